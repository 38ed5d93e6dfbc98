//! `cumulearn check`: a backend against the CPU reference, the checks `tests/backends.rs`
//! runs (the tests call these functions), as a command for anyone about to trust a sweep to
//! a new device. Each check runs the same batch on both backends and compares them world by
//! world: discrete events exactly, weights, float state and reinforcement sums within the
//! tolerances below, learning curves within the spread between seeds. Why the tolerances
//! are what they are: docs/gpu.md.
//!
//! `sweep`: the checks of what a sweep meets (trained worlds, `--big`) and the replay that
//! names where a failed world first differs; `probes`: the device's arithmetic (`--probes`).
//!
//! Over 450 lines: every check and its tolerance beside the comparison they share; the
//! sweep-scale checks and the probes are submodules.

pub mod probes;
pub mod sweep;

use crate::backend::cpu::CpuBackend;
use crate::backend::gpu::{self, GpuBackend, GpuDevice, GpuKernel, GpuOptions};
use crate::backend::Backend;
use crate::commands::bench::bench_batch;
use crate::experiment::batch::Batch;
use crate::experiment::config::{Condition, Config};
use crate::model::agent::N_PRED;
use crate::model::step;
use crate::records::Grids;
use crate::records::{BlockMetrics, BlockSpec, Params, TdPrevious, WorldState};
use crate::run_dir::metrics::BlockRow;
use crate::Result;
use sweep::{bits, state_words, CpuStepper, GpuStepper, Stepper};

/// Weights: |a - b| <= RTOL max(|a|, |b|) + ATOL S, S the largest |w| of the same network in
/// the same world (docs/gpu.md).
pub const RTOL: f32 = 1e-3;
pub const ATOL: f32 = 1e-4;
/// Float metrics and the state's error averages: |a - b| <= STATE_TOL max(1, |a|, |b|). The
/// rest of the float state: STATE_TOL per step of a trial, |a - b| <= STATE_TOL n max(1, |a|,
/// |b|), n the world's `max_steps`: positions add up the commands' differences step by step
/// and are drawn afresh, identically, at each trial's start, and the inputs, read-outs and
/// commands follow them (docs/gpu.md). A NaN is out of every tolerance.
pub const STATE_TOL: f32 = 1e-4;

/// Builds a backend for a batch: the reference or the backend under test.
pub type Make<'a> = &'a dyn Fn(&Batch) -> Result<Box<dyn Backend>>;

/// How big each check is: `Full` is what the tests run; `Quick` a version of seconds on a
/// GPU (fewer worlds and trials, the same comparisons).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    Full,
    Quick,
}

/// How two backends' runs of the same batch compare, world by world.
#[derive(Debug, Default, Clone)]
pub struct Comparison {
    /// Worlds whose discrete events (metric counts, discrete state) differ.
    pub diverged: Vec<usize>,
    /// Among the others: worlds with a weight, float state or float metric out of tolerance.
    pub out_of_tolerance: Vec<(usize, String)>,
    /// Largest weight difference over S (the network's largest |w|), and over the
    /// tolerance, among the others.
    pub worst_weight: f32,
    pub worst_vs_tolerance: f32,
    /// The world of `worst_vs_tolerance`.
    pub worst_world: usize,
    /// Largest float state difference over its tolerance, among the others, and its world.
    pub worst_state_vs_tolerance: f32,
    pub worst_state_world: usize,
    /// What replaying the failing worlds alone needs (`None`: none failed, or a check too long
    /// to replay step by step).
    pub replay: Option<Replay>,
}

/// Failing worlds of a check replayed alone, at most.
pub const REPLAYED: usize = 4;

/// What replaying some worlds of a check alone needs: each one's parameters, state and weights
/// at the check's start, and the check's blocks (`sweep::locate`).
#[derive(Clone)]
pub struct Replay {
    pub grids: Grids,
    /// The worlds' numbers in the check's batch.
    pub worlds: Vec<usize>,
    pub params: Vec<Params>,
    pub start: Vec<WorldState>,
    pub start_weights: Vec<Vec<f32>>,
    pub blocks: Vec<BlockSpec>,
}

impl std::fmt::Debug for Replay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Replay {{ worlds: {:?}, blocks: {:?} }}", self.worlds, self.blocks)
    }
}

