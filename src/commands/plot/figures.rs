//! The paper's figures: Fig. 3 (performance), Figs. 4–5 (behaviour and reinforcements of one
//! condition), Fig. 6 (final performance against a sweep axis).

use super::draw::*;
use super::groups::{short_name, spread, Group, Place, Spread};
use crate::experiment::config::Condition;
use crate::run_dir::measures::{Group as MeasureGroup, Measure as Column, MEASURES};
use crate::run_dir::metrics::{final_value, interval, FINAL_BLOCKS};
use plotters::prelude::*;

/// Fig. 3: performance per condition, mean over seeds with a ±1 SD band.
pub(super) struct Performance<'a> {
    pub(super) groups: &'a [&'a Group<'a>],
    pub(super) place: &'a Place,
    pub(super) smooth: usize,
}

impl Figure for Performance<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB> {
        let heading = self.place.title(&format!(
            "Performance: mean over seeds, band ±1 SD clipped to 0–100{}",
            smoothing_note(self.smooth)
        ));
        let entries: Vec<(String, RGBColor)> = self
            .groups
            .iter()
            .map(|g| (format!("{} ({})", g.condition, seeds(g.worlds.len())), condition_colour(g.condition)))
            .collect();
        let area = legend(&title(root, &heading)?, &entries)?;
        let mut chart =
            axes(&area, trials_axis(self.groups), 0.0..100.0, ("Trials", "Performance (%)"), &whole, PERCENT)?;
        for g in self.groups {
            let s = spread(&g.worlds, |r| r.perf, self.smooth);
            let colour = condition_colour(g.condition);
            let upper = s.trials.iter().zip(s.mean.iter().zip(&s.sd)).map(|(&t, (m, d))| (t, (m + d).min(100.0)));
            let lower = s.trials.iter().zip(s.mean.iter().zip(&s.sd)).map(|(&t, (m, d))| (t, (m - d).max(0.0))).rev();
            chart.draw_series(std::iter::once(Polygon::new(
                upper.chain(lower).collect::<Vec<_>>(),
                colour.mix(0.18).filled(),
            )))?;
            line(&mut chart, &s, colour)?;
        }
        Ok(())
    }
}

/// Figs. 4–5: what the eye and the arm do in one condition (top) and the reinforcements the
/// sensors give (bottom), means over seeds.
pub(super) struct Behaviour<'a> {
    pub(super) group: &'a Group<'a>,
    pub(super) place: &'a Place,
    pub(super) smooth: usize,
}

impl Behaviour<'_> {
    /// One panel: the measures' mean curves against trials.
    fn panel<DB: DrawingBackend>(
        &self,
        area: &Area<DB>,
        measures: &[Coloured; 3],
        y_desc: &str,
        percent: bool,
    ) -> Drawn<(), DB> {
        let curves: Vec<Spread> =
            measures.iter().map(|m| spread(&self.group.worlds, |r| m.value(r), self.smooth)).collect();
        let top = if percent {
            100.0
        } else {
            (1.1 * curves.iter().flat_map(|s| s.mean.iter().copied()).fold(0.0, f64::max)).max(1e-3)
        };
        let area = legend(area, &measures.iter().map(|m| (m.legend().to_string(), m.colour)).collect::<Vec<_>>())?;
        let mut chart = axes(
            &area,
            trials_axis(&[self.group]),
            0.0..top,
            ("Trials", y_desc),
            &whole,
            if percent { PERCENT } else { None },
        )?;
        for (m, s) in measures.iter().zip(&curves) {
            line(&mut chart, s, m.colour)?;
        }
        Ok(())
    }
}

impl Figure for Behaviour<'_> {
    fn size(&self) -> (u32, u32) {
        STACKED_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB> {
        let g = self.group;
        let heading = self.place.title(&format!(
            "Behaviour in the {} condition: mean over {}{}",
            g.condition,
            seeds(g.worlds.len()),
            smoothing_note(self.smooth)
        ));
        let area = title(root, &heading)?;
        let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 / 2);
        self.panel(&top, &PERCENTAGES, "Test trials (%)", true)?;
        self.panel(&bottom, &REINFORCEMENTS, "Reinforcement per step", false)
    }
}

/// Fig. 6 for any sweep axis: final performance against the axis value, one line per
/// condition (and per value of the other axes), error bars the 95% interval over seeds.
pub(super) struct FinalVsAxis {
    pub(super) key: String,
    pub(super) lines: Vec<FinalLine>,
    /// Axis values spanning a factor 8 or more are drawn on a log scale.
    pub(super) log: bool,
    /// More lines than a legend can tell apart (a sampled sweep, a large grid): one mark per
    /// world, coloured by condition, without lines or bars.
    pub(super) scatter: bool,
}

/// Lines (condition × values of the other axes) beyond which `FinalVsAxis` is a scatter.
pub(super) const MAX_LINES: usize = 8;

