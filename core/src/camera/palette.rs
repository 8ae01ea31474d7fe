//! Colours, vehicle shapes, face shading and distance haze: every look-dependent constant of
//! the camera in one place (docs/camera.md lists them).

use crate::world::{Phase, VehicleType};

/// Linear 0..255 RGB used while shading; quantised once per pixel.
pub type Rgb = [f32; 3];

pub const SKY_ZENITH: Rgb = [78.0, 128.0, 204.0];
/// The sky at the horizon, and the haze distant things fade into.
pub const HAZE: Rgb = [196.0, 212.0, 228.0];
pub const GRASS: Rgb = [88.0, 138.0, 62.0];
pub const ASPHALT: Rgb = [74.0, 76.0, 80.0];
pub const CONCRETE: Rgb = [158.0, 156.0, 150.0];
pub const PAINT_WHITE: Rgb = [236.0, 236.0, 230.0];
pub const PAINT_YELLOW: Rgb = [232.0, 188.0, 44.0];
pub const POLE: Rgb = [92.0, 96.0, 100.0];
pub const SIGNAL_HEAD: Rgb = [36.0, 38.0, 30.0];
pub const GLASS: Rgb = [34.0, 44.0, 58.0];
pub const TAIL_OFF: Rgb = [110.0, 24.0, 24.0];
pub const TAIL_ON: Rgb = [255.0, 40.0, 30.0];

/// Body colour of each background type: A red, B blue, C orange, D purple, F teal (none
/// close to a paint, ground or sky colour).
pub fn body(t: VehicleType) -> Rgb {
    match t {
        VehicleType::A => [204.0, 44.0, 44.0],
        VehicleType::B => [44.0, 96.0, 210.0],
        VehicleType::C => [242.0, 128.0, 28.0],
        VehicleType::D => [146.0, 72.0, 186.0],
        VehicleType::F => [24.0, 156.0, 146.0],
    }
}

/// Body height, m: the slow types are the tall ones (D a van, F a truck).
pub fn height(t: VehicleType) -> f64 {
    match t {
        VehicleType::A => 1.40,
        VehicleType::B => 1.50,
        VehicleType::C => 1.65,
        VehicleType::D => 2.30,
        VehicleType::F => 3.20,
    }
}

/// The rear window's bottom and top as fractions of the height (None: a windowless box).
pub fn rear_window(t: VehicleType) -> Option<(f64, f64)> {
    match t {
        VehicleType::A | VehicleType::B | VehicleType::C => Some((0.58, 0.92)),
        VehicleType::D => Some((0.55, 0.88)),
        VehicleType::F => None,
    }
}

/// The colours of a signal head's three lamps, top (red) to bottom (green), and which one
/// is lit.
pub fn lamps(phase: Phase) -> ([Rgb; 3], usize) {
    const RED: Rgb = [255.0, 44.0, 36.0];
    const YELLOW: Rgb = [255.0, 196.0, 32.0];
    const GREEN: Rgb = [40.0, 230.0, 110.0];
    const OFF: [Rgb; 3] = [[70.0, 22.0, 20.0], [70.0, 58.0, 18.0], [18.0, 60.0, 34.0]];
    match phase {
        Phase::Red => ([RED, OFF[1], OFF[2]], 0),
        Phase::Yellow => ([OFF[0], YELLOW, OFF[2]], 1),
        Phase::Green => ([OFF[0], OFF[1], GREEN], 2),
    }
}

/// Brightness of box faces under a high sun from behind-left of the camera.
pub const SHADE_TOP: f32 = 1.0;
pub const SHADE_REAR: f32 = 0.86;
pub const SHADE_LEFT: f32 = 0.70;
pub const SHADE_RIGHT: f32 = 0.56;

/// Distance at which haze reaches half strength, m.
const HAZE_HALF: f32 = 250.0;

/// Haze weight at forward distance `d`: d^2 / (d^2 + 250^2), rational so it is exact.
pub fn haze(d: f32) -> f32 {
    let d2 = d * d;
    d2 / (d2 + HAZE_HALF * HAZE_HALF)
}

pub fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

pub fn scale(c: Rgb, k: f32) -> Rgb {
    [c[0] * k, c[1] * k, c[2] * k]
}

/// Rounds to 8 bits (saturating).
pub fn to_u8(c: Rgb) -> [u8; 3] {
    [(c[0] + 0.5) as u8, (c[1] + 0.5) as u8, (c[2] + 0.5) as u8]
}

/// `c` seen through haze of weight `w` (see [`haze`]).
pub fn hazed_by(c: Rgb, w: f32) -> Rgb {
    mix(c, HAZE, w)
}

/// Blends an 8-bit pixel toward `c` by `alpha` in [0, 1].
pub fn blend(px: [u8; 3], c: Rgb, alpha: f32) -> [u8; 3] {
    let p = [px[0] as f32, px[1] as f32, px[2] as f32];
    to_u8(mix(p, c, alpha))
}

/// `px.fill(c)` 16 pixels (48 bytes) at a time: a plain fill of `[u8; 3]` compiles to a
/// loop of byte stores, which was most of the ground's time.
pub fn fill(px: &mut [[u8; 3]], c: [u8; 3]) {
    let (chunks, rest) = px.as_chunks_mut::<16>();
    if !chunks.is_empty() {
        let pattern: [u8; 48] = std::array::from_fn(|k| c[k % 3]);
        for chunk in chunks {
            chunk.as_flattened_mut().copy_from_slice(&pattern);
        }
    }
    rest.fill(c);
}
