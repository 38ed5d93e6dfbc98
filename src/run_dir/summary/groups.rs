//! summary.json's groups (condition × sweep point): each group's tallies over its seeds, from
//! its worlds, and the score a ranking sorts them by.

use super::world::{Trap, WorldSummary};
use crate::records::Condition;
use crate::run_dir::metrics::{interval, Interval, Metric};
use crate::stats::clopper_pearson;
use serde::Serialize;
use std::collections::BTreeMap;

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
