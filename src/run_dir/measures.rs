//! The measures of a test block as one table: each curves column after the world's own four
//! (`IDS`) is declared once here, with its name, the group of files that carry it, how a
//! block computes it from its counts, its decimals in curves.csv, its Parquet encoding and
//! what the summary and `report` make of it. curves.csv (and its gzip), curves.parquet,
//! `BlockRow::from_metrics`, summary.json's final measures and `report`'s trap table all read
//! this table: adding a measure is one entry here, a field of `BlockRow`, and its counts in
//! the step (`model::step::count_trap`, mirrored in `shaders/step.wgsl`).
//!
//! A file carries the measures of the groups up to one (`Group`): curves written before a
//! group was kept lack its columns and those of every later group, and read as before; a run
//! continued keeps its file's columns.

use crate::records::{BlockMetrics, Condition};
use serde::Serialize;

/// The columns every curves file starts with, before its measures.
pub const IDS: [&str; 4] = ["world", "condition", "seed", "trial"];

/// The groups of measures in the order they were kept. Every file has the paper's, each of
/// which always holds a number; a later group's measure may be empty (no step to measure).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Group {
    /// The paper's measures (§3): performance, behaviour, mean reinforcements.
    Paper,
    /// The trap measures: the distractor's fixations and its prediction where it is seen.
    Trap,
    /// The gaze measures: the eye's arrivals on the distractor, seen or hidden, the
    /// prediction at arrivals and at held fixations, and what the distractor pays per step.
    Gaze,
    /// What each term of the reinforcement pays per step (`records::TERMS`), over the sensors:
    /// written where a condition is a config's own (`Group::written`), so that a run of the
    /// presets keeps the columns it had.
    Terms,
}

impl Group {
    /// Every group, oldest first.
    pub const ALL: [Group; 4] = [Group::Paper, Group::Trap, Group::Gaze, Group::Terms];
    /// The latest group.
    pub const NEWEST: Group = Group::Terms;

    /// What training writes for a batch whose conditions are all presets (`own` false) or not:
    /// a preset pays one term, its by-sensor columns say which, and its files keep the bits
    /// they had before the terms' columns.
    pub fn written(own: bool) -> Group {
        if own {
            Group::Terms
        } else {
            Group::Gaze
        }
    }
}

/// How a measure is shown where the summary keeps it (`report`'s trap table, summary.json's
/// final measures): its column heading and decimals.
#[derive(Clone, Copy, Debug)]
pub struct Shown {
    pub heading: &'static str,
    pub decimals: usize,
}

/// One curves column.
#[derive(Clone, Copy)]
pub struct Measure {
    pub name: &'static str,
    /// The files that carry it: those with this group or a later one.
    pub group: Group,
    /// What it is, in a sentence (docs/outputs.md lists the table).
    pub what: &'static str,
    /// Its axis in a figure (`plot`).
    pub label: &'static str,
    /// The figure's fixed top (a probability's 1); `None`: from the data.
    pub ceiling: Option<f64>,
    /// Decimals in curves.csv.
    pub digits: usize,
    /// Parquet: on the grid and byte-stream-split (values that hardly repeat), else stored as
    /// the CSV's double by dictionary (few distinct values) (`run_dir::parquet`).
    pub on_grid: bool,
    /// The summary keeps its mean over the last blocks (`summary::FinalMeasures`), and
    /// `report` shows it so; `None`: it does not.
    pub shown: Option<Shown>,
    /// A block's value from its counts; `None` where there was nothing to measure.
    pub of: fn(&BlockMetrics) -> Option<f64>,
    pub get: fn(&BlockRow) -> Option<f64>,
    pub set: fn(&mut BlockRow, Option<f64>),
}

impl std::fmt::Debug for Measure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

impl Measure {
    /// Whether a paper measure: never empty.
    pub fn required(&self) -> bool {
        self.group == Group::Paper
    }
}

/// A percentage of the block's test trials.
fn pct(m: &BlockMetrics, x: u32) -> Option<f64> {
    Some(if m.test_trials == 0 { 0.0 } else { 100.0 * x as f64 / m.test_trials as f64 })
}

/// A sum over the block's test steps, per step.
fn per_step(m: &BlockMetrics, x: f64) -> Option<f64> {
    Some(if m.test_steps == 0 { 0.0 } else { x / m.test_steps as f64 })
}

/// A count per test trial.
fn per_trial(m: &BlockMetrics, x: u32) -> Option<f64> {
    Some(if m.test_trials == 0 { 0.0 } else { x as f64 / m.test_trials as f64 })
}

