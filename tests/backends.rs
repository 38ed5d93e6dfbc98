//! Every backend against the block protocol and against the CPU reference. Each check is a
//! function of `Backend`s written once and instantiated per backend; the tolerances and why
//! they are what they are: docs/gpu.md.

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::gpu::{self, GpuBackend, GpuDevice, GpuKernel, GpuOptions};
use cumulearn::backend::Backend;
use cumulearn::batch::Batch;
use cumulearn::bench::bench_batch;
use cumulearn::config::{Condition, Config};
use cumulearn::metrics::BlockRow;
use cumulearn::model::agent::N_PRED;
use cumulearn::model::step;
use cumulearn::records::{BlockMetrics, BlockSpec, Grids, TdPrevious, WorldState, PHASE_TRAIN};
use std::sync::Mutex;

/// llvmpipe spreads each dispatch over every core, so GPU tests run one at a time.
static ONE_GPU_TEST: Mutex<()> = Mutex::new(());

/// Weights: |a - b| <= RTOL max(|a|, |b|) + ATOL S, S the largest |w| of the same network in
/// the same world (docs/gpu.md).
const RTOL: f32 = 1e-3;
const ATOL: f32 = 1e-4;
/// Float state and metrics: |a - b| <= STATE_TOL max(1, |a|, |b|).
const STATE_TOL: f32 = 1e-4;

fn cpu(batch: &Batch) -> Box<dyn Backend> {
    Box::new(CpuBackend::new(batch.grids, batch.params()))
}

fn gpu_with(batch: &Batch, kernel: GpuKernel, options: impl FnOnce(GpuOptions) -> GpuOptions) -> Box<dyn Backend> {
    let device = GpuDevice::new().expect("an adapter exists, so it opens");
    let options = options(GpuOptions { kernel, ..GpuOptions::for_adapter(&device.info) });
    Box::new(GpuBackend::on(device, batch.grids, batch.params(), options).expect("the batch fits"))
}

fn gpu(kernel: GpuKernel) -> impl Fn(&Batch) -> Box<dyn Backend> {
    move |batch| gpu_with(batch, kernel, |o| o)
}

/// A GPU test per kernel: `name::invocation` and `name::workgroup` run `name(kernel)`, each
/// skipping (saying why) without an adapter.
macro_rules! for_each_kernel {
    ($($name:ident),* $(,)?) => {$(
        mod $name {
            use super::*;

            #[test]
            fn invocation() {
                let Some(_gpu) = gpu_test(concat!(stringify!($name), "::invocation")) else { return };
                super::$name(GpuKernel::Invocation);
            }

            #[test]
            fn workgroup() {
                let Some(_gpu) = gpu_test(concat!(stringify!($name), "::workgroup")) else { return };
                super::$name(GpuKernel::Workgroup);
            }
        }
    )*};
}

/// `None` (after saying why) when there is no adapter; else the lock that serializes GPU tests.
fn gpu_test(name: &str) -> Option<std::sync::MutexGuard<'static, ()>> {
    cumulearn::testing::adapter_or_skip(name).then(|| ONE_GPU_TEST.lock().unwrap_or_else(|e| e.into_inner()))
}

/// `n` worlds cycling through the three conditions, seeds 1..=n.
fn worlds(n: usize) -> Batch {
    bench_batch(n).expect("paper config")
}

/// `worlds(n)`, with random initial weights in every other world, test noise off in every
/// third and the TD errors' stored read-outs (`learning.td_previous = "stored"`) in every
/// fourth, so that the device's weight initialisation, noise scaling and both TD readings are
/// compared too.
fn varied_worlds(n: usize) -> Batch {
    let mut b = worlds(n);
    for (i, w) in b.worlds.iter_mut().enumerate() {
        w.params.agent.init_weights = if i % 2 == 1 { 0.05 } else { 0.0 };
        w.params.agent.test_noise = if i % 3 == 2 { 0.0 } else { 1.0 };
        w.params.learning.td_previous = if i % 4 == 3 { TdPrevious::STORED } else { TdPrevious::UPDATED };
    }
    b
}

// ---- the block protocol, for any backend ----

