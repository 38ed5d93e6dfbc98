//! Markdown tables of a run's `summary.json`: per group how many seeds learned (final
//! performance >= 50%) with the exact interval, how many ever reached 50% and how many
//! learned and lost it, the learners' own final performance and trials to 50%, then every
//! seed's (a mean hides a condition where some seeds learn and others never do).

use crate::run_dir::summary::{GroupSummary, WorldSummary};
use crate::run_dir::Summary;
use crate::text::with_commas;
use std::fmt::Write;

fn thousands(t: Option<u32>) -> String {
    t.map_or("never".to_string(), |t| format!("{}k", t as f64 / 1000.0))
}

/// `k/n [lo, hi]`: seeds that learned, with the exact 95% interval of the fraction in %.
pub fn learned_count(g: &GroupSummary) -> String {
    let [lo, hi] = g.learned_interval;
    format!("{}/{} [{lo:.0}, {hi:.0}]", g.seeds_learned, g.seeds)
}

/// One row per group (condition × sweep point). Outcomes are bimodal (a seed learns or it
/// does not), so a group is first how many of its seeds learned, with the exact interval,
/// then how well and how fast those did; the mean over all seeds comes after, for reference.
pub fn markdown(s: &Summary) -> String {
    let mut out = String::new();
    let axes: Vec<String> = s.conditions.first().map(|g| g.axes.keys().cloned().collect()).unwrap_or_default();
    // One reachable fraction for the run, or (a sweep of the geometry) one per point.
    let per_point = s.reachable_fraction.is_none();
    let mut head: String = axes.iter().map(|a| format!(" {a} |")).collect();
    if per_point {
        head += " reachable % |";
    }
    writeln!(
        out,
        "| condition |{head} learned (final >= 50%) [exact 95% CI, %] | ever reached 50% | learned, then lost | \
         learners' final % | learners' trials to 50% (median) | final perf %, all seeds (95% t CI) | per seed | \
         trials to 50% per seed |"
    )
    .unwrap();
    writeln!(out, "|---|{}---|---|---|---|---|---|---|---|", "---|".repeat(axes.len() + per_point as usize)).unwrap();
    for g in &s.conditions {
        let members: Vec<_> = s.per_world.iter().filter(|w| w.condition == g.condition && w.axes == g.axes).collect();
        let mut vals: String = g.axes.values().map(|v| format!(" {v} |")).collect();
        if per_point {
            vals += &format!(" {:.1} |", 100.0 * g.reachable_fraction);
        }
        let finals: Vec<String> = members
            .iter()
            .map(|w| match w.diverged_by {
                Some(t) => format!("{:.0} (diverged by {})", w.final_perf, thousands(Some(t))),
                None => format!("{:.0}", w.final_perf),
            })
            .collect();
        let t50: Vec<String> = members.iter().map(|w| thousands(w.trials_to_50)).collect();
        let f = &g.final_perf;
        let lost = g.seeds_lost.map_or("-".to_string(), |n| n.to_string());
        let own = g.learners_final_perf.map_or("-".to_string(), |p| format!("{p:.1}"));
        let fast = g.learners_trials_to_50.map_or("-".to_string(), |t| thousands(Some(t)));
        writeln!(
            out,
            "| {} |{vals} {} | {} | {lost} | {own} | {fast} | {f} | {} | {} |",
            g.condition,
            learned_count(g),
            g.seeds_reaching_50,
            finals.join(" "),
            t50.join(" ")
        )
        .unwrap();
    }
    out
}

/// Per group, how far the distractor holds the eye at the end (the seeds' means over the
/// last 10 blocks): a column for each measure the table shows (`Measure::shown`) that the
/// curves carry: L-Distr, fixations of the distractor per test trial and the prediction
/// O_distr(t-1) at test steps with the distractor seen (what the intrinsic signal pays there
/// is 1 minus it), then the eye's arrivals, dwell, the prediction at arrivals and at held
/// steps, and what the distractor pays per step on it. `None` where the curves predate these
/// measures.
pub fn trap_table(s: &Summary) -> Option<String> {
    use crate::run_dir::measures::MEASURES;
    let kept =
        |name: &str| s.conditions.iter().any(|g| g.trap.as_ref().is_some_and(|t| t.0.iter().any(|(n, _)| *n == name)));
    let columns: Vec<_> = MEASURES.iter().filter_map(|m| Some((m.name, m.shown?))).filter(|(n, _)| kept(n)).collect();
    if columns.is_empty() {
        return None;
    }
    let axes: Vec<String> = s.conditions.first().map(|g| g.axes.keys().cloned().collect()).unwrap_or_default();
    let head: String = axes.iter().map(|a| format!(" {a} |")).collect();
    let headings: String = columns.iter().map(|(_, c)| format!(" {} |", c.heading)).collect();
    let mut out = String::new();
    writeln!(out, "| condition |{head}{headings}").unwrap();
    writeln!(out, "|---|{}{}", "---|".repeat(axes.len()), "---|".repeat(columns.len())).unwrap();
    for g in &s.conditions {
        let vals: String = g.axes.values().map(|v| format!(" {v} |")).collect();
        let cells: String = columns
            .iter()
            .map(|(name, c)| {
                let v = g.trap.as_ref().and_then(|t| t.get(name));
                v.map_or(" - |".to_string(), |v| format!(" {v:.*} |", c.decimals))
            })
            .collect();
        writeln!(out, "| {} |{vals}{cells}", g.condition).unwrap();
    }
    Some(out)
}

