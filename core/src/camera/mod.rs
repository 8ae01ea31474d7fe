//! The ego's front camera: a deterministic software renderer and the network's
//! preprocessing (docs/camera.md shows what it draws and how fast).
//!
//! Camera model: a pinhole at the driver's seat, [`SEAT_BEHIND_BUMPER`] behind the ego's
//! front bumper on its lateral centre, [`EYE_HEIGHT`] above the road, looking straight down
//! the road with a level optical axis. 90 degrees horizontal field of view on 320 pixels
//! gives a focal length of 160 pixels. The principal point sits 8 pixels above the image
//! centre (a shift lens: the horizon is row 72, the road gets 88 of the 160 rows, verticals
//! stay vertical). Depth range [`NEAR`]..[`FAR`].
//!
//! Pipeline: [`Scene`] (built from a [`World`](crate::World) or by hand) -> [`Renderer`]
//! (320x160 RGB8 [`Frame`]) -> [`preprocess::resize`] (3x80x80); [`Camera`] ties them
//! together. The agent's observer renders only the frames it keeps and stacks them
//! ([`crate::agent::obs`]).
//!
//! Determinism: only f32/f64 `+ - * /`, `sqrt`, `floor`/`ceil` and integer arithmetic, in
//! a fixed order, so a scene gives the same bytes natively and in wasm.

mod ground;
pub mod palette;
mod pipeline;
pub mod preprocess;
mod raster;
mod render;
mod scene;
mod scenery;
mod signal;

pub use pipeline::Camera;
pub use preprocess::{INPUT_PLANE, INPUT_SIZE, Input};
pub use render::Renderer;
pub use scene::{RoadGeometry, Scene, SceneVehicle};

/// Frame size, pixels.
pub const WIDTH: usize = 320;
pub const HEIGHT: usize = 160;
pub const FRAME_PIXELS: usize = WIDTH * HEIGHT;
/// A rendered frame: RGB8 pixels, rows top to bottom.
pub type Frame = [[u8; 3]; FRAME_PIXELS];

/// Focal length, pixels: (WIDTH / 2) / tan(90 deg / 2).
pub const FOCAL: f32 = 160.0;
/// Principal point, pixels from the top-left corner.
pub const CX: f32 = 160.0;
pub const CY: f32 = 72.0;
/// The first image row below the horizon.
pub const HORIZON_ROW: usize = 72;
/// Eye height above the road, m.
pub const EYE_HEIGHT: f64 = 1.2;
/// Eye position behind the ego's front bumper, m.
pub const SEAT_BEHIND_BUMPER: f64 = 2.0;
/// Depth range, m ahead of the eye.
pub const NEAR: f32 = 0.5;
pub const FAR: f32 = 200.0;

/// Where a point (x along the road, y lateral, z up; m) appears in the frame, as (column,
/// row) in pixels, or None when it is outside the depth range.
pub fn project(scene: &Scene, x: f64, y: f64, z: f64) -> Option<(f32, f32)> {
    let (ex, ey) = scene.eye();
    let p = raster::Cam {
        f: (x - ex) as f32,
        r: (y - ey) as f32,
        u: (z - EYE_HEIGHT) as f32,
    };
    (p.f >= NEAR && p.f <= FAR).then(|| raster::screen(p))
}

/// Digest of [`Scene::reference`] rendered at full size and resized: the golden value the
/// native and browser tests compare, so any change to the pixels shows.
pub fn reference_digest() -> crate::digest::Digest {
    let mut renderer = Renderer::new();
    let frame = renderer.render(&Scene::reference());
    let mut input = [0u8; 3 * preprocess::INPUT_PLANE];
    preprocess::resize(frame, &mut input);
    let mut d = crate::digest::Digest::default();
    d.bytes(frame.as_flattened());
    d.bytes(&input);
    d
}

#[cfg(test)]
mod tests;