/// A mean over `steps` steps: `None` where there were none, or where the sum is not finite
/// (a diverged predictor: the world's `diverged_by` says so), so that the field is empty,
/// not NaN.
fn mean_over(sum: f32, steps: u32) -> Option<f64> {
    (steps > 0 && sum.is_finite()).then(|| sum as f64 / steps as f64)
}

const fn shown(heading: &'static str, decimals: usize) -> Option<Shown> {
    Some(Shown { heading, decimals })
}

/// Term `$t`'s pay (`records::TERMS`' order, `Group::Terms`): its sum over the block's test
/// steps and the sensors, gains included (`BlockMetrics::term_pay`), per test step.
macro_rules! term_pay {
    ($t:literal, $term:literal, $formula:literal) => {
        Measure {
            name: concat!("r_", $term),
            group: Group::Terms,
            what: concat!(
                "reinforcement from the `",
                $term,
                "` term (",
                $formula,
                ") per test step, over the sensors, gains included"
            ),
            label: concat!("R-", $term, " per test step"),
            ceiling: None,
            digits: 6,
            on_grid: true,
            shown: shown(concat!($term, "'s pay per step"), 4),
            of: |m| per_step(m, m.term_pay[$t] as f64),
            get: |r| r.term_pay[$t],
            set: |r, v| r.term_pay[$t] = v,
        }
    };
}

