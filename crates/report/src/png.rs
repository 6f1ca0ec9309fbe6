//! SVG figures as PNG images, drawn by resvg with the system's fonts.

use std::sync::{Arc, OnceLock};

use resvg::{tiny_skia, usvg};

use crate::FigureError;

/// Pixels per SVG unit: the figures are laid out for 96 dpi screens, the PNG is drawn at twice
/// that for print and high-density displays.
const SCALE: f32 = 2.0;

/// The system's fonts, loaded once, with "sans-serif" (the figures' font) mapped to the first of
/// the usual sans families that is installed.
fn fonts() -> Arc<usvg::fontdb::Database> {
    static FONTS: OnceLock<Arc<usvg::fontdb::Database>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let mut db = usvg::fontdb::Database::new();
            db.load_system_fonts();
            let installed: Vec<String> =
                db.faces().flat_map(|face| face.families.iter().map(|(name, _)| name.clone())).collect();
            let preferred = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "Arial", "Helvetica", "FreeSans"];
            let sans = preferred
                .iter()
                .find(|name| installed.iter().any(|i| i == *name))
                .map(|name| (*name).to_owned())
                .or_else(|| installed.first().cloned());
            if let Some(sans) = sans {
                db.set_sans_serif_family(sans);
            }
            Arc::new(db)
        })
        .clone()
}

/// Whether any font was found; without one a PNG has its lines and bars but no text.
pub fn system_fonts_found() -> bool {
    !fonts().is_empty()
}

/// The PNG file of an SVG figure.
pub fn png(svg: &str) -> Result<Vec<u8>, FigureError> {
    let failed = |message: String| FigureError { figure: "png", message };
    let options = usvg::Options { fontdb: fonts(), ..usvg::Options::default() };
    let tree = usvg::Tree::from_str(svg, &options).map_err(|e| failed(format!("the SVG does not parse: {e}")))?;
    let size = tree.size().to_int_size().scale_by(SCALE).ok_or_else(|| failed("the figure has no size".to_owned()))?;
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| failed(format!("cannot allocate {}×{} pixels", size.width(), size.height())))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::from_scale(SCALE, SCALE), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| failed(format!("cannot encode the PNG: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Line, Panel, small_multiples};

    #[test]
    fn a_figure_becomes_a_png_of_twice_its_size_with_its_lines_drawn() {
        let panel = Panel {
            title: "knee".into(),
            lines: vec![Line::sampled("reference", 0.02, (0..100).map(|i| (i as f64 * 0.1).sin()))],
        };
        let svg = small_multiples("tracking", "time (s)", "rad", 2, &[panel]).unwrap();
        let bytes = png(&svg).unwrap();
        let image = tiny_skia::Pixmap::decode_png(&bytes).unwrap();
        // One panel: 360 + 40 wide, 48 + 240 high, at twice the scale.
        assert_eq!((image.width(), image.height()), (800, 576));
        // The line's blue is there; a blank figure would be white and grey only.
        let blue = image.pixels().iter().filter(|p| p.blue() > 150 && p.red() < 80 && p.green() < 150).count();
        assert!(blue > 200, "{blue} blue pixels");
    }

    #[test]
    fn a_broken_svg_is_an_error_not_a_panic() {
        let e = png("<svg").unwrap_err();
        assert!(e.to_string().contains("does not parse"), "{e}");
    }
}
