//! Sky and ground: the background every frame starts from.
//!
//! The sky is fixed (the camera never rotates) and is made once. The ground is flat and the
//! optical axis level, so each image row below the horizon sees one distance: every row is
//! cast as a strip of road and painted with exact area coverage, laterally per pixel and
//! along the road over the row's distance range, so markings fade smoothly with distance
//! instead of flickering. Nothing stands below the ground, so painting it first and letting
//! every object overwrite it is exact without a depth test.

use super::palette::{self, Rgb};
use super::scene::RoadGeometry;
use super::{CX, CY, EYE_HEIGHT, FOCAL, HORIZON_ROW, WIDTH};

/// Along-road layout, m relative to the stop line.
const STOP_LINE_DEPTH: f64 = 0.5;
const CROSSWALKS: [(f64, f64); 2] = [(1.0, 4.0), (22.0, 25.0)];
const CROSS_STREET: (f64, f64) = (5.0, 21.0);
/// Lines resume downstream of the far crosswalk.
const LINES_RESUME: f64 = 26.0;
/// Lane-line dashes: 3 m painted every 9 m.
const DASH: f64 = 3.0;
const DASH_PERIOD: f64 = 9.0;
const LANE_LINE: f64 = 0.15;
const EDGE_LINE: f64 = 0.2;
const EDGE_INSET: f64 = 0.1;
const SIDEWALK: f64 = 2.5;
/// Crosswalk bars: 0.5 m painted every 1 m across the road.
const BAR: f64 = 0.5;
const BAR_PERIOD: f64 = 1.0;
/// The top ground row sees out to the horizon; its range is cut here, m.
const HORIZON_DISTANCE: f64 = 2000.0;

/// The sky above the horizon, row by row.
pub(super) fn sky() -> Vec<[u8; 3]> {
    let mut rows = Vec::with_capacity(HORIZON_ROW * WIDTH);
    for j in 0..HORIZON_ROW {
        let t = (j as f32 + 0.5) / CY;
        let c = palette::to_u8(palette::mix(palette::SKY_ZENITH, palette::HAZE, t * t));
        rows.extend(std::iter::repeat_n(c, WIDTH));
    }
    rows
}

/// Measure of [a, b] covered by the bands [k p, k p + on] for all integers k.
fn periodic(a: f64, b: f64, period: f64, on: f64) -> f64 {
    let cum = |x: f64| {
        let k = (x / period).floor();
        k * on + (x - k * period).min(on)
    };
    if b > a { cum(b) - cum(a) } else { 0.0 }
}

/// Length of [a, b] inside [lo, hi].
fn overlap(a: f64, b: f64, lo: f64, hi: f64) -> f64 {
    (b.min(hi) - a.max(lo)).max(0.0)
}

/// One ground row being painted: its pixels, lateral metres per pixel, the eye's y.
struct Row<'a> {
    px: &'a mut [[u8; 3]],
    ey: f64,
    s: f64,
    haze: f32,
}

impl Row<'_> {
    /// Screen column (continuous) of lateral position `y`.
    fn col(&self, y: f64) -> f64 {
        (y - self.ey) / self.s + CX as f64
    }

    /// Paints [ya, yb] with `c` at `strength` (the along-road coverage), weighting each pixel
    /// by the fraction of it the interval covers; whole pixels at full strength are filled.
    fn band(&mut self, ya: f64, yb: f64, c: Rgb, strength: f64) {
        if strength <= 0.0 {
            return;
        }
        let Some((u0, u1)) = self.cols(ya, yb) else {
            return;
        };
        let c = palette::hazed_by(c, self.haze);
        let (first, last) = (u0.floor() as usize, u1.floor() as usize);
        if first == last {
            self.cover(first, (u1 - u0) * strength, c);
            return;
        }
        self.cover(first, (first as f64 + 1.0 - u0) * strength, c);
        let whole = &mut self.px[first + 1..last];
        if strength >= 1.0 {
            palette::fill(whole, palette::to_u8(c));
        } else {
            whole
                .iter_mut()
                .for_each(|p| *p = palette::blend(*p, c, strength as f32));
        }
        if last < WIDTH {
            self.cover(last, (u1 - last as f64) * strength, c);
        }
    }

    /// The continuous columns [u0, u1] of [ya, yb] within the frame, None when empty (NaN
    /// positions too).
    fn cols(&self, ya: f64, yb: f64) -> Option<(f64, f64)> {
        let (u0, u1) = (self.col(ya).max(0.0), self.col(yb).min(WIDTH as f64));
        (u1.partial_cmp(&u0) == Some(std::cmp::Ordering::Greater)).then_some((u0, u1))
    }

    /// The pixels [`Row::band`] at full strength overwrites whatever was there: all but the
    /// partly covered first and last.
    fn filled_by(&self, ya: f64, yb: f64) -> std::ops::Range<usize> {
        match self.cols(ya, yb) {
            Some((u0, u1)) => u0.floor() as usize + 1..u1.floor() as usize,
            None => 0..0,
        }
    }

    /// Blends pixel `i` toward `c` by `cover` (clamped to 1).
    fn cover(&mut self, i: usize, cover: f64, c: Rgb) {
        if cover > 0.0 {
            self.px[i] = palette::blend(self.px[i], c, cover.min(1.0) as f32);
        }
    }

    /// Crosswalk bars over [ya, yb] at along-road coverage `strength`.
    fn bars(&mut self, ya: f64, yb: f64, c: Rgb, strength: f64) {
        if strength <= 0.0 {
            return;
        }
        let c = palette::hazed_by(c, self.haze);
        let (u0, u1) = (self.col(ya).max(0.0), self.col(yb).min(WIDTH as f64));
        if u1.partial_cmp(&u0) != Some(std::cmp::Ordering::Greater) {
            return;
        }
        for i in u0.floor() as usize..(u1.ceil() as usize).min(WIDTH) {
            let y0 = (self.ey + (i as f64 - CX as f64) * self.s).max(ya);
            let y1 = (self.ey + (i as f64 + 1.0 - CX as f64) * self.s).min(yb);
            self.cover(i, periodic(y0, y1, BAR_PERIOD, BAR) / self.s * strength, c);
        }
    }
}

