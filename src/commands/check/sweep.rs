//! The checks of `cumulearn check` that meet what a sweep meets, and what a failed check
//! leaves: worlds that have learned (`trained`: eating, grasping and carrying food under
//! exact events), a batch big enough to split into binding chunks (`big`, `check --big`),
//! and for a failed world the trial, step and state field where the backends first part,
//! with both backends' state and weights there in a file (`locate`, `write_failure`). A module
//! of its own, under `check`, because `check.rs` (the comparison and the first four checks)
//! was past 450 lines.
//!
//! Over 450 lines: the trained and the big check share the steppers that locate a first
//! difference.

use crate::backend::cpu::CpuBackend;
use crate::backend::gpu::{self, GpuBackend, GpuDevice, GpuKernel, GpuOptions};
use crate::backend::Backend;
use crate::commands::bench::bench_batch;
use crate::commands::check::{self, CheckResult, Comparison, Make, Scale};
use crate::experiment::batch::Batch;
use crate::model::geometry;
use crate::model::step::{self, Block, Nets, PrevWindows};
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState, PHASE_TRAIN};
use crate::Result;
use std::path::{Path, PathBuf};

/// One 4-byte word of `WorldState`, named as the WGSL declaration (generated from the Rust
/// struct, `records::WorldState::wgsl_struct`) names it: `held`, `arm_on[2]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StateWord {
    pub name: String,
    pub float: bool,
    /// One of the running error averages, never redrawn at a trial's start (compared at a
    /// fixed tolerance, not one per step of a trial: `check::STATE_TOL`).
    pub average: bool,
}

/// `WorldState`'s words in memory order: every field is an `f32`, a `u32` or an array of
/// them, so the struct is its declaration's words without padding (`tests/layout.rs` checks
/// the offsets against the WGSL).
pub fn state_words() -> Vec<StateWord> {
    let mut words = Vec::new();
    for line in WorldState::wgsl_struct().lines().skip(1) {
        let Some((name, ty)) = line.trim().trim_end_matches(',').split_once(": ") else { continue };
        let (float, n) = match ty.strip_prefix("array<").and_then(|t| t.strip_suffix('>')) {
            Some(t) => {
                let (elem, n) = t.split_once(", ").expect("array<T, N>");
                (elem == "f32", n.parse().expect("an array's length"))
            }
            None => (ty == "f32", 0),
        };
        let average = name.starts_with("error_");
        if n == 0 {
            words.push(StateWord { name: name.into(), float, average });
        }
        for k in 0..n {
            words.push(StateWord { name: format!("{name}[{k}]"), float, average });
        }
    }
    assert_eq!(words.len() * 4, std::mem::size_of::<WorldState>(), "WorldState is words of f32 and u32");
    words
}

/// The state's words as bits, in `state_words` order.
pub(crate) fn bits(s: &WorldState) -> &[u32] {
    bytemuck::cast_slice(bytemuck::bytes_of(s))
}

/// How one world's state and weights differ between two backends, by check's rules: a
/// discrete word differs at all, a float or a weight is out of its tolerance; `None` where
/// neither. Names the first such word or weight.
pub fn difference(g: &Grids, max_steps: u32, a: (&WorldState, &[f32]), b: (&WorldState, &[f32])) -> Option<String> {
    let words = state_words();
    let (sa, sb) = (bits(a.0), bits(b.0));
    for (k, w) in words.iter().enumerate().filter(|(_, w)| !w.float) {
        if sa[k] != sb[k] {
            return Some(format!("`{}` {} vs {}", w.name, sa[k], sb[k]));
        }
    }
    for (k, w) in words.iter().enumerate().filter(|(_, w)| w.float) {
        let (x, y) = (f32::from_bits(sa[k]), f32::from_bits(sb[k]));
        let vs = check::state_vs_tolerance(x, y, if w.average { 1 } else { max_steps });
        if vs > 1.0 {
            return Some(format!("`{}` {x} vs {y} ({vs:.2} of its tolerance)", w.name));
        }
    }
    check::weight_difference(g, a.1, b.1)
}