/// The table `train` prints when a run ends: one line per group, tab-separated; for a sweep
/// of more than `FULL_TABLE_GROUPS` groups, the 10 best by final performance.
pub fn outcome_table(s: &Summary) -> String {
    let mut out = String::from("condition\tfinal perf % (mean [95% CI])\tseeds reaching 50%\n");
    let big = s.conditions.len() > FULL_TABLE_GROUPS && s.conditions.iter().any(|g| !g.axes.is_empty());
    let mut shown: Vec<usize> = if big { ranking(s, Metric::Final) } else { (0..s.conditions.len()).collect() };
    shown.truncate(if big { 10 } else { shown.len() });
    for g in shown.iter().map(|&i| &s.conditions[i]) {
        let axes: String = g.axes.iter().map(|(k, v)| format!(" {k}={v}")).collect();
        let diverged = if g.seeds_diverged > 0 { format!("\t({} diverged)", g.seeds_diverged) } else { String::new() };
        writeln!(out, "{}{axes}\t{}\t{}/{}{diverged}", g.condition, g.final_perf, g.seeds_reaching_50, g.seeds)
            .unwrap();
    }
    if big {
        writeln!(
            out,
            "(the 10 best of {} groups by final performance: `report --top K` ranks more)",
            s.conditions.len()
        )
        .unwrap();
    }
    out
}

pub use crate::run_dir::metrics::Metric;

/// A group's members in `s`.
fn members<'a>(s: &'a Summary, g: &GroupSummary) -> Vec<&'a WorldSummary> {
    s.per_world.iter().filter(|w| w.condition == g.condition && w.axes == g.axes).collect()
}

/// The group's value of `by`, oriented so that larger ranks first; `None` where unknown.
fn score(s: &Summary, g: &GroupSummary, by: Metric) -> Option<f64> {
    score_of(&members(s, g), g, by)
}

/// The groups ranked by `by`: `run_dir::summary::ranking` (the summary's own order, which
/// successive halving ranks by too).
pub use crate::run_dir::summary::{ranking, score_of};

/// The `top` best groups by `by`, one row each: rank, condition, sweep values, mean final
/// performance with its interval, how many seeds learned with the exact interval, the
/// learners' median trials to 50% and the mean area under the curve.
pub fn leaderboard(s: &Summary, top: usize, by: Metric) -> String {
    let mut out = String::new();
    let axes: Vec<String> = s.conditions.first().map(|g| g.axes.keys().cloned().collect()).unwrap_or_default();
    let head: String = axes.iter().map(|a| format!(" {a} |")).collect();
    let order = ranking(s, by);
    let shown = top.min(order.len());
    writeln!(out, "Top {shown} of {} groups by {}:\n", order.len(), by.name()).unwrap();
    // Under successive halving, where each group stopped.
    let halved = s.conditions.iter().any(|g| g.stopped_at.is_some());
    writeln!(
        out,
        "| rank | condition |{head} final perf % (95% t CI) | learned (final >= 50%) [exact 95% CI, %] | \
         learners' trials to 50% (median) | AUC % (mean perf over all blocks) |{}",
        if halved { " trained to |" } else { "" }
    )
    .unwrap();
    writeln!(out, "|---|---|{}---|---|---|---|{}", "---|".repeat(axes.len()), if halved { "---|" } else { "" })
        .unwrap();
    for (rank, &i) in order.iter().take(shown).enumerate() {
        let g = &s.conditions[i];
        let vals: String = g.axes.values().map(|v| format!(" {v} |")).collect();
        let fast = g.learners_trials_to_50.map_or("-".to_string(), |t| thousands(Some(t)));
        let auc = score(s, g, Metric::Auc).map_or("-".to_string(), |a| format!("{a:.1}"));
        let trained = if halved {
            format!(
                " {} |",
                g.stopped_at.map_or("the end".to_string(), |t| format!("{} (stopped)", with_commas(t as u64)))
            )
        } else {
            String::new()
        };
        writeln!(
            out,
            "| {} | {} |{vals} {} | {} | {fast} | {auc} |{trained}",
            rank + 1,
            g.condition,
            g.final_perf,
            learned_count(g)
        )
        .unwrap();
    }
    out
}

/// Up to this many groups, `report` prints the full table by default.
pub const FULL_TABLE_GROUPS: usize = 24;

