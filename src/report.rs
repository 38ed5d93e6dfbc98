//! Markdown tables of a run's `summary.json`: final performance per group with its 95%
//! interval, how many seeds learned (final performance >= 50%), every seed's final
//! performance and trials to 50% (a mean hides a condition where some seeds learn and others
//! never do).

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

/// One row per group (condition × sweep point).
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
        "| condition |{head} final perf % (95% CI) | learned (final >= 50%) | per seed | trials to 50% per seed |"
    )
    .unwrap();
    writeln!(out, "|---|{}---|---|---|---|", "---|".repeat(axes.len() + per_point as usize)).unwrap();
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
        let learned = format!("{}/{}", g.seeds_learned, g.seeds);
        writeln!(out, "| {} |{vals} {f} | {learned} | {} | {} |", g.condition, finals.join(" "), t50.join(" "))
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