impl Replay {
    /// The first `REPLAYED` failing worlds of `c`; `batch`'s world k is the check's world
    /// `index[k]`, and `start` holds `batch`'s states and weights at the check's start.
    pub fn of(
        batch: &Batch,
        c: &Comparison,
        index: &[usize],
        start: &(Vec<WorldState>, Vec<f32>),
        blocks: &[BlockSpec],
    ) -> Option<Replay> {
        let failing = c.diverged.iter().chain(c.out_of_tolerance.iter().map(|o| &o.0)).take(REPLAYED);
        let ks: Vec<usize> =
            failing.map(|i| index.iter().position(|x| x == i).expect("a failing world was compared")).collect();
        (!ks.is_empty()).then(|| Replay::worlds(batch, &ks, index, start, blocks))
    }

    /// Every world of `batch`, from `start`.
    pub fn all(batch: &Batch, start: &(Vec<WorldState>, Vec<f32>), blocks: &[BlockSpec]) -> Replay {
        let n = batch.worlds.len();
        Replay::worlds(batch, &(0..n).collect::<Vec<_>>(), &(0..n).collect::<Vec<_>>(), start, blocks)
    }

    fn worlds(
        batch: &Batch,
        ks: &[usize],
        index: &[usize],
        start: &(Vec<WorldState>, Vec<f32>),
        blocks: &[BlockSpec],
    ) -> Replay {
        let per = batch.grids.weights_per_world();
        Replay {
            grids: batch.grids,
            worlds: ks.iter().map(|&k| index[k]).collect(),
            params: ks.iter().map(|&k| batch.worlds[k].params).collect(),
            start: ks.iter().map(|&k| start.0[k]).collect(),
            start_weights: ks.iter().map(|&k| start.1[k * per..][..per].to_vec()).collect(),
            blocks: blocks.to_vec(),
        }
    }
}

/// One check's outcome.
#[derive(Debug, Clone)]
pub struct CheckResult {
    pub name: &'static str,
    /// What ran: worlds, trials.
    pub what: String,
    pub comparison: Comparison,
    /// Worlds allowed to diverge.
    pub allowed_diverged: usize,
    /// For the curve check: the largest |CPU - other| of a curve over its bound.
    pub worst_curve_vs_bound: Option<f64>,
    /// Why it failed, naming the check and the world (or condition and block); `None`: passed.
    pub failure: Option<String>,
}

impl CheckResult {
    pub fn passed(&self) -> bool {
        self.failure.is_none()
    }

    /// One line: the worst differences against their tolerance, and the verdict.
    pub fn line(&self) -> String {
        let c = &self.comparison;
        let mut s = format!(
            "{}: {}; {} of {} allowed diverged; worst weight difference {:.2e} S, {:.3} of the tolerance (world {}); worst state difference {:.3} of its tolerance (world {})",
            self.name,
            self.what,
            c.diverged.len(),
            self.allowed_diverged,
            c.worst_weight,
            c.worst_vs_tolerance,
            c.worst_world,
            c.worst_state_vs_tolerance,
            c.worst_state_world
        );
        if let Some(v) = self.worst_curve_vs_bound {
            s.push_str(&format!("; worst curve difference {v:.3} of its bound (over this many trials worlds may diverge and weights are not judged)"));
        }
        match &self.failure {
            None => s.push_str(": ok"),
            Some(f) => s.push_str(&format!(": FAILED: {f}")),
        }
        s
    }

    pub(crate) fn judge(mut self) -> Self {
        let c = &self.comparison;
        if self.failure.is_none() && c.diverged.len() > self.allowed_diverged {
            self.failure = Some(format!(
                "{}: worlds {:?} diverged (their events differ), {} allowed",
                self.name, c.diverged, self.allowed_diverged
            ));
        }
        if self.failure.is_none() {
            if let Some((w, why)) = c.out_of_tolerance.first() {
                self.failure = Some(format!(
                    "{}: world {w} out of tolerance: {why} ({} worlds in all)",
                    self.name,
                    c.out_of_tolerance.len()
                ));
            }
        }
        self
    }
}

pub fn counts(m: &BlockMetrics) -> [u32; 16] {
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
        m.distr_fixations,
        m.distr_steps,
        m.gaze_arrivals,
        m.gaze_steps,
        m.arrival_steps,
        m.held_steps,
    ]
}

