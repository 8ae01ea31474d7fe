//! The renderer: background, then vehicles and the signal as depth-tested boxes.

use super::palette::{self, Rgb};
use super::raster::{Cam, Poly, Rect, Triangle, screen};
use super::scene::{Scene, SceneVehicle};
use super::{CX, EYE_HEIGHT, FAR, FOCAL, FRAME_PIXELS, Frame, HEIGHT, HORIZON_ROW, NEAR, WIDTH};
use super::{ground, scenery, signal};

/// Decals (windows, lights) sit this far in front of the face they are painted on, m.
const DECAL: f32 = 0.02;
/// How far a vehicle's contact shadow reaches past its footprint, m.
const SHADOW: f32 = 0.18;
/// A rear face narrower than this many pixels is drawn without its decals.
const DECAL_MIN_PX: f32 = 4.0;

/// An axis-aligned box in camera space: forward f0..f1, right r0..r1, up u0..u1.
#[derive(Debug, Clone, Copy)]
pub(super) struct Box3 {
    pub f0: f32,
    pub f1: f32,
    pub r0: f32,
    pub r1: f32,
    pub u0: f32,
    pub u1: f32,
}

impl Box3 {
    /// A box from world extents (x along the road, y lateral, z height) seen from the eye.
    pub fn from_world(x: (f64, f64), y: (f64, f64), z: (f64, f64), eye: (f64, f64)) -> Self {
        let f = |v: f64| (v - eye.0) as f32;
        let r = |v: f64| (v - eye.1) as f32;
        let u = |v: f64| (v - EYE_HEIGHT) as f32;
        Self {
            f0: f(x.0),
            f1: f(x.1),
            r0: r(y.0),
            r1: r(y.1),
            u0: u(z.0),
            u1: u(z.1),
        }
    }

    /// False when the box certainly projects outside the frame or the depth range. Every
    /// test is a comparison of finite values, so NaN boxes are rejected too.
    pub fn may_be_visible(&self) -> bool {
        let far = self.f1.min(FAR);
        let ahead = self.f1 > NEAR && self.f0 < FAR;
        // A box wholly right of the eye is leftmost on screen at its far end; mirrored left.
        let right_out = self.r0 > 0.0 && FOCAL * self.r0 >= (WIDTH as f32 - CX) * far;
        let left_out = self.r1 < 0.0 && FOCAL * -self.r1 >= CX * far;
        ahead && !right_out && !left_out
    }
}

/// Colours of the faces a box can show, before haze: rear, left, right, top.
pub(super) fn faces(c: Rgb) -> [Rgb; 4] {
    [
        palette::scale(c, palette::SHADE_REAR),
        palette::scale(c, palette::SHADE_LEFT),
        palette::scale(c, palette::SHADE_RIGHT),
        palette::scale(c, palette::SHADE_TOP),
    ]
}

/// A deterministic software renderer of [`Scene`]s into 320x160 RGB8 frames.
#[derive(Debug, Clone)]
pub struct Renderer {
    frame: Box<Frame>,
    /// 1 / forward distance of the nearest object drawn at each pixel (0: none).
    depth: Box<[f32; FRAME_PIXELS]>,
    sky: Vec<[u8; 3]>,
    order: Vec<(f32, usize)>,
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

impl Renderer {
    pub fn new() -> Self {
        Self {
            frame: Box::new([[0; 3]; FRAME_PIXELS]),
            depth: Box::new([0.0; FRAME_PIXELS]),
            sky: ground::sky(),
            order: Vec::new(),
        }
    }

    /// Draws `scene` and returns the frame, rows top to bottom, pixels left to right.
    pub fn render(&mut self, scene: &Scene) -> &Frame {
        let eye = scene.eye();
        self.frame[..HORIZON_ROW * WIDTH].copy_from_slice(&self.sky);
        ground::draw(&mut self.frame[..], &scene.road, eye.0, eye.1);
        self.depth.fill(0.0);

        // Near vehicles first: farther ones then fail the depth test early.
        self.order.clear();
        for (k, v) in scene.vehicles.iter().enumerate() {
            let b = vehicle_box(scene, v, eye);
            if b.may_be_visible() {
                self.order.push((b.f0, k));
            }
        }
        self.order
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for n in 0..self.order.len() {
            let v = &scene.vehicles[self.order[n].1];
            self.vehicle(scene, v, eye);
        }
        signal::draw(self, scene, eye);
        if scene.scenery {
            scenery::draw(self, &scene.road, eye);
        }
        self.frame()
    }

    /// The last frame rendered.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// True when some object (not sky or ground) was drawn at pixel (col, row).
    pub fn object_at(&self, col: usize, row: usize) -> bool {
        row < HEIGHT && col < WIDTH && self.depth[row * WIDTH + col] > 0.0
    }