fn follows_the_block_protocol(make: impl Fn(&Batch) -> Box<dyn Backend>) {
    let batch = worlds(6);
    let mut b = make(&batch);
    let m = b.run_block(BlockSpec { train_target: 3, test_trials: 2 }).unwrap();
    let s = b.states().unwrap();
    for (i, (m, s)) in m.iter().zip(&s).enumerate() {
        assert_eq!((m.train_trials, m.test_trials), (3, 2), "world {i}: {m:?}");
        assert!((3..=3 * 40).contains(&m.train_steps) && (2..=2 * 40).contains(&m.test_steps), "world {i}: {m:?}");
        assert!(
            m.eaten <= 2 && m.l_food <= 2 && m.l_distr <= 2 && m.touch <= 2 && m.train_eaten + m.train_fell <= 3,
            "world {i}: {m:?}"
        );
        // The block ended at a trial's end: a fresh trial, training next.
        assert_eq!(
            (s.block_done, s.phase, s.train_trials, s.trial, s.step, s.has_prev),
            (1, PHASE_TRAIN, 3, 5, 0, 0),
            "world {i}"
        );
    }
    // A target already reached: one more training trial, then the tests.
    let m = b.run_block(BlockSpec { train_target: 3, test_trials: 1 }).unwrap();
    let s = b.states().unwrap();
    for (m, s) in m.iter().zip(&s) {
        assert_eq!((m.train_trials, m.test_trials, s.train_trials, s.trial), (1, 1, 4, 7));
    }
    let w = b.weights().unwrap();
    assert_eq!(w.len(), 6 * batch.grids.weights_per_world());
    assert!(w.iter().all(|x| x.is_finite()) && w.iter().any(|&x| x != 0.0), "learning changed the weights");
}

#[test]
fn cpu_follows_the_block_protocol() {
    follows_the_block_protocol(cpu);
}

fn gpu_follows_the_block_protocol(kernel: GpuKernel) {
    follows_the_block_protocol(gpu(kernel));
}

// ---- determinism, for any backend ----

/// Metrics, states and weights after one block.
type Snapshot = (Vec<BlockMetrics>, Vec<WorldState>, Vec<f32>);

fn snapshot(b: &mut dyn Backend, spec: BlockSpec) -> Snapshot {
    let m = b.run_block(spec).unwrap();
    (m, b.states().unwrap(), b.weights().unwrap())
}

fn is_deterministic(make: impl Fn(&Batch) -> Box<dyn Backend>) {
    let batch = worlds(5);
    let spec = BlockSpec { train_target: 4, test_trials: 2 };
    let a = snapshot(make(&batch).as_mut(), spec);
    let b = snapshot(make(&batch).as_mut(), spec);
    assert!(a == b, "two runs of the same batch differ");
}

#[test]
fn cpu_is_deterministic() {
    is_deterministic(cpu);
}

fn gpu_is_deterministic(kernel: GpuKernel) {
    is_deterministic(gpu(kernel));
}

/// A fresh backend loaded with another's state at a block end continues exactly as the
/// original does; a snapshot of the wrong batch is refused.
fn continues_from_a_loaded_snapshot(
    make: impl Fn(&Batch) -> Box<dyn Backend>,
    fresh: impl Fn(&Batch) -> Box<dyn Backend>,
) {
    let batch = varied_worlds(5);
    let mut a = make(&batch);
    let (_, states, weights) = snapshot(a.as_mut(), BlockSpec { train_target: 3, test_trials: 2 });
    let next = BlockSpec { train_target: 6, test_trials: 2 };
    let expected = snapshot(a.as_mut(), next);
    let mut b = fresh(&batch);
    b.load(&states, &weights).unwrap();
    assert!(
        b.states().unwrap() == states && b.weights().unwrap() == weights,
        "load then read back changed the snapshot"
    );
    assert!(snapshot(b.as_mut(), next) == expected, "the loaded backend continued differently");

    let err = b.load(&states[..4], &weights).unwrap_err().to_string();
    assert!(err.contains("4 world states") && err.contains("batch of 5 worlds"), "{err}");
    let mut mid = states.clone();
    mid[2].block_done = 0;
    assert!(b.load(&mid, &weights).unwrap_err().to_string().contains("world 2 is not at the end of a block"));
}

#[test]
fn cpu_continues_from_a_loaded_snapshot() {
    continues_from_a_loaded_snapshot(cpu, cpu);
}

