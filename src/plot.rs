//! `cumulearn plot`: the paper's Figs. 3–6 (§3) drawn from a run's curves.csv, each figure
//! written as SVG and PNG. A file still being written is fine: an unfinished last row is
//! dropped and each group is cut to the blocks all its seeds have. A finished run with its
//! checkpoint also gets one rendered test trial per condition (`render::plot_trials`).

use crate::config::Condition;
use crate::error::{Error, Result};
use crate::metrics::{final_value, interval, mean, BlockRow, FINAL_BLOCKS};
use crate::run_dir::files::CURVES;
use crate::run_dir::{Curves, WorldCurve};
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

/// The embedded font, registered as "sans-serif" (no system font library is needed).
const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Draws every figure the run has data for into `out` and returns the files written.
pub fn plot(run_dir: &Path, out: &Path, smooth: usize) -> Result<Vec<PathBuf>> {
    let curves = Curves::read(&run_dir.join(CURVES))?;
    std::fs::create_dir_all(out).map_err(|source| Error::Write { path: out.to_path_buf(), source })?;
    let groups = groups(&curves);
    let mut points: Vec<&[f64]> = groups.iter().map(|g| g.axes.as_slice()).collect();
    points.dedup();
    let mut written = Vec::new();
    for point in points {
        let at: Vec<&Group> = groups.iter().filter(|g| g.axes == point).collect();
        let place = Place::new(&curves.axes, point);
        written.extend(save(
            &Performance { groups: &at, place: &place, smooth },
            out,
            &format!("fig3_performance{}", place.suffix),
        )?);
        // Fig. 5's measures for the progress condition too (beyond the paper).
        let behaviour = [(4, Condition::SubTasks), (5, Condition::Intrinsic), (5, Condition::Progress)];
        for (fig, condition) in behaviour {
            if let Some(group) = at.iter().find(|g| g.condition == condition) {
                written.extend(save(
                    &Behaviour { group, place: &place, smooth },
                    out,
                    &format!("fig{fig}_{condition}{}", place.suffix),
                )?);
            }
        }
    }
    for axis in 0..curves.axes.len() {
        written.extend(save(
            &FinalVsAxis::new(&curves.axes, axis, &groups),
            out,
            &format!("final_vs_{}", file_safe(&curves.axes[axis])),
        )?);
    }
    // What the curves describe, seen: one test trial per condition (a finished run's).
    if run_dir.join("summary.json").exists() {
        written.extend(crate::render::plot_trials(run_dir, out)?);
    }
    Ok(written)
}

/// Worlds that differ only in their seed: one condition at one point of the sweep grid.
struct Group<'a> {
    condition: Condition,
    axes: Vec<f64>,
    worlds: Vec<&'a WorldCurve>,
}

/// Groups ordered by sweep point, then condition.
fn groups(curves: &Curves) -> Vec<Group<'_>> {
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
struct Place {
    caption: String,
    suffix: String,
}

impl Place {
    fn new(axes: &[String], values: &[f64]) -> Place {
        let pairs: Vec<String> = axes.iter().zip(values).map(|(k, v)| format!("{k} = {v}")).collect();
        let suffix: String =
            axes.iter().zip(values).map(|(k, v)| format!("_{}_{}", file_safe(k), file_safe(&v.to_string()))).collect();
        Place { caption: pairs.join(", "), suffix }
    }

    fn title(&self, what: &str) -> String {
        if self.caption.is_empty() {
            what.to_string()
        } else {
            format!("{what} ({})", self.caption)
        }
    }
}

