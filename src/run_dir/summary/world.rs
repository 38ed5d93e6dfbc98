//! summary.json's record of one world: its final measures, its peak, its trap measures, and
//! the folds over its curve that fill them (`Tail`, `TrapSums`).

use crate::records::Condition;
use crate::run_dir::measures::{self, Group, MEASURES};
use crate::run_dir::metrics::{mean, peak, BlockRow, FINAL_BLOCKS};
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct WorldSummary {
    pub world: usize,
    pub condition: Condition,
    pub seed: u32,
    pub axes: BTreeMap<String, f64>,
    /// Mean performance (%) over the last 10 test blocks.
    pub final_perf: f64,
    /// Training trials until the 10-block running mean of performance first reaches 50%.
    pub trials_to_50: Option<u32>,
    /// Training trials at the first test block whose state was non-finite (or the run's end,
    /// for a non-finite weight the world no longer read).
    #[serde(default)]
    pub diverged_by: Option<u32>,
    /// Fraction of the table the hand can reach in this world's geometry (caps performance).
    pub reachable_fraction: f64,
    /// The highest 10-block running mean of performance (%) and the training trials at its
    /// first block (`metrics::peak`); summaries written before these were kept lack them.
    #[serde(default)]
    pub peak_perf: Option<f64>,
    #[serde(default)]
    pub peak_at: Option<u32>,
    /// Area under the performance curve, normalised: the mean performance (%) over all test
    /// blocks (blocks are `run.test_every` apart). Summaries written before it lack it.
    #[serde(default)]
    pub auc: Option<f64>,
    /// The trap measures over the last 10 test blocks, from curves.csv; `None` for curves
    /// written before they were kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trap: Option<Trap>,
    /// The rung of successive halving at which the world stopped training (`None`: it ran
    /// to the end); its final performance and the rest are then its own at that rung.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_at: Option<u32>,
}

