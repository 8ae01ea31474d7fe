//! The signal installation at the stop line: a pole at the right kerb, a mast arm across
//! the road, and one three-lamp head above each lane with the lit lamp in its phase colour.

use super::palette;
use super::raster::Cam;
use super::render::{Box3, Renderer, faces};
use super::scene::Scene;
use super::{EYE_HEIGHT, FAR};

/// Pole: 0.3 m square, 6.5 m tall, 1 m right of the road edge.
const POLE_OFFSET: f64 = 1.0;
const POLE_SIDE: f64 = 0.3;
const POLE_TOP: f64 = 6.5;
/// Mast arm: from the pole to 0.8 m from the left road edge, at 6.15..6.4 m.
const ARM: (f64, f64) = (6.15, 6.4);
const ARM_END: f64 = 0.8;
/// Heads hang under the arm: 0.5 m wide, 0.35 m deep, bottom at 4.7 m.
const HEAD_WIDTH: f64 = 0.5;
const HEAD_DEPTH: f64 = 0.35;
const HEAD_BOTTOM: f64 = 4.7;
/// Lamp centres top (red) to bottom (green), m above the road; lamp radius, m.
pub(super) const LAMP_HEIGHTS: [f64; 3] = [5.86, 5.43, 5.0];
const LAMP_RADIUS: f32 = 0.17;
/// The lit lamp is never smaller than this radius in pixels, so it covers at least one
/// pixel centre wherever it is in view (a disc of radius >= 1/sqrt(2) always does).
const LIT_MIN_PX: f32 = 0.75;

pub(super) fn draw(r: &mut Renderer, scene: &Scene, eye: (f64, f64)) {
    let road = &scene.road;
    let sl = road.stop_line;
    let ahead = (sl - eye.0) as f32;
    if !(ahead > -1.0 && ahead < FAR) {
        return;
    }
    let haze = palette::haze(ahead.max(0.0));
    let w = road.width();
    let pole_y = w + POLE_OFFSET;
    let pole = Box3::from_world(
        (sl, sl + POLE_SIDE),
        (pole_y, pole_y + POLE_SIDE),
        (0.0, POLE_TOP),
        eye,
    );
    r.solid_box(&pole, faces(palette::POLE), haze);
    let arm = Box3::from_world((sl + 0.05, sl + 0.25), (ARM_END, pole_y), ARM, eye);
    r.solid_box(&arm, faces(palette::POLE), haze);
    let (lamps, lit) = palette::lamps(scene.phase);
    for k in 0..road.lanes {
        let c = road.lane_centre(k);
        let half = HEAD_WIDTH / 2.0;
        let head = Box3::from_world(
            (sl, sl + HEAD_DEPTH),
            (c - half, c + half),
            (HEAD_BOTTOM, ARM.0),
            eye,
        );
        if !head.may_be_visible() {
            continue;
        }
        r.solid_box(&head, faces(palette::SIGNAL_HEAD), haze);
        let lamp = |z: f64| Cam {
            f: head.f0 - 0.01,
            r: (c - eye.1) as f32,
            u: (z - EYE_HEIGHT) as f32,
        };
        // Unlit lamps at their size, then the lit one on top at least a pixel wide.
        for (n, &z) in LAMP_HEIGHTS.iter().enumerate() {
            if n != lit {
                r.disc(lamp(z), LAMP_RADIUS, 0.0, palette::hazed_by(lamps[n], haze));
            }
        }
        let glow = palette::hazed_by(lamps[lit], haze * 0.5);
        r.disc(lamp(LAMP_HEIGHTS[lit]), LAMP_RADIUS, LIT_MIN_PX, glow);
    }
}