/// Every measure, in column order: a group's measures together, groups in `Group::ALL`'s order.
pub const MEASURES: [Measure; 20] = [
    Measure {
        name: "perf",
        group: Group::Paper,
        what: "test trials that ended with the food eaten (%)",
        label: "Performance (%)",
        ceiling: Some(100.0),
        digits: 2,
        on_grid: false,
        shown: None,
        of: |m| pct(m, m.eaten),
        get: |r| Some(r.perf),
        set: |r, v| r.perf = v.unwrap_or(f64::NAN),
    },
    Measure {
        name: "l_food",
        group: Group::Paper,
        what: "test trials with the food on the fovea at some step (%, L-Food)",
        label: "L-Food (%)",
        ceiling: Some(100.0),
        digits: 2,
        on_grid: false,
        shown: None,
        of: |m| pct(m, m.l_food),
        get: |r| Some(r.l_food),
        set: |r, v| r.l_food = v.unwrap_or(f64::NAN),
    },
    Measure {
        name: "l_distr",
        group: Group::Paper,
        what: "test trials with the distractor on the fovea at some step (%, L-Distr)",
        label: "L-Distr (%)",
        ceiling: Some(100.0),
        digits: 2,
        on_grid: false,
        shown: shown("L-Distr %", 1),
        of: |m| pct(m, m.l_distr),
        get: |r| Some(r.l_distr),
        set: |r, v| r.l_distr = v.unwrap_or(f64::NAN),
    },
    Measure {
        name: "touch",
        group: Group::Paper,
        what: "test trials in which the hand touched the food (%)",
        label: "Touch (%)",
        ceiling: Some(100.0),
        digits: 2,
        on_grid: false,
        shown: None,
        of: |m| pct(m, m.touch),
        get: |r| Some(r.touch),
        set: |r, v| r.touch = v.unwrap_or(f64::NAN),
    },
    Measure {
        name: "r_food",
        group: Group::Paper,
        what: "reinforcement from the food sensor per test step",
        label: "R-Food per test step",
        ceiling: None,
        digits: 6,
        on_grid: true,
        shown: None,
        of: |m| per_step(m, m.r_food as f64),
        get: |r| Some(r.r_food),
        set: |r, v| r.r_food = v.unwrap_or(f64::NAN),
    },
    Measure {
        name: "r_distr",
        group: Group::Paper,
        what: "reinforcement from the distractor sensor per test step",
        label: "R-Distr per test step",
        ceiling: None,
        digits: 6,
        on_grid: true,
        shown: None,
        of: |m| per_step(m, m.r_distr as f64),
        get: |r| Some(r.r_distr),
        set: |r, v| r.r_distr = v.unwrap_or(f64::NAN),
    },
    Measure {
        name: "r_touch",
        group: Group::Paper,
        what: "reinforcement from the touch sensor per test step",
        label: "R-Touch per test step",
        ceiling: None,
        digits: 6,
        on_grid: true,
        shown: None,
        of: |m| per_step(m, m.r_touch as f64),
        get: |r| Some(r.r_touch),
        set: |r, v| r.r_touch = v.unwrap_or(f64::NAN),
    },
    Measure {
        name: "fixations",
        group: Group::Trap,
        what: "times per test trial the distractor's sensor came on (a flicker's return counts again)",
        label: "Distractor fixations per test trial",
        ceiling: None,
        digits: 4,
        on_grid: false,
        shown: shown("distractor fixations per test trial", 2),
        of: |m| per_trial(m, m.distr_fixations),
        get: |r| r.fixations,
        set: |r, v| r.fixations = v,
    },
    Measure {
        name: "p_distr",
        group: Group::Trap,
        what: "mean O_distr(t-1) at test steps with the distractor seen on the fovea",
        label: "O_distr at distractor-on steps",
        ceiling: Some(1.0),
        digits: 6,
        on_grid: true,
        shown: shown("O_distr at distractor-on steps", 3),
        of: |m| mean_over(m.distr_predicted, m.distr_steps),
        get: |r| r.p_distr,
        set: |r, v| r.p_distr = v,
    },
    Measure {
        name: "arrivals",
        group: Group::Gaze,
        what: "arrivals of the eye on the distractor per test trial, seen or hidden",
        label: "Eye arrivals on the distractor per test trial",
        ceiling: None,
        digits: 4,
        on_grid: false,
        shown: shown("eye arrivals on the distractor per test trial", 2),
        of: |m| per_trial(m, m.gaze_arrivals),
        get: |r| r.arrivals,
        set: |r, v| r.arrivals = v,
    },
    Measure {
        name: "arrival_rate",
        group: Group::Gaze,
        what: "arrivals of the eye on the distractor per test step",
        label: "Eye arrivals on the distractor per test step",
        ceiling: None,
        digits: 6,
        on_grid: true,
        shown: None,
        of: |m| per_step(m, m.gaze_arrivals as f64),
        get: |r| r.arrival_rate,
        set: |r, v| r.arrival_rate = v,
    },
    Measure {
        name: "dwell",
        group: Group::Gaze,
        what: "test steps per test trial with the eye on the distractor, seen or hidden",
        label: "Steps on the distractor per test trial",
        ceiling: None,
        digits: 4,
        on_grid: false,
        shown: shown("steps on the distractor per test trial", 2),
        of: |m| per_trial(m, m.gaze_steps),
        get: |r| r.dwell,
        set: |r, v| r.dwell = v,
    },
    Measure {
        name: "o_arrival",
        group: Group::Gaze,
        what: "mean O_distr(t-1) at seen steps the eye had just arrived at (off it the step before)",
        label: "O_distr at arrivals",
        ceiling: Some(1.0),
        digits: 6,
        on_grid: true,
        shown: shown("O_distr at arrivals", 3),
        of: |m| mean_over(m.arrival_predicted, m.arrival_steps),
        get: |r| r.o_arrival,
        set: |r, v| r.o_arrival = v,
    },
    Measure {
        name: "o_held",
        group: Group::Gaze,
        what: "mean O_distr(t-1) at seen steps of a held gaze (on it the step before)",
        label: "O_distr at held steps",
        ceiling: Some(1.0),
        digits: 6,
        on_grid: true,
        shown: shown("O_distr at held steps", 3),
        of: |m| mean_over(m.held_predicted, m.held_steps),
        get: |r| r.o_held,
        set: |r, v| r.o_held = v,
    },
    Measure {
        name: "distr_pay",
        group: Group::Gaze,
        what: "reinforcement from the distractor sensor per test step with the eye on the distractor",
        label: "Distractor's pay per step on it",
        ceiling: None,
        digits: 6,
        on_grid: true,
        shown: shown("distractor's pay per step on it", 4),
        of: |m| mean_over(m.r_distr, m.gaze_steps),
        get: |r| r.distr_pay,
        set: |r, v| r.distr_pay = v,
    },
    term_pay!(0, "on", "A_S"),
    term_pay!(1, "unpredicted", "max(A_S - O_S, 0)"),
    term_pay!(2, "error", "abs(A_S - O_S)"),
    term_pay!(3, "progress", "A_S LP_S"),
    term_pay!(4, "novelty", "A_S / sqrt(N_S + 1)"),
];

/// The measures a file with the groups up to `kept` carries, in column order.
pub fn kept(kept: Group) -> impl Iterator<Item = &'static Measure> + Clone {
    MEASURES.iter().filter(move |m| m.group <= kept)
}

/// How many columns the measures up to `kept` take.
pub fn count(kept: Group) -> usize {
    self::kept(kept).count()
}

/// The measures' names up to `kept`, in column order.
pub fn names(kept: Group) -> Vec<&'static str> {
    self::kept(kept).map(|m| m.name).collect()
}

/// The columns every curves file starts with: `IDS` and the paper's measures.
pub fn required_columns() -> Vec<&'static str> {
    IDS.iter().copied().chain(names(Group::Paper)).collect()
}