fn gpu_continues_from_a_loaded_snapshot(kernel: GpuKernel) {
    // Loaded into weights split over three buffers.
    let two_worlds = |b: &Batch| 2 * b.grids.weights_per_world() as u64 * 4;
    continues_from_a_loaded_snapshot(gpu(kernel), |b| {
        gpu_with(b, kernel, |o| GpuOptions { max_binding_bytes: Some(two_worlds(b)), ..o })
    });
    // A CPU checkpoint goes on on the device (the state layout is shared).
    let batch = varied_worlds(5);
    let (_, states, weights) = snapshot(cpu(&batch).as_mut(), BlockSpec { train_target: 3, test_trials: 2 });
    let mut g = gpu(kernel)(&batch);
    g.load(&states, &weights).unwrap();
    assert!(g.states().unwrap() == states && g.weights().unwrap() == weights);
    g.run_block(BlockSpec { train_target: 6, test_trials: 2 }).unwrap();
    assert!(g.states().unwrap().iter().all(|s| s.train_trials == 6 && s.block_done == 1));
}

fn gpu_weights_split_over_buffers_give_the_same_bits(kernel: GpuKernel) {
    let batch = worlds(7);
    let three_worlds = 3 * batch.grids.weights_per_world() as u64 * 4;
    let limits = GpuDevice::new().unwrap().limits;
    let split = gpu::split(&batch.grids, 7, &limits, Some(three_worlds)).unwrap();
    assert_eq!((split.worlds_per_chunk, split.chunks), (3, 3));
    let spec = BlockSpec { train_target: 3, test_trials: 1 };
    let whole = snapshot(gpu(kernel)(&batch).as_mut(), spec);
    // Also fewer steps per dispatch: the same block in more submissions.
    let parts =
        |o| GpuOptions { max_binding_bytes: Some(three_worlds), steps_per_dispatch: 5, dispatches_per_submit: 3, ..o };
    let parts = snapshot(gpu_with(&batch, kernel, parts).as_mut(), spec);
    assert!(whole == parts, "splitting the weights over three buffers, or the dispatch size, changed the results");
}

fn gpu_refuses_results_when_the_device_cut_its_loops_short(kernel: GpuKernel) {
    let batch = worlds(2);
    let cpu_adapter = GpuDevice::new().unwrap().info.device_type == wgpu::DeviceType::Cpu;
    let mut b = gpu_with(&batch, kernel, |o| GpuOptions { steps_per_dispatch: 1000, dispatches_per_submit: 1, ..o });
    let r = b.run_block(BlockSpec { train_target: 30, test_trials: 0 });
    if cpu_adapter {
        let msg = r.expect_err("1,000 steps take more than llvmpipe's 65,535 loop iterations").to_string();
        assert!(msg.contains("steps_per_dispatch"), "{msg}");
    } else {
        r.expect("a GPU runs every loop to its end");
    }
}

fn gpu_runs_an_empty_batch(kernel: GpuKernel) {
    let mut b = gpu(kernel)(&worlds(0));
    assert!(b.run_block(BlockSpec { train_target: 1, test_trials: 1 }).unwrap().is_empty());
    assert!(b.states().unwrap().is_empty() && b.weights().unwrap().is_empty());
}

fn gpu_refuses_a_batch_over_the_binding_limit(kernel: GpuKernel) {
    let batch = worlds(600);
    let device = GpuDevice::new().unwrap();
    let options = GpuOptions { kernel, max_binding_bytes: Some(120_000), ..GpuOptions::for_adapter(&device.info) };
    let err = GpuBackend::on(device, batch.grids, batch.params(), options)
        .err()
        .expect("600 worlds' states need 153,600 bytes");
    let msg = err.to_string();
    let largest = 120_000 / std::mem::size_of::<WorldState>();
    assert!(
        msg.contains("max_binding_bytes") && msg.contains(&format!("the largest batch that fits is {largest} worlds")),
        "{msg}"
    );
}

fn gpu_dispatches_in_2d_beyond_the_per_dimension_limit(kernel: GpuKernel) {
    // 20 worlds: 3 workgroups of the invocation kernel on llvmpipe, 20 of the workgroup
    // kernel; at most 2 per dimension they go 2-D, with groups to spare in the last row.
    let batch = varied_worlds(20);
    let spec = BlockSpec { train_target: 2, test_trials: 1 };
    let flat = snapshot(gpu(kernel)(&batch).as_mut(), spec);
    let tiled = snapshot(
        gpu_with(&batch, kernel, |o| GpuOptions { max_workgroups_per_dimension: Some(2), ..o }).as_mut(),
        spec,
    );
    assert!(flat == tiled, "a 2-D dispatch changed the results");
}