/// One world stepped alone, one step at a time: the CPU reference (`model::step`) or a
/// backend under test.
pub trait Stepper {
    /// Starts a block of `spec` (the world must be at a block's end).
    fn begin(&mut self, spec: BlockSpec) -> Result<()>;
    /// One step of the block begun (none once the block is done).
    fn step(&mut self) -> Result<()>;
    fn state(&mut self) -> Result<WorldState>;
    fn weights(&mut self) -> Result<Vec<f32>>;
}

/// Builds a stepper for one world's parameters, loaded with a state and weights.
pub type MakeStepper<'a> = &'a dyn Fn(&Grids, Params, &WorldState, &[f32]) -> Result<Box<dyn Stepper>>;

/// The CPU reference, step by step as `model::step::run_block` runs a block.
pub struct CpuStepper {
    grids: Grids,
    params: Params,
    state: WorldState,
    weights: Vec<f32>,
    metrics: BlockMetrics,
    prev: Option<PrevWindows>,
    spec: BlockSpec,
}

impl CpuStepper {
    pub fn new(grids: &Grids, params: Params, state: &WorldState, weights: &[f32]) -> Self {
        CpuStepper {
            grids: *grids,
            params,
            state: *state,
            weights: weights.to_vec(),
            metrics: BlockMetrics::default(),
            prev: None,
            spec: BlockSpec { train_target: 0, test_trials: 0 },
        }
    }

    pub fn make(grids: &Grids, params: Params, state: &WorldState, weights: &[f32]) -> Result<Box<dyn Stepper>> {
        Ok(Box::new(CpuStepper::new(grids, params, state, weights)))
    }
}

impl Stepper for CpuStepper {
    fn begin(&mut self, spec: BlockSpec) -> Result<()> {
        self.state.block_done = 0;
        self.metrics = BlockMetrics::default();
        self.prev = Some(PrevWindows::of(&self.params, &self.grids, &self.state));
        self.spec = spec;
        Ok(())
    }

    fn step(&mut self) -> Result<()> {
        let prev = self.prev.as_mut().expect("a block begun");
        if self.state.block_done == 0 {
            let at = Block { p: &self.params, g: &self.grids, spec: &self.spec };
            step::step(at, &mut self.state, &mut Nets::split(&self.grids, &mut self.weights), prev, &mut self.metrics);
        }
        Ok(())
    }

    fn state(&mut self) -> Result<WorldState> {
        Ok(self.state)
    }

    fn weights(&mut self) -> Result<Vec<f32>> {
        Ok(self.weights.clone())
    }
}

/// The GPU backend over one world, one step per dispatch.
pub struct GpuStepper(GpuBackend);

impl GpuStepper {
    pub fn new(device: &GpuDevice, kernel: GpuKernel, g: &Grids, p: Params, s: &WorldState, w: &[f32]) -> Result<Self> {
        let options = GpuOptions {
            kernel,
            steps_per_dispatch: 1,
            dispatches_per_submit: 1,
            ..GpuOptions::for_adapter(&device.info)
        };
        let mut b = GpuBackend::on(device.clone(), *g, vec![p], options)?;
        // A fresh world is at a block's boundary too; `load` takes states only there.
        b.load(&[WorldState { block_done: 1, ..*s }], w)?;
        Ok(GpuStepper(b))
    }
}

impl Stepper for GpuStepper {
    fn begin(&mut self, spec: BlockSpec) -> Result<()> {
        self.0.steps_into_block(Some(spec), 0);
        Ok(())
    }

    fn step(&mut self) -> Result<()> {
        self.0.steps_into_block(None, 1);
        Ok(())
    }

    fn state(&mut self) -> Result<WorldState> {
        Ok(self.0.states()?[0])
    }

    fn weights(&mut self) -> Result<Vec<f32>> {
        self.0.weights()
    }
}

