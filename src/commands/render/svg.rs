//! The animated SVG: the background once, then one `<g class="frame">` per moment, each
//! visible for its slot of one looping timeline (SMIL `animate` on `visibility`, which every
//! browser plays with no script).

use super::scene::{Anchor, Film, Moment, Rgb, Shape, Stroke};
use crate::error::Result;
use std::fmt::Write;
use std::path::Path;

/// Seconds a moment is shown, and the last moment of a trial.
pub const STEP_SECONDS: f64 = 0.25;
pub const LAST_SECONDS: f64 = 1.5;

fn duration(m: &Moment) -> f64 {
    if m.last {
        LAST_SECONDS
    } else {
        STEP_SECONDS
    }
}

fn colour(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn paint(fill: Option<Rgb>, stroke: Option<Stroke>) -> String {
    let mut s = format!(" fill=\"{}\"", fill.map_or("none".into(), colour));
    if let Some(st) = stroke {
        s += &stroke_attrs(st);
    }
    s
}

fn stroke_attrs(st: Stroke) -> String {
    let dash = if st.dashed {
        format!(" stroke-dasharray=\"{:.1} {:.1}\"", 3.0 * st.width, 2.5 * st.width)
    } else {
        String::new()
    };
    format!(" stroke=\"{}\" stroke-width=\"{:.2}\"{dash}", colour(st.colour), st.width)
}

/// One shape as an SVG element.
pub fn element(shape: &Shape) -> String {
    match shape {
        Shape::Rect { x, y, w, h, fill, stroke } => {
            format!("<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\"{}/>", paint(*fill, *stroke))
        }
        Shape::Circle { c, r, fill, stroke } => {
            format!("<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{r:.1}\"{}/>", c.0, c.1, paint(*fill, *stroke))
        }
        Shape::Path { points, stroke } => {
            let pts: Vec<String> = points.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
            format!(
                "<polyline points=\"{}\" fill=\"none\" stroke-linejoin=\"round\" stroke-linecap=\"round\"{}/>",
                pts.join(" "),
                stroke_attrs(*stroke)
            )
        }
        Shape::Text { at, text, size, colour: c, anchor } => {
            let anchor = match anchor {
                Anchor::Start => "start",
                Anchor::Middle => "middle",
            };
            format!(
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{size}\" fill=\"{}\" text-anchor=\"{anchor}\">{}</text>",
                at.0,
                at.1,
                colour(*c),
                escape(text)
            )
        }
    }
}

/// The whole animation as SVG text.
pub fn document(film: &Film) -> String {
    let (w, h) = film.size();
    let moments = film.moments();
    let total: f64 = moments.iter().map(duration).sum();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, Verdana, sans-serif\">"
    );
    let _ = writeln!(out, "<title>cumulearn render: {} moments, {total:.2} s a loop</title>", moments.len());
    for s in film.background() {
        let _ = writeln!(out, "{}", element(&s));
    }
    let mut start = 0.0;
    for (i, m) in moments.iter().enumerate() {
        let (from, to) = (start / total, (start + duration(m)) / total);
        start += duration(m);
        // Discrete values hold from their key time to the next one.
        let (values, times) = match (i == 0, i + 1 == moments.len()) {
            (true, true) => ("visible".to_string(), "0".to_string()),
            (true, false) => ("visible;hidden".into(), format!("0;{to:.6}")),
            (false, true) => ("hidden;visible".into(), format!("0;{from:.6}")),
            (false, false) => ("hidden;visible;hidden".into(), format!("0;{from:.6};{to:.6}")),
        };
        let _ = writeln!(
            out,
            "<g class=\"frame\" data-trial=\"{}\" data-step=\"{}\" visibility=\"{}\"><animate attributeName=\"visibility\" calcMode=\"discrete\" values=\"{values}\" keyTimes=\"{times}\" dur=\"{total:.3}s\" repeatCount=\"indefinite\"/>",
            m.trial,
            m.step,
            if i == 0 { "visible" } else { "hidden" }
        );
        for s in film.moment(*m) {
            let _ = writeln!(out, "{}", element(&s));
        }
        out.push_str("</g>\n");
    }
    out.push_str("</svg>\n");
    out
}

pub fn write(film: &Film, path: &Path) -> Result<()> {
    crate::run_dir::atomic::write(path, document(film).as_bytes())
}
