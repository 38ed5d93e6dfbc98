//! The bitmap writers, through plotters' bitmap backend as the figures are drawn: an animated
//! GIF (plotters' GIF encoder, the `gif` crate), a PNG contact sheet of every step, and a PNG
//! of one step.

use super::scene::{Anchor, Film, Moment, Shape, Stroke, View, CELL_SCALE, TOP};
use super::svg::{LAST_SECONDS, STEP_SECONDS};
use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Drawn = std::result::Result<(), DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

fn rgb(c: (u8, u8, u8)) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn px(p: (f32, f32)) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

fn style(st: Stroke) -> ShapeStyle {
    rgb(st.colour).stroke_width(st.width.round().max(1.0) as u32)
}

fn draw(area: &Area, shape: &Shape) -> Drawn {
    match shape {
        Shape::Rect { x, y, w, h, fill, stroke } => {
            let corners = [px((*x, *y)), px((x + w, y + h))];
            if let Some(f) = fill {
                area.draw(&Rectangle::new(corners, rgb(*f).filled()))?;
            }
            if let Some(st) = stroke {
                area.draw(&Rectangle::new(corners, style(*st)))?;
            }
        }
        Shape::Circle { c, r, fill, stroke } => {
            let r = r.round().max(1.0) as i32;
            if let Some(f) = fill {
                area.draw(&Circle::new(px(*c), r, rgb(*f).filled()))?;
            }
            if let Some(st) = stroke {
                area.draw(&Circle::new(px(*c), r, style(*st)))?;
            }
        }
        Shape::Path { points, stroke } => {
            let pts: Vec<(i32, i32)> = points.iter().map(|&p| px(p)).collect();
            if stroke.dashed {
                let (dash, gap) = ((3.0 * stroke.width).round() as u32, (2.5 * stroke.width).round() as u32);
                area.draw(&DashedPathElement::new(pts, dash.max(2), gap.max(2), style(*stroke)))?;
            } else {
                area.draw(&PathElement::new(pts, style(*stroke)))?;
            }
        }
        Shape::Text { at, text, size, colour, anchor } => {
            let h = match anchor {
                Anchor::Start => HPos::Left,
                Anchor::Middle => HPos::Center,
            };
            let font = ("sans-serif", *size as f64).into_font().color(&rgb(*colour)).pos(Pos::new(h, VPos::Bottom));
            // SVG places text on its baseline; the bottom of plotters' text box is near it.
            area.draw(&Text::new(text.clone(), px((at.0, at.1 + 0.2 * size)), font))?;
        }
    }
    Ok(())
}

fn failed(path: &Path, e: &dyn std::fmt::Display) -> Error {
    Error::Plot { path: path.to_path_buf(), message: e.to_string() }
}

fn draw_all(area: &Area, shapes: impl IntoIterator<Item = Shape>) -> Drawn {
    shapes.into_iter().try_for_each(|s| draw(area, &s))
}

/// Every moment as a GIF frame; a trial's last moment is held as in the SVG.
pub fn write_gif(film: &Film, path: &Path) -> Result<()> {
    crate::commands::font::register();
    let delay = (STEP_SECONDS * 1000.0) as u32;
    let root = BitMapBackend::gif(path, film.size(), delay).map_err(|e| failed(path, &e))?.into_drawing_area();
    let background = film.background();
    for m in film.moments() {
        let repeats = if m.last { (LAST_SECONDS / STEP_SECONDS).round() as usize } else { 1 };
        let frame = film.moment(m);
        for _ in 0..repeats {
            draw_all(&root, background.iter().cloned())
                .and_then(|()| draw_all(&root, frame.iter().cloned()))
                .and_then(|()| root.present())
                .map_err(|e| failed(path, &e))?;
        }
    }
    Ok(())
}

/// The first trial at step `step` (0: the start) as a PNG, every stage beside the other.
pub fn write_frame(film: &Film, step: usize, path: &Path) -> Result<()> {
    let longest = film.stages.iter().map(|(_, t)| t[0].steps()).max().unwrap_or(0);
    if step > longest {
        return Err(Error::Render(format!("--step {step}: the trial has {longest} steps (0 is its start)")));
    }
    crate::commands::font::register();
    let root = BitMapBackend::new(path, film.size()).into_drawing_area();
    draw_all(&root, film.background())
        .and_then(|()| draw_all(&root, film.moment(Moment { trial: 0, step, last: step == longest })))
        .and_then(|()| root.present())
        .map_err(|e| failed(path, &e))
}

/// Cells per row of a contact sheet.
pub const SHEET_COLUMNS: usize = 8;
const GAP: f32 = 8.0;
const CAPTION: f32 = 18.0;
const ROW_TITLE: f32 = 24.0;

/// Every step of every trial (and stage) as a small picture with a caption, in rows of
/// `SHEET_COLUMNS`: a trial and stage per block of rows, titled.
pub fn write_sheet(film: &Film, path: &Path) -> Result<()> {
    let (cw, ch) = View::size(CELL_SCALE);
    let (cw, ch) = (cw + GAP, ch + CAPTION + GAP);
    let mut blocks = Vec::new();
    for trial in 0..film.trials() {
        for (stage, (trials, traces)) in film.stages.iter().enumerate() {
            blocks.push((trial, stage, *trials, &traces[trial]));
        }
    }
    let rows = |frames: usize| frames.div_ceil(SHEET_COLUMNS) as f32;
    let height = TOP + blocks.iter().map(|b| ROW_TITLE + rows(b.3.frames.len()) * ch).sum::<f32>() + GAP;
    let width = GAP + SHEET_COLUMNS as f32 * cw;
    crate::commands::font::register();
    let root = BitMapBackend::new(path, (width.ceil() as u32, height.ceil() as u32)).into_drawing_area();
    let mut shapes =
        vec![Shape::Rect { x: 0.0, y: 0.0, w: width, h: height, fill: Some((255, 255, 255)), stroke: None }];
    // The line naming the world, as over the animation.
    shapes.extend(film.background().into_iter().filter(|s| matches!(s, Shape::Text { at, .. } if at.1 < TOP)));
    let mut y = TOP;
    for (trial, stage, trials, trace) in blocks {
        let title = format!(
            "test trial {} (key {}) after {trials} training trials: {} in {} steps",
            trial + 1,
            trace.trial,
            trace.outcome.name(),
            trace.steps()
        );
        shapes.push(Shape::Text {
            at: (GAP, y + 17.0),
            text: title,
            size: 14.0,
            colour: (30, 30, 30),
            anchor: Anchor::Start,
        });
        y += ROW_TITLE;
        for step in 0..trace.frames.len() {
            let (col, row) = (step % SHEET_COLUMNS, step / SHEET_COLUMNS);
            let view = View { origin: (GAP + col as f32 * cw, y + row as f32 * ch), scale: CELL_SCALE };
            shapes.extend(film.cell(stage, trial, step, &view));
        }
        y += rows(trace.frames.len()) * ch;
    }
    draw_all(&root, shapes).and_then(|()| root.present()).map_err(|e| failed(path, &e))
}
