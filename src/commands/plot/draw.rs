//! The drawing primitives the figures share: colours, axes, legends, the `Figure` trait and
//! its SVG + PNG writer (with the embedded font of `crate::commands::font`).

use super::groups::{Group, Spread};
use crate::error::{Error, Result};
use crate::experiment::config::Condition;
use crate::run_dir::measures::{Measure, MEASURES};
use crate::run_dir::metrics::BlockRow;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Pixel size of the single-panel figures (Figs. 3 and 6).
pub const SIZE: (u32, u32) = (960, 600);
/// Pixel size of the two-panel behaviour figures (Figs. 4 and 5).
pub const STACKED_SIZE: (u32, u32) = (960, 860);

/// The four presets, distinct in every figure (Okabe–Ito colours, safe for colour blindness);
/// an own condition takes one of Okabe–Ito's other colours (or a grey) by its name's hash,
/// the same in every figure and run.
pub(super) fn condition_colour(c: Condition) -> RGBColor {
    match c {
        Condition::Extrinsic => RGBColor(204, 121, 167),
        Condition::SubTasks => RGBColor(230, 159, 0),
        Condition::Intrinsic => RGBColor(0, 114, 178),
        Condition::Progress => RGBColor(0, 158, 115),
        own => {
            const OTHERS: [RGBColor; 5] = [
                RGBColor(213, 94, 0),
                RGBColor(86, 180, 233),
                RGBColor(240, 228, 66),
                RGBColor(0, 0, 0),
                RGBColor(153, 153, 153),
            ];
            let hash = crate::run_dir::checkpoint::fnv1a(own.name().as_bytes());
            OTHERS[(hash % OTHERS.len() as u64) as usize]
        }
    }
}

/// A measure of Figs. 4–5, a column of `MEASURES` named as curves.csv names it, with its
/// colour; food is red and the distractor blue, as on the table.
pub(super) struct Coloured {
    pub(super) name: &'static str,
    pub(super) colour: RGBColor,
}

impl Coloured {
    /// Its entry of the measures table.
    pub(super) fn measure(&self) -> &'static Measure {
        MEASURES.iter().find(|m| m.name == self.name).expect("a column of MEASURES")
    }

    /// Its name in a legend: its axis label's first word (`L-Food (%)`: `L-Food`).
    pub(super) fn legend(&self) -> &'static str {
        let label = self.measure().label;
        label.split(' ').next().unwrap_or(label)
    }

    /// Its value in a block (a paper measure: never empty).
    pub(super) fn value(&self, row: &BlockRow) -> f64 {
        (self.measure().get)(row).unwrap_or(f64::NAN)
    }
}

pub(super) const FOOD: RGBColor = RGBColor(213, 94, 0);
pub(super) const DISTRACTOR: RGBColor = RGBColor(86, 150, 233);
pub(super) const TOUCH: RGBColor = RGBColor(0, 158, 115);

pub(super) const PERCENTAGES: [Coloured; 3] = [
    Coloured { name: "l_food", colour: FOOD },
    Coloured { name: "l_distr", colour: DISTRACTOR },
    Coloured { name: "touch", colour: TOUCH },
];

pub(super) const REINFORCEMENTS: [Coloured; 3] = [
    Coloured { name: "r_food", colour: FOOD },
    Coloured { name: "r_distr", colour: DISTRACTOR },
    Coloured { name: "r_touch", colour: TOUCH },
];

pub(super) type Area<DB> = DrawingArea<DB, Shift>;
pub(super) type Drawn<T, DB> = std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<XAxis, RangedCoordf64>>;

/// A figure that can be drawn on any backend (the same code makes the SVG and the PNG).
pub(super) trait Figure {
    fn size(&self) -> (u32, u32) {
        SIZE
    }
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB>;
}

/// Writes `<name>.svg` and `<name>.png` into `dir`.
pub(super) fn save(fig: &impl Figure, dir: &Path, name: &str) -> Result<[PathBuf; 2]> {
    crate::commands::font::register();
    let (svg, png) = (dir.join(format!("{name}.svg")), dir.join(format!("{name}.png")));
    let failed =
        |path: &Path, e: &dyn std::fmt::Display| Error::Plot { path: path.to_path_buf(), message: e.to_string() };
    {
        let root = SVGBackend::new(&svg, fig.size()).into_drawing_area();
        root.fill(&WHITE)
            .and_then(|()| fig.draw(&root.margin(8, 0, 0, 0)))
            .and_then(|()| root.present())
            .map_err(|e| failed(&svg, &e))?;
        let root = BitMapBackend::new(&png, fig.size()).into_drawing_area();
        root.fill(&WHITE)
            .and_then(|()| fig.draw(&root.margin(8, 0, 0, 0)))
            .and_then(|()| root.present())
            .map_err(|e| failed(&png, &e))?;
    }
    Ok([svg, png])
}

