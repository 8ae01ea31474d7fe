//! Fixed roadside scenery: trees along both verges and four buildings at the corners of
//! the intersection. It gives the camera what a real one has, a sense of speed from
//! parallax and a landmark for the junction ahead; it never changes between frames of the
//! same pose.

use super::EYE_HEIGHT;
use super::palette::{self, Rgb};
use super::raster::Cam;
use super::render::{Box3, Renderer, faces};
use super::scene::RoadGeometry;

/// Trees every 24 m, 5 m out from each road edge, none in the junction.
const TREE_SPACING: f64 = 24.0;
const TREE_OFFSET: f64 = 5.0;
const TRUNK: (f64, f64) = (0.35, 2.0);
const CANOPY: (f64, f64, f64) = (2.8, 1.8, 5.2);
/// The junction, m relative to the stop line, kept clear of trees.
const JUNCTION: (f64, f64) = (-42.0, 72.0);
const TRUNK_COLOUR: Rgb = [96.0, 70.0, 48.0];
const LEAVES: [Rgb; 3] = [[52.0, 104.0, 46.0], [70.0, 118.0, 50.0], [44.0, 92.0, 56.0]];

/// A corner building: (x from, x to) relative to the stop line, (y from, y to) relative to
/// the left road edge (negative: left of the road) or, for the right side, to the right
/// edge, height, colour.
type Building = ((f64, f64), (f64, f64), f64, Rgb);
const BUILDINGS: [Building; 4] = [
    ((-40.0, 2.0), (-30.0, -8.0), 12.0, [176.0, 150.0, 118.0]),
    ((-32.0, 2.0), (8.0, 28.0), 9.0, [150.0, 84.0, 66.0]),
    ((28.0, 70.0), (-34.0, -8.0), 18.0, [140.0, 146.0, 156.0]),
    ((28.0, 60.0), (8.0, 24.0), 14.0, [190.0, 178.0, 150.0]),
];

/// A small integer hash, for fixed per-tree variety.
fn hash(k: u64) -> u64 {
    let mut x = k.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    x ^= x >> 29;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^ (x >> 32)
}

pub(super) fn draw(r: &mut Renderer, road: &RoadGeometry, eye: (f64, f64)) {
    let sl = road.stop_line;
    let w = road.width();
    for &((x0, x1), (y0, y1), h, c) in &BUILDINGS {
        let shift = if y0 > 0.0 { w } else { 0.0 };
        let b = Box3::from_world((sl + x0, sl + x1), (y0 + shift, y1 + shift), (0.0, h), eye);
        if b.may_be_visible() {
            let haze = palette::haze(b.f0.max(0.0));
            r.solid_box(&b, faces(c), haze);
            windows(r, &b, h, haze);
        }
    }
    // Only the trees between the eye and the far plane.
    let first = ((eye.0 / TREE_SPACING).floor().max(0.0)) as u64;
    let last = ((eye.0 + super::FAR as f64) / TREE_SPACING).ceil().max(0.0) as u64;
    for k in first..=last {
        for (side, y) in [(0u64, -TREE_OFFSET), (1, w + TREE_OFFSET)] {
            let x = k as f64 * TREE_SPACING + 8.0 * side as f64;
            if x > sl + JUNCTION.0 && x < sl + JUNCTION.1 {
                continue;
            }
            let h = hash(2 * k + side);
            let jitter = (h % 1000) as f64 / 1000.0 - 0.5;
            let (y, x) = (y + jitter * 1.6, x + jitter * 4.0);
            let size = 0.85 + ((h >> 12) % 300) as f64 / 1000.0;
            tree(r, x, y, size, LEAVES[((h >> 20) % 3) as usize], eye);
        }
    }
}

/// One band of windows per 3.2 m floor on the faces the camera sees.
fn windows(r: &mut Renderer, b: &Box3, height: f64, haze: f32) {
    const FLOOR: f64 = 3.2;
    const GAP: f32 = 0.02;
    let glass = palette::hazed_by(palette::GLASS, haze);
    let mut z = 1.2;
    while z + 1.4 < height - 0.6 {
        let u = ((z - EYE_HEIGHT) as f32, (z + 1.4 - EYE_HEIGHT) as f32);
        if b.f0 > 0.0 {
            r.quad(Cam::across(b.f0 - GAP, (b.r0 + 1.0, b.r1 - 1.0), u), glass);
        }
        // The side facing the road: the right one of a building left of the eye.
        let side = if b.r1 < 0.0 {
            Some(b.r1 + GAP)
        } else if b.r0 > 0.0 {
            Some(b.r0 - GAP)
        } else {
            None
        };
        if let Some(s) = side {
            r.quad(Cam::along(s, (b.f0 + 1.0, b.f1 - 1.0), u), glass);
        }
        z += FLOOR;
    }
}

fn tree(r: &mut Renderer, x: f64, y: f64, size: f64, leaves: Rgb, eye: (f64, f64)) {
    let (t, th) = (TRUNK.0 / 2.0, TRUNK.1 * size);
    let (c, c0, c1) = (CANOPY.0 * size / 2.0, CANOPY.1 * size, CANOPY.2 * size);
    let canopy = Box3::from_world((x - c, x + c), (y - c, y + c), (c0, c1), eye);
    if !canopy.may_be_visible() {
        return;
    }
    let haze = palette::haze(canopy.f0.max(0.0));
    r.solid_box(&canopy, faces(leaves), haze);
    let trunk = Box3::from_world((x - t, x + t), (y - t, y + t), (0.0, th), eye);
    r.solid_box(&trunk, faces(TRUNK_COLOUR), haze);
}