pub fn discrete(s: &WorldState) -> [u32; 17] {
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

fn close(a: f32, b: f32) -> bool {
    state_vs_tolerance(a, b, 1) <= 1.0
}

/// A difference over its tolerance `tol` (infinite for a NaN).
fn over(d: f32, tol: f32) -> f32 {
    let v = d / tol;
    if v.is_nan() {
        f32::INFINITY
    } else {
        v
    }
}

/// A float of the state's difference over its tolerance, after up to `steps` steps of a trial.
pub(crate) fn state_vs_tolerance(a: f32, b: f32, steps: u32) -> f32 {
    over((a - b).abs(), STATE_TOL * steps.max(1) as f32 * a.abs().max(b.abs()).max(1.0))
}

/// The networks' ranges in one world's weights.
fn networks(g: &Grids) -> Vec<std::ops::Range<usize>> {
    let mut r = vec![0..g.arm_offset(), g.arm_offset()..g.pred_offset(0)];
    r.extend((0..N_PRED).map(|k| g.pred_offset(k)..g.pred_offset(k + 1)));
    r
}

/// `n` worlds cycling through the three conditions (seeds 1..=n), with random initial
/// weights in every other world, test noise off in every third and the TD errors' stored
/// read-outs in every fourth, so that the device's weight initialisation, noise scaling and
/// both TD readings are compared too.
pub fn varied_worlds(n: usize) -> Result<Batch> {
    let mut b = bench_batch(n)?;
    for (i, w) in b.worlds.iter_mut().enumerate() {
        w.params.agent.init_weights = if i % 2 == 1 { 0.05 } else { 0.0 };
        w.params.agent.test_noise = if i % 3 == 2 { 0.0 } else { 1.0 };
        w.params.learning.td_previous = if i % 4 == 3 { TdPrevious::STORED } else { TdPrevious::UPDATED };
    }
    Ok(b)
}

/// Every block's metrics of every world, per backend.
pub type Blocks = Vec<Vec<BlockMetrics>>;

/// Runs `blocks` on both backends and compares them after the last.
pub fn compare(
    batch: &Batch,
    reference: &mut dyn Backend,
    other: &mut dyn Backend,
    blocks: &[BlockSpec],
) -> Result<(Comparison, Blocks, Blocks)> {
    // The reference's start, to replay failing worlds from.
    let start = (reference.states()?, reference.weights()?);
    let (mut ra, mut rb) = (Vec::new(), Vec::new());
    for &spec in blocks {
        ra.push(reference.run_block(spec)?);
        rb.push(other.run_block(spec)?);
    }
    let (sa, sb) = (reference.states()?, other.states()?);
    let (wa, wb) = (reference.weights()?, other.weights()?);
    let per = batch.grids.weights_per_world();
    let mut c = Comparison::default();
    for i in 0..sa.len() {
        let (ma, mb): (Vec<_>, Vec<_>) = ra.iter().zip(&rb).map(|(a, b)| (a[i], b[i])).unzip();
        let steps = batch.worlds[i].params.world.max_steps;
        let w = (&wa[i * per..][..per], &wb[i * per..][..per]);
        compare_world(&mut c, i, &batch.grids, steps, (&ma, &mb), (&sa[i], &sb[i]), w);
    }
    c.replay = Replay::of(batch, &c, &(0..sa.len()).collect::<Vec<_>>(), &start, blocks);
    Ok((c, ra, rb))
}

/// Compares world `i` of two runs, its metrics of each block (`m`), final state and weights,
/// by the tolerances above; adds it to `c` as diverged or out of tolerance where it is, and to
/// the worst differences. `steps`: the world's `max_steps`.
pub(crate) fn compare_world(
    c: &mut Comparison,
    i: usize,
    grids: &Grids,
    steps: u32,
    m: (&[BlockMetrics], &[BlockMetrics]),
    s: (&WorldState, &WorldState),
    w: (&[f32], &[f32]),
) {
    let events_a: Vec<_> = m.0.iter().map(counts).collect();
    let events_b: Vec<_> = m.1.iter().map(counts).collect();
    if events_a != events_b || discrete(s.0) != discrete(s.1) {
        c.diverged.push(i);
        return;
    }
    let mut bad = Vec::new();
    let (fa, fb) = (bits(s.0), bits(s.1));
    for (k, word) in state_words().iter().enumerate().filter(|(_, w)| w.float) {
        let (x, y) = (f32::from_bits(fa[k]), f32::from_bits(fb[k]));
        let v = state_vs_tolerance(x, y, if word.average { 1 } else { steps });
        if v > c.worst_state_vs_tolerance {
            (c.worst_state_vs_tolerance, c.worst_state_world) = (v, i);
        }
        if v > 1.0 && !bad.iter().any(|b: &String| b.starts_with("state")) {
            bad.push(format!("state `{}`: {x} vs {y}", word.name));
        }
    }
    for (x, y) in m.0.iter().zip(m.1) {
        if !(close(x.r_food, y.r_food) && close(x.r_distr, y.r_distr) && close(x.r_touch, y.r_touch)) {
            bad.push(format!("reinforcement sums {x:?} vs {y:?}"));
        }
        let predicted = |m: &BlockMetrics| [m.distr_predicted, m.arrival_predicted, m.held_predicted];
        if predicted(x).into_iter().zip(predicted(y)).any(|(a, b)| !close(a, b)) {
            bad.push(format!("distractor predictions {:?} vs {:?}", predicted(x), predicted(y)));
        }
    }
    for net in networks(grids) {
        let (a, b) = (&w.0[net.clone()], &w.1[net.clone()]);
        let scale = a.iter().fold(0f32, |m, x| m.max(x.abs()));
        for (k, (&x, &y)) in a.iter().zip(b).enumerate() {
            let d = (x - y).abs();
            let tol = RTOL * x.abs().max(y.abs()) + ATOL * scale;
            c.worst_weight = c.worst_weight.max(if scale > 0.0 { d / scale } else { d });
            let vs = if tol > 0.0 { over(d, tol) } else { over(d, 1.0) };
            if vs > c.worst_vs_tolerance {
                (c.worst_vs_tolerance, c.worst_world) = (vs, i);
            }
            if d > tol || d.is_nan() {
                bad.push(format!("weight {} of network {net:?}: {x} vs {y} (S = {scale})", net.start + k));
                break;
            }
        }
    }
    if !bad.is_empty() {
        c.out_of_tolerance.push((i, bad.join("; ")));
    }
}

/// The first weight of one world out of tolerance between `a` and `b`, by network; `None`
/// where every one is within.
pub(crate) fn weight_difference(g: &Grids, a: &[f32], b: &[f32]) -> Option<String> {
    networks(g).into_iter().find_map(|net| {
        let scale = a[net.clone()].iter().fold(0f32, |m, x| m.max(x.abs()));
        (net.clone()).find_map(|k| {
            let (x, y) = (a[k], b[k]);
            let d = (x - y).abs();
            (d > RTOL * x.abs().max(y.abs()) + ATOL * scale || d.is_nan())
                .then(|| format!("weight {k} (network {net:?}) {x} vs {y} (S = {scale})"))
        })
    })
}

/// After one short block (4 trials) every world's events are identical and its weights within
/// tolerance: none may diverge.
pub fn short_block(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let n = match scale {
        Scale::Full => 64,
        Scale::Quick => 32,
    };
    let batch = varied_worlds(n)?;
    let spec = BlockSpec { train_target: 3, test_trials: 1 };
    let (comparison, _, _) = compare(&batch, reference(&batch)?.as_mut(), other(&batch)?.as_mut(), &[spec])?;
    let what = format!("{n} worlds, 4 trials");
    Ok(CheckResult {
        name: "short_block",
        what,
        comparison,
        allowed_diverged: 0,
        worst_curve_vs_bound: None,
        failure: None,
    }
    .judge())
}

/// One block of 60 training and 5 test trials (at least 2,000 learning steps per world at the
/// full scale): a float difference can flip a threshold, so one world in 64 may diverge.
pub fn learning_steps(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let (n, train, fewest_wanted) = match scale {
        Scale::Full => (64, 60, 2000),
        Scale::Quick => (16, 15, 400),
    };
    let batch = varied_worlds(n)?;
    let spec = BlockSpec { train_target: train, test_trials: 5 };
    let (comparison, m, _) = compare(&batch, reference(&batch)?.as_mut(), other(&batch)?.as_mut(), &[spec])?;
    let fewest = m[0].iter().map(|m| m.train_steps).min().unwrap_or(0);
    let failure = (fewest < fewest_wanted)
        .then(|| format!("learning_steps: a world learned for only {fewest} steps, under {fewest_wanted}"));
    Ok(CheckResult {
        name: "learning_steps",
        what: format!("{n} worlds, {train} training and 5 test trials, >= {fewest} learning steps"),
        comparison,
        allowed_diverged: 1,
        worst_curve_vs_bound: None,
        failure,
    }
    .judge())
}

/// The four conditions with the distractor unseen half the time, every sensor given a history
/// so that both kinds of progress are paid from the start; one block. One world may diverge.
pub fn progress_and_flicker(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let (seeds, train) = match scale {
        Scale::Full => (3, 40),
        Scale::Quick => (1, 15),
    };
    let mut config = Config::paper();
    config.run.conditions = Condition::ALL.to_vec();
    config.run.seeds = seeds;
    config.sweep.axes.insert("world.distractor_flicker".into(), vec![0.0, 0.5].into());
    config.learning.progress_fast = 50.0;
    config.learning.progress_slow = 1000.0;
    config.learning.progress_rising = 0.5;
    let batch = Batch::from_config(&config)?;
    // Fresh worlds given a history: every sensor has fired 1,000 times, the food sensor's
    // error falling (0.8 on the slow average, 0.2 on the fast), the distractor's rising (a
    // rising error pays half its relative size here).
    let mut states: Vec<WorldState> = batch.params().iter().map(step::init_world).collect();
    for s in &mut states {
        s.block_done = 1;
        (s.fired, s.error_fast, s.error_slow) = ([1000; 3], [0.2, 0.9, 0.5], [0.8, 0.3, 0.5]);
    }
    let weights = vec![0.0; batch.worlds.len() * batch.grids.weights_per_world()];
    let (mut a, mut b) = (reference(&batch)?, other(&batch)?);
    a.load(&states, &weights)?;
    b.load(&states, &weights)?;
    let spec = BlockSpec { train_target: train, test_trials: 5 };
    let (comparison, m, _) = compare(&batch, a.as_mut(), b.as_mut(), &[spec])?;
    // The comparison saw progress paid in the tests.
    let progress = |i: usize| batch.worlds[i].condition == Condition::Progress;
    let paid = (0..batch.worlds.len()).any(|i| progress(i) && m[0][i].r_food + m[0][i].r_distr + m[0][i].r_touch > 0.0);
    let failure = (!paid).then(|| "progress_and_flicker: no progress world was paid in the tests".to_string());
    Ok(CheckResult {
        name: "progress_and_flicker",
        what: format!("{} worlds, {train} training and 5 test trials", batch.worlds.len()),
        comparison,
        allowed_diverged: 1,
        worst_curve_vs_bound: None,
        failure,
    }
    .judge())
}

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
/// every `every` on both backends; each condition's curves of performance, L-Food and Touch
/// must agree within the spread between seeds: per block within four standard errors of the
/// difference, and the mean over the last 10 blocks within three. Worlds may diverge.
pub fn curves(reference: Make, other: Make, seeds: u32, trials: u32, every: u32, test: u32) -> Result<CheckResult> {
    let mut config = Config::paper();
    config.run.seeds = seeds;
    let batch = Batch::from_config(&config)?;
    let blocks: Vec<BlockSpec> =
        (1..=trials / every).map(|k| BlockSpec { train_target: k * every, test_trials: test }).collect();
    let (mut comparison, mc, mg) = compare(&batch, reference(&batch)?.as_mut(), other(&batch)?.as_mut(), &blocks)?;
    // Over this many trials a step-by-step replay would take minutes a world.
    comparison.replay = None;
    type Measure = (&'static str, fn(&BlockMetrics) -> f64);
    let measures: [Measure; 3] = [
        ("perf", |m| BlockRow::from_metrics(m).perf),
        ("L-Food", |m| BlockRow::from_metrics(m).l_food),
        ("Touch", |m| BlockRow::from_metrics(m).touch),
    ];
    let mut worst = 0f64;
    let mut failure = None;
    let mut note = |vs: f64, why: String| {
        worst = worst.max(vs);
        if vs > 1.0 && failure.is_none() {
            failure = Some(format!("curves: {why}"));
        }
    };
    for cond in &config.run.conditions {
        let members: Vec<usize> = (0..batch.worlds.len()).filter(|&i| batch.worlds[i].condition == *cond).collect();
        for (name, f) in measures {
            let (a, b) = (curve(&mc, &members, f), curve(&mg, &members, f));
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                let bound = 4.0 * (x.1 * x.1 + y.1 * y.1).sqrt() + 1e-9;
                let why = format!(
                    "{cond} {name}, block {k}: reference {:.1} ± {:.1}, other {:.1} ± {:.1}",
                    x.0, x.1, y.0, y.1
                );
                note((x.0 - y.0).abs() / bound, why);
            }
            let tail = a.len().saturating_sub(10);
            let fin = |c: &[(f64, f64)]| c[tail..].iter().map(|p| p.0).sum::<f64>() / (c.len() - tail) as f64;
            let se = |c: &[(f64, f64)]| c[tail..].iter().map(|p| p.1).sum::<f64>() / (c.len() - tail) as f64;
            let (fa, fb) = (fin(&a), fin(&b));
            let bound = 3.0 * (se(&a).powi(2) + se(&b).powi(2)).sqrt() + 1e-9;
            note((fa - fb).abs() / bound, format!("{cond} {name}: final reference {fa:.2} vs other {fb:.2}"));
        }
    }
    Ok(CheckResult {
        name: "curves",
        what: format!("{} worlds, {trials} trials, a test block of {test} every {every}", batch.worlds.len()),
        allowed_diverged: comparison.diverged.len(),
        comparison,
        worst_curve_vs_bound: Some(worst),
        failure,
    })
}

/// The curve check at `scale`; `slow`: the backend is slow here (the workgroup kernel on a CPU
/// adapter), so fewer trials.
pub fn curves_at(reference: Make, other: Make, scale: Scale, slow: bool) -> Result<CheckResult> {
    match (scale, slow) {
        (Scale::Full, false) => curves(reference, other, 5, 1000, 100, 20),
        (Scale::Full, true) => curves(reference, other, 5, 300, 100, 20),
        (Scale::Quick, _) => curves(reference, other, 3, 60, 30, 10),
    }
}

/// Every check, in order, at `scale`; stops at the first that cannot run (an error), not at
/// the first that fails.
pub fn all(
    reference: Make,
    other: Make,
    scale: Scale,
    slow: bool,
    mut each: impl FnMut(&CheckResult),
) -> Result<Vec<CheckResult>> {
    let checks: [&dyn Fn() -> Result<CheckResult>; 5] = [
        &|| short_block(reference, other, scale),
        &|| learning_steps(reference, other, scale),
        &|| progress_and_flicker(reference, other, scale),
        &|| sweep::trained(reference, other, scale),
        &|| curves_at(reference, other, scale, slow),
    ];
    let mut out = Vec::new();
    for check in checks {
        let r = check()?;
        each(&r);
        out.push(r);
    }
    Ok(out)
}

/// `cumulearn check`: prints the adapter, driver and features, then every check of each
/// kernel against the CPU reference (`big`: the big check alone, `sweep::big`), one line
/// each, as it finishes. Returns the failures, one line each naming the kernel, the check and
/// the world, and for a failed world (at most `REPLAYED` a check) the trial, step and state
/// field where it first differed when replayed alone, and the file in the current directory
/// that holds both backends' state and weights there; an adapter that cannot be opened or a
/// batch that cannot run is an error.
pub fn run(scale: Scale, kernels: &[GpuKernel], big: bool) -> Result<Vec<String>> {
    let info = print_adapter()?;
    let kernels = if kernels.is_empty() { vec![GpuKernel::Invocation, GpuKernel::Workgroup] } else { kernels.to_vec() };
    let slow = info.device_type == wgpu::DeviceType::Cpu;
    let reference = |b: &Batch| -> Result<Box<dyn Backend>> { Ok(Box::new(CpuBackend::new(b.grids, b.params()))) };
    let mut failures = Vec::new();
    // One device for every check: each kernel's shader compiles once (`GpuDevice::cached`).
    let device = GpuDevice::new()?;
    for kernel in kernels {
        let other = |b: &Batch| -> Result<Box<dyn Backend>> {
            let options = GpuOptions { kernel, ..GpuOptions::for_adapter(&device.info) };
            Ok(Box::new(GpuBackend::on(device.clone(), b.grids, b.params(), options)?))
        };
        println!("{} kernel against the CPU reference ({scale:?}{}):", kernel.name(), if big { ", big" } else { "" });
        let start = std::time::Instant::now();
        let print = |r: &CheckResult| println!("  {} ({:.1} s)", r.line(), start.elapsed().as_secs_f64());
        let results = if big {
            let r = sweep::big(&device, kernel, scale)?;
            print(&r);
            vec![r]
        } else {
            all(&reference, &other, scale, slow && kernel == GpuKernel::Workgroup, print)?
        };
        let on_gpu = |g: &Grids, p: Params, s: &WorldState, w: &[f32]| -> Result<Box<dyn Stepper>> {
            Ok(Box::new(GpuStepper::new(&device, kernel, g, p, s, w)?))
        };
        let here = std::env::current_dir().unwrap_or_else(|_| ".".into());
        let names = ["cpu", &format!("gpu ({}, {} kernel)", device.info.name, kernel.name())];
        for r in results.iter().filter(|r| !r.passed()) {
            let mut line = format!("{} kernel: {}", kernel.name(), r.failure.as_deref().unwrap_or(""));
            let label = format!("{}-{}", kernel.name(), r.name);
            match sweep::explain(r, &label, &here, names, &CpuStepper::make, &on_gpu) {
                Ok(Some(why)) => line.push_str(&format!("; {why}")),
                Ok(None) => {}
                Err(e) => line.push_str(&format!("; replaying the failing worlds alone failed: {e}")),
            }
            failures.push(line);
        }
    }
    Ok(failures)
}

/// Prints the adapter wgpu picks (name, type, graphics API), its driver, features, the limits
/// a batch's size meets, the subgroup size and the kernel it runs by default; an error when
/// there is none. The bundle's run.sh reads the `adapter: ` and `default kernel: ` lines.
pub fn print_adapter() -> Result<wgpu::AdapterInfo> {
    let adapter = gpu::adapter()?;
    let info = adapter.get_info();
    let l = adapter.limits();
    println!("adapter: {} ({:?}, {:?})", info.name, info.device_type, info.backend);
    println!("driver: {} {} (vendor {:#06x}, device {:#06x})", info.driver, info.driver_info, info.vendor, info.device);
    println!("features: {:?}", adapter.features());
    println!(
        "limits: max_storage_buffer_binding_size {}, max_buffer_size {}, max_compute_workgroups_per_dimension {}, max_compute_invocations_per_workgroup {}, max_compute_workgroup_storage_size {}",
        l.max_storage_buffer_binding_size,
        l.max_buffer_size,
        l.max_compute_workgroups_per_dimension,
        l.max_compute_invocations_per_workgroup,
        l.max_compute_workgroup_storage_size
    );
    println!("subgroup size: {} to {}", info.subgroup_min_size, info.subgroup_max_size);
    println!("default kernel: {}", gpu::kernel_for_adapter(&info).name());
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_tolerance_grows_with_a_trials_steps_and_never_passes_a_nan() {
        // 1e-4 per step, relative above 1: 40 steps allow 4e-3 at 1, 8e-3 at 2.
        assert!(state_vs_tolerance(1.0, 1.0 + 3.9e-3, 40) < 1.0);
        assert!(state_vs_tolerance(1.0, 1.0 + 4.1e-3, 40) > 1.0);
        assert!(state_vs_tolerance(2.0, 2.0 + 7.9e-3, 40) < 1.0);
        assert!(state_vs_tolerance(0.5, 0.5 + 1.1e-4, 1) > 1.0);
        assert_eq!(state_vs_tolerance(f32::NAN, 0.0, 40), f32::INFINITY);
        assert_eq!(over(f32::NAN, 1.0), f32::INFINITY);
    }

    #[test]
    fn a_nan_weight_or_state_is_out_of_tolerance() {
        let batch = varied_worlds(2).unwrap();
        let spec = BlockSpec { train_target: 1, test_trials: 1 };
        let plain = |b: &Batch| -> Result<Box<dyn Backend>> { Ok(Box::new(CpuBackend::new(b.grids, b.params()))) };
        for poison in ["weight", "state"] {
            let mut a = plain(&batch).unwrap();
            let mut b = plain(&batch).unwrap();
            b.run_block(spec).unwrap();
            let (mut s, mut w) = (b.states().unwrap(), b.weights().unwrap());
            let mut b = plain(&batch).unwrap();
            a.run_block(spec).unwrap();
            if poison == "weight" {
                w[7] = f32::NAN;
            } else {
                s[1].eye[0] = f32::NAN;
            }
            // `b` holds the same run with one float poisoned; the comparison runs no block.
            b.load(&s, &w).unwrap();
            let (c, _, _) = compare(&batch, a.as_mut(), b.as_mut(), &[]).unwrap();
            let world = if poison == "weight" { 0 } else { 1 };
            assert_eq!(c.out_of_tolerance.iter().map(|o| o.0).collect::<Vec<_>>(), vec![world], "{poison}: {c:?}");
        }
    }
}