/// A linear horizontal axis, with its ticks where plotters puts them or at given values
/// (the points of a sweep).
pub(super) struct XAxis {
    pub(super) range: Range<f64>,
    pub(super) ticks: Option<Vec<f64>>,
}

impl Ranged for XAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        RangedCoordf64::from(self.range.clone()).map(value, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        match &self.ticks {
            None => RangedCoordf64::from(self.range.clone()).key_points(hint),
            Some(ticks) if !hint.weight().allow_light_points() => ticks.clone(),
            Some(_) => Vec::new(),
        }
    }

    fn range(&self) -> Range<f64> {
        self.range.clone()
    }
}

/// Draws a one-line title, smaller when long so it fits, and returns the area below it.
pub(super) fn title<DB: DrawingBackend>(area: &Area<DB>, text: &str) -> Drawn<Area<DB>, DB> {
    let width = ("sans-serif", 22).into_font().box_size(text).map_or(0, |(w, _)| w).max(1);
    area.titled(text, ("sans-serif", 22.0 * (0.96 * area.dim_in_pixel().0 as f64 / width as f64).min(1.0)))
}

/// Draws `entries` (label, colour) as a legend in a strip at the right of `area`, outside
/// the data, and returns the rest of the area.
pub(super) fn legend<DB: DrawingBackend>(area: &Area<DB>, entries: &[(String, RGBColor)]) -> Drawn<Area<DB>, DB> {
    let chars = entries.iter().map(|(label, _)| label.chars().count()).max().unwrap_or(0) as u32;
    let (plot, strip) = area.split_horizontally(area.dim_in_pixel().0 - (52 + 9 * chars));
    for (i, (label, colour)) in entries.iter().enumerate() {
        let y = 40 + 28 * i as i32;
        strip.draw(&PathElement::new(vec![(4, y), (32, y)], colour.stroke_width(3)))?;
        strip.draw(&Text::new(label.clone(), (40, y - 3), ("sans-serif", 16)))?;
    }
    Ok(plot)
}

/// Axes with their descriptions and a grid at the labelled values.
pub(super) fn axes<'a, DB: DrawingBackend>(
    area: &'a Area<DB>,
    x: XAxis,
    y: Range<f64>,
    desc: (&str, &str),
    x_fmt: &dyn Fn(&f64) -> String,
    y_fmt: Option<&dyn Fn(&f64) -> String>,
) -> Drawn<Chart<'a, DB>, DB> {
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .margin_right(28)
        .x_label_area_size(50)
        .y_label_area_size(72)
        .build_cartesian_2d(x, y)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(desc.0)
        .y_desc(desc.1)
        .x_label_formatter(x_fmt)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18));
    if let Some(y_fmt) = y_fmt {
        mesh.y_label_formatter(y_fmt);
    }
    mesh.max_light_lines(0).bold_line_style(RGBColor(225, 225, 225)).draw()?;
    Ok(chart)
}

/// Whole numbers: training trials and percentages.
pub(super) fn whole(v: &f64) -> String {
    format!("{v:.0}")
}

/// Percentage axes show whole numbers.
pub(super) const PERCENT: Option<&dyn Fn(&f64) -> String> = Some(&whole);

pub(super) fn trials_axis(groups: &[&Group]) -> XAxis {
    let last = groups.iter().flat_map(|g| g.worlds.iter().filter_map(|w| w.trials.last())).max().copied().unwrap_or(1);
    XAxis { range: 0.0..last as f64, ticks: None }
}

/// A mean curve over trials.
pub(super) fn line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    s: &Spread,
    colour: RGBColor,
) -> Drawn<(), DB> {
    chart.draw_series(LineSeries::new(s.trials.iter().copied().zip(s.mean.iter().copied()), colour.stroke_width(2)))?;
    Ok(())
}

pub(super) fn smoothing_note(smooth: usize) -> String {
    if smooth > 1 {
        format!(", running mean over {smooth} blocks")
    } else {
        String::new()
    }
}

/// "1 seed", "10 seeds".
pub(super) fn seeds(n: usize) -> String {
    format!("{n} seed{}", if n == 1 { "" } else { "s" })
}

/// `colour` darkened by a third for each step.
pub(super) fn shade(colour: RGBColor, steps: usize) -> RGBColor {
    let f = (2.0f64 / 3.0).powi(steps as i32);
    let scale = |c: u8| (c as f64 * f) as u8;
    RGBColor(scale(colour.0), scale(colour.1), scale(colour.2))
}