pub(super) struct FinalLine {
    pub(super) condition: Condition,
    pub(super) label: String,
    /// (axis value, final performance over seeds)
    pub(super) points: Vec<(f64, crate::run_dir::metrics::Interval)>,
    /// Every seed's final performance at each point (a mean hides seeds that never learn).
    pub(super) seeds: Vec<Vec<f64>>,
}

impl FinalVsAxis {
    pub(super) fn new(axes: &[String], axis: usize, groups: &[Group]) -> FinalVsAxis {
        let others = |g: &Group| -> Vec<f64> {
            g.axes.iter().enumerate().filter(|&(i, _)| i != axis).map(|(_, &v)| v).collect()
        };
        let mut lines: Vec<(Vec<f64>, FinalLine)> = Vec::new();
        for g in groups {
            let finals: Vec<f64> =
                g.worlds.iter().map(|w| final_value(&w.rows.iter().map(|r| r.perf).collect::<Vec<_>>())).collect();
            let point = (g.axes[axis], interval(&finals));
            let key = others(g);
            match lines.iter_mut().find(|(k, l)| l.condition == g.condition && *k == key) {
                Some((_, l)) => {
                    l.points.push(point);
                    l.seeds.push(finals);
                }
                None => {
                    let names = axes.iter().enumerate().filter(|&(i, _)| i != axis).map(|(_, k)| short_name(k));
                    let label = std::iter::once(g.condition.to_string())
                        .chain(names.zip(&key).map(|(k, v)| format!("{k} = {v}")))
                        .collect::<Vec<_>>()
                        .join(", ");
                    lines.push((
                        key,
                        FinalLine { condition: g.condition, label, points: vec![point], seeds: vec![finals] },
                    ));
                }
            }
        }
        let mut lines: Vec<FinalLine> = lines.into_iter().map(|(_, l)| l).collect();
        let scatter = lines.len() > MAX_LINES;
        if scatter {
            let mut by_condition: Vec<FinalLine> = Vec::new();
            for l in lines {
                match by_condition.iter_mut().find(|m| m.condition == l.condition) {
                    Some(m) => {
                        m.points.extend(l.points);
                        m.seeds.extend(l.seeds);
                    }
                    None => by_condition.push(FinalLine { label: l.condition.to_string(), ..l }),
                }
            }
            lines = by_condition;
        }
        lines.sort_by_key(|l| l.condition);
        let values: Vec<f64> = lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)).collect();
        let (lo, hi) = (
            values.iter().copied().fold(f64::INFINITY, f64::min),
            values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        FinalVsAxis { key: axes[axis].clone(), lines, log: lo > 0.0 && hi / lo >= 8.0, scatter }
    }

    /// Axis value to horizontal plot position.
    fn x(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }
}

impl Figure for FinalVsAxis {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB> {
        let mut ticks: Vec<f64> = self.lines.iter().flat_map(|l| l.points.iter().map(|p| self.x(p.0))).collect();
        ticks.sort_by(f64::total_cmp);
        ticks.dedup();
        let (first, last) = (ticks[0], ticks[ticks.len() - 1]);
        let span = if last > first { last - first } else { 1.0 };
        // A tick at every swept value, unless they are too many to read: then at 1, 2 and 5
        // times the powers of ten on a log axis, plotters' own on a linear one.
        let ticks = if ticks.len() <= 12 {
            Some(ticks)
        } else if self.log {
            let decades = first.floor() as i32..=last.ceil() as i32;
            let nice = decades.flat_map(|k| [1.0, 2.0, 5.0].map(|m: f64| (m * 10f64.powi(k)).log10()));
            Some(nice.filter(|t| (first..=last).contains(t)).collect())
        } else {
            None
        };
        let x = XAxis { range: (first - 0.08 * span)..(last + 0.08 * span), ticks };
        let value = |p: &f64| format!("{}", if self.log { 10f64.powf(*p) } else { *p } as f32);
        let scale = if self.log { ", log scale" } else { "" };
        let marks = if self.scatter { "circles: worlds" } else { "bars: 95% CI, circles: seeds" };
        let heading =
            format!("Final performance (mean of the last {FINAL_BLOCKS} blocks) vs {}{scale}; {marks}", self.key);
        // Lines of one condition (at other values of the other axes) get darker shades.
        let colours: Vec<RGBColor> = self
            .lines
            .iter()
            .enumerate()
            .map(|(i, l)| {
                shade(
                    condition_colour(l.condition),
                    self.lines[..i].iter().filter(|m| m.condition == l.condition).count(),
                )
            })
            .collect();
        let entries: Vec<(String, RGBColor)> =
            self.lines.iter().zip(&colours).map(|(l, &c)| (l.label.clone(), c)).collect();
        let area = legend(&title(root, &heading)?, &entries)?;
        let mut chart = axes(&area, x, 0.0..100.0, (short_name(&self.key), "Final performance (%)"), &value, PERCENT)?;
        for (i, (l, &colour)) in self.lines.iter().zip(&colours).enumerate() {
            // Lines side by side, so that their error bars do not hide each other.
            let dodge = (i as f64 - (self.lines.len() - 1) as f64 / 2.0) * 0.012 * span;
            let at: Vec<(f64, crate::run_dir::metrics::Interval)> =
                l.points.iter().map(|&(v, iv)| (self.x(v) + dodge, iv)).collect();
            let seeds = at.iter().zip(&l.seeds).flat_map(|(&(x, _), finals)| finals.iter().map(move |&f| (x, f)));
            if self.scatter {
                chart.draw_series(seeds.map(|p| Circle::new(p, 3, colour.mix(0.6).filled())))?;
                continue;
            }
            chart.draw_series(at.iter().map(|&(x, iv)| {
                ErrorBar::new_vertical(
                    x,
                    iv.lo.max(0.0),
                    iv.mean,
                    iv.hi.min(100.0),
                    colour.filled().stroke_width(2),
                    10,
                )
            }))?;
            chart.draw_series(LineSeries::new(at.iter().map(|&(x, iv)| (x, iv.mean)), colour.stroke_width(2)))?;
            let seeds = at.iter().zip(&l.seeds).flat_map(|(&(x, _), finals)| finals.iter().map(move |&f| (x, f)));
            chart.draw_series(
                seeds.flat_map(|p| [Circle::new(p, 5, WHITE.filled()), Circle::new(p, 5, colour.stroke_width(2))]),
            )?;
        }
        Ok(())
    }
}