/// A config key without its table, as the paper names its parameters (`Re`).
fn short_name(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

fn file_safe(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

/// Mean and standard deviation over a group's seeds of one measure, at each block all the
/// seeds have, after a trailing running mean of `smooth` blocks per seed.
struct Spread {
    trials: Vec<f64>,
    mean: Vec<f64>,
    sd: Vec<f64>,
}

fn spread(worlds: &[&WorldCurve], measure: fn(&BlockRow) -> f64, smooth: usize) -> Spread {
    let blocks = worlds.iter().map(|w| w.rows.len()).min().unwrap_or(0);
    let series: Vec<Vec<f64>> = worlds
        .iter()
        .map(|w| running_mean(&w.rows[..blocks].iter().map(measure).collect::<Vec<_>>(), smooth))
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

/// The four conditions, distinct in every figure (Okabe–Ito colours, safe for colour blindness).
fn condition_colour(c: Condition) -> RGBColor {
    match c {
        Condition::Extrinsic => RGBColor(204, 121, 167),
        Condition::SubTasks => RGBColor(230, 159, 0),
        Condition::Intrinsic => RGBColor(0, 114, 178),
        Condition::Progress => RGBColor(0, 158, 115),
    }
}

/// A behaviour measure of Figs. 4–5; food is red and the distractor blue, as on the table.
struct Measure {
    label: &'static str,
    get: fn(&BlockRow) -> f64,
    colour: RGBColor,
}

const FOOD: RGBColor = RGBColor(213, 94, 0);
const DISTRACTOR: RGBColor = RGBColor(86, 150, 233);
const TOUCH: RGBColor = RGBColor(0, 158, 115);

const PERCENTAGES: [Measure; 3] = [
    Measure { label: "L-Food", get: |r| r.l_food, colour: FOOD },
    Measure { label: "L-Distr", get: |r| r.l_distr, colour: DISTRACTOR },
    Measure { label: "Touch", get: |r| r.touch, colour: TOUCH },
];

const REINFORCEMENTS: [Measure; 3] = [
    Measure { label: "R-Food", get: |r| r.r_food, colour: FOOD },
    Measure { label: "R-Distr", get: |r| r.r_distr, colour: DISTRACTOR },
    Measure { label: "R-Touch", get: |r| r.r_touch, colour: TOUCH },
];

type Area<DB> = DrawingArea<DB, Shift>;
type Drawn<T, DB> = std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<XAxis, RangedCoordf64>>;

/// A figure that can be drawn on any backend (the same code makes the SVG and the PNG).
trait Figure {
    fn size(&self) -> (u32, u32) {
        SIZE
    }
    fn draw<DB: DrawingBackend>(&self, root: &Area<DB>) -> Drawn<(), DB>;
}

/// Registers the embedded font for the bitmap backend (once per process).
pub(crate) fn register_font() {
    static FONT_REGISTERED: std::sync::Once = std::sync::Once::new();
    FONT_REGISTERED.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("assets/fonts/DejaVuSans.ttf is not a valid TrueType font");
        }
    });
}

