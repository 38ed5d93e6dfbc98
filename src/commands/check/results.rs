//! What a check of `cumulearn check` gives: how two backends' runs compared world by world
//! (`Comparison`), what replaying the failing worlds alone needs (`Replay`), and the check's
//! verdict (`CheckResult`); with the shapes every check takes (`Make`, `Scale`). A leaf of
//! `check`: the comparison, the checks, the replay and the big check build on it.

use crate::backend::Backend;
use crate::experiment::batch::Batch;
use crate::records::{BlockSpec, Grids, Params, WorldState};
use crate::Result;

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
/// at the check's start, and the check's blocks (`replay::locate`).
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