/// A batch of more worlds than max_compute_workgroups_per_dimension (65,535 on Vulkan) lets
/// workgroups along one dimension, with the workgroup kernel's workgroup per world: where a
/// chunk holds them all it is dispatched in 2-D, elsewhere (llvmpipe's 128 MiB bindings hold
/// 6,145 of these worlds) it is split into chunks. Small grids and one-step trials keep it
/// short (1.4 GB of weights); the last worlds match the CPU. (The forced limit above tests the
/// 2-D dispatch of both kernels on any adapter.)
#[test]
fn gpu_runs_more_than_65535_worlds() {
    let Some(_gpu) = gpu_test("gpu_runs_more_than_65535_worlds") else { return };
    let kernel = GpuKernel::Workgroup;
    let n = 65_536 + 64;
    let mut batch = worlds(n);
    batch.grids = Grids { eye_grid: 5, arm_grid: 5, predictor_grid: 5 };
    for w in &mut batch.worlds {
        w.params.world.max_steps = 1;
    }
    let limits = GpuDevice::new().unwrap().limits;
    let plan = gpu::split(&batch.grids, n, &limits, None).unwrap();
    let (x, y) = gpu::dispatch_shape(plan.worlds_per_chunk as u32, limits.max_compute_workgroups_per_dimension);
    eprintln!(
        "{n} worlds: {} chunks of up to {} worlds, dispatched as {x} x {y} workgroups",
        plan.chunks, plan.worlds_per_chunk
    );
    // One trial of one step per world, one dispatch per submission: on llvmpipe every
    // workgroup of a dispatch costs its start even when its world is done.
    let spec = BlockSpec { train_target: 1, test_trials: 0 };
    let mut g = gpu_with(&batch, kernel, |o| GpuOptions { dispatches_per_submit: 1, ..o });
    let m = g.run_block(spec).unwrap();
    let s = g.states().unwrap();
    let tail: Vec<usize> = (n - 64..n).collect();
    let mut last = batch.clone();
    last.worlds = tail.iter().map(|&i| batch.worlds[i].clone()).collect();
    let mut c = cpu(&last);
    let mc = c.run_block(spec).unwrap();
    let sc = c.states().unwrap();
    for (k, &i) in tail.iter().enumerate() {
        assert_eq!(counts(&m[i]), counts(&mc[k]), "world {i}");
        assert_eq!(discrete(&s[i]), discrete(&sc[k]), "world {i}");
    }
    assert!(m.iter().all(|m| m.train_trials == 1 && m.train_steps == 1), "every world ran the block");
}

for_each_kernel!(
    gpu_follows_the_block_protocol,
    gpu_is_deterministic,
    gpu_continues_from_a_loaded_snapshot,
    gpu_weights_split_over_buffers_give_the_same_bits,
    gpu_refuses_results_when_the_device_cut_its_loops_short,
    gpu_runs_an_empty_batch,
    gpu_refuses_a_batch_over_the_binding_limit,
    gpu_dispatches_in_2d_beyond_the_per_dimension_limit,
    gpu_matches_cpu_exactly_on_events_after_a_short_block,
    gpu_matches_cpu_after_2000_learning_steps,
    gpu_learning_curves_agree_with_cpu_over_1000_trials,
);

// ---- the GPU against the CPU reference ----

/// How two backends' runs of the same batch compare, world by world.
#[derive(Debug, Default)]
struct Comparison {
    /// Worlds whose discrete events (metric counts, discrete state) differ.
    diverged: Vec<usize>,
    /// Among the others: worlds with a weight, float state or float metric out of tolerance.
    out_of_tolerance: Vec<(usize, String)>,
    /// Largest weight difference over S (the network's largest |w|), and over the
    /// tolerance, among the others.
    worst_weight: f32,
    worst_vs_tolerance: f32,
    /// The world of `worst_vs_tolerance`.
    worst_world: usize,
}

fn counts(m: &BlockMetrics) -> [u32; 10] {
    [
        m.train_steps,
        m.train_trials,
        m.test_steps,
        m.test_trials,
        m.eaten,
        m.l_food,
        m.l_distr,
        m.touch,
        m.train_eaten,
        m.train_fell,
    ]
}