/// Paints the ground rows of `frame` for an eye at (`ex`, `ey`).
pub(super) fn draw(frame: &mut [[u8; 3]], road: &RoadGeometry, ex: f64, ey: f64) {
    let sl = road.stop_line;
    let w = road.width();
    let h = FOCAL as f64 * EYE_HEIGHT;
    for (j, px) in frame.chunks_exact_mut(WIDTH).enumerate().skip(HORIZON_ROW) {
        let k = j as f64 + 0.5 - CY as f64;
        let top = j as f64 - CY as f64;
        let d = h / k;
        let d_far = if top > 0.0 { h / top } else { HORIZON_DISTANCE };
        let (xa, xb) = (ex + h / (k + 0.5), ex + d_far.min(HORIZON_DISTANCE));
        let len = xb - xa;
        let frac = |lo: f64, hi: f64| overlap(xa, xb, sl + lo, sl + hi) / len;
        let cross = frac(CROSS_STREET.0, CROSS_STREET.1);
        let mut row = Row {
            px,
            ey,
            s: d / FOCAL as f64,
            haze: palette::haze(d as f32),
        };
        let ground = palette::mix(palette::GRASS, palette::ASPHALT, cross as f32);
        let ground = palette::to_u8(palette::hazed_by(ground, row.haze));
        // The asphalt overwrites its inner pixels: the ground goes only where it shows.
        let asphalt = row.filled_by(0.0, w);
        let (left, right) = row.px.split_at_mut(asphalt.start.min(WIDTH));
        palette::fill(left, ground);
        palette::fill(&mut right[asphalt.len()..], ground);
        let walk = palette::mix(palette::CONCRETE, palette::ASPHALT, cross as f32);
        row.band(-SIDEWALK, 0.0, walk, 1.0);
        row.band(w, w + SIDEWALK, walk, 1.0);
        row.band(0.0, w, palette::ASPHALT, 1.0);

        // Edge lines stop at the stop line and resume past the intersection.
        let edge = 1.0 - frac(-STOP_LINE_DEPTH, LINES_RESUME);
        let (lo, hi) = (EDGE_INSET, EDGE_INSET + EDGE_LINE);
        row.band(lo, hi, palette::PAINT_YELLOW, edge);
        row.band(w - hi, w - lo, palette::PAINT_WHITE, edge);
        // Lane lines: dashed, solid in the no-change zone, resumed dashed downstream.
        let solid_from = sl - road.no_change_zone;
        let line_end = sl - STOP_LINE_DEPTH;
        let resume = sl + LINES_RESUME;
        let lane = (periodic(xa, xb.min(solid_from), DASH_PERIOD, DASH)
            + overlap(xa, xb, solid_from, line_end)
            + periodic(xa.max(resume), xb, DASH_PERIOD, DASH))
            / len;
        for k in 1..road.lanes {
            let y = road.lane_width * k as f64;
            row.band(
                y - LANE_LINE / 2.0,
                y + LANE_LINE / 2.0,
                palette::PAINT_WHITE,
                lane,
            );
        }
        row.band(0.0, w, palette::PAINT_WHITE, frac(-STOP_LINE_DEPTH, 0.0));
        for (lo, hi) in CROSSWALKS {
            row.bars(0.25, w - 0.25, palette::PAINT_WHITE, frac(lo, hi));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_coverage_is_exact() {
        assert_eq!(periodic(0.0, 9.0, 9.0, 3.0), 3.0);
        assert_eq!(periodic(1.0, 2.0, 9.0, 3.0), 1.0);
        assert_eq!(periodic(4.0, 8.0, 9.0, 3.0), 0.0);
        assert_eq!(periodic(-9.0, 18.0, 9.0, 3.0), 9.0);
        assert_eq!(periodic(2.0, 10.0, 9.0, 3.0), 2.0);
        assert_eq!(periodic(5.0, 1.0, 9.0, 3.0), 0.0);
    }
}
