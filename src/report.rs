//! Markdown tables of a run's `summary.json`: per group how many seeds learned (final
//! performance >= 50%) with the exact interval, how many ever reached 50% and how many
//! learned and lost it, the learners' own final performance and trials to 50%, then every
//! seed's (a mean hides a condition where some seeds learn and others never do).

use crate::run_dir::summary::GroupSummary;
use crate::run_dir::Summary;
use std::fmt::Write;

/// 1234567 as "1,234,567": numbers in messages and figures.
pub fn with_commas(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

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

/// The table `train` prints when a run ends: one line per group, tab-separated.
pub fn outcome_table(s: &Summary) -> String {
    let mut out = String::from("condition\tfinal perf % (mean [95% CI])\tseeds reaching 50%\n");
    for g in &s.conditions {
        let axes: String = g.axes.iter().map(|(k, v)| format!(" {k}={v}")).collect();
        let diverged = if g.seeds_diverged > 0 { format!("\t({} diverged)", g.seeds_diverged) } else { String::new() };
        writeln!(out, "{}{axes}\t{}\t{}/{}{diverged}", g.condition, g.final_perf, g.seeds_reaching_50, g.seeds)
            .unwrap();
    }
    out
}