/// How far the distractor holds the eye at the end of training: the mean over the last 10
/// test blocks (`metrics::FINAL_BLOCKS`) of each measure the table shows
/// (`Measure::shown`: L-Distr, the trap and the gaze measures) that the curves carry, in
/// the table's order; a mean is `None` where no block had a value. summary.json holds it as
/// an object by measure name.
#[derive(Clone, Debug, PartialEq)]
pub struct Trap(pub Vec<(&'static str, Option<f64>)>);

impl Trap {
    /// From one world's curve, whose file carries the measures up to `kept`: its last
    /// `FINAL_BLOCKS` blocks; `None` for curves from before the trap measures.
    pub fn of(rows: &[BlockRow], kept: Group) -> Option<Trap> {
        Trap::over(&rows[rows.len().saturating_sub(FINAL_BLOCKS)..], kept)
    }

    /// The means over the blocks `rows` (`report --trials`: a window of training).
    pub fn over(last: &[BlockRow], kept: Group) -> Option<Trap> {
        let mut sums = TrapSums::new(kept)?;
        last.iter().for_each(|r| sums.add(r));
        Some(sums.trap())
    }

    /// A measure's mean, `None` where it has none or is not kept.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(n, _)| *n == name).and_then(|(_, v)| *v)
    }

    /// The mean over worlds of each measure (over those that have one), the measures those
    /// every world keeps.
    pub(super) fn mean(traps: &[Trap]) -> Option<Trap> {
        let first = traps.first()?;
        let names = first.0.iter().map(|(n, _)| *n).filter(|n| traps.iter().all(|t| t.0.iter().any(|(m, _)| m == n)));
        Some(Trap(
            names
                .map(|n| {
                    let v: Vec<f64> = traps.iter().filter_map(|t| t.get(n)).collect();
                    (n, (!v.is_empty()).then(|| mean(&v)))
                })
                .collect(),
        ))
    }
}

/// Each shown measure's sum and count over blocks as they pass: `Trap::over` without holding
/// the blocks (the same sums in the same order, so the same bits).
pub(super) struct TrapSums(Vec<(&'static crate::run_dir::measures::Measure, f64, usize)>);

impl TrapSums {
    /// `None` for curves from before the trap measures.
    pub(super) fn new(kept: Group) -> Option<TrapSums> {
        (kept >= Group::Trap).then(|| {
            // (-0.0, as `Iterator::sum` begins: the same bits as `metrics::mean`.)
            TrapSums(measures::kept(kept).filter(|m| m.shown.is_some()).map(|m| (m, -0.0, 0)).collect())
        })
    }

    pub(super) fn add(&mut self, row: &BlockRow) {
        for (m, sum, n) in &mut self.0 {
            if let Some(v) = (m.get)(row) {
                *sum += v;
                *n += 1;
            }
        }
    }

    pub(super) fn trap(self) -> Trap {
        Trap(self.0.into_iter().map(|(m, sum, n)| (m.name, (n > 0).then(|| sum / n as f64))).collect())
    }
}

/// A world's last `FINAL_BLOCKS` blocks and its best running mean of performance so far, as
/// its blocks pass: `metrics::peak` and `Trap::of` without holding the whole curve.
pub(super) struct Tail {
    last: std::collections::VecDeque<(u32, BlockRow)>,
    blocks: usize,
    best: Option<(f64, u32)>,
}

impl Tail {
    pub(super) fn new() -> Tail {
        Tail { last: std::collections::VecDeque::with_capacity(FINAL_BLOCKS), blocks: 0, best: None }
    }

    pub(super) fn push(&mut self, trial: u32, row: BlockRow) {
        if self.last.len() == FINAL_BLOCKS {
            self.last.pop_front();
        }
        self.last.push_back((trial, row));
        self.blocks += 1;
        if self.blocks >= FINAL_BLOCKS {
            let m = mean(&self.last.iter().map(|(_, r)| r.perf).collect::<Vec<_>>());
            if self.best.is_none_or(|(b, _)| m > b) {
                self.best = Some((m, trial));
            }
        }
    }

    /// `metrics::peak` of the whole curve: with fewer blocks than a window, the one window
    /// of all of them.
    pub(super) fn peak(&self) -> Option<(f64, u32)> {
        if self.blocks >= FINAL_BLOCKS {
            return self.best;
        }
        let (trials, perf): (Vec<u32>, Vec<f64>) = self.last.iter().map(|(t, r)| (*t, r.perf)).unzip();
        peak(&perf, &trials)
    }

    pub(super) fn rows(&self) -> Vec<BlockRow> {
        self.last.iter().map(|(_, r)| *r).collect()
    }
}

impl Serialize for Trap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (name, value) in &self.0 {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

impl<'de> serde::Deserialize<'de> for Trap {
    /// An object by measure name, in the table's order whatever the file's; a name the table
    /// does not have is an error naming it.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Trap, D::Error> {
        let read: BTreeMap<String, Option<f64>> = BTreeMap::deserialize(d)?;
        if let Some(unknown) = read.keys().find(|k| !MEASURES.iter().any(|m| m.name == k.as_str())) {
            return Err(serde::de::Error::custom(format!("unknown measure `{unknown}`")));
        }
        Ok(Trap(MEASURES.iter().filter_map(|m| read.get(m.name).map(|v| (m.name, *v))).collect()))
    }
}

impl WorldSummary {
    /// Learned the task: final performance at least 50%.
    pub fn learned(&self) -> bool {
        self.final_perf >= LEARNED
    }

    /// Reached 50% and ended below it; `None` where the peak is not known.
    pub fn lost(&self) -> Option<bool> {
        self.peak_perf.map(|p| p >= LEARNED && !self.learned())
    }
}

/// Final performance (%) at or above which a seed counts as having learned the task. Seeds
/// end near 0 or near their reachable fraction, rarely between (docs/model.md §4).
pub const LEARNED: f64 = 50.0;
