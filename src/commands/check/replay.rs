//! What a failed check leaves: each failing world replayed alone, step by step on both
//! backends (`Stepper`), to the trial, step and state field where they first part (`locate`),
//! with both backends' state and weights there in a file (`write_failure`, `explain`).

use super::results::{CheckResult, Replay};
use super::state::{bits, state_words};
use super::tolerance::difference;
use crate::backend::gpu::{GpuBackend, GpuDevice, GpuKernel, GpuOptions};
use crate::backend::Backend;
use crate::model::step::{self, Block, Nets, PrevWindows};
use crate::records::{BlockMetrics, BlockSpec, Grids, Params, WorldState, PHASE_TRAIN};
use crate::Result;
use std::path::{Path, PathBuf};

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
pub fn locate(replay: &Replay, k: usize, reference: MakeStepper, other: MakeStepper) -> Result<Located> {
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

/// Locates the failing worlds of a failed check (at most `results::REPLAYED`), writes them to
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuBackend;
    use crate::commands::check::checks::varied_worlds;
    use crate::experiment::batch::Batch;

    fn plain(b: &Batch) -> Result<Box<dyn Backend>> {
        Ok(Box::new(CpuBackend::new(b.grids, b.params())))
    }

    /// The CPU stepper, step by step, gives the CPU backend's block bit for bit.
    #[test]
    fn the_cpu_stepper_runs_a_block_as_the_cpu_backend() {
        let batch = varied_worlds(2).unwrap();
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
}
