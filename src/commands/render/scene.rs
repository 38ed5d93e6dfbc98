//! What a rendered trial looks like, as shapes in pixels, for every writer alike: the table,
//! the distractor, the food, the arm's two segments and the hand (filled while grasping),
//! the fovea and the retina's outline, the mouth and its eating radius, the trails of the hand
//! and the eye; under the scene a strip of the sensor events and the reinforcement of each
//! step; above it the trial's outcome and step count. Several stages of learning are panels
//! side by side that play in step.

use super::trace::{Frame, Noise, Trace};
use crate::experiment::config::Condition;
use crate::records::WorldParams;

pub type Rgb = (u8, u8, u8);

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stroke {
    pub colour: Rgb,
    pub width: f32,
    pub dashed: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Rect { x: f32, y: f32, w: f32, h: f32, fill: Option<Rgb>, stroke: Option<Stroke> },
    Circle { c: (f32, f32), r: f32, fill: Option<Rgb>, stroke: Option<Stroke> },
    Path { points: Vec<(f32, f32)>, stroke: Stroke },
    Text { at: (f32, f32), text: String, size: f32, colour: Rgb, anchor: Anchor },
}

// Food red and distractor blue as in the behaviour figures (src/commands/plot/), touch green.
pub const FOOD: Rgb = (213, 94, 0);
pub const DISTRACTOR: Rgb = (86, 150, 233);
pub const TOUCH: Rgb = (0, 158, 115);
const REINFORCEMENT: Rgb = (90, 90, 90);
const EATEN: Rgb = (0, 114, 178);
const TABLE: Rgb = (238, 228, 210);
const ARM: Rgb = (60, 60, 60);
const EYE: Rgb = (120, 60, 160);
const RETINA: Rgb = (200, 175, 220);
const INK: Rgb = (30, 30, 30);
const FAINT: Rgb = (170, 170, 170);
const WHITE: Rgb = (255, 255, 255);

/// The world region drawn: the table, the mouth and all the arm can reach (the hand goes
/// down to y = -4 with the upper arm along -x and the forearm folded back).
const VIEW_X: (f32, f32) = (-7.0, 10.0);
const VIEW_Y: (f32, f32) = (-4.3, 8.5);
/// Pixels per world unit in an animation panel, and in a contact sheet's cells.
pub const SCALE: f32 = 30.0;
pub const CELL_SCALE: f32 = 14.0;
const HEADER: f32 = 46.0;
const STRIP_ROW: f32 = 11.0;
const STRIP_LABEL: f32 = 78.0;
/// Rows of the strip: fovea-food, fovea-distractor, touch, reinforcement.
const STRIP_ROWS: usize = 4;
const STRIP: f32 = STRIP_ROWS as f32 * STRIP_ROW + 16.0;
/// A line above the panels naming the world.
pub const TOP: f32 = 26.0;

/// World units to pixels: `origin` is the pixel of the view's top-left corner.
#[derive(Clone, Copy, Debug)]
pub struct View {
    pub origin: (f32, f32),
    pub scale: f32,
}

impl View {
    pub fn size(scale: f32) -> (f32, f32) {
        ((VIEW_X.1 - VIEW_X.0) * scale, (VIEW_Y.1 - VIEW_Y.0) * scale)
    }

    fn at(&self, p: [f32; 2]) -> (f32, f32) {
        (self.origin.0 + (p[0] - VIEW_X.0) * self.scale, self.origin.1 + (VIEW_Y.1 - p[1]) * self.scale)
    }

    fn len(&self, d: f32) -> f32 {
        d * self.scale
    }

    /// Line widths grow with the scale, slowly.
    fn width(&self, w: f32) -> f32 {
        w * (self.scale / SCALE).sqrt()
    }
}

/// Who is rendered, for the line above the panels.
#[derive(Clone, Debug)]
pub struct Title {
    pub condition: Condition,
    pub seed: u32,
    pub world: usize,
    pub noise: Noise,
}

/// One point of the animation: trial `trial` (index into each stage's traces), step `step`
/// (0: the start; a stage whose trial has ended shows its last frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Moment {
    pub trial: usize,
    pub step: usize,
    /// The last moment of a trial: shown longer.
    pub last: bool,
}

/// The stages' replayed trials, laid out as panels.
pub struct Film<'a> {
    pub world: WorldParams,
    pub title: Title,
    /// Per stage, its training trials and its traces (every stage has as many).
    pub stages: &'a [(u32, Vec<Trace>)],
}

