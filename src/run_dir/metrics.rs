//! The paper's measures over a world's test blocks (§3): final performance over its last
//! `FINAL_BLOCKS` blocks, its peak, the trials to a level, and a 95% interval over seeds; and
//! `Metric`, what a leaderboard and successive halving rank groups by. A block's row (per-block
//! counts to measures) is `measures`' `BlockRow`, re-exported here.

use serde::Serialize;

pub use super::measures::BlockRow;

/// What a leaderboard (`report --top`) and successive halving (`[sweep.halving]`) rank groups by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Metric {
    /// Mean final performance over seeds (higher first).
    Final,
    /// Mean area under the performance curve (mean performance over all test blocks).
    Auc,
    /// Median trials to 50% over all seeds, a seed that never got there counting as never
    /// (fewer first).
    T50,
}

impl Metric {
    pub const ALL: [Metric; 3] = [Metric::Final, Metric::Auc, Metric::T50];

    /// The name `report --by`, `[sweep.halving] metric` and the Python module take.
    pub fn name(self) -> &'static str {
        match self {
            Metric::Final => "final",
            Metric::Auc => "auc",
            Metric::T50 => "t50",
        }
    }
}

impl std::str::FromStr for Metric {
    type Err = crate::error::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        crate::error::UnknownName::pick("a metric", s, &Metric::ALL.map(|m| (m.name(), m)))
    }
}

/// Blocks averaged for the final performance (the last 5,000 trials at test_every = 500).
pub const FINAL_BLOCKS: usize = 10;

/// Mean of the last `FINAL_BLOCKS` values (or all, if fewer).
pub fn final_value(series: &[f64]) -> f64 {
    mean(&series[series.len().saturating_sub(FINAL_BLOCKS)..])
}

/// The mean of `xs` (NaN for none).
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// The highest running mean of `FINAL_BLOCKS` blocks (of all blocks, if there are fewer)
/// and the training trials at the first block where it was reached: a world that learned
/// and lost it peaks high and ends low. `None` for an empty series.
pub fn peak(series: &[f64], trials: &[u32]) -> Option<(f64, u32)> {
    let width = FINAL_BLOCKS.min(series.len());
    let mut best: Option<(f64, u32)> = None;
    for i in width.max(1) - 1..series.len() {
        let m = mean(&series[i + 1 - width..=i]);
        if best.is_none_or(|(b, _)| m > b) {
            best = Some((m, trials[i]));
        }
    }
    best
}

/// Training trials at the first block where the running mean of `FINAL_BLOCKS` blocks
/// reaches `level`; `None` if it never does.
pub fn trials_to(series: &[f64], trials: &[u32], level: f64) -> Option<u32> {
    (0..series.len()).find_map(|i| {
        let lo = (i + 1).saturating_sub(FINAL_BLOCKS);
        let w = &series[lo..=i];
        (w.len() == FINAL_BLOCKS.min(series.len()) && w.iter().sum::<f64>() / w.len() as f64 >= level)
            .then(|| trials[i])
    })
}

/// Two-sided 97.5% quantiles of Student's t for 1..=30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// Mean and 95% confidence interval of the mean (Student's t); one value has no interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Interval {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl std::fmt::Display for Interval {
    /// `mean [lo, hi]`, or `mean (1 seed, no interval)`, to one decimal.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.n < 2 {
            write!(f, "{:.1} ({} seed, no interval)", self.mean, self.n)
        } else {
            write!(f, "{:.1} [{:.1}, {:.1}]", self.mean, self.lo, self.hi)
        }
    }
}

