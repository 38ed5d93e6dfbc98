//! Successive halving inside one batch (`[sweep.halving]`, `crate::experiment::sweep::Halving`): at each
//! rung the groups (condition x sweep point) still training are ranked by the halving's metric
//! over their seeds' performance so far (`run_dir::summary::ranking`, the leaderboard's order), and the
//! worlds of all but the best `keep` stop: the backend is rebuilt over the rest (`Backend::load`
//! of their states and weights), so a stopped world costs nothing after its rung, on the CPU
//! and on a GPU alike. A world's steps do not depend on the other worlds of its batch, so a
//! kept world's curve is bit for bit the one it has in a run without halving.
//!
//! One batch, not shards: a rung ranks every point, so `--shard` (and `slurm submit`) refuse
//! a halving sweep (`Batch::shard`).

use crate::experiment::batch::Batch;
use crate::experiment::sweep::Halving;
use crate::run_dir::summary::groups;
use crate::run_dir::Checkpoint;

/// What a rung decides.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Rung {
    /// The worlds (indices into `batch.worlds`) that stop.
    pub stopping: Vec<usize>,
    /// The groups that were still training, and those of them that go on.
    pub groups: usize,
    pub kept: usize,
}

/// The rung at the performance in `at` so far: the worlds of the groups still training that
/// rank below the best `h.kept(n)` of the n stop (a group with a diverged seed ranks last).
pub fn rung(h: &Halving, batch: &Batch, at: &Checkpoint) -> Rung {
    let mut s = batch.summarize(at, 0.0);
    let running: Vec<usize> = (0..batch.worlds.len()).filter(|&i| at.stopped[i].is_none()).collect();
    s.per_world = running.iter().map(|&i| s.per_world[i].clone()).collect();
    s.conditions = groups(&s.per_world);
    // A group with a diverged seed ranks last, whatever its score: its numbers mean nothing.
    let mut order = crate::run_dir::summary::ranking(&s, h.metric);
    order.sort_by_key(|&g| s.conditions[g].seeds_diverged > 0);
    let keep = h.kept(order.len());
    let key = |c: crate::experiment::config::Condition, axes: &std::collections::BTreeMap<String, f64>| {
        (c, axes.values().map(|v| v.to_bits()).collect::<Vec<u64>>())
    };
    let dropped: std::collections::HashSet<_> =
        order[keep..].iter().map(|&g| key(s.conditions[g].condition, &s.conditions[g].axes)).collect();
    let stopping = running
        .into_iter()
        .zip(&s.per_world)
        .filter(|(_, w)| dropped.contains(&key(w.condition, &w.axes)))
        .map(|(i, _)| i)
        .collect();
    Rung { stopping, groups: order.len(), kept: keep }
}

/// The worlds that stop at this rung (`rung`'s).
pub fn stopping(h: &Halving, batch: &Batch, at: &Checkpoint) -> Vec<usize> {
    rung(h, batch, at).stopping
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::config::Config;

    #[test]
    fn a_rung_stops_the_worlds_of_the_groups_ranked_last() {
        // Intrinsic, 4 points x 2 seeds; worlds 2p and 2p + 1 are point p.
        let text = "[run]\nconditions = [\"intrinsic\"]\nseeds = 2\ntrials = 4000\ntest_every = 500\n\n[sweep.axes]\n\"learning.Re\" = [5.0, 10.0, 15.0, 20.0]\n\n[sweep.halving]\nrungs = [1000, 2000]\nkeep = 0.5\n";
        let config = Config::layered(Some((text, "test")), &[]).unwrap();
        let batch = Batch::from_config(&config).unwrap();
        let h = batch.halving.clone().unwrap();
        // Two blocks each; final (mean of both) per point: 30, 60, 10, 45 over its seeds.
        let perf = [[20.0, 40.0], [50.0, 70.0], [0.0, 20.0], [45.0, 45.0]];
        let at = Checkpoint {
            config: config.to_toml(),
            backend: "cpu".into(),
            backend_ids: vec![crate::run_dir::backend_id::BackendId::Cpu { isa: None }],
            curves_bytes: 0,
            wall_seconds: 0.0,
            block_trials: vec![500, 1000],
            perf: (0..8).map(|i| perf[i / 2].to_vec()).collect(),
            diverged: vec![None; 8],
            stopped: vec![None; 8],
            states: Vec::new(),
            weights: Vec::new(),
        };
        assert_eq!(stopping(&h, &batch, &at), vec![0, 1, 4, 5], "points 0 and 2 are last");
        // At the next rung only the running groups compete: point 3 (45) falls behind 1 (60),
        // though a stopped point (0) would rank below it.
        let mut next = at.clone();
        for i in [0, 1, 4, 5] {
            next.stopped[i] = Some(1000);
        }
        assert_eq!(stopping(&h, &batch, &next), vec![6, 7]);
        // By trials to 50%: point 1 reaches it (at 1,000), the others never; ties go by
        // final performance: 3 (45), then 0 (30), then 2 (10).
        let t50 = Halving { metric: crate::run_dir::metrics::Metric::T50, ..h.clone() };
        let one = Halving { keep: 0.25, ..t50 };
        assert_eq!(stopping(&one, &batch, &at), vec![0, 1, 4, 5, 6, 7]);
        assert_eq!(h.kept(4), 2);
        assert_eq!(h.kept(3), 2);
        assert_eq!(h.kept(1), 1);
    }
}