/// The groups a header's columns carry: the latest group whose measures all follow `IDS` in
/// order; `None` where the paper's are not there (the caller names what was expected).
pub fn kept_in<S: AsRef<str>>(header: &[S]) -> Option<Group> {
    if header.len() < IDS.len() || header.iter().zip(IDS).any(|(a, b)| a.as_ref() != b) {
        return None;
    }
    let after = &header[IDS.len()..];
    let matched = after.iter().zip(&MEASURES).take_while(|(a, m)| a.as_ref() == m.name).count();
    Group::ALL.into_iter().rev().find(|&g| count(g) <= matched)
}

/// One test block of one world, as written to curves.csv (percentages in 0–100); each field
/// is a measure of `run_dir::measures::MEASURES`, which says what it is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct BlockRow {
    pub perf: f64,
    pub l_food: f64,
    pub l_distr: f64,
    pub touch: f64,
    pub r_food: f64,
    pub r_distr: f64,
    pub r_touch: f64,
    /// The trap measures (`Group::Trap`; `None` in curves written before they were kept, and
    /// `p_distr` where no test step had the distractor on the fovea).
    pub fixations: Option<f64>,
    pub p_distr: Option<f64>,
    /// The gaze measures (`Group::Gaze`; `None` in curves written before they were kept, and
    /// the means where they had no step to average).
    pub arrivals: Option<f64>,
    pub arrival_rate: Option<f64>,
    pub dwell: Option<f64>,
    pub o_arrival: Option<f64>,
    pub o_held: Option<f64>,
    pub distr_pay: Option<f64>,
    /// Each term's pay per test step (`Group::Terms`, `records::TERMS`' order; `None` in
    /// curves of the presets alone and those written before they were kept).
    pub term_pay: [Option<f64>; 5],
}

impl BlockRow {
    /// A block's measures from its counts, as the table computes each.
    pub fn from_metrics(m: &BlockMetrics) -> BlockRow {
        let mut row = BlockRow::default();
        for measure in &MEASURES {
            (measure.set)(&mut row, (measure.of)(m));
        }
        row
    }
}

/// One row of curves: one world's measures in one test block.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub world: usize,
    pub condition: Condition,
    pub seed: u32,
    /// Training trials done before the block.
    pub trial: u32,
    pub block: BlockRow,
    /// Values of the sweep axes, in the header's order.
    pub axes: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_group_order_with_distinct_names_and_its_accessors_agree() {
        assert!(MEASURES.windows(2).all(|w| w[0].group <= w[1].group));
        let mut names: Vec<_> = MEASURES.iter().map(|m| m.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), MEASURES.len());
        // Each measure's setter writes its own field and no other.
        for (i, m) in MEASURES.iter().enumerate() {
            let mut r = BlockRow::default();
            (m.set)(&mut r, Some(7.5 + i as f64));
            for (j, n) in MEASURES.iter().enumerate() {
                let want = if i == j { Some(7.5 + i as f64) } else { (n.get)(&BlockRow::default()) };
                assert_eq!((n.get)(&r), want, "{} set, {} read", m.name, n.name);
            }
        }
        assert_eq!((count(Group::Paper), count(Group::Trap), count(Group::Gaze), count(Group::Terms)), (7, 9, 15, 20));
        // The terms' group is `records::TERMS`, in its order, each reading its own sum.
        let terms: Vec<String> = crate::records::TERMS.iter().map(|t| format!("r_{t}")).collect();
        assert_eq!(super::names(Group::Terms)[count(Group::Gaze)..], terms);
        let m = BlockMetrics { test_steps: 4, term_pay: [1.0, 2.0, 3.0, 4.0, 5.0], ..Default::default() };
        let row = BlockRow::from_metrics(&m);
        assert_eq!(row.term_pay, [0.25, 0.5, 0.75, 1.0, 1.25].map(Some));
    }

    #[test]
    fn a_header_carries_the_groups_whose_columns_it_has_all_of() {
        let header = |extra: &[&str]| -> Vec<String> {
            IDS.iter().copied().chain(names(Group::Paper)).chain(extra.iter().copied()).map(String::from).collect()
        };
        assert_eq!(kept_in(&header(&[])), Some(Group::Paper));
        assert_eq!(kept_in(&header(&["learning.Re"])), Some(Group::Paper));
        assert_eq!(kept_in(&header(&["fixations", "p_distr", "learning.Re"])), Some(Group::Trap));
        // Part of a group is none of it (those columns would be read as sweep axes).
        assert_eq!(kept_in(&header(&["fixations", "p_distr", "arrivals"])), Some(Group::Trap));
        let all: Vec<String> = IDS.iter().copied().chain(names(Group::Gaze)).map(String::from).collect();
        assert_eq!(kept_in(&all), Some(Group::Gaze));
        assert_eq!(kept_in(&["world", "condition", "seed", "trial", "perf"]), None);
        assert_eq!(kept_in(&["trial", "perf"]), None);
    }
}
