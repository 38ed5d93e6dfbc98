//! What plot's figures share: worlds grouped by condition and sweep point (`Group`), a sweep
//! point's caption and file name (`Place`), and a measure's mean and spread over a group's
//! seeds (`Spread`). A leaf of `plot`: the figures and the drawing primitives read it, and it
//! reads only the curves.

use crate::experiment::config::Condition;
use crate::run_dir::metrics::{mean, BlockRow};
use crate::run_dir::{Curves, WorldCurve};

/// Worlds that differ only in their seed: one condition at one point of the sweep grid.
pub(super) struct Group<'a> {
    pub(super) condition: Condition,
    pub(super) axes: Vec<f64>,
    pub(super) worlds: Vec<&'a WorldCurve>,
}

/// Groups ordered by sweep point, then condition.
pub(super) fn groups(curves: &Curves) -> Vec<Group<'_>> {
    let mut groups: Vec<Group> = Vec::new();
    for w in &curves.worlds {
        match groups.iter_mut().find(|g| g.condition == w.condition && g.axes == w.axes) {
            Some(g) => g.worlds.push(w),
            None => groups.push(Group { condition: w.condition, axes: w.axes.clone(), worlds: vec![w] }),
        }
    }
    groups.sort_by(|a, b| {
        a.axes.partial_cmp(&b.axes).expect("axis values are finite").then(a.condition.cmp(&b.condition))
    });
    groups
}

/// A sweep point, as a caption line and as a file name suffix (both empty without sweep).
pub(super) struct Place {
    pub(super) caption: String,
    pub(super) suffix: String,
}

impl Place {
    pub(super) fn new(axes: &[String], values: &[f64]) -> Place {
        let pairs: Vec<String> = axes.iter().zip(values).map(|(k, v)| format!("{k} = {v}")).collect();
        let suffix: String =
            axes.iter().zip(values).map(|(k, v)| format!("_{}_{}", file_safe(k), file_safe(&v.to_string()))).collect();
        Place { caption: pairs.join(", "), suffix }
    }

    pub(super) fn title(&self, what: &str) -> String {
        if self.caption.is_empty() {
            what.to_string()
        } else {
            format!("{what} ({})", self.caption)
        }
    }
}

/// A config key without its table, as the paper names its parameters (`Re`).
pub(super) fn short_name(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

pub(super) fn file_safe(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

/// Mean and standard deviation over a group's seeds of one measure, at each block all the
/// seeds have, after a trailing running mean of `smooth` blocks per seed.
pub(super) struct Spread {
    pub(super) trials: Vec<f64>,
    pub(super) mean: Vec<f64>,
    pub(super) sd: Vec<f64>,
}

pub(super) fn spread(worlds: &[&WorldCurve], measure: impl Fn(&BlockRow) -> f64, smooth: usize) -> Spread {
    let blocks = worlds.iter().map(|w| w.rows.len()).min().unwrap_or(0);
    let series: Vec<Vec<f64>> = worlds
        .iter()
        .map(|w| running_mean(&w.rows[..blocks].iter().map(&measure).collect::<Vec<_>>(), smooth))
        .collect();
    let n = series.len() as f64;
    let mean: Vec<f64> = (0..blocks).map(|b| series.iter().map(|s| s[b]).sum::<f64>() / n).collect();
    let sd = (0..blocks)
        .map(|b| {
            if n < 2.0 {
                0.0
            } else {
                (series.iter().map(|s| (s[b] - mean[b]).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            }
        })
        .collect();
    Spread { trials: worlds[0].trials[..blocks].iter().map(|&t| t as f64).collect(), mean, sd }
}

/// Mean of each value and the `window - 1` before it (fewer at the start).
fn running_mean(xs: &[f64], window: usize) -> Vec<f64> {
    (0..xs.len()).map(|i| mean(&xs[(i + 1).saturating_sub(window.max(1))..=i])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::curves::testing::{curves_from, row, HEADER};

    #[test]
    fn running_mean_and_spread_known_answers() {
        assert_eq!(running_mean(&[0.0, 2.0, 4.0, 6.0], 2), vec![0.0, 1.0, 3.0, 5.0]);
        assert_eq!(running_mean(&[0.0, 2.0, 4.0], 1), vec![0.0, 2.0, 4.0]);
        // A window wider than the 10 blocks of the final value: the mean of all 20 of them.
        let ramp: Vec<f64> = (0..25).map(|i| i as f64).collect();
        let smooth = running_mean(&ramp, 20);
        assert_eq!((smooth[4], smooth[19], smooth[24]), (2.0, 9.5, 14.5));
        // Seed 2 has one block fewer (the file is still being written): two blocks are kept.
        let text = format!(
            "{HEADER}\n{}{}{}{}{}",
            row(0, "intrinsic", 1, 500, 0.0),
            row(1, "intrinsic", 2, 500, 10.0),
            row(0, "intrinsic", 1, 1000, 10.0),
            row(1, "intrinsic", 2, 1000, 30.0),
            row(0, "intrinsic", 1, 1500, 50.0)
        );
        let c = curves_from(&text).unwrap();
        let s = spread(&c.worlds.iter().collect::<Vec<_>>(), |r| r.perf, 1);
        assert_eq!((s.trials, s.mean), (vec![500.0, 1000.0], vec![5.0, 20.0]));
        assert!((s.sd[0] - 50f64.sqrt()).abs() < 1e-12 && (s.sd[1] - 200f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn sweep_points_name_files_safely() {
        let p = Place::new(&["world.eat_radius".into(), "learning.Re".into()], &[0.5, 15.0]);
        assert_eq!(p.suffix, "_world_eat_radius_0_5_learning_Re_15");
        assert_eq!(p.title("Performance"), "Performance (world.eat_radius = 0.5, learning.Re = 15)");
        assert_eq!(Place::new(&[], &[]).title("Performance"), "Performance");
    }
}
