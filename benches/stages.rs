//! Where a CPU step's time goes (docs/cpu.md): each stage of `model::step` timed alone by
//! criterion, on a world part-way through training, in the portable build (a stage called
//! from here is compiled without the step's AVX copies); and, built with the `profile`
//! feature, the portable build's cycles per world-step of each stage inside whole steps
//! (rdtsc, `model::profile`), with the threads' idle time at each block's join.
//!
//! `cargo bench --features profile --bench stages` (or `scripts/cpu-profile.sh`, which adds
//! callgrind's instruction counts).

use criterion::{black_box, Criterion};
use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::Backend;
use cumulearn::commands::bench::bench_batch;
use cumulearn::experiment::batch::Batch;
use cumulearn::experiment::config::Config;
use cumulearn::model::agent::{self, N_PRED};
use cumulearn::model::kernel::Portable;
use cumulearn::model::profile::{self, STAGES};
use cumulearn::model::rbf::{eval_with, learn_with};
use cumulearn::model::reinforcement::{learning_progress, signal};
use cumulearn::model::rng::{draw, STREAM_ACTION, STREAM_GRASP};
use cumulearn::model::simd::Isa;
use cumulearn::model::step::{predictor_inputs, Nets};
use cumulearn::model::world;
use cumulearn::records::BlockSpec;
use cumulearn::run_dir::RunDir;
use std::time::Duration;

/// 64 worlds (the three conditions), 100 training trials and 10 test trials each: cycles per
/// world-step of each stage, less the timers' own cost, in the portable build (the AVX
/// copies call their intrinsics out of line in a profiling build: `model::profile`).
fn cycles_per_stage() {
    let overhead = profile::overhead();
    println!("stage cycles per world-step (rdtsc; timer overhead {overhead} cycles a call subtracted)");
    println!("{:<10} {}", "isa", STAGES.map(|s| format!("{s:>10}")).join(""));
    let isa = Isa::Portable;
    {
        let batch = bench_batch(64).expect("paper config");
        let mut b = CpuBackend::with_isa(batch.grids, batch.params(), isa);
        profile::take();
        let m = b.run_block(BlockSpec { train_target: 100, test_trials: 10 }).expect("block");
        let t = profile::take();
        let steps: u64 = m.iter().map(|m| m.train_steps as u64 + m.test_steps as u64).sum();
        let per = |i: usize| (t.cycles[i].saturating_sub(t.calls[i] * overhead)) as f64 / steps as f64;
        let stages: Vec<f64> = (0..STAGES.len()).map(per).collect();
        // `draws` is marked inside `act` (step.rs's `choose`): the step's own part is the
        // step less the stages marked directly in it.
        let inner = |i: &usize| STAGES[*i] == "draws";
        let rest =
            stages[STAGES.len() - 1] - (0..STAGES.len() - 1).filter(|i| !inner(i)).map(|i| stages[i]).sum::<f64>();
        let idle = 1.0 - t.cycles[STAGES.len() - 1] as f64 / t.pool as f64;
        let cols: String = stages.iter().map(|c| format!("{c:>10.0}")).collect();
        println!("{:<10} {cols}   bookkeeping {rest:.0}, idle at the join {:.1}%", isa.name(), 100.0 * idle);
    }
}

/// The join at fig. 3's blocks' ends: its 30 worlds from results/fig3's last checkpoint (500,000
/// trials in), two more blocks of 500 training and 50 test trials on the pool's threads. Each
/// world's work is taken as its steps: the block's end on `threads` threads when worlds are
/// taken in the batch's order, longest first by the last block (what `CpuBackend` does), and
/// the bound no order beats; then the measured idle time of the threads (rdtsc).
fn fig3_join() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results/fig3");
    let run = RunDir::read(&dir);
    let c = Config::load(Some(&run.config_path()), &[]).expect("results/fig3/config.toml");
    let ck = run.checkpoint().expect("results/fig3/checkpoint.bin");
    let batch = Batch::from_config(&c).expect("fig3 batch");
    let mut b = CpuBackend::with_isa(batch.grids, batch.params(), Isa::Portable);
    b.load(&ck.states, &ck.weights).expect("the checkpoint's worlds");
    let threads = rayon::current_num_threads();
    let mut last: Vec<u64> = Vec::new();
    for block in 1..=2u32 {
        profile::take();
        let spec = BlockSpec { train_target: ck.trials() + 500 * block, test_trials: 50 };
        let m = b.run_block(spec).expect("block");
        let t = profile::take();
        let steps: Vec<u64> = m.iter().map(|m| m.train_steps as u64 + m.test_steps as u64).collect();
        if block == 2 {
            let total: u64 = steps.iter().sum();
            let bound = (total as f64 / threads as f64).max(*steps.iter().max().unwrap_or(&0) as f64);
            let mut order: Vec<usize> = (0..steps.len()).collect();
            let in_order = end(&steps, &order, threads);
            order.sort_by_key(|&i| std::cmp::Reverse(last[i]));
            let longest_first = end(&steps, &order, threads);
            let idle = |e: f64| 100.0 * (1.0 - total as f64 / (threads as f64 * e));
            println!(
                "fig3 block's end on {threads} threads, in world-steps (steps {}..{} a world): in the batch's order \
                 {in_order:.0} ({:.1}% idle), longest first {longest_first:.0} ({:.1}% idle), bound {bound:.0} \
                 ({:.1}%); measured idle {:.1}%",
                steps.iter().min().unwrap_or(&0),
                steps.iter().max().unwrap_or(&0),
                idle(in_order),
                idle(longest_first),
                idle(bound),
                100.0 * (1.0 - t.cycles[STAGES.len() - 1] as f64 / t.pool as f64)
            );
        }
        last = steps;
    }
}

