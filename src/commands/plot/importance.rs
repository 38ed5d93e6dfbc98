//! Figures of a sweep that read at thousands of points: which axes matter (Spearman's rank
//! correlation of each axis with the worlds' final performance, per condition) and, for the
//! two that matter most, the mean final performance over a grid of their values.

use super::draw::*;
use super::groups::{short_name, Group};
use crate::experiment::config::Condition;
use crate::run_dir::metrics::{final_value, mean};
use crate::stats::spearman;
use plotters::prelude::*;

/// A world's final performance (mean of its last 10 blocks).
fn final_of(w: &crate::run_dir::WorldCurve) -> f64 {
    final_value(&w.rows.iter().map(|r| r.perf).collect::<Vec<_>>())
}

/// A world's sweep values and final performance.
type Point = (Vec<f64>, f64);

/// Per condition, every world's axis values and final performance.
fn worlds_by_condition(groups: &[Group]) -> Vec<(Condition, Vec<Point>)> {
    let mut out: Vec<(Condition, Vec<Point>)> = Vec::new();
    for g in groups {
        let rows = g.worlds.iter().map(|w| (g.axes.clone(), final_of(w)));
        match out.iter_mut().find(|(c, _)| *c == g.condition) {
            Some((_, v)) => v.extend(rows),
            None => out.push((g.condition, rows.collect())),
        }
    }
    out.sort_by_key(|(c, _)| *c);
    out
}

/// Spearman's rho of each axis with final performance, per condition (`None`: a constant side).
pub(super) struct AxisImportance {
    pub(super) axes: Vec<String>,
    pub(super) rho: Vec<(Condition, Vec<Option<f64>>)>,
    pub(super) worlds: usize,
    /// Some worlds stopped early (successive halving): their finals are at their rung.
    pub(super) halved: bool,
}

/// What a figure of a halved sweep says of its stopped worlds.
const HALVED_NOTE: &str = "; stopped worlds at their rung";

/// Whether some world's curve ends before the others' (successive halving).
fn halved(groups: &[Group]) -> bool {
    let last = |w: &&crate::run_dir::WorldCurve| w.trials.last().copied().unwrap_or(0);
    let ends: Vec<u32> = groups.iter().flat_map(|g| g.worlds.iter().map(last)).collect();
    ends.iter().min() != ends.iter().max()
}

impl AxisImportance {
    pub(super) fn new(axes: &[String], groups: &[Group]) -> AxisImportance {
        let by = worlds_by_condition(groups);
        let worlds = by.iter().map(|(_, v)| v.len()).sum();
        let rho = by
            .into_iter()
            .map(|(c, v)| {
                let finals: Vec<f64> = v.iter().map(|(_, f)| *f).collect();
                let per_axis = (0..axes.len())
                    .map(|a| spearman(&v.iter().map(|(x, _)| x[a]).collect::<Vec<_>>(), &finals))
                    .collect();
                (c, per_axis)
            })
            .collect();
        AxisImportance { axes: axes.to_vec(), rho, worlds, halved: halved(groups) }
    }

    /// The axes by the largest |rho| over the conditions, most important first.
    pub(super) fn order(&self) -> Vec<usize> {
        let strength = |a: usize| self.rho.iter().filter_map(|(_, r)| r[a]).map(f64::abs).fold(0.0, f64::max);
        let mut order: Vec<usize> = (0..self.axes.len()).collect();
        order.sort_by(|&a, &b| strength(b).total_cmp(&strength(a)).then(a.cmp(&b)));
        order
    }
}

impl Figure for AxisImportance {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB> {
        let order = self.order();
        let heading = format!(
            "Which axes matter: Spearman's rank correlation with final performance ({} worlds{})",
            crate::text::with_commas(self.worlds as u64),
            if self.halved { HALVED_NOTE } else { "" }
        );
        let entries: Vec<(String, RGBColor)> =
            self.rho.iter().map(|(c, _)| (c.to_string(), condition_colour(*c))).collect();
        let area = legend(&title(root, &heading)?, &entries)?;
        let n = order.len() as f64;
        let x = XAxis { range: -0.5..n - 0.5, ticks: Some((0..order.len()).map(|i| i as f64).collect()) };
        let names: Vec<String> = order.iter().map(|&a| short_name(&self.axes[a]).to_string()).collect();
        let label = move |v: &f64| names.get(v.round() as usize).cloned().unwrap_or_default();
        let mut chart = axes(&area, x, -1.0..1.0, ("axis, most important first", "Spearman's rho"), &label, None)?;
        chart.draw_series(LineSeries::new([(-0.5, 0.0), (n - 0.5, 0.0)], BLACK.stroke_width(1)))?;
        let width = 0.8 / self.rho.len().max(1) as f64;
        for (k, (c, rho)) in self.rho.iter().enumerate() {
            let colour = condition_colour(*c);
            for (i, &a) in order.iter().enumerate() {
                let Some(r) = rho[a] else { continue };
                let left = i as f64 - 0.4 + k as f64 * width;
                chart.draw_series([Rectangle::new([(left, 0.0), (left + 0.9 * width, r)], colour.filled())])?;
            }
        }
        Ok(())
    }
}

/// Bins of one axis: its distinct values where they are few, else equal steps (in log where
/// the axis spans a factor 8 or more).
struct Bins {
    edges: Vec<f64>,
    distinct: Option<Vec<f64>>,
    log: bool,
}

const MAX_BINS: usize = 8;