fn discrete(s: &WorldState) -> [u32; 17] {
    [
        s.held,
        s.step,
        s.trial,
        s.train_trials,
        s.test_done,
        s.phase,
        s.block_done,
        s.has_prev,
        s.event,
        s.grasp,
        s.saw_food,
        s.saw_distr,
        s.touched,
        s.touch_in,
        s.fired[0],
        s.fired[1],
        s.fired[2],
    ]
}

fn floats(s: &WorldState) -> Vec<f32> {
    [
        &s.eye[..],
        &s.food[..],
        &s.joints[..],
        &s.eye_in[..],
        &s.arm_in[..],
        &s.pred_in[..],
        &s.eye_o[..],
        &s.eye_on[..],
        &s.arm_o[..],
        &s.arm_on[..],
        &s.value[..],
        &s.pred[..],
        &s.error_fast[..],
        &s.error_slow[..],
    ]
    .concat()
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= STATE_TOL * a.abs().max(b.abs()).max(1.0)
}

/// The networks' ranges in one world's weights.
fn networks(g: &Grids) -> Vec<std::ops::Range<usize>> {
    let mut r = vec![0..g.arm_offset(), g.arm_offset()..g.pred_offset(0)];
    r.extend((0..N_PRED).map(|k| g.pred_offset(k)..g.pred_offset(k + 1)));
    r
}

/// Runs `blocks` on both backends and compares them after each block.
fn compare(
    grids: &Grids,
    reference: &mut dyn Backend,
    other: &mut dyn Backend,
    blocks: &[BlockSpec],
) -> (Comparison, Vec<Vec<BlockMetrics>>, Vec<Vec<BlockMetrics>>) {
    let (mut ra, mut rb) = (Vec::new(), Vec::new());
    for &spec in blocks {
        ra.push(reference.run_block(spec).unwrap());
        rb.push(other.run_block(spec).unwrap());
    }
    let (sa, sb) = (reference.states().unwrap(), other.states().unwrap());
    let (wa, wb) = (reference.weights().unwrap(), other.weights().unwrap());
    let per = grids.weights_per_world();
    let mut c = Comparison::default();
    for i in 0..sa.len() {
        let events_a: Vec<_> = ra.iter().map(|m| counts(&m[i])).collect();
        let events_b: Vec<_> = rb.iter().map(|m| counts(&m[i])).collect();
        if events_a != events_b || discrete(&sa[i]) != discrete(&sb[i]) {
            c.diverged.push(i);
            continue;
        }
        let mut bad = Vec::new();
        let (fa, fb) = (floats(&sa[i]), floats(&sb[i]));
        if let Some(k) = (0..fa.len()).find(|&k| !close(fa[k], fb[k])) {
            bad.push(format!("state float {k}: {} vs {}", fa[k], fb[k]));
        }
        for (ma, mb) in ra.iter().zip(&rb) {
            let (x, y) = (&ma[i], &mb[i]);
            if !(close(x.r_food, y.r_food) && close(x.r_distr, y.r_distr) && close(x.r_touch, y.r_touch)) {
                bad.push(format!("reinforcement sums {x:?} vs {y:?}"));
            }
        }
        for net in networks(grids) {
            let (a, b) = (&wa[i * per..][net.clone()], &wb[i * per..][net.clone()]);
            let scale = a.iter().fold(0f32, |m, x| m.max(x.abs()));
            for (k, (&x, &y)) in a.iter().zip(b).enumerate() {
                let d = (x - y).abs();
                let tol = RTOL * x.abs().max(y.abs()) + ATOL * scale;
                c.worst_weight = c.worst_weight.max(if scale > 0.0 { d / scale } else { d });
                let vs = if tol > 0.0 { d / tol } else { d };
                if vs > c.worst_vs_tolerance {
                    (c.worst_vs_tolerance, c.worst_world) = (vs, i);
                }
                if d > tol {
                    bad.push(format!("weight {} of network {net:?}: {x} vs {y} (S = {scale})", net.start + k));
                    break;
                }
            }
        }
        if !bad.is_empty() {
            c.out_of_tolerance.push((i, bad.join("; ")));
        }
    }
    (c, ra, rb)
}

