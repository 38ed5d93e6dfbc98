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