/// The trap and gaze measures at one point, one panel each (`measures::MEASURES` after the
/// paper's group, those the curves carry): per condition, means over seeds (of a mean over
/// steps, over the seeds whose block had such a step). Drawn where the curves have them:
/// stacked for the two trap measures, two columns with the gaze measures too.
pub(super) struct Trap<'a> {
    pub(super) groups: &'a [&'a Group<'a>],
    pub(super) place: &'a Place,
}

impl Trap<'_> {
    /// Per block all seeds have: the mean of `get` over the seeds where it is known.
    fn mean_of(g: &Group, get: fn(&crate::run_dir::metrics::BlockRow) -> Option<f64>) -> Vec<(f64, f64)> {
        let blocks = g.worlds.iter().map(|w| w.rows.len()).min().unwrap_or(0);
        (0..blocks)
            .filter_map(|b| {
                let v: Vec<f64> = g.worlds.iter().filter_map(|w| get(&w.rows[b])).collect();
                (!v.is_empty()).then(|| (g.worlds[0].trials[b] as f64, v.iter().sum::<f64>() / v.len() as f64))
            })
            .collect()
    }

    /// The measures drawn: those after the paper's group with a value in some block.
    fn panels(groups: &[&Group]) -> Vec<&'static Column> {
        MEASURES
            .iter()
            .filter(|m| m.group > MeasureGroup::Paper)
            .filter(|m| groups.iter().any(|g| g.worlds.iter().any(|w| w.rows.iter().any(|r| (m.get)(r).is_some()))))
            .collect()
    }

    pub(super) fn has_data(groups: &[&Group]) -> bool {
        !Self::panels(groups).is_empty()
    }

    fn panel<DB: DrawingBackend>(&self, area: &Area<DB>, m: &Column) -> Drawn<(), DB> {
        let lines: Vec<(Condition, Vec<(f64, f64)>)> =
            self.groups.iter().map(|g| (g.condition, Self::mean_of(g, m.get))).collect();
        let highest = lines.iter().flat_map(|(_, l)| l.iter().map(|p| p.1)).fold(0.0, f64::max);
        let top = m.ceiling.unwrap_or((1.1 * highest).max(1e-3));
        let entries: Vec<(String, RGBColor)> =
            self.groups.iter().map(|g| (g.condition.to_string(), condition_colour(g.condition))).collect();
        let area = legend(area, &entries)?;
        let y_desc = m.label;
        let mut chart = axes(&area, trials_axis(self.groups), 0.0..top, ("Trials", y_desc), &whole, None)?;
        for (c, l) in &lines {
            chart.draw_series(LineSeries::new(l.iter().copied(), condition_colour(*c).stroke_width(2)))?;
        }
        Ok(())
    }
}

impl Figure for Trap<'_> {
    fn size(&self) -> (u32, u32) {
        match Self::panels(self.groups).len() {
            0..=2 => STACKED_SIZE,
            n => (2 * STACKED_SIZE.0, STACKED_SIZE.1 * n.div_ceil(2) as u32 / 2),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB> {
        let heading = self.place.title("Trap measures: mean over seeds");
        let area = title(root, &heading)?;
        let panels = Self::panels(self.groups);
        let columns = if panels.len() <= 2 { 1 } else { 2 };
        let areas = area.split_evenly((panels.len().div_ceil(columns), columns));
        for (a, m) in areas.iter().zip(panels) {
            self.panel(a, m)?;
        }
        Ok(())
    }
}