impl<'a> Film<'a> {
    pub fn new(world: &WorldParams, title: Title, stages: &'a [(u32, Vec<Trace>)]) -> Film<'a> {
        Film { world: *world, title, stages }
    }

    pub fn panel_size() -> (f32, f32) {
        let (w, h) = View::size(SCALE);
        (w, HEADER + h + STRIP)
    }

    /// Pixel size of the whole animation.
    pub fn size(&self) -> (u32, u32) {
        let (w, h) = Film::panel_size();
        ((w * self.stages.len() as f32).ceil() as u32, (TOP + h).ceil() as u32)
    }

    pub fn trials(&self) -> usize {
        self.stages[0].1.len()
    }

    /// Every moment of the animation, trial after trial.
    pub fn moments(&self) -> Vec<Moment> {
        let mut out = Vec::new();
        for trial in 0..self.trials() {
            let len = self.stages.iter().map(|(_, t)| t[trial].frames.len()).max().unwrap_or(1);
            out.extend((0..len).map(|step| Moment { trial, step, last: step + 1 == len }));
        }
        out
    }

    fn panel_origin(&self, stage: usize) -> (f32, f32) {
        (stage as f32 * Film::panel_size().0, TOP)
    }

    fn view(&self, stage: usize) -> View {
        let (x, y) = self.panel_origin(stage);
        View { origin: (x, y + HEADER), scale: SCALE }
    }

    /// What every moment shows: the table, the fixed objects, the panels' titles and the
    /// strip's labels.
    pub fn background(&self) -> Vec<Shape> {
        let (w, h) = self.size();
        let mut out = vec![Shape::Rect { x: 0.0, y: 0.0, w: w as f32, h: h as f32, fill: Some(WHITE), stroke: None }];
        let t = &self.title;
        let noise = match t.noise {
            Noise::Test => "test noise as in the test blocks",
            Noise::Off => "no action noise",
        };
        out.push(text(
            (8.0, 18.0),
            format!("{}, seed {} (world {}): test trials, {noise}", t.condition, t.seed, t.world),
            15.0,
        ));
        for (stage, (trials, _)) in self.stages.iter().enumerate() {
            let (x, y) = self.panel_origin(stage);
            out.push(text((x + 8.0, y + 17.0), format!("after {} training trials", thousands(*trials)), 14.0));
            out.extend(still(&self.world, &self.view(stage)));
            let top = y + HEADER + View::size(SCALE).1 + 8.0;
            for (row, label) in ["fovea food", "fovea distr.", "touch", "R"].iter().enumerate() {
                let at = (x + 8.0, top + STRIP_ROW * (row as f32 + 1.0) - 2.0);
                out.push(Shape::Text { at, text: label.to_string(), size: 10.0, colour: INK, anchor: Anchor::Start });
            }
        }
        out
    }

    /// What changes: per panel, the moving parts, the trails, the strip so far and the step.
    pub fn moment(&self, m: Moment) -> Vec<Shape> {
        let mut out = Vec::new();
        for (stage, (_, traces)) in self.stages.iter().enumerate() {
            let trace = &traces[m.trial];
            let step = m.step.min(trace.steps());
            let (x, y) = self.panel_origin(stage);
            let state = if step == trace.steps() {
                format!("{} in {} steps", trace.outcome.name(), trace.steps())
            } else {
                format!("step {step} of {}", trace.steps())
            };
            let label = format!("test trial {} (key {}): {state}", m.trial + 1, trace.trial);
            out.push(text((x + 8.0, y + 36.0), label, 13.0));
            out.extend(moving(&self.world, &self.view(stage), &trace.frames[..=step]));
            let top = y + HEADER + View::size(SCALE).1 + 8.0;
            out.extend(strip(
                &self.world,
                (x + STRIP_LABEL, top),
                Film::panel_size().0 - STRIP_LABEL - 8.0,
                trace,
                step,
            ));
        }
        out
    }

    /// One contact-sheet cell: stage `stage`'s trial at `step`, the world only, at `view`,
    /// with a one-line caption under it.
    pub fn cell(&self, stage: usize, trial: usize, step: usize, view: &View) -> Vec<Shape> {
        let trace = &self.stages[stage].1[trial];
        let f = &trace.frames[step];
        let mut out = still(&self.world, view);
        out.extend(moving(&self.world, view, &trace.frames[..=step]));
        let mut caption = format!("step {step}");
        for (on, what) in [(f.fovea_food, "F"), (f.fovea_distr, "D"), (f.touch, "T")] {
            if on {
                caption += &format!(" {what}");
            }
        }
        if step > 0 {
            caption += &format!("  R {}", short(f.reinforcement.total()));
        }
        if step == trace.steps() {
            caption += &format!("  {}", trace.outcome.name());
        }
        let (w, h) = View::size(view.scale);
        out.push(Shape::Rect { x: view.origin.0, y: view.origin.1, w, h, fill: None, stroke: Some(thin(FAINT)) });
        out.push(text((view.origin.0 + 2.0, view.origin.1 + h + 13.0), caption, 11.0));
        out
    }
}

fn text(at: (f32, f32), text: String, size: f32) -> Shape {
    Shape::Text { at, text, size, colour: INK, anchor: Anchor::Start }
}

fn thin(colour: Rgb) -> Stroke {
    Stroke { colour, width: 1.0, dashed: false }
}

/// A reinforcement in a few characters: the grasp cost (1e-4) does not round to 0.
fn short(r: f32) -> String {
    if r == 0.0 {
        "0".into()
    } else if r.abs() < 0.01 {
        format!("{r:.4}")
    } else {
        format!("{r:.2}")
    }
}

fn thousands(n: u32) -> String {
    crate::text::with_commas(n as u64)
}

/// The parts that never move: the table, the distractor, the mouth and the shoulder.
fn still(w: &WorldParams, v: &View) -> Vec<Shape> {
    let (x0, y0) = v.at([w.table_x_min, w.table_y_max]);
    let (x1, y1) = v.at([w.table_x_max, w.table_y_min]);
    vec![
        Shape::Rect { x: x0, y: y0, w: x1 - x0, h: y1 - y0, fill: Some(TABLE), stroke: Some(thin(FAINT)) },
        Shape::Circle {
            c: v.at([w.distractor_x, w.distractor_y]),
            r: v.len(0.5 * w.distractor_diameter),
            fill: Some(DISTRACTOR),
            stroke: None,
        },
        Shape::Circle {
            c: v.at([w.mouth_x, w.mouth_y]),
            r: v.len(w.eat_radius),
            fill: None,
            stroke: Some(Stroke { colour: FAINT, width: v.width(1.0), dashed: true }),
        },
        Shape::Circle { c: v.at([w.mouth_x, w.mouth_y]), r: v.len(0.15), fill: Some((150, 40, 60)), stroke: None },
        Shape::Circle { c: v.at([w.shoulder_x, w.shoulder_y]), r: v.len(0.12), fill: Some(ARM), stroke: None },
    ]
}

/// The parts that move, at the last of `frames`, with the trails of the hand and the eye.
fn moving(w: &WorldParams, v: &View, frames: &[Frame]) -> Vec<Shape> {
    let f = frames.last().expect("at least the start");
    let mut out = Vec::new();
    let trail = |pick: fn(&Frame) -> [f32; 2], colour: Rgb| Shape::Path {
        points: frames.iter().map(|f| v.at(pick(f))).collect(),
        stroke: Stroke { colour, width: v.width(1.2), dashed: true },
    };
    if frames.len() > 1 {
        out.push(trail(|f| f.eye, EYE));
        out.push(trail(|f| f.hand, (120, 120, 120)));
    }
    let (ex, ey) = v.at(f.eye);
    let (r, fo) = (v.len(0.5 * w.retina), v.len(0.5 * w.fovea));
    // The retina reaches past the view: its outline is cut to it, so panels and cells do not
    // overlap.
    let (vw, vh) = View::size(v.scale);
    let (x0, y0) = ((ex - r).max(v.origin.0), (ey - r).max(v.origin.1));
    let (x1, y1) = ((ex + r).min(v.origin.0 + vw), (ey + r).min(v.origin.1 + vh));
    out.push(Shape::Rect {
        x: x0,
        y: y0,
        w: x1 - x0,
        h: y1 - y0,
        fill: None,
        stroke: Some(Stroke { colour: RETINA, width: v.width(1.0), dashed: true }),
    });
    let elbow = [
        w.shoulder_x + w.upper_arm * (f.joints[0] * crate::model::geometry::DEG).cos(),
        w.shoulder_y + w.upper_arm * (f.joints[0] * crate::model::geometry::DEG).sin(),
    ];
    out.push(Shape::Path {
        points: vec![v.at([w.shoulder_x, w.shoulder_y]), v.at(elbow), v.at(f.hand)],
        stroke: Stroke { colour: ARM, width: v.width(4.0), dashed: false },
    });
    out.push(Shape::Circle {
        c: v.at(f.hand),
        r: v.len(0.5 * w.hand_diameter),
        fill: f.grasp.then_some(ARM),
        stroke: Some(Stroke { colour: if f.touch { TOUCH } else { ARM }, width: v.width(2.0), dashed: false }),
    });
    // The food over the hand, so that a held food stays in sight.
    out.push(Shape::Circle {
        c: v.at(f.food),
        r: v.len(0.5 * w.food_diameter),
        fill: Some(FOOD),
        stroke: Some(Stroke { colour: INK, width: v.width(0.6), dashed: false }),
    });
    let fovea_colour = if f.fovea_food {
        FOOD
    } else if f.fovea_distr {
        DISTRACTOR
    } else {
        EYE
    };
    out.push(Shape::Rect {
        x: ex - fo,
        y: ey - fo,
        w: 2.0 * fo,
        h: 2.0 * fo,
        fill: None,
        stroke: Some(Stroke { colour: fovea_colour, width: v.width(2.0), dashed: false }),
    });
    out
}

/// The strip of steps 1..=`step` of `trace` (one column per step, room for max_steps): a
/// filled cell per active sensor, a bar per step for R (up to 1; eating shown full, darker).
fn strip(w: &WorldParams, origin: (f32, f32), width: f32, trace: &Trace, step: usize) -> Vec<Shape> {
    let col = width / w.max_steps as f32;
    let mut out = Vec::new();
    for (k, f) in trace.frames.iter().enumerate().take(step + 1).skip(1) {
        let x = origin.0 + col * (k - 1) as f32;
        for (row, (on, colour)) in
            [(f.fovea_food, FOOD), (f.fovea_distr, DISTRACTOR), (f.touch, TOUCH)].into_iter().enumerate()
        {
            if on {
                let y = origin.1 + STRIP_ROW * row as f32 + 1.0;
                out.push(Shape::Rect { x, y, w: col - 1.0, h: STRIP_ROW - 2.0, fill: Some(colour), stroke: None });
            }
        }
        let r = f.reinforcement.total();
        let (h, colour) = if f.event == crate::records::EVENT_EATEN {
            (STRIP_ROW - 1.0, EATEN)
        } else {
            ((STRIP_ROW - 1.0) * r.clamp(0.0, 1.0), REINFORCEMENT)
        };
        if h > 0.0 {
            let base = origin.1 + STRIP_ROW * 4.0;
            out.push(Shape::Rect { x, y: base - h, w: col - 1.0, h, fill: Some(colour), stroke: None });
        }
    }
    let rows = STRIP_ROWS as f32 * STRIP_ROW;
    out.push(Shape::Rect { x: origin.0, y: origin.1, w: width, h: rows, fill: None, stroke: Some(thin(FAINT)) });
    let at = origin.0 + col * step.saturating_sub(1) as f32;
    if step > 0 {
        out.push(Shape::Path {
            points: vec![(at, origin.1 + rows), (at + col - 1.0, origin.1 + rows)],
            stroke: Stroke { colour: INK, width: 2.0, dashed: false },
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_separators() {
        assert_eq!(
            (thousands(0), thousands(500), thousands(50000), thousands(500000)),
            ("0".into(), "500".into(), "50,000".into(), "500,000".into())
        );
        assert_eq!(thousands(1234567), "1,234,567");
    }

    #[test]
    fn view_maps_the_table_inside_the_picture() {
        let w = crate::experiment::config::Config::paper().world;
        let v = View { origin: (0.0, 0.0), scale: SCALE };
        let (width, height) = View::size(SCALE);
        for p in [[w.table_x_min, w.table_y_min], [w.table_x_max, w.table_y_max], [w.mouth_x, w.mouth_y], [9.5, 0.0]] {
            let (x, y) = v.at(p);
            assert!((0.0..=width).contains(&x) && (0.0..=height).contains(&y), "{p:?} at {x},{y}");
        }
        // y grows upwards in the world and downwards in pixels.
        assert!(v.at([0.0, 6.0]).1 < v.at([0.0, 2.0]).1);
    }
}