fn gpu_matches_cpu_exactly_on_events_after_a_short_block(kernel: GpuKernel) {
    let batch = varied_worlds(64);
    let (c, _, _) = compare(
        &batch.grids,
        cpu(&batch).as_mut(),
        gpu(kernel)(&batch).as_mut(),
        &[BlockSpec { train_target: 3, test_trials: 1 }],
    );
    assert!(c.diverged.is_empty(), "worlds whose events differ: {:?}", c.diverged);
    assert!(c.out_of_tolerance.is_empty(), "{:?}", c.out_of_tolerance);
    eprintln!(
        "64 worlds, 4 trials: events identical; worst weight difference {:e} S, {:.3} of the tolerance",
        c.worst_weight, c.worst_vs_tolerance
    );
}

fn gpu_matches_cpu_after_2000_learning_steps(kernel: GpuKernel) {
    let batch = varied_worlds(64);
    let (c, m, _) = compare(
        &batch.grids,
        cpu(&batch).as_mut(),
        gpu(kernel)(&batch).as_mut(),
        &[BlockSpec { train_target: 60, test_trials: 5 }],
    );
    let fewest = m[0].iter().map(|m| m.train_steps).min().unwrap();
    assert!(fewest >= 2000, "every world learns for at least 2,000 steps (fewest {fewest})");
    eprintln!(
        "64 worlds, >= {fewest} learning steps: {} diverged {:?}; worst weight difference {:e} S, {:.3} of the tolerance",
        c.diverged.len(),
        c.diverged,
        c.worst_weight,
        c.worst_vs_tolerance
    );
    // A float difference can flip a threshold (docs/gpu.md); one world in 64 may diverge.
    assert!(c.diverged.len() <= 1, "worlds whose events differ: {:?}", c.diverged);
    assert!(c.out_of_tolerance.is_empty(), "{:?}", c.out_of_tolerance);
}

for_each_kernel!(gpu_matches_cpu_with_progress_and_a_flickering_distractor);

fn gpu_matches_cpu_with_progress_and_a_flickering_distractor(kernel: GpuKernel) {
    // The four conditions in the paper's world and with the distractor unseen half the time,
    // 3 seeds each.
    let mut config = Config::paper();
    config.run.conditions = Condition::ALL.to_vec();
    config.run.seeds = 3;
    config.sweep.axes.insert("world.distractor_flicker".into(), vec![0.0, 0.5]);
    config.learning.progress_fast = 50.0;
    config.learning.progress_slow = 1000.0;
    config.learning.progress_rising = 0.5;
    let batch = Batch::from_config(&config).unwrap();
    // Fresh worlds given a history: every sensor has fired 1,000 times, the food sensor's
    // error falling (0.8 on the slow average, 0.2 on the fast), the distractor's rising (a
    // rising error pays half its relative size here), so that both kinds of progress are paid
    // from the start.
    let mut states: Vec<WorldState> = batch.params().iter().map(step::init_world).collect();
    for s in &mut states {
        s.block_done = 1;
        (s.fired, s.error_fast, s.error_slow) = ([1000; 3], [0.2, 0.9, 0.5], [0.8, 0.3, 0.5]);
    }
    let weights = vec![0.0; batch.worlds.len() * batch.grids.weights_per_world()];
    let (mut a, mut b) = (cpu(&batch), gpu(kernel)(&batch));
    a.load(&states, &weights).unwrap();
    b.load(&states, &weights).unwrap();
    let (c, m, _) = compare(&batch.grids, a.as_mut(), b.as_mut(), &[BlockSpec { train_target: 40, test_trials: 5 }]);
    eprintln!(
        "{} worlds with progress and flicker: {} diverged {:?}; worst weight difference {:e} S, {:.3} of the tolerance (world {})",
        batch.worlds.len(),
        c.diverged.len(),
        c.diverged,
        c.worst_weight,
        c.worst_vs_tolerance,
        c.worst_world
    );
    // The comparison saw progress paid in the tests.
    let progress = |i: usize| batch.worlds[i].condition == Condition::Progress;
    assert!((0..batch.worlds.len()).any(|i| progress(i) && m[0][i].r_food + m[0][i].r_distr + m[0][i].r_touch > 0.0));
    assert!(c.diverged.len() <= 1, "worlds whose events differ: {:?}", c.diverged);
    assert!(c.out_of_tolerance.is_empty(), "{:?}", c.out_of_tolerance);
}

// ---- learning curves ----