/// When the last of the worlds ends, `threads` taking them in `order`, each the next one as it
/// finishes the last (greedy list scheduling), a world's work being its `steps`.
fn end(steps: &[u64], order: &[usize], threads: usize) -> f64 {
    let mut free = vec![0u64; threads];
    for &i in order {
        let t = (0..threads).min_by_key(|&t| free[t]).unwrap_or(0);
        free[t] += steps[i];
    }
    *free.iter().max().unwrap_or(&0) as f64
}

fn stages_alone(c: &mut Criterion) {
    // A world of the intrinsic condition, 30 trials into training.
    let batch = bench_batch(3).expect("paper config");
    let (p, g) = (batch.params()[2], batch.grids);
    let mut b = CpuBackend::with_isa(g, batch.params(), Isa::Portable);
    b.run_block(BlockSpec { train_target: 30, test_trials: 0 }).expect("block");
    let s = b.states().expect("states")[2];
    let n = g.weights_per_world();
    let mut w = b.weights().expect("weights")[2 * n..3 * n].to_vec();
    let k = Portable;
    let sen = world::observe_with(k, &p, &s);
    let eye_in = [sen.food[0], sen.food[1], sen.distr[0], sen.distr[1]];
    let arm_in = [s.joints[0], s.joints[1], sen.hand_rel[0], sen.hand_rel[1]];
    let (ew, aw) = agent::controller_windows_with(k, &p, &g, eye_in, arm_in, sen.touch as u32);
    let aw = [aw];
    let motion = world::plan_with(k, &p.world, &s, &sen, [0.1, -0.1], [1.0, -1.0]);
    let pin = predictor_inputs(&p, &sen, s.food, &motion);
    let pws = agent::all_pred_windows_with(k, &p, &g, pin);

    let mut group = c.benchmark_group("stage");
    group.sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    group.bench_function("sense", |bench| bench.iter(|| world::observe_with(k, &p, black_box(&s))));
    group.bench_function("codes", |bench| {
        bench.iter(|| {
            let c = agent::controller_windows_with(k, &p, &g, black_box(eye_in), arm_in, sen.touch as u32);
            (c, agent::all_pred_windows_with(k, &p, &g, black_box(pin)))
        })
    });
    group.bench_function("eval", |bench| {
        let nets = Nets::split(&g, &mut w);
        bench.iter(|| {
            let eo: [f32; agent::EYE_OUT] = eval_with(k, nets.eye, g.eye_units(), black_box(&ew));
            let ao: [f32; agent::ARM_OUT] = eval_with(k, nets.arm, g.arm_units(), black_box(&aw));
            let po: [[f32; 1]; N_PRED] = std::array::from_fn(|j| eval_with(k, nets.pred[j], g.pred_units(), &pws[j]));
            (eo, ao, po)
        })
    });
    group.bench_function("learn", |bench| {
        let mut nets = Nets::split(&g, &mut w);
        // Coefficients small enough that repeated updates stay far from overflow.
        let c = black_box(1e-9f32);
        bench.iter(|| {
            learn_with(k, nets.eye, g.eye_units(), &ew, [c; agent::EYE_OUT]);
            learn_with(k, nets.arm, g.arm_units(), &aw, [c; agent::ARM_OUT]);
            for (j, pw) in pws.iter().enumerate() {
                learn_with(k, nets.pred[j], g.pred_units(), pw, [c]);
            }
        })
    });
    let active = [sen.fovea_food, sen.fovea_distr, sen.touch];
    group.bench_function("reinforce", |bench| {
        bench.iter(|| {
            signal(&p, active, black_box(s.pred), learning_progress(&p.learning, &s), s.fired, false, s.grasp == 1)
        })
    });
    group.bench_function("draws", |bench| {
        bench.iter(|| {
            (draw(p.seed, s.trial, black_box(s.step), STREAM_ACTION), draw(p.seed, s.trial, s.step, STREAM_GRASP))
        })
    });
    group.bench_function("act", |bench| {
        bench.iter(|| {
            let mut t = s;
            let m = world::plan_with(k, &p.world, &t, &sen, black_box([0.1, -0.1]), [1.0, -1.0]);
            world::apply(&p.world, &mut t, &sen, &m, false);
            t
        })
    });
    group.finish();
}

fn main() {
    if profile::ON {
        cycles_per_stage();
        fig3_join();
    } else {
        println!("built without the profile feature: no per-stage cycles (`--features profile`)");
    }
    let mut c = Criterion::default().configure_from_args();
    stages_alone(&mut c);
    c.final_summary();
}