/// Where a replayed world first differed: before which step, and how; `None` in `Located` for
/// a replay that never differed.
#[derive(Clone, Debug, PartialEq)]
pub struct FirstDifference {
    /// The trial (`WorldState::trial`, counted from the run's start) and its step, and whether
    /// it was a training trial.
    pub trial: u32,
    pub step: u32,
    pub training: bool,
    /// The state field (or weight) and both values.
    pub what: String,
}

/// A failed world replayed alone: where it first differed, and both backends' state and
/// weights there (at the replay's end where it never differed).
pub struct Located {
    pub world: usize,
    pub first: Option<FirstDifference>,
    pub states: [WorldState; 2],
    pub weights: [Vec<f32>; 2],
}

impl Located {
    pub fn line(&self) -> String {
        match &self.first {
            Some(f) => format!(
                "world {} first differed in trial {} ({}), at its step {}: {}",
                self.world,
                f.trial,
                if f.training { "training" } else { "test" },
                f.step,
                f.what
            ),
            None => format!(
                "world {} replayed alone did not differ (the difference needs its batch: its chunk or its neighbours)",
                self.world
            ),
        }
    }
}

/// Replays world `world` of `replay` alone on both steppers, step by step from the check's
/// start, and stops at the first step after which its state or weights differ.
pub fn locate(replay: &check::Replay, k: usize, reference: MakeStepper, other: MakeStepper) -> Result<Located> {
    let (world, start, weights) = (&replay.worlds[k], &replay.start[k], &replay.start_weights[k]);
    let p = replay.params[k];
    let (mut a, mut b) = (reference(&replay.grids, p, start, weights)?, other(&replay.grids, p, start, weights)?);
    for &spec in &replay.blocks {
        a.begin(spec)?;
        b.begin(spec)?;
        loop {
            let before = a.state()?;
            a.step()?;
            b.step()?;
            let (sa, sb) = (a.state()?, b.state()?);
            let (wa, wb) = (a.weights()?, b.weights()?);
            if let Some(what) = difference(&replay.grids, p.world.max_steps, (&sa, &wa), (&sb, &wb)) {
                let first = FirstDifference {
                    trial: before.trial,
                    step: before.step,
                    training: before.phase == PHASE_TRAIN,
                    what,
                };
                return Ok(Located { world: *world, first: Some(first), states: [sa, sb], weights: [wa, wb] });
            }
            if sa.block_done == 1 {
                break;
            }
        }
    }
    let (states, weights) = ([a.state()?, b.state()?], [a.weights()?, b.weights()?]);
    Ok(Located { world: *world, first: None, states, weights })
}

/// Writes the located worlds to `path` as JSON: per world its number, where it first differed,
/// and each backend's state (by field, `state_words`) and weights there. One home for this
/// file: nothing reads it back but people and their scripts.
pub fn write_failure(path: &Path, check: &str, names: [&str; 2], located: &[Located]) -> Result<()> {
    let words = state_words();
    let state = |s: &WorldState| -> serde_json::Value {
        let map = words.iter().zip(bits(s)).map(|(w, &b)| {
            let v = if w.float { serde_json::json!(f32::from_bits(b)) } else { serde_json::json!(b) };
            (w.name.clone(), v)
        });
        serde_json::Value::Object(map.collect())
    };
    let worlds: Vec<serde_json::Value> = located
        .iter()
        .map(|l| {
            let side = |i: usize| serde_json::json!({ "backend": names[i], "state": state(&l.states[i]), "weights": l.weights[i] });
            serde_json::json!({
                "world": l.world,
                "first_difference": l.first.as_ref().map(|f| serde_json::json!({
                    "trial": f.trial, "step": f.step, "training": f.training, "what": f.what })),
                "summary": l.line(),
                "reference": side(0),
                "other": side(1),
            })
        })
        .collect();
    let doc = serde_json::json!({ "check": check, "worlds": worlds });
    std::fs::write(path, serde_json::to_vec(&doc).expect("JSON of numbers and strings"))
        .map_err(|e| crate::Error::Write { path: path.to_path_buf(), source: e })?;
    Ok(())
}