/// Per block, the seeds' mean and standard error of the mean of `f`, for one condition.
fn curve(blocks: &[Vec<BlockMetrics>], worlds: &[usize], f: fn(&BlockMetrics) -> f64) -> Vec<(f64, f64)> {
    blocks
        .iter()
        .map(|m| {
            let xs: Vec<f64> = worlds.iter().map(|&i| f(&m[i])).collect();
            let n = xs.len() as f64;
            let mean = xs.iter().sum::<f64>() / n;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
            (mean, (var / n).sqrt())
        })
        .collect()
}

/// Trains `seeds` worlds per condition for `trials` trials with a test block of `test` trials
/// every `every`, on the CPU and the GPU, and checks that each condition's curves of
/// performance, L-Food and Touch agree within the spread between seeds: per block within
/// four standard errors of the difference, and the mean over the last 10 blocks within three.
fn curves_agree(kernel: GpuKernel, seeds: u32, trials: u32, every: u32, test: u32) {
    let mut config = Config::paper();
    config.run.seeds = seeds;
    let batch = Batch::from_config(&config).unwrap();
    let blocks: Vec<BlockSpec> =
        (1..=trials / every).map(|k| BlockSpec { train_target: k * every, test_trials: test }).collect();
    let (c, mc, mg) = compare(&batch.grids, cpu(&batch).as_mut(), gpu(kernel)(&batch).as_mut(), &blocks);
    eprintln!("{} worlds x {trials} trials: {} diverged {:?}", batch.worlds.len(), c.diverged.len(), c.diverged);
    type Measure = (&'static str, fn(&BlockMetrics) -> f64);
    let measures: [Measure; 3] = [
        ("perf", |m| BlockRow::from_metrics(m).perf),
        ("L-Food", |m| BlockRow::from_metrics(m).l_food),
        ("Touch", |m| BlockRow::from_metrics(m).touch),
    ];
    for cond in &config.run.conditions {
        let members: Vec<usize> = (0..batch.worlds.len()).filter(|&i| batch.worlds[i].condition == *cond).collect();
        for (name, f) in measures {
            let (a, b) = (curve(&mc, &members, f), curve(&mg, &members, f));
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                let se = (x.1 * x.1 + y.1 * y.1).sqrt();
                assert!(
                    (x.0 - y.0).abs() <= 4.0 * se + 1e-9,
                    "{cond} {name}, block {k}: CPU {:.1} ± {:.1}, GPU {:.1} ± {:.1}",
                    x.0,
                    x.1,
                    y.0,
                    y.1
                );
            }
            let tail = a.len().saturating_sub(10);
            let fin = |c: &[(f64, f64)]| c[tail..].iter().map(|p| p.0).sum::<f64>() / (c.len() - tail) as f64;
            let se = |c: &[(f64, f64)]| c[tail..].iter().map(|p| p.1).sum::<f64>() / (c.len() - tail) as f64;
            let (fa, fb) = (fin(&a), fin(&b));
            eprintln!("{cond} {name}: final CPU {fa:.2}, GPU {fb:.2} (seed SE {:.2})", se(&a));
            assert!(
                (fa - fb).abs() <= 3.0 * (se(&a).powi(2) + se(&b).powi(2)).sqrt() + 1e-9,
                "{cond} {name}: final CPU {fa:.2} vs GPU {fb:.2}"
            );
        }
    }
}

fn gpu_learning_curves_agree_with_cpu_over_1000_trials(kernel: GpuKernel) {
    // 15 worlds: two workgroups of the invocation kernel on llvmpipe, one per core. The
    // workgroup kernel runs about 6 times slower there (docs/gpu.md): 300 trials on a CPU
    // adapter keep CI short.
    let cpu_adapter = GpuDevice::new().unwrap().info.device_type == wgpu::DeviceType::Cpu;
    let trials = if kernel == GpuKernel::Workgroup && cpu_adapter { 300 } else { 1000 };
    curves_agree(kernel, 5, trials, 100, 20);
}

#[test]
#[ignore = "about 15 million world-steps: minutes on a GPU, far too long on llvmpipe for CI; run with --ignored"]
fn gpu_learning_curves_agree_with_cpu_over_20000_trials() {
    let Some(_gpu) = gpu_test("gpu_learning_curves_agree_with_cpu_over_20000_trials") else { return };
    for kernel in [GpuKernel::Invocation, GpuKernel::Workgroup] {
        curves_agree(kernel, 6, 20_000, 500, 50);
    }
}