/// What `report` prints of one summary: the leaderboard when `top` is given (and by default
/// for a sweep of more than `FULL_TABLE_GROUPS` groups, its top 10), the full table when `all`
/// or when the run is small.
pub fn report(s: &Summary, top: Option<usize>, by: Metric, all: bool) -> String {
    let has_axes = s.conditions.first().is_some_and(|g| !g.axes.is_empty());
    let big = has_axes && s.conditions.len() > FULL_TABLE_GROUPS;
    let top = top.or(big.then_some(10));
    let mut out = String::new();
    if let Some(k) = top {
        out += &leaderboard(s, k, by);
    }
    if all || top.is_none() {
        if !out.is_empty() {
            out += "\n";
        }
        out += &markdown(s);
        if let Some(t) = trap_table(s) {
            out += "\n";
            out += &t;
        }
    } else if k_hidden(s, top) {
        writeln!(out, "\n({} groups in all: --all prints every one)", s.conditions.len()).unwrap();
    }
    out
}

fn k_hidden(s: &Summary, top: Option<usize>) -> bool {
    top.is_some_and(|k| k < s.conditions.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::batch::Batch;
    use crate::experiment::config::Config;
    use crate::model::geometry::reachable_fraction;
    use crate::run_dir::backend_id::BackendId;
    use crate::run_dir::Checkpoint;

    /// A finished run of `config` whose worlds performed `perf(world)` in each of 10 blocks.
    fn finished(config: &Config, perf: impl Fn(usize) -> f64) -> Summary {
        let batch = Batch::from_config(config).unwrap();
        let n = batch.worlds.len();
        let at = Checkpoint {
            config: config.to_toml(),
            backend: "cpu".into(),
            backend_ids: vec![BackendId::Cpu { isa: None }],
            curves_bytes: 0,
            wall_seconds: 1.0,
            block_trials: (1..=10).map(|b| 500 * b).collect(),
            perf: (0..n).map(|i| vec![perf(i); 10]).collect(),
            diverged: vec![None; n],
            stopped: vec![None; n],
            states: Vec::new(),
            weights: Vec::new(),
        };
        batch.summarize(&at, 1.0)
    }

    #[test]
    fn a_geometry_sweep_reports_each_points_reachable_fraction() {
        let text = "[run]\nconditions = [\"intrinsic\"]\nseeds = 2\n[sweep.axes]\n\"world.shoulder_x\" = [0.0, 1.5]\n";
        let config = Config::layered(Some((text, "test")), &[]).unwrap();
        // Worlds: (shoulder 0, seeds 1, 2), (shoulder 1.5, seeds 1, 2).
        let s = finished(&config, |i| [70.0, 40.0, 50.0, 49.9][i]);
        assert_eq!(s.reachable_fraction, None, "the points differ");
        let reach: Vec<f64> = s.conditions.iter().map(|g| g.reachable_fraction).collect();
        let paper = reachable_fraction(&Config::paper().world);
        assert_eq!(reach[1], paper, "the paper's shoulder");
        assert!(reach[0] != reach[1], "{reach:?}");
        assert_eq!(s.conditions.iter().map(|g| g.seeds_learned).collect::<Vec<_>>(), vec![1, 1]);
        let table = markdown(&s);
        assert!(
            table.contains(&format!("| 1.5 | {:.1} |", 100.0 * paper)) && table.contains("| 1/2 [1, 99] |"),
            "{table}"
        );
        // Without a geometry axis the run has one fraction and the table no column for it.
        let plain = finished(&Config::paper(), |_| 0.0);
        assert_eq!(plain.reachable_fraction, Some(paper));
        assert!(!markdown(&plain).contains("reachable"));
    }

    #[test]
    fn a_leaderboard_ranks_groups_by_the_metric_asked() {
        let text =
            "[run]\nconditions = [\"intrinsic\"]\nseeds = 2\n[sweep.axes]\n\"learning.Re\" = [5.0, 15.0, 30.0]\n";
        let config = Config::layered(Some((text, "test")), &[]).unwrap();
        // Re 5: 55 and 55; Re 15: 100 and 20; Re 30: 70 and 70 (each flat over 10 blocks).
        let s = finished(&config, |i| [55.0, 55.0, 100.0, 20.0, 70.0, 70.0][i]);
        assert_eq!(ranking(&s, Metric::Final), vec![2, 1, 0], "means 55, 60, 70");
        assert_eq!(ranking(&s, Metric::Auc), vec![2, 1, 0], "flat curves: AUC = final");
        // Trials to 50%: Re 5 and Re 30 both seeds at block 10 (5,000), a tie that final
        // performance breaks; Re 15 the median of 5,000 and never: never.
        assert_eq!(ranking(&s, Metric::T50), vec![2, 0, 1]);
        let board = leaderboard(&s, 2, Metric::Final);
        assert!(board.starts_with("Top 2 of 3 groups by final"), "{board}");
        assert!(board.contains("| 1 | intrinsic | 30 | 70.0 [70.0, 70.0] | 2/2 [16, 100] | 5k | 70.0 |"), "{board}");
        assert!(board.contains("| 2 | intrinsic | 15 |") && !board.contains("| 5 |"), "{board}");
        // Few groups: the full table; asked for a top: the leaderboard, the table only with --all.
        assert!(report(&s, None, Metric::Final, false).contains("| per seed |"));
        let top = report(&s, Some(1), Metric::Final, false);
        assert!(!top.contains("| per seed |") && top.contains("--all prints every one"), "{top}");
        assert!(report(&s, Some(1), Metric::Final, true).contains("| per seed |"));
    }
}