    fn vehicle(&mut self, scene: &Scene, v: &SceneVehicle, eye: (f64, f64)) {
        let b = vehicle_box(scene, v, eye);
        let haze = palette::haze(b.f0.max(0.0));
        self.solid_box(&b, faces(palette::body(v.kind)), haze);
        // A soft contact shadow around the footprint (after the body, which hides most of it).
        let shadow = palette::hazed_by(palette::scale(palette::ASPHALT, 0.55), haze);
        let around = |a: f32, b: f32| (a - SHADOW, b + SHADOW);
        let ground = Cam::level(-EYE_HEIGHT as f32, around(b.f0, b.f1), around(b.r0, b.r1));
        self.quad(ground, shadow);
        if b.f0 <= NEAR || FOCAL * (b.r1 - b.r0) < DECAL_MIN_PX * b.f0 {
            return;
        }
        let f = b.f0 - DECAL;
        let rect = |r0: f32, r1: f32, z0: f64, z1: f64| {
            let u = ((z0 - EYE_HEIGHT) as f32, (z1 - EYE_HEIGHT) as f32);
            Cam::across(f, (r0, r1), u)
        };
        let height = palette::height(v.kind);
        if let Some((lo, hi)) = palette::rear_window(v.kind) {
            let c = palette::hazed_by(palette::GLASS, haze);
            self.quad(rect(b.r0 + 0.12, b.r1 - 0.12, lo * height, hi * height), c);
        }
        let tail = if v.braking {
            palette::TAIL_ON
        } else {
            palette::TAIL_OFF
        };
        let c = palette::hazed_by(tail, haze);
        self.quad(rect(b.r0 + 0.06, b.r0 + 0.36, 0.62, 0.84), c);
        self.quad(rect(b.r1 - 0.36, b.r1 - 0.06, 0.62, 0.84), c);
    }

    /// Draws the faces of `b` that face the eye (the front face never does: the camera
    /// looks forward), each in its colour of `c` (rear, left, right, top) through `haze`.
    pub(super) fn solid_box(&mut self, b: &Box3, c: [Rgb; 4], haze: f32) {
        let (f, r, u) = ((b.f0, b.f1), (b.r0, b.r1), (b.u0, b.u1));
        let faces = [
            (b.f0 > 0.0, Cam::across(b.f0, r, u)),
            (b.r0 > 0.0, Cam::along(b.r0, f, u)),
            (b.r1 < 0.0, Cam::along(b.r1, f, u)),
            (b.u1 < 0.0, Cam::level(b.u1, f, r)),
        ];
        for (k, (seen, q)) in faces.into_iter().enumerate() {
            if seen {
                self.quad(q, palette::hazed_by(c[k], haze));
            }
        }
    }

    /// A planar convex quad in one colour, clipped, depth-tested.
    pub(super) fn quad(&mut self, q: [Cam; 4], c: Rgb) {
        let c = palette::to_u8(c);
        if let Some(rect) = Rect::of(&q) {
            let (a, b) = rect.cols;
            for row in rect.rows.0..rect.rows.1 {
                let span = row * WIDTH + a..row * WIDTH + b;
                flat_span(
                    &mut self.frame[span.clone()],
                    &mut self.depth[span],
                    rect.w,
                    c,
                );
            }
            return;
        }
        let Some(poly) = Poly::quad(q).project() else {
            return;
        };
        for t in poly.triangles() {
            let Some(tri) = Triangle::new(t) else {
                continue;
            };
            let (frame, depth) = (&mut self.frame, &mut self.depth);
            tri.spans(|row, a, b, dr| {
                let base = row * WIDTH;
                let px = frame[base + a..base + b].iter_mut();
                let zs = depth[base + a..base + b].iter_mut();
                for (col, (p, z)) in (a..b).zip(px.zip(zs)) {
                    let w = dr.at(col);
                    if w > *z {
                        *z = w;
                        *p = c;
                    }
                }
            });
        }
    }

    /// A disc facing the camera, centred at `centre`, of radius `radius` m but at least
    /// `min_px` pixels (so a lamp stays visible at range), depth-tested.
    pub(super) fn disc(&mut self, centre: Cam, radius: f32, min_px: f32, c: Rgb) {
        if !(centre.f >= NEAR && centre.f <= FAR) {
            return;
        }
        let (sx, sy) = screen(centre);
        let r = (FOCAL * radius / centre.f).max(min_px);
        let w = 1.0 / centre.f;
        let c = palette::to_u8(c);
        let clamp = |v: f32, n: usize| (v as i64).clamp(0, n as i64 - 1) as usize;
        let (top, bottom) = ((sy - r - 0.5).ceil(), (sy + r - 0.5).floor());
        if bottom < 0.0 || top > HEIGHT as f32 - 1.0 {
            return;
        }
        for row in clamp(top, HEIGHT)..=clamp(bottom, HEIGHT) {
            let dy = row as f32 + 0.5 - sy;
            let rem = r * r - dy * dy;
            if rem < 0.0 {
                continue;
            }
            let half = rem.sqrt();
            let (left, right) = ((sx - half - 0.5).ceil(), (sx + half - 0.5).floor());
            if right < 0.0 || left > WIDTH as f32 - 1.0 || left > right {
                continue;
            }
            for col in clamp(left, WIDTH)..=clamp(right, WIDTH) {
                let k = row * WIDTH + col;
                if w > self.depth[k] {
                    self.depth[k] = w;
                    self.frame[k] = c;
                }
            }
        }
    }
}

/// Paints `px` in `c` where depth `w` is nearer than `zs` (as a per-pixel test would): a
/// span wholly in front is filled, one wholly behind skipped, only a mixed one tested
/// pixel by pixel.
fn flat_span(px: &mut [[u8; 3]], zs: &mut [f32], w: f32, c: [u8; 3]) {
    let nearer = zs.iter().filter(|z| w > **z).count();
    if nearer == zs.len() {
        zs.fill(w);
        palette::fill(px, c);
    } else if nearer > 0 {
        for (p, z) in px.iter_mut().zip(zs) {
            if w > *z {
                *z = w;
                *p = c;
            }
        }
    }
}

fn vehicle_box(scene: &Scene, v: &SceneVehicle, eye: (f64, f64)) -> Box3 {
    let (len, half) = (scene.road.vehicle_length, scene.road.vehicle_width / 2.0);
    Box3::from_world(
        (v.x - len, v.x),
        (v.y - half, v.y + half),
        (0.0, palette::height(v.kind)),
        eye,
    )
}