/// Locates the failing worlds of a failed check (at most `check::REPLAYED`), writes them to
/// `dir/check-failure-<label>.json` and returns one line naming each world's first difference
/// and the file.
pub fn explain(
    result: &CheckResult,
    label: &str,
    dir: &Path,
    names: [&str; 2],
    reference: MakeStepper,
    other: MakeStepper,
) -> Result<Option<String>> {
    let Some(replay) = result.comparison.replay.as_ref().filter(|_| !result.passed()) else { return Ok(None) };
    let located: Vec<Located> =
        (0..replay.worlds.len()).map(|k| locate(replay, k, reference, other)).collect::<Result<_>>()?;
    let path: PathBuf = dir.join(format!("check-failure-{label}.json"));
    write_failure(&path, result.name, names, &located)?;
    let lines: Vec<String> = located.iter().map(Located::line).collect();
    Ok(Some(format!("{}; both backends' state and weights there: {}", lines.join("; "), path.display())))
}

/// Trials the `trained` check trains for on the CPU before the two backends take over.
pub const TRAINED_TRIALS: u32 = 1000;

/// Where the `trained` check puts the hand with the food in it: 0.42 from the mouth (0, 0),
/// inside the eating radius (0.5), so a held food is eaten unless the arm carries it away.
const NEAR_MOUTH: [f32; 2] = [0.3, 0.3];

/// Worlds trained for 1,000 trials on the CPU, loaded into both backends, one block; their
/// events must be identical (none may diverge), their weights and state within tolerance.
/// After 1,000 trials the worlds touch the food but do not yet eat (that takes thousands
/// more), so every other world starts the block's first trial with the food in its hand near
/// the mouth: its trained grasp then holds it or not, and its arm carries it to be eaten,
/// away, or drops it. Fails too if no world ate in the block.
pub fn trained(reference: Make, other: Make, scale: Scale) -> Result<CheckResult> {
    let (n, train) = match scale {
        Scale::Full => (32, 10),
        Scale::Quick => (12, 5),
    };
    let batch = bench_batch(n)?;
    let mut cpu = CpuBackend::new(batch.grids, batch.params());
    cpu.run_block(BlockSpec { train_target: TRAINED_TRIALS, test_trials: 0 })?;
    let (mut states, weights) = (cpu.states()?, cpu.weights()?);
    for (s, w) in states.iter_mut().zip(&batch.worlds).step_by(2) {
        let w = &w.params.world;
        s.joints = geometry::inverse_kinematics(w, NEAR_MOUTH).expect("the arm reaches near its mouth");
        s.food = geometry::hand_position(w, s.joints);
    }
    let (mut a, mut b) = (reference(&batch)?, other(&batch)?);
    a.load(&states, &weights)?;
    b.load(&states, &weights)?;
    let spec = BlockSpec { train_target: TRAINED_TRIALS + train, test_trials: 5 };
    let (comparison, m, _) = check::compare(&batch, a.as_mut(), b.as_mut(), &[spec])?;
    let eaten: u32 = m[0].iter().map(|m| m.eaten + m.train_eaten).sum();
    let failure = (eaten == 0).then(|| "trained: no world ate in the block, so eating went unchecked".to_string());
    Ok(CheckResult {
        name: "trained",
        what: format!("{n} worlds trained {TRAINED_TRIALS} trials on the CPU, half with the food in hand, then {train} training and 5 test trials; {eaten} eaten"),
        comparison,
        allowed_diverged: 0,
        worst_curve_vs_bound: None,
        failure,
    }
    .judge())
}

/// Worlds of `check --big`: a sweep's batch, large enough to split into binding chunks.
pub const BIG_WORLDS: usize = 65_536;