/// Writes `<name>.svg` and `<name>.png` into `dir`.
fn save(fig: &impl Figure, dir: &Path, name: &str) -> Result<[PathBuf; 2]> {
    register_font();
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
struct XAxis {
    range: Range<f64>,
    ticks: Option<Vec<f64>>,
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
fn title<DB: DrawingBackend>(area: &Area<DB>, text: &str) -> Drawn<Area<DB>, DB> {
    let width = ("sans-serif", 22).into_font().box_size(text).map_or(0, |(w, _)| w).max(1);
    area.titled(text, ("sans-serif", 22.0 * (0.96 * area.dim_in_pixel().0 as f64 / width as f64).min(1.0)))
}

/// Draws `entries` (label, colour) as a legend in a strip at the right of `area`, outside
/// the data, and returns the rest of the area.
fn legend<DB: DrawingBackend>(area: &Area<DB>, entries: &[(String, RGBColor)]) -> Drawn<Area<DB>, DB> {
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
fn axes<'a, DB: DrawingBackend>(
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
fn whole(v: &f64) -> String {
    format!("{v:.0}")
}

/// Percentage axes show whole numbers.
const PERCENT: Option<&dyn Fn(&f64) -> String> = Some(&whole);

fn trials_axis(groups: &[&Group]) -> XAxis {
    let last = groups.iter().flat_map(|g| g.worlds.iter().filter_map(|w| w.trials.last())).max().copied().unwrap_or(1);
    XAxis { range: 0.0..last as f64, ticks: None }
}

/// A mean curve over trials.
fn line<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>, s: &Spread, colour: RGBColor) -> Drawn<(), DB> {
    chart.draw_series(LineSeries::new(s.trials.iter().copied().zip(s.mean.iter().copied()), colour.stroke_width(2)))?;
    Ok(())
}

fn smoothing_note(smooth: usize) -> String {
    if smooth > 1 {
        format!(", running mean over {smooth} blocks")
    } else {
        String::new()
    }
}

/// "1 seed", "10 seeds".
fn seeds(n: usize) -> String {
    format!("{n} seed{}", if n == 1 { "" } else { "s" })
}

/// Fig. 3: performance per condition, mean over seeds with a ±1 SD band.
struct Performance<'a> {
    groups: &'a [&'a Group<'a>],
    place: &'a Place,
    smooth: usize,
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
struct Behaviour<'a> {
    group: &'a Group<'a>,
    place: &'a Place,
    smooth: usize,
}

impl Behaviour<'_> {
    /// One panel: the measures' mean curves against trials.
    fn panel<DB: DrawingBackend>(
        &self,
        area: &Area<DB>,
        measures: &[Measure; 3],
        y_desc: &str,
        percent: bool,
    ) -> Drawn<(), DB> {
        let curves: Vec<Spread> = measures.iter().map(|m| spread(&self.group.worlds, m.get, self.smooth)).collect();
        let top = if percent {
            100.0
        } else {
            (1.1 * curves.iter().flat_map(|s| s.mean.iter().copied()).fold(0.0, f64::max)).max(1e-3)
        };
        let area = legend(area, &measures.iter().map(|m| (m.label.to_string(), m.colour)).collect::<Vec<_>>())?;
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
struct FinalVsAxis {
    key: String,
    lines: Vec<FinalLine>,
    /// Axis values spanning a factor 8 or more are drawn on a log scale.
    log: bool,
}

struct FinalLine {
    condition: Condition,
    label: String,
    /// (axis value, final performance over seeds)
    points: Vec<(f64, crate::metrics::Interval)>,
    /// Every seed's final performance at each point (a mean hides seeds that never learn).
    seeds: Vec<Vec<f64>>,
}

impl FinalVsAxis {
    fn new(axes: &[String], axis: usize, groups: &[Group]) -> FinalVsAxis {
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
        lines.sort_by_key(|l| l.condition);
        let values: Vec<f64> = lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)).collect();
        let (lo, hi) = (
            values.iter().copied().fold(f64::INFINITY, f64::min),
            values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        FinalVsAxis { key: axes[axis].clone(), lines, log: lo > 0.0 && hi / lo >= 8.0 }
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
        let x = XAxis { range: (first - 0.08 * span)..(last + 0.08 * span), ticks: Some(ticks) };
        let value = |p: &f64| format!("{}", if self.log { 10f64.powf(*p) } else { *p } as f32);
        let scale = if self.log { ", log scale" } else { "" };
        let heading = format!(
            "Final performance (mean of the last {FINAL_BLOCKS} blocks) vs {}{scale}; bars: 95% CI, circles: seeds",
            self.key
        );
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
            let at: Vec<(f64, crate::metrics::Interval)> =
                l.points.iter().map(|&(v, iv)| (self.x(v) + dodge, iv)).collect();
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

/// `colour` darkened by a third for each step.
fn shade(colour: RGBColor, steps: usize) -> RGBColor {
    let f = (2.0f64 / 3.0).powi(steps as i32);
    let scale = |c: u8| (c as f64 * f) as u8;
    RGBColor(scale(colour.0), scale(colour.1), scale(colour.2))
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
    fn final_performance_per_condition_along_an_axis() {
        // Two seeds at each Re; perf is constant over 12 blocks so the final value is that constant.
        let mut text = format!("{HEADER},learning.Re\n");
        for block in 1..=12 {
            for (world, (condition, seed, re, perf)) in [
                ("intrinsic", 1, 5, 60.0),
                ("intrinsic", 2, 5, 80.0),
                ("intrinsic", 1, 45, 90.0),
                ("intrinsic", 2, 45, 90.0),
                ("extrinsic", 1, 5, 0.0),
                ("extrinsic", 2, 5, 2.0),
            ]
            .into_iter()
            .enumerate()
            {
                text += &format!("{},{re}\n", row(world, condition, seed, 500 * block, perf).trim_end());
            }
        }
        let c = curves_from(&text).unwrap();
        let fig = FinalVsAxis::new(&c.axes, 0, &groups(&c));
        assert!(fig.log, "5 to 45 spans a factor 9");
        type Line = (Condition, Vec<(f64, f64, usize)>);
        let lines: Vec<Line> = fig
            .lines
            .iter()
            .map(|l| (l.condition, l.points.iter().map(|(v, i)| (*v, i.mean, i.n)).collect()))
            .collect();
        assert_eq!(
            lines,
            vec![
                (Condition::Extrinsic, vec![(5.0, 1.0, 2)]),
                (Condition::Intrinsic, vec![(5.0, 70.0, 2), (45.0, 90.0, 2)])
            ]
        );
        let expected = interval(&[60.0, 80.0]);
        assert_eq!(fig.lines[1].points[0].1, expected);
        assert_eq!(fig.lines[1].label, "intrinsic");
        assert_eq!(fig.lines[1].seeds, vec![vec![60.0, 80.0], vec![90.0, 90.0]]);
    }

    #[test]
    fn sweep_points_name_files_safely() {
        let p = Place::new(&["world.eat_radius".into(), "learning.Re".into()], &[0.5, 15.0]);
        assert_eq!(p.suffix, "_world_eat_radius_0_5_learning_Re_15");
        assert_eq!(p.title("Performance"), "Performance (world.eat_radius = 0.5, learning.Re = 15)");
        assert_eq!(Place::new(&[], &[]).title("Performance"), "Performance");
    }
}
