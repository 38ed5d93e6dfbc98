//! The embedded font the figures (`plot`) and the rendered trials (`render`) draw their text
//! with, registered as "sans-serif": no system font library is needed.

use plotters::style::FontStyle;

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font for plotters' bitmap backend (once per process).
pub fn register() {
    static FONT_REGISTERED: std::sync::Once = std::sync::Once::new();
    FONT_REGISTERED.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("assets/fonts/DejaVuSans.ttf is not a valid TrueType font");
        }
    });
}