impl Bins {
    fn of(values: &[f64]) -> Bins {
        let mut distinct = values.to_vec();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        let (lo, hi) = (distinct[0], distinct[distinct.len() - 1]);
        let log = lo > 0.0 && hi / lo >= 8.0;
        if distinct.len() <= MAX_BINS {
            return Bins { edges: Vec::new(), distinct: Some(distinct), log };
        }
        let t = |v: f64| if log { v.ln() } else { v };
        let (a, b) = (t(lo), t(hi));
        let edges = (0..=MAX_BINS).map(|i| a + (b - a) * i as f64 / MAX_BINS as f64).collect();
        Bins { edges, distinct: None, log }
    }

    fn count(&self) -> usize {
        self.distinct.as_ref().map_or(MAX_BINS, Vec::len)
    }

    fn index(&self, v: f64) -> usize {
        match &self.distinct {
            Some(d) => d.iter().position(|&x| x == v).unwrap_or(0),
            None => {
                let t = if self.log { v.ln() } else { v };
                let (a, b) = (self.edges[0], self.edges[MAX_BINS]);
                (((t - a) / (b - a) * MAX_BINS as f64) as usize).min(MAX_BINS - 1)
            }
        }
    }

    fn label(&self, i: usize) -> String {
        let v = |t: f64| if self.log { t.exp() } else { t };
        match &self.distinct {
            Some(d) => format!("{}", d[i] as f32),
            None => format!("{:.3}–{:.3}", v(self.edges[i]), v(self.edges[i + 1])),
        }
    }
}

/// The mean final performance of one condition's worlds over the bins of two axes.
pub(super) struct Heatmap {
    condition: Condition,
    keys: [String; 2],
    bins: [Bins; 2],
    /// Per cell (x bin, y bin): the mean final performance and the worlds in it.
    cells: Vec<(usize, usize, f64, usize)>,
    halved: bool,
}

impl Heatmap {
    pub(super) fn new(axes: &[String], pair: [usize; 2], groups: &[Group], condition: Condition) -> Option<Heatmap> {
        let by = worlds_by_condition(groups);
        let (_, worlds) = by.into_iter().find(|(c, _)| *c == condition)?;
        let bins = pair.map(|a| Bins::of(&worlds.iter().map(|(x, _)| x[a]).collect::<Vec<_>>()));
        let mut sums: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); bins[1].count()]; bins[0].count()];
        for (x, f) in &worlds {
            sums[bins[0].index(x[pair[0]])][bins[1].index(x[pair[1]])].push(*f);
        }
        let cells = sums
            .iter()
            .enumerate()
            .flat_map(|(i, col)| {
                col.iter().enumerate().filter(|(_, v)| !v.is_empty()).map(move |(j, v)| (i, j, mean(v), v.len()))
            })
            .collect();
        Some(Heatmap { condition, keys: pair.map(|a| axes[a].clone()), bins, cells, halved: halved(groups) })
    }
}

/// White (0%) to the condition's colour (100%).
fn tint(colour: RGBColor, perf: f64) -> RGBColor {
    let f = (perf / 100.0).clamp(0.0, 1.0);
    let mix = |c: u8| (255.0 - (255.0 - c as f64) * f) as u8;
    RGBColor(mix(colour.0), mix(colour.1), mix(colour.2))
}

impl Figure for Heatmap {
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB> {
        let heading = format!(
            "{}: mean final performance (%) over {} and {}; n: worlds per cell{}",
            self.condition,
            short_name(&self.keys[0]),
            short_name(&self.keys[1]),
            if self.halved { HALVED_NOTE } else { "" }
        );
        let area = title(root, &heading)?;
        let (nx, ny) = (self.bins[0].count(), self.bins[1].count());
        let x = XAxis { range: 0.0..nx as f64, ticks: Some((0..nx).map(|i| i as f64 + 0.5).collect()) };
        let xl: Vec<String> = (0..nx).map(|i| self.bins[0].label(i)).collect();
        let x_fmt = move |v: &f64| xl.get(v.floor() as usize).cloned().unwrap_or_default();
        let yl: Vec<String> = (0..ny).map(|i| self.bins[1].label(i)).collect();
        let y_fmt = move |v: &f64| {
            if v.fract() == 0.5 {
                yl.get(v.floor() as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        let scale = |b: &Bins| if b.log { ", log bins" } else { "" };
        let xd = format!("{}{}", short_name(&self.keys[0]), scale(&self.bins[0]));
        let yd = format!("{}{}", short_name(&self.keys[1]), scale(&self.bins[1]));
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .margin_right(28)
            .x_label_area_size(50)
            .y_label_area_size(110)
            .build_cartesian_2d(x, 0.0..ny as f64)?;
        chart
            .configure_mesh()
            .x_desc(xd)
            .y_desc(yd)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .y_labels(2 * ny + 1)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 18))
            .disable_mesh()
            .draw()?;
        let colour = condition_colour(self.condition);
        for &(i, j, perf, n) in &self.cells {
            let (x0, y0) = (i as f64, j as f64);
            chart.draw_series([Rectangle::new([(x0, y0), (x0 + 1.0, y0 + 1.0)], tint(colour, perf).filled())])?;
            let ink = if perf > 60.0 { WHITE } else { BLACK };
            let style = ("sans-serif", 14).into_font().color(&ink);
            chart.draw_series([Text::new(format!("{perf:.0}"), (x0 + 0.38, y0 + 0.62), style.clone())])?;
            chart.draw_series([Text::new(format!("n {n}"), (x0 + 0.38, y0 + 0.35), style)])?;
        }
        Ok(())
    }
}
