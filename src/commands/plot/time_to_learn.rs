//! Time-to-learn curves (beyond the paper): per group (condition at a sweep point), the
//! fraction of its seeds that have reached 50% by trial t, a step function with exact
//! (Clopper–Pearson) pointwise 95% bands.
//!
//! A seed has reached 50% from the first test block at which the running mean of its last 10
//! blocks is at least 50% (`metrics::trials_to`: the `trials_to_50` of summary.json, and the
//! time the log-rank tests of `compare --family` compare). The curve runs to the last block
//! every seed of the group has (a run still training, or stopped by successive halving), so
//! that each point is k of the same n seeds, and a seed counts as not yet reached until then.

use super::draw::*;
use super::groups::{Group, Place};
use crate::experiment::config::Condition;
use crate::run_dir::metrics::trials_to;
use crate::stats::clopper_pearson;
use plotters::prelude::*;

/// The performance (%) a seed's running mean must reach.
const LEVEL: f64 = crate::run_dir::summary::LEARNED;

/// One step of a curve: from `trial` on, `reached` of the group's seeds had reached 50%, with
/// the exact 95% interval of that fraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Step {
    pub(super) trial: u32,
    pub(super) reached: usize,
    pub(super) lo: f64,
    pub(super) hi: f64,
}

/// A group's curve.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Curve {
    pub(super) condition: Condition,
    pub(super) seeds: usize,
    /// The last trial every seed of the group has a block at: where the curve ends.
    pub(super) horizon: u32,
    /// From trial 0 (none reached), one step per trial at which some seed reached 50%.
    pub(super) steps: Vec<Step>,
}

impl Curve {
    pub(super) fn of(g: &Group) -> Curve {
        let n = g.worlds.len();
        let horizon = g.worlds.iter().map(|w| w.trials.last().copied().unwrap_or(0)).min().unwrap_or(0);
        let mut times: Vec<u32> = g
            .worlds
            .iter()
            .filter_map(|w| trials_to(&w.rows.iter().map(|r| r.perf).collect::<Vec<_>>(), &w.trials, LEVEL))
            .filter(|&t| t <= horizon)
            .collect();
        times.sort_unstable();
        let step = |trial: u32, reached: usize| {
            let (lo, hi) = clopper_pearson(reached as u64, n as u64, 0.05);
            Step { trial, reached, lo, hi }
        };
        let mut steps = vec![step(0, 0)];
        for (i, &t) in times.iter().enumerate() {
            match steps.last_mut() {
                Some(s) if s.trial == t => *s = step(t, i + 1),
                _ => steps.push(step(t, i + 1)),
            }
        }
        Curve { condition: g.condition, seeds: n, horizon, steps }
    }

    /// The step function's corners (trial, value) up to the horizon, for `value` of a step.
    fn path(&self, value: impl Fn(&Step) -> f64) -> Vec<(f64, f64)> {
        let mut points = Vec::with_capacity(2 * self.steps.len() + 1);
        for (i, s) in self.steps.iter().enumerate() {
            if i > 0 {
                points.push((s.trial as f64, value(&self.steps[i - 1])));
            }
            points.push((s.trial as f64, value(s)));
        }
        let last = self.steps.last().expect("a curve starts at trial 0");
        points.push((self.horizon.max(last.trial) as f64, value(last)));
        points
    }
}

/// The figure: one curve per condition at a point, its band shaded.
pub(super) struct TimeToLearn<'a> {
    pub(super) curves: Vec<Curve>,
    pub(super) groups: &'a [&'a Group<'a>],
    pub(super) place: &'a Place,
}

impl<'a> TimeToLearn<'a> {
    pub(super) fn new(groups: &'a [&'a Group<'a>], place: &'a Place) -> TimeToLearn<'a> {
        TimeToLearn { curves: groups.iter().map(|g| Curve::of(g)).collect(), groups, place }
    }
}

