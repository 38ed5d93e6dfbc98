//! A run's `summary.json`: final performance (mean of the last 10 test blocks) per world and
//! per group (condition × sweep point) with its 95% interval over seeds, trials to 50%,
//! divergence, wall time, backend. Written when a run finishes (or is merged) and read by
//! `report` and `merge`.
//!
//! Over 450 lines with its unit tests: the file's records, the final measures the table
//! keeps, the groups' tallies and their rankings are one format with one home.

use super::backend_id::BackendId;
use super::measures::{self, Group, MEASURES};
use super::rows::CurvesReader;
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::metrics::{interval, mean, peak, BlockRow, Interval, Metric, FINAL_BLOCKS};
use crate::stats::clopper_pearson;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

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
    fn mean(traps: &[Trap]) -> Option<Trap> {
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
struct TrapSums(Vec<(&'static super::measures::Measure, f64, usize)>);

impl TrapSums {
    /// `None` for curves from before the trap measures.
    fn new(kept: Group) -> Option<TrapSums> {
        (kept >= Group::Trap).then(|| {
            // (-0.0, as `Iterator::sum` begins: the same bits as `metrics::mean`.)
            TrapSums(measures::kept(kept).filter(|m| m.shown.is_some()).map(|m| (m, -0.0, 0)).collect())
        })
    }

    fn add(&mut self, row: &BlockRow) {
        for (m, sum, n) in &mut self.0 {
            if let Some(v) = (m.get)(row) {
                *sum += v;
                *n += 1;
            }
        }
    }

    fn trap(self) -> Trap {
        Trap(self.0.into_iter().map(|(m, sum, n)| (m.name, (n > 0).then(|| sum / n as f64))).collect())
    }
}

/// A world's last `FINAL_BLOCKS` blocks and its best running mean of performance so far, as
/// its blocks pass: `metrics::peak` and `Trap::of` without holding the whole curve.
struct Tail {
    last: std::collections::VecDeque<(u32, BlockRow)>,
    blocks: usize,
    best: Option<(f64, u32)>,
}

impl Tail {
    fn new() -> Tail {
        Tail { last: std::collections::VecDeque::with_capacity(FINAL_BLOCKS), blocks: 0, best: None }
    }

    fn push(&mut self, trial: u32, row: BlockRow) {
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
    fn peak(&self) -> Option<(f64, u32)> {
        if self.blocks >= FINAL_BLOCKS {
            return self.best;
        }
        let (trials, perf): (Vec<u32>, Vec<f64>) = self.last.iter().map(|(t, r)| (*t, r.perf)).unzip();
        peak(&perf, &trials)
    }

    fn rows(&self) -> Vec<BlockRow> {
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

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct GroupSummary {
    pub condition: Condition,
    pub axes: BTreeMap<String, f64>,
    /// Final performance (%): mean over seeds and its 95% interval.
    pub final_perf: Interval,
    /// Seeds whose running mean reached 50% at some block.
    pub seeds_reaching_50: usize,
    /// Seeds that learned the task: final performance at least 50%.
    #[serde(default)]
    pub seeds_learned: usize,
    /// The exact (Clopper–Pearson) 95% interval of the fraction of seeds that learn, in %.
    #[serde(default)]
    pub learned_interval: [f64; 2],
    /// Mean final performance (%) of the seeds that learned, and the median of their trials
    /// to 50%: how well and how fast the task is learned where it is.
    #[serde(default)]
    pub learners_final_perf: Option<f64>,
    #[serde(default)]
    pub learners_trials_to_50: Option<u32>,
    /// Seeds that reached 50% and ended below it; `None` where the peaks are not known.
    #[serde(default)]
    pub seeds_lost: Option<usize>,
    /// Seeds whose weights turned non-finite.
    #[serde(default)]
    pub seeds_diverged: usize,
    pub seeds: usize,
    /// Fraction of the table the hand can reach at this point (a sweep of the geometry gives
    /// each point its own).
    pub reachable_fraction: f64,
    /// The seeds' mean trap measures, where every seed has them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trap: Option<Trap>,
    /// Where successive halving stopped the group's worlds (`None`: they ran to the end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_at: Option<u32>,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct Summary {
    /// The backends that ran it (`Backend::name`, for people).
    pub backend: String,
    /// The same as data (`Backend::id`), each once, in order; empty in a summary written
    /// before there was this field.
    #[serde(default)]
    pub backend_ids: Vec<BackendId>,
    pub trials: u32,
    pub worlds: usize,
    pub wall_seconds: f64,
    /// Fraction of the table the hand can reach (caps performance), where every world has the
    /// same; a sweep of the geometry gives it per group instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reachable_fraction: Option<f64>,
    pub conditions: Vec<GroupSummary>,
    pub per_world: Vec<WorldSummary>,
}

impl Summary {
    /// Reads the summary at `path` as it was written (`RunDir::summary` adds what an older
    /// one lacks).
    pub(super) fn read(path: &Path) -> Result<Summary> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        serde_json::from_str(&text).map_err(|e| {
            RunDirError::Parse { path: path.to_path_buf(), format: "summary", message: e.to_string() }.into()
        })
    }

    /// Fills each world's trap measures (and, with `peaks`, its peak) from the run's curves
    /// (`RunDir::fill_summary` opens them); the groups are recounted. The curves pass row by
    /// row: a world's last `FINAL_BLOCKS` blocks are held, not its curve.
    pub(super) fn fill_from_curves(&mut self, reader: CurvesReader, peaks: bool) -> Result<()> {
        let (tails, kept) = self.fold_curves(reader, |_| Tail::new(), |t, row| t.push(row.trial, row.block))?;
        self.with_folds(tails, |w, t| {
            if let Some(t) = t {
                if peaks {
                    let p = t.peak();
                    (w.peak_perf, w.peak_at) = (p.map(|p| p.0), p.map(|p| p.1));
                }
                w.trap = Trap::over(&t.rows(), kept);
            }
        });
        Ok(())
    }

    /// Each world's trap measures over the test blocks at `from` to `to` training trials
    /// (inclusive) instead of its last blocks, from the run's curves; the groups are recounted.
    /// A world without a block there has none (`report --trials`). The curves pass row by
    /// row: each world holds its sums, not its blocks.
    pub(super) fn trap_over_trials(&mut self, reader: CurvesReader, from: u32, to: u32) -> Result<()> {
        let (sums, _) = self.fold_curves(
            reader,
            |kept| (TrapSums::new(kept), 0usize),
            |(s, n), row| {
                if let Some(s) = s.as_mut().filter(|_| (from..=to).contains(&row.trial)) {
                    s.add(&row.block);
                    *n += 1;
                }
            },
        )?;
        self.with_folds(sums, |w, s| w.trap = s.and_then(|(s, n)| s.filter(|_| n > 0)).map(TrapSums::trap));
        Ok(())
    }

    /// `step` over the rows of `reader` (the run's curves, bounded by what its summary says it
    /// ran: its worlds and trials), each world's state begun by `start` with the file's groups
    /// of measures; the states by world and those groups.
    fn fold_curves<S>(
        &self,
        reader: CurvesReader,
        mut start: impl FnMut(Group) -> S,
        mut step: impl FnMut(&mut S, &super::measures::Row),
    ) -> Result<(std::collections::HashMap<usize, S>, Group)> {
        let kept = reader.kept;
        let mut states = std::collections::HashMap::new();
        reader.for_each(|row| {
            step(states.entry(row.world).or_insert_with(|| start(kept)), &row);
            Ok(())
        })?;
        Ok((states, kept))
    }

    /// `f` on each world with its state of `fold_curves` (`None` where it has no curve), then
    /// the groups recounted.
    fn with_folds<S>(
        &mut self,
        mut states: std::collections::HashMap<usize, S>,
        mut f: impl FnMut(&mut WorldSummary, Option<S>),
    ) {
        for w in &mut self.per_world {
            f(w, states.remove(&w.world));
        }
        self.conditions = groups(&self.per_world);
    }

    /// The run's size as summary.json gives it, which bounds its curves.
    pub fn size(&self) -> super::rows::RunSize {
        super::rows::RunSize { worlds: self.per_world.len() as u64, trials: self.trials, file: "summary.json" }
    }

    /// Writes the summary at `path` (`RunDir::write_summary`).
    pub(super) fn write(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).expect("summary serializes");
        super::atomic::write(path, json.as_bytes())
    }
}

/// `score` from the group's members.
pub fn score_of(members: &[&WorldSummary], g: &GroupSummary, by: Metric) -> Option<f64> {
    match by {
        Metric::Final => Some(g.final_perf.mean),
        Metric::Auc => {
            let a: Option<Vec<f64>> = members.iter().map(|w| w.auc).collect();
            a.filter(|a| !a.is_empty()).map(|a| crate::run_dir::metrics::mean(&a))
        }
        Metric::T50 => {
            let mut t: Vec<f64> = members.iter().map(|w| w.trials_to_50.map_or(f64::INFINITY, f64::from)).collect();
            t.sort_by(f64::total_cmp);
            // The median; of an even count the mean of the middle two (never, if one is).
            let n = t.len();
            (n > 0).then(|| -(t[(n - 1) / 2] + t[n / 2]) / 2.0)
        }
    }
}

/// The groups ranked by `by` (ties, and groups without a value, by final performance, then
/// in the summary's order): indices into `s.conditions`. Under successive halving the groups
/// that trained longest come first, each rung's by `by`.
pub fn ranking(s: &Summary, by: Metric) -> Vec<usize> {
    // Each group's members found in one pass, each score computed once: linear in the worlds.
    let of = |c: Condition, axes: &std::collections::BTreeMap<String, f64>| {
        (c, axes.values().map(|v| v.to_bits()).collect::<Vec<u64>>())
    };
    let members: std::collections::HashMap<_, _> =
        group_members(&s.per_world).into_iter().map(|m| (of(m[0].condition, &m[0].axes), m)).collect();
    let keys: Vec<(u32, f64, f64)> = s
        .conditions
        .iter()
        .map(|g| {
            let m = members.get(&of(g.condition, &g.axes)).map_or(&[][..], |m| &m[..]);
            (g.stopped_at.unwrap_or(u32::MAX), score_of(m, g, by).unwrap_or(f64::NEG_INFINITY), g.final_perf.mean)
        })
        .collect();
    let key = |i: usize| keys[i];
    let mut order: Vec<usize> = (0..s.conditions.len()).collect();
    order.sort_by(|&a, &b| {
        let (ka, kb) = (key(a), key(b));
        kb.0.cmp(&ka.0).then(kb.1.total_cmp(&ka.1)).then(kb.2.total_cmp(&ka.2)).then(a.cmp(&b))
    });
    order
}

/// The reachable fraction every world shares, if they do.
pub fn common_reach(per_world: &[WorldSummary]) -> Option<f64> {
    let first = per_world.first()?.reachable_fraction;
    per_world.iter().all(|w| w.reachable_fraction == first).then_some(first)
}

/// The worlds grouped by condition and sweep point, in order of first appearance: final
/// performance over the group's seeds and how many reached 50% or diverged.
pub fn groups(per_world: &[WorldSummary]) -> Vec<GroupSummary> {
    group_members(per_world).into_iter().map(group_of).collect()
}

/// The worlds of each group (condition x sweep point), the groups in order of first
/// appearance: one pass, so that a sweep of 65,536 points groups in linear time.
pub fn group_members(per_world: &[WorldSummary]) -> Vec<Vec<&WorldSummary>> {
    let key = |w: &WorldSummary| (w.condition, w.axes.values().map(|v| v.to_bits()).collect::<Vec<_>>());
    let mut at: std::collections::HashMap<(Condition, Vec<u64>), usize> = std::collections::HashMap::new();
    let mut members: Vec<Vec<&WorldSummary>> = Vec::new();
    for w in per_world {
        let i = *at.entry(key(w)).or_insert_with(|| {
            members.push(Vec::new());
            members.len() - 1
        });
        members[i].push(w);
    }
    members
}

/// One group's summary from its worlds.
fn group_of(members: Vec<&WorldSummary>) -> GroupSummary {
    let w = members[0];
    let finals: Vec<f64> = members.iter().map(|v| v.final_perf).collect();
    let learners: Vec<&&WorldSummary> = members.iter().filter(|v| v.learned()).collect();
    let (lo, hi) = clopper_pearson(learners.len() as u64, members.len() as u64, 0.05);
    let mut t50: Vec<u32> = learners.iter().filter_map(|v| v.trials_to_50).collect();
    t50.sort_unstable();
    GroupSummary {
        condition: w.condition,
        axes: w.axes.clone(),
        final_perf: interval(&finals),
        seeds_reaching_50: members.iter().filter(|v| v.trials_to_50.is_some()).count(),
        seeds_learned: learners.len(),
        learned_interval: [100.0 * lo, 100.0 * hi],
        learners_final_perf: (!learners.is_empty())
            .then(|| learners.iter().map(|v| v.final_perf).sum::<f64>() / learners.len() as f64),
        // The lower median of an even count: a trial count that some seed took.
        learners_trials_to_50: (!t50.is_empty()).then(|| t50[(t50.len() - 1) / 2]),
        seeds_lost: members.iter().map(|v| v.lost().map(usize::from)).sum(),
        seeds_diverged: members.iter().filter(|v| v.diverged_by.is_some()).count(),
        seeds: members.len(),
        reachable_fraction: w.reachable_fraction,
        trap: members.iter().map(|v| v.trap.clone()).collect::<Option<Vec<Trap>>>().and_then(|t| Trap::mean(&t)),
        stopped_at: w.stopped_at,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trap_measures_over_a_window_of_trials_are_the_means_of_its_blocks() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/trap-horizon");
        let run = super::super::RunDir::read(&dir);
        let mut s = run.summary().unwrap();
        run.trap_over_trials(&mut s, 7500, 20000).unwrap();
        let curves = run.curves().unwrap();
        let c = curves.worlds.iter().find(|c| c.world == s.per_world[3].world).unwrap();
        let window: Vec<f64> = c
            .trials
            .iter()
            .zip(&c.rows)
            .filter(|(t, _)| (7500..=20000).contains(*t))
            .map(|(_, r)| r.fixations.unwrap())
            .collect();
        assert_eq!(window.len(), 26, "blocks at 7,500, 8,000, ..., 20,000 trials");
        assert_eq!(s.per_world[3].trap.as_ref().unwrap().get("fixations"), Some(mean(&window)));
        // The groups are the seeds' means of those.
        let g = &s.conditions[0];
        let members: Vec<f64> = s
            .per_world
            .iter()
            .filter(|w| w.condition == g.condition && w.axes == g.axes)
            .map(|w| w.trap.as_ref().unwrap().get("fixations").unwrap())
            .collect();
        assert!((g.trap.as_ref().unwrap().get("fixations").unwrap() - mean(&members)).abs() < 1e-12);
        // No block in the window: no measures.
        run.trap_over_trials(&mut s, 1, 2).unwrap();
        assert!(s.per_world.iter().all(|w| w.trap.is_none()) && s.conditions.iter().all(|g| g.trap.is_none()));
    }

    #[test]
    fn a_broken_summary_is_refused_naming_the_file_not_a_config() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("summary.json"), b"{\"trials\": ").unwrap();
        match super::super::RunDir::read(dir.path()).summary() {
            Err(Error::RunDir(RunDirError::Parse { path, format: "summary", .. })) => {
                assert_eq!(path, dir.path().join("summary.json"))
            }
            other => panic!("expected a parse error of summary.json, got {other:?}"),
        }
    }

    #[test]
    fn a_summary_from_before_the_backend_identity_reads() {
        // results/fig6 was written before summaries held the identity.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/fig6");
        let s = super::super::RunDir::read(&dir).summary().unwrap();
        assert_eq!((s.backend.as_str(), s.backend_ids.len()), ("cpu avx2 (2 threads)", 0));
    }
}
