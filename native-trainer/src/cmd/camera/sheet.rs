//! The contact sheet: frames in a grid, each with a caption and a swatch of the signal's
//! phase, captions in a built-in 5x7 pixel font so the picture needs no font files.

use ecodrive_core::camera::{Frame, HEIGHT, WIDTH};
use ecodrive_core::world::Phase;

/// One frame on the sheet.
pub struct Tile {
    pub frame: Box<Frame>,
    pub label: String,
    pub phase: Phase,
}

const COLUMNS: usize = 4;
const GAP: usize = 4;
const CAPTION: usize = 13;
const BACKGROUND: [u8; 3] = [24, 26, 30];
const INK: [u8; 3] = [230, 232, 236];

/// Lays `tiles` out row by row; returns (width, height, RGB bytes).
pub fn contact_sheet(tiles: &[Tile]) -> (u32, u32, Vec<u8>) {
    let cols = COLUMNS.min(tiles.len()).max(1);
    let rows = tiles.len().div_ceil(cols);
    let (cell_w, cell_h) = (WIDTH + GAP, HEIGHT + CAPTION + GAP);
    let (w, h) = (cols * cell_w + GAP, rows * cell_h + GAP);
    let mut img = Image {
        w,
        px: vec![BACKGROUND; w * h],
    };
    for (k, t) in tiles.iter().enumerate() {
        let (x0, y0) = (GAP + (k % cols) * cell_w, GAP + (k / cols) * cell_h);
        for (r, line) in t.frame.chunks_exact(WIDTH).enumerate() {
            let start = (y0 + r) * w + x0;
            img.px[start..start + WIDTH].copy_from_slice(line);
        }
        let swatch = match t.phase {
            Phase::Green => [40, 200, 100],
            Phase::Yellow => [240, 190, 30],
            Phase::Red => [230, 50, 40],
        };
        let cy = y0 + HEIGHT + 3;
        img.rect(x0, cy, 7, 7, swatch);
        img.text(x0 + 11, cy, &t.label, INK);
    }
    (w as u32, h as u32, img.px.concat())
}

struct Image {
    w: usize,
    px: Vec<[u8; 3]>,
}

impl Image {
    fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.w
            && let Some(p) = self.px.get_mut(y * self.w + x)
        {
            *p = c;
        }
    }

    fn rect(&mut self, x: usize, y: usize, w: usize, h: usize, c: [u8; 3]) {
        for dy in 0..h {
            for dx in 0..w {
                self.set(x + dx, y + dy, c);
            }
        }
    }

    /// Draws `s` with its top-left at (x, y); characters without a glyph are blank.
    fn text(&mut self, x: usize, y: usize, s: &str, c: [u8; 3]) {
        for (n, ch) in s.chars().enumerate() {
            let rows = glyph(ch);
            for (dy, bits) in rows.iter().enumerate() {
                for dx in 0..5 {
                    if bits & (0b10000 >> dx) != 0 {
                        self.set(x + n * 6 + dx, y + dy, c);
                    }
                }
            }
        }
    }
}

/// 5x7 glyphs, one byte per row, the high of five bits on the left.
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e],
        '1' => [0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e],
        '2' => [0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f],
        '3' => [0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e],
        '4' => [0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02],
        '5' => [0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e],
        '6' => [0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e],
        '7' => [0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e],
        '9' => [0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x0c],
        '=' => [0x00, 0x00, 0x1f, 0x00, 0x1f, 0x00, 0x00],
        '/' => [0x01, 0x02, 0x02, 0x04, 0x08, 0x08, 0x10],
        '-' => [0x00, 0x00, 0x00, 0x1f, 0x00, 0x00, 0x00],
        't' => [0x08, 0x08, 0x1c, 0x08, 0x08, 0x09, 0x06],
        'd' => [0x01, 0x01, 0x0d, 0x13, 0x11, 0x13, 0x0d],
        'v' => [0x00, 0x00, 0x11, 0x11, 0x11, 0x0a, 0x04],
        's' => [0x00, 0x00, 0x0e, 0x10, 0x0e, 0x01, 0x1e],
        'm' => [0x00, 0x00, 0x1a, 0x15, 0x15, 0x11, 0x11],
        'k' => [0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12],
        'h' => [0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11],
        _ => [0; 7],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sheet_holds_every_tile_and_its_caption() {
        let tile = |c: u8, phase| Tile {
            frame: Box::new([[c; 3]; WIDTH * HEIGHT]),
            label: "t=1.0s".into(),
            phase,
        };
        let tiles: Vec<Tile> = (0..5)
            .map(|k| tile(40 * k as u8 + 50, Phase::Red))
            .collect();
        let (w, h, rgb) = contact_sheet(&tiles);
        assert_eq!(
            (w as usize, h as usize),
            (4 * (WIDTH + GAP) + GAP, 2 * (HEIGHT + CAPTION + GAP) + GAP)
        );
        let px = |x: usize, y: usize| &rgb[3 * (y * w as usize + x)..][..3];
        // The fifth tile starts the second row; its centre has its colour.
        let (x, y) = (GAP + WIDTH / 2, GAP + HEIGHT + CAPTION + GAP + HEIGHT / 2);
        assert_eq!(px(x, y), [210, 210, 210]);
        // Caption ink under the first tile.
        let ink =
            (0..CAPTION).any(|dy| (0..60).any(|dx| px(GAP + 11 + dx, GAP + HEIGHT + dy) == INK));
        assert!(ink);
        assert!(crate::io::png_rgb(w, h, &rgb).is_ok());
    }
}