impl Figure for TimeToLearn<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB> {
        let heading = self.place.title(
            "Seeds whose 10-block running mean has reached 50%, by trial; bands: exact 95% (Clopper–Pearson), pointwise",
        );
        let entries: Vec<(String, RGBColor)> = self
            .curves
            .iter()
            .map(|c| {
                let last = c.steps.last().map_or(0, |s| s.reached);
                (format!("{} ({last}/{})", c.condition, c.seeds), condition_colour(c.condition))
            })
            .collect();
        let area = legend(&title(root, &heading)?, &entries)?;
        let mut chart = axes(
            &area,
            trials_axis(self.groups),
            0.0..100.0,
            ("Trials", "Seeds that reached 50% (%)"),
            &whole,
            PERCENT,
        )?;
        for c in &self.curves {
            let colour = condition_colour(c.condition);
            let upper = c.path(|s| 100.0 * s.hi);
            let lower = c.path(|s| 100.0 * s.lo);
            let band: Vec<(f64, f64)> = upper.into_iter().chain(lower.into_iter().rev()).collect();
            chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.15).filled())))?;
            let fraction = |s: &Step| 100.0 * s.reached as f64 / c.seeds.max(1) as f64;
            chart.draw_series(LineSeries::new(c.path(fraction), colour.stroke_width(2)))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::plot::groups::groups;
    use crate::run_dir::curves::testing::{curves_from, row, HEADER};

    #[test]
    fn a_curve_steps_where_each_seeds_running_mean_reaches_50_with_exact_bands() {
        // Four intrinsic seeds over 20 blocks of 500 trials: seed 1 at 100% from block 1, so
        // its 10-block mean reaches 50% at block 10 (5,000 trials) — the first full window;
        // seed 2 at 100% from block 6: the mean of blocks 1-10 is 50% at block 10 too; seed 3
        // from block 11: 50% at block 15 (7,500); seed 4 never. One extrinsic seed never.
        let mut text = format!("{HEADER}\n");
        for block in 1..=20u32 {
            for (world, (condition, seed, from)) in [
                ("intrinsic", 1, 1),
                ("intrinsic", 2, 6),
                ("intrinsic", 3, 11),
                ("intrinsic", 4, 99),
                ("extrinsic", 5, 99),
            ]
            .into_iter()
            .enumerate()
            {
                let perf = if block >= from { 100.0 } else { 0.0 };
                text += &row(world, condition, seed, 500 * block, perf);
            }
        }
        let c = curves_from(&text).unwrap();
        let g = groups(&c);
        let intrinsic = g.iter().find(|g| g.condition == Condition::Intrinsic).unwrap();
        let curve = Curve::of(intrinsic);
        assert_eq!((curve.seeds, curve.horizon), (4, 10_000));
        let got: Vec<(u32, usize)> = curve.steps.iter().map(|s| (s.trial, s.reached)).collect();
        assert_eq!(got, [(0, 0), (5000, 2), (7500, 3)]);
        // The bands: 0 of 4 is [0, 1 - 0.025^(1/4)], 2 of 4 [0.0676, 0.9324], 3 of 4
        // [0.1941, 0.9937] (R's binom.test).
        let s = &curve.steps;
        assert_eq!(s[0].lo, 0.0);
        assert!((s[0].hi - (1.0 - 0.025f64.powf(0.25))).abs() < 1e-9, "{:?}", s[0]);
        assert!((s[1].lo - 0.067_586).abs() < 1e-6 && (s[1].hi - 0.932_414).abs() < 1e-6, "{:?}", s[1]);
        assert!((s[2].lo - 0.194_120).abs() < 1e-6 && (s[2].hi - 0.993_690).abs() < 1e-6, "{:?}", s[2]);
        // The drawn path: flat, up at each step, flat to the horizon.
        let path = curve.path(|s| s.reached as f64);
        assert_eq!(path, [(0.0, 0.0), (5000.0, 0.0), (5000.0, 2.0), (7500.0, 2.0), (7500.0, 3.0), (10_000.0, 3.0)]);
        // A group that never reaches: one flat step, 0 of 1 with [0, 0.975].
        let extrinsic = Curve::of(g.iter().find(|g| g.condition == Condition::Extrinsic).unwrap());
        assert_eq!(extrinsic.steps.len(), 1);
        assert!((extrinsic.steps[0].hi - 0.975).abs() < 1e-9);
    }

    #[test]
    fn a_seed_counts_only_within_the_blocks_all_seeds_have() {
        // Seed 2's curve stops at block 12 (a run still training): the curve ends at 6,000
        // trials, and seed 1, which reaches 50% at block 14, is not yet counted.
        let mut text = format!("{HEADER}\n");
        for block in 1..=16u32 {
            text += &row(0, "intrinsic", 1, 500 * block, if block >= 10 { 100.0 } else { 0.0 });
            if block <= 12 {
                text += &row(1, "intrinsic", 2, 500 * block, 0.0);
            }
        }
        let c = curves_from(&text).unwrap();
        let curve = Curve::of(&groups(&c)[0]);
        assert_eq!((curve.horizon, curve.steps.len(), curve.steps[0].reached), (6000, 1, 0));
    }
}
