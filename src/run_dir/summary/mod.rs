//! A run's `summary.json`: final performance (mean of the last 10 test blocks) per world and
//! per group (condition × sweep point) with its 95% interval over seeds, trials to 50%,
//! divergence, wall time, backend. Written when a run finishes (or is merged) and read by
//! `report` and `merge`.
//!
//! The records: `world` (one world's, and the folds over its curve that fill it), `groups`
//! (the tallies of its seeds); this file holds the whole and its ranking.

mod groups;
mod world;

pub use groups::{common_reach, group_members, groups, score_of, GroupSummary};
pub use world::{Trap, WorldSummary, LEARNED};

use super::backend_id::BackendId;
use super::reader::CurvesReader;
use crate::error::{Error, Result, RunDirError};
use crate::records::Condition;
use crate::run_dir::measures::Group;
use crate::run_dir::metrics::Metric;
use serde::Serialize;
use std::path::Path;
use world::{Tail, TrapSums};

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
    pub fn size(&self) -> super::reader::RunSize {
        super::reader::RunSize { worlds: self.per_world.len() as u64, trials: self.trials, file: "summary.json" }
    }

    /// Writes the summary at `path` (`RunDir::write_summary`).
    pub(super) fn write(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).expect("summary serializes");
        super::atomic::write(path, json.as_bytes())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::metrics::mean;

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