pub fn interval(xs: &[f64]) -> Interval {
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Interval { mean, lo: mean, hi: mean, n };
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = if n - 1 <= 30 { T975[n - 2] } else { 1.96 };
    let h = t * (var / n as f64).sqrt();
    Interval { mean, lo: mean - h, hi: mean + h, n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::records::BlockMetrics;

    #[test]
    fn rows_are_percentages_and_per_step_means() {
        let m = BlockMetrics {
            test_trials: 50,
            test_steps: 400,
            eaten: 10,
            l_food: 25,
            l_distr: 50,
            touch: 5,
            r_food: 4.0,
            r_distr: 0.0,
            r_touch: 2.0,
            distr_fixations: 75,
            distr_steps: 40,
            distr_predicted: 10.0,
            ..Default::default()
        };
        let r = BlockRow::from_metrics(&m);
        assert_eq!((r.perf, r.l_food, r.l_distr, r.touch), (20.0, 50.0, 100.0, 10.0));
        assert_eq!((r.r_food, r.r_distr, r.r_touch), (0.01, 0.0, 0.005));
        assert_eq!((r.fixations, r.p_distr), (Some(1.5), Some(0.25)));
        // No step with the eye on the distractor: nothing to average, arrivals 0.
        assert_eq!((r.arrivals, r.dwell, r.o_arrival, r.o_held, r.distr_pay), (Some(0.0), Some(0.0), None, None, None));
        let gaze = BlockMetrics {
            gaze_arrivals: 20,
            gaze_steps: 80,
            arrival_steps: 10,
            arrival_predicted: 2.0,
            held_steps: 30,
            held_predicted: 24.0,
            r_distr: 20.0,
            ..m
        };
        let r = BlockRow::from_metrics(&gaze);
        assert_eq!((r.arrivals, r.arrival_rate, r.dwell), (Some(0.4), Some(0.05), Some(1.6)));
        assert_eq!((r.o_arrival, r.o_held, r.distr_pay), (Some(0.2), Some(0.8), Some(0.25)));
        let unseen = BlockMetrics { test_trials: 50, ..Default::default() };
        assert_eq!(
            (BlockRow::from_metrics(&unseen).fixations, BlockRow::from_metrics(&unseen).p_distr),
            (Some(0.0), None)
        );
    }

    #[test]
    fn final_value_and_trials_to_half() {
        let s: Vec<f64> = (0..30).map(|i| i as f64 * 4.0).collect();
        assert_eq!(final_value(&s), (20..30).map(|i| i as f64 * 4.0).sum::<f64>() / 10.0);
        let trials: Vec<u32> = (1..=30).map(|i| i * 500).collect();
        // Running mean of 10 blocks ending at i: 4 * (i - 4.5) >= 50 first at i = 17.
        assert_eq!(trials_to(&s, &trials, 50.0), Some(18 * 500));
        assert_eq!(trials_to(&s, &trials, 500.0), None);
    }

    #[test]
    fn peak_of_a_world_that_learned_and_lost_it() {
        // 10 blocks at 0, 10 at 80, 10 at 20: the running mean peaks at 80 when its window
        // is the ten 80s (block 20, the first such), and ends at 20.
        let s: Vec<f64> = [0.0; 10].iter().chain(&[80.0; 10]).chain(&[20.0; 10]).cloned().collect();
        let trials: Vec<u32> = (1..=30).map(|i| i * 500).collect();
        assert_eq!(peak(&s, &trials), Some((80.0, 20 * 500)));
        assert_eq!(final_value(&s), 20.0);
        // Fewer blocks than the window: the mean of all of them, at the last.
        assert_eq!(peak(&[10.0, 30.0], &[500, 1000]), Some((20.0, 1000)));
        assert_eq!(peak(&[], &[]), None);
    }

    #[test]
    fn interval_prints_as_mean_and_bounds_or_says_there_is_none() {
        assert_eq!(interval(&[10.0, 20.0, 30.0]).to_string(), "20.0 [-4.8, 44.8]");
        assert_eq!(interval(&[42.0]).to_string(), "42.0 (1 seed, no interval)");
    }

    #[test]
    fn interval_known_answer() {
        let i = interval(&[1.0, 2.0, 3.0, 4.0]);
        // sd = 1.291, se = 0.6455, t(3) = 3.182.
        assert!((i.mean - 2.5).abs() < 1e-12 && (i.hi - 2.5 - 3.182 * 0.645497).abs() < 1e-4);
        assert_eq!(interval(&[7.0]).lo, 7.0);
    }
}