/// The backend under test of the big check: most of its worlds' weights are never read back.
pub trait Partial: Backend {
    /// One world's weights.
    fn weights_of(&mut self, world: usize) -> Result<Vec<f32>>;
}

impl Partial for GpuBackend {
    fn weights_of(&mut self, world: usize) -> Result<Vec<f32>> {
        self.world_weights(world)
    }
}

impl Partial for CpuBackend {
    fn weights_of(&mut self, world: usize) -> Result<Vec<f32>> {
        let w = self.weights()?;
        let n = w.len() / self.states()?.len();
        Ok(w[world * n..][..n].to_vec())
    }
}

/// The worlds on each side of every chunk boundary, and the first and last.
pub fn boundary_worlds(n: usize, per_chunk: usize) -> Vec<usize> {
    let mut w = vec![0, n - 1];
    for c in (per_chunk..n).step_by(per_chunk) {
        w.extend([c - 1, c]);
    }
    w.sort_unstable();
    w.dedup();
    w
}

/// The big check's comparison: `other` runs one short block of the whole `batch`; the CPU
/// reference runs just the worlds `compared` (each world's run depends on its own parameters
/// alone), and those are compared as every check compares (events exactly, weights and state
/// within tolerance). `what` describes the batch's split.
pub fn big_compare(batch: &Batch, compared: &[usize], other: &mut dyn Partial, what: String) -> Result<CheckResult> {
    let spec = BlockSpec { train_target: 1, test_trials: 1 };
    let mb = other.run_block(spec)?;
    let sb = other.states()?;
    let mut sub = batch.clone();
    sub.worlds = compared.iter().map(|&i| batch.worlds[i].clone()).collect();
    let mut reference = CpuBackend::new(sub.grids, sub.params());
    let start = (reference.states()?, reference.weights()?);
    let ma = reference.run_block(spec)?;
    let (sa, wa) = (reference.states()?, reference.weights()?);
    let per = batch.grids.weights_per_world();
    let mut c = Comparison::default();
    for (k, &i) in compared.iter().enumerate() {
        let wb = other.weights_of(i)?;
        let steps = batch.worlds[i].params.world.max_steps;
        check::compare_world(
            &mut c,
            i,
            &batch.grids,
            steps,
            (&[ma[k]], &[mb[i]]),
            (&sa[k], &sb[i]),
            (&wa[k * per..][..per], &wb),
        );
    }
    c.replay = check::Replay::of(&sub, &c, compared, &start, &[spec]);
    Ok(CheckResult {
        name: "big",
        what: format!("{what}, 2 trials; {} worlds at the chunk boundaries against the CPU", compared.len()),
        comparison: c,
        allowed_diverged: 0,
        worst_curve_vs_bound: None,
        failure: None,
    }
    .judge())
}

/// `check --big` of one kernel: `BIG_WORLDS` worlds (`Scale::Quick`: 1,024), split as the
/// adapter's binding limits split them; into at least 4 chunks (`GpuOptions::max_binding_bytes`)
/// where they would fit fewer than 2, and into chunks of 256 worlds at the quick scale.
pub fn big(device: &GpuDevice, kernel: GpuKernel, scale: Scale) -> Result<CheckResult> {
    let n = match scale {
        Scale::Full => BIG_WORLDS,
        Scale::Quick => 1024,
    };
    // Judged before the batch is built: the CPU's copy of every world's weights and the GPU's
    // read-backs (about 111,000 bytes a world resident at 65,536 worlds; counted as twice the
    // weights and the records, to leave room).
    let grids = crate::experiment::config::Config::paper().grids;
    let host = 2 * (grids.weights_per_world() as u64 * 4) + crate::experiment::memory::records_per_world();
    crate::experiment::memory::refuse_over("check --big", n as u64, host)?;
    let batch = check::varied_worlds(n)?;
    let per_world = batch.grids.weights_per_world() as u64 * 4;
    let natural = gpu::split(&batch.grids, n, &device.limits, None)?;
    let cap = match scale {
        Scale::Quick => Some(256 * per_world),
        Scale::Full if natural.chunks < 2 => Some(n.div_ceil(4) as u64 * per_world),
        Scale::Full => None,
    };
    big_on(device, kernel, &batch, cap)
}

