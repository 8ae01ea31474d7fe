//! PNG plots drawn with plotters into memory and written atomically: the evaluation's
//! heat maps and time-speed / time-distance diagrams, and the energy-time front.
//!
//! Text uses a subset of DejaVu Sans embedded in the binary (`assets/`), registered with
//! plotters' ab_glyph font table, so a plot looks the same on any machine: no fontconfig,
//! no system fonts.

mod curves;
mod diagram;
mod front;
mod heatmap;

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

pub use curves::{Curve, curves};
pub use diagram::{PhaseSpan, Road, Trace, diagram};
pub use front::{FrontMark, FrontSeries, front};
pub use heatmap::{Heatmap, heatmap};

/// The family name every text style here asks for.
const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans-subset.ttf");

/// Registers the embedded font once per process.
fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    ok.then_some(())
        .ok_or_else(|| anyhow!("the embedded plot font does not parse"))
}

/// Text style of the given pixel size.
fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Draws a `w` x `h` picture with `draw` and writes it to `path` as PNG.
fn render(
    path: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<()>,
) -> Result<()> {
    register_font()?;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root).with_context(|| format!("drawing {}", path.display()))?;
        root.present()?;
    }
    crate::io::write_atomic(path, &crate::io::png_rgb(w, h, &rgb)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_text_with_the_embedded_font() {
        let dir = std::env::temp_dir().join(format!("ecodrive-plot-{}", std::process::id()));
        let path = dir.join("t.png");
        render(&path, (120, 40), |root| {
            root.draw(&Text::new("Ag 12%", (5, 5), text(24)))?;
            Ok(())
        })
        .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        reader.next_frame(&mut buf).unwrap();
        // Text drew dark pixels on the white canvas.
        assert!(buf.chunks(3).any(|p| p.iter().all(|&c| c < 100)));
        std::fs::remove_dir_all(&dir).ok();
    }
}