/// `big` of `batch` with the bindings capped at `max_binding_bytes`.
pub fn big_on(
    device: &GpuDevice,
    kernel: GpuKernel,
    batch: &Batch,
    max_binding_bytes: Option<u64>,
) -> Result<CheckResult> {
    let n = batch.worlds.len();
    let split = gpu::split(&batch.grids, n, &device.limits, max_binding_bytes)?;
    let options = GpuOptions { kernel, max_binding_bytes, ..GpuOptions::for_adapter(&device.info) };
    let mut other = GpuBackend::on(device.clone(), batch.grids, batch.params(), options)?;
    let compared = boundary_worlds(n, split.worlds_per_chunk);
    let what = format!("{n} worlds in {} chunks of {} worlds", split.chunks, split.worlds_per_chunk);
    big_compare(batch, &compared, &mut other, what)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_words_are_the_fields_by_name() {
        let words = state_words();
        assert_eq!(words[0], StateWord { name: "eye[0]".into(), float: true, average: false });
        let held = words.iter().position(|w| w.name == "held").unwrap();
        assert_eq!(held * 4, std::mem::offset_of!(WorldState, held));
        assert!(!words[held].float);
        let arm_on = words.iter().position(|w| w.name == "arm_on[2]").unwrap();
        assert_eq!(arm_on * 4, std::mem::offset_of!(WorldState, arm_on) + 8);
        assert!(words.iter().filter(|w| w.average).all(|w| w.float && w.name.starts_with("error_")));
        assert_eq!(words.iter().filter(|w| !w.float).count(), check::discrete(&bytemuck::Zeroable::zeroed()).len());
    }

    #[test]
    fn boundary_worlds_are_both_sides_of_every_chunk_boundary() {
        assert_eq!(boundary_worlds(10, 4), vec![0, 3, 4, 7, 8, 9]);
        assert_eq!(boundary_worlds(8, 4), vec![0, 3, 4, 7]);
        assert_eq!(boundary_worlds(3, 8), vec![0, 2]);
    }

    fn plain(b: &Batch) -> Result<Box<dyn Backend>> {
        Ok(Box::new(CpuBackend::new(b.grids, b.params())))
    }

    /// The CPU stepper, step by step, gives the CPU backend's block bit for bit.
    #[test]
    fn the_cpu_stepper_runs_a_block_as_the_cpu_backend() {
        let batch = check::varied_worlds(2).unwrap();
        let spec = BlockSpec { train_target: 2, test_trials: 1 };
        let mut b = plain(&batch).unwrap();
        let (s0, w0) = (b.states().unwrap(), b.weights().unwrap());
        b.run_block(spec).unwrap();
        let (s1, w1) = (b.states().unwrap(), b.weights().unwrap());
        let per = batch.grids.weights_per_world();
        let p = batch.params()[1];
        let mut st = CpuStepper::new(&batch.grids, p, &s0[1], &w0[per..]);
        st.begin(spec).unwrap();
        let mut steps = 0;
        while st.state().unwrap().block_done == 0 {
            st.step().unwrap();
            steps += 1;
        }
        assert!(steps > 2, "{steps}");
        assert_eq!(st.state().unwrap(), s1[1]);
        assert_eq!(st.weights().unwrap(), w1[per..]);
    }

    /// The big comparison against a backend whose world at a chunk boundary runs with other
    /// parameters (a boundary off by one would give it its neighbour's): it fails naming that
    /// world, and the replay names the trial, step and field where it first differs and writes
    /// both backends' state and weights to the file it names.
    #[test]
    fn a_world_that_differs_at_a_chunk_boundary_is_named_with_its_first_difference() {
        let batch = check::varied_worlds(12).unwrap();
        let compared = boundary_worlds(12, 4);
        // Another seed: other action noise from the first step.
        let mut wrong = batch.params();
        wrong[4].seed += 1000;
        let mut other = CpuBackend::new(batch.grids, wrong.clone());
        let r = big_compare(&batch, &compared, &mut other, "12 worlds in 3 chunks of 4".into()).unwrap();
        assert!(!r.passed(), "{}", r.line());
        let bad: Vec<usize> =
            r.comparison.diverged.iter().chain(r.comparison.out_of_tolerance.iter().map(|o| &o.0)).copied().collect();
        assert_eq!(bad, vec![4], "{}", r.line());

        let dir = tempfile::tempdir().unwrap();
        let faulty = |g: &Grids, p: Params, s: &WorldState, w: &[f32]| -> Result<Box<dyn Stepper>> {
            let p = if p.seed == batch.worlds[4].seed { wrong[4] } else { p };
            CpuStepper::make(g, p, s, w)
        };
        let why = explain(&r, "cpu-big", dir.path(), ["cpu", "cpu with a wrong world"], &CpuStepper::make, &faulty)
            .unwrap()
            .expect("a failed check is explained");
        eprintln!("{why}");
        assert!(why.contains("world 4 first differed in trial 0 (training), at its step 0: `"), "{why}");
        assert!(
            why.contains('`') && why.contains(&dir.path().join("check-failure-cpu-big.json").display().to_string()),
            "{why}"
        );
        let doc: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("check-failure-cpu-big.json")).unwrap()).unwrap();
        let w = &doc["worlds"][0];
        assert_eq!(w["world"], 4);
        assert_eq!(w["first_difference"]["trial"], 0);
        assert_eq!(w["reference"]["weights"].as_array().unwrap().len(), batch.grids.weights_per_world());
        assert!(w["other"]["state"]["arm_on[2]"].is_number() && w["reference"]["state"]["held"].is_u64(), "{w}");
        assert!(w["reference"]["state"] != w["other"]["state"], "the two states written differ");
    }

    /// The GPU big check at a reduced size (300 worlds in chunks of 64): every boundary world
    /// matches its CPU run alone; and the GPU stepper follows the CPU's step for step (a
    /// stepper a step off, or a block begun wrong, would differ at once).
    #[test]
    fn gpu_big_check_at_a_reduced_size_and_the_gpu_steps_with_the_cpu() {
        if !crate::testing::adapter_or_skip("gpu_big_check_at_a_reduced_size_and_the_gpu_steps_with_the_cpu") {
            return;
        }
        let device = GpuDevice::new().unwrap();
        let kernel = gpu::kernel_for_adapter(&device.info);
        let batch = check::varied_worlds(300).unwrap();
        let per_world = batch.grids.weights_per_world() as u64 * 4;
        let r = big_on(&device, kernel, &batch, Some(64 * per_world)).unwrap();
        eprintln!("{}", r.line());
        assert!(r.passed() && r.what.contains("300 worlds in 5 chunks of 64"), "{}", r.line());
        assert_eq!(r.comparison.replay.as_ref().map(|p| p.worlds.len()), None);

        let small = check::varied_worlds(4).unwrap();
        let start = (plain(&small).unwrap().states().unwrap(), plain(&small).unwrap().weights().unwrap());
        let blocks = [BlockSpec { train_target: 2, test_trials: 1 }];
        let replay = check::Replay::all(&small, &start, &blocks);
        let on_gpu = |g: &Grids, p: Params, s: &WorldState, w: &[f32]| -> Result<Box<dyn Stepper>> {
            Ok(Box::new(GpuStepper::new(&device, kernel, g, p, s, w)?))
        };
        for k in [1, 3] {
            let l = locate(&replay, k, &CpuStepper::make, &on_gpu).unwrap();
            assert!(l.first.is_none(), "{}", l.line());
            assert_eq!(l.states[0].trial, 3, "the replay ran the whole block");
        }
    }
}
