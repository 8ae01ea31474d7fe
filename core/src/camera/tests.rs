//! Semantic checks of the camera: what is drawn where, and the bytes of a fixed frame.

use super::palette::{self, SHADE_LEFT, SHADE_REAR, SHADE_RIGHT, SHADE_TOP};
use super::preprocess::{self, INPUT_PLANE};
use super::signal::LAMP_HEIGHTS;
use super::*;
use crate::config::RoadConfig;
use crate::world::{Phase, VehicleType};

const EGO_LANE: usize = 2;

fn road() -> RoadConfig {
    RoadConfig::default()
}

fn scene(ego_x: f64, phase: Phase) -> Scene {
    Scene::new(&road(), ego_x, EGO_LANE, phase)
}

/// The vehicle type whose shaded body colour is nearest `px`, if any is close.
fn kind_of(px: [u8; 3]) -> Option<VehicleType> {
    let mut best = None;
    let mut best_d = 36.0;
    for t in VehicleType::ALL {
        for k in [SHADE_REAR, SHADE_LEFT, SHADE_RIGHT, SHADE_TOP] {
            let c = palette::scale(palette::body(t), k);
            let d: f32 = (0..3).map(|i| (c[i] - px[i] as f32).abs()).sum();
            if d < best_d {
                (best, best_d) = (Some(t), d);
            }
        }
    }
    best
}

fn pixel(frame: &Frame, col: usize, row: usize) -> [u8; 3] {
    frame[row * WIDTH + col]
}

/// Columns of every pixel showing a vehicle of type `t`.
fn columns_of(frame: &Frame, t: VehicleType) -> Vec<usize> {
    (0..FRAME_PIXELS)
        .filter(|&k| kind_of(frame[k]) == Some(t))
        .map(|k| k % WIDTH)
        .collect()
}

fn at(frame: &Frame, s: &Scene, x: f64, y: f64, z: f64) -> [u8; 3] {
    let (c, r) = project(s, x, y, z).expect("point in view");
    pixel(frame, c as usize, r as usize)
}

#[test]
fn a_stopped_car_ten_metres_ahead_covers_the_image_centre() {
    let mut s = scene(300.0, Phase::Green);
    let mut r = Renderer::new();
    let (col, row) = (WIDTH / 2, HEIGHT / 2);
    assert_eq!(kind_of(pixel(r.render(&s), col, row)), None);
    s.add(VehicleType::C, EGO_LANE, 300.0 + 10.0 + 4.5, true);
    let frame = r.render(&s);
    assert_eq!(kind_of(pixel(frame, col, row)), Some(VehicleType::C));
    assert!(r.object_at(col, row));
}

#[test]
fn an_empty_road_shows_nothing_but_road_and_sky() {
    let mut s = scene(100.0, Phase::Red);
    s.scenery = false;
    let mut r = Renderer::new();
    let frame = *r.render(&s);
    assert!((0..FRAME_PIXELS).all(|k| !r.object_at(k % WIDTH, k / WIDTH)));
    for row in 0..HORIZON_ROW {
        let p = pixel(&frame, 0, row);
        assert!(p[2] > p[0], "sky row {row} is {p:?}");
        assert!(
            (0..WIDTH).all(|c| pixel(&frame, c, row) == p),
            "sky row {row}"
        );
    }
    // Below the horizon only asphalt, paint, concrete and grass: greys, or green-dominant
    // (the two rows nearest the horizon are mostly haze).
    for (k, px) in frame.iter().enumerate().skip((HORIZON_ROW + 2) * WIDTH) {
        let [r, g, b] = px.map(i32::from);
        let grey = (r - g).abs() < 14 && (g - b).abs() < 14;
        let grass = g > r && g > b;
        let paint = r >= g && g >= b; // yellow and white paint over asphalt

        assert!(grey || grass || paint, "ground pixel {k}: {px:?}");
        assert_eq!(kind_of(*px), None, "ground pixel {k}: {px:?}");
    }
    // The bottom centre is asphalt (the ego's own lane).
    let [pr, pg, pb] = pixel(&frame, WIDTH / 2, HEIGHT - 1).map(i32::from);
    assert!(pr < 100 && (pr - pg).abs() < 6 && (pg - pb).abs() < 8);
    // A vehicle beyond the far plane changes nothing.
    let mut far = s.clone();
    far.add(
        VehicleType::F,
        EGO_LANE,
        s.eye().0 + FAR as f64 + 10.0,
        false,
    );
    assert_eq!(*Renderer::new().render(&far), frame);
    // Scenery adds objects beside the road, never a vehicle colour or anything on it.
    s.scenery = true;
    let with = *r.render(&s);
    assert!((0..FRAME_PIXELS).any(|k| r.object_at(k % WIDTH, k / WIDTH)));
    assert!(with.iter().all(|&p| kind_of(p).is_none()));
    // The road 30 m ahead looks the same with scenery: nothing stands on it.
    let ahead = s.eye().0 + 30.0;
    let (left, row) = project(&s, ahead, 0.0, 0.0).expect("in view");
    let (right, _) = project(&s, ahead, s.road.width(), 0.0).expect("in view");
    let k = row as usize * WIDTH;
    let road = k + left.max(0.0) as usize + 1..k + (right as usize).min(WIDTH);
    assert_eq!(with[road.clone()], frame[road]);
}

#[test]
fn the_lit_lamp_follows_the_phase() {
    let sl = road().stop_line;
    let mut frames = Vec::new();
    for phase in [Phase::Red, Phase::Yellow, Phase::Green] {
        let s = scene(sl - 25.0, phase);
        let y = s.road.lane_centre(EGO_LANE);
        let frame = *Renderer::new().render(&s);
        let lamps: Vec<[u8; 3]> = LAMP_HEIGHTS
            .iter()
            .map(|&z| at(&frame, &s, sl - 0.01, y, z))
            .collect();
        frames.push((phase, frame, lamps));
    }
    let bright = |p: [u8; 3]| p.iter().map(|&c| c as u32).max().unwrap_or(0) > 200;
    for (phase, _, lamps) in &frames {
        let lit = match phase {
            Phase::Red => 0,
            Phase::Yellow => 1,
            Phase::Green => 2,
        };
        for (n, &p) in lamps.iter().enumerate() {
            assert_eq!(bright(p), n == lit, "{phase:?} lamp {n}: {p:?}");
        }
        let [r, g, b] = lamps[lit].map(i32::from);
        match phase {
            Phase::Red => assert!(r > 200 && g < 100 && b < 100, "{:?}", lamps[lit]),
            Phase::Yellow => assert!(r > 200 && g > 150 && b < 100, "{:?}", lamps[lit]),
            Phase::Green => assert!(g > 200 && r < 100, "{:?}", lamps[lit]),
        }
    }
    // Only the signal heads change between phases: nothing below the lowest lamp.
    let s = scene(sl - 25.0, Phase::Red);
    let (_, low) = project(&s, sl, 0.0, LAMP_HEIGHTS[2] - 0.5).expect("in view");
    let (a, b) = (&frames[0].1, &frames[2].1);
    let changed: Vec<usize> = (0..FRAME_PIXELS).filter(|&k| a[k] != b[k]).collect();
    assert!(
        changed.len() >= 2 * s.road.lanes,
        "{} pixels",
        changed.len()
    );
    assert!(changed.iter().all(|&k| ((k / WIDTH) as f32) < low));
}

#[test]
fn a_car_in_the_left_lane_is_left_of_centre() {
    for (lane, left) in [(EGO_LANE - 1, true), (EGO_LANE + 1, false)] {
        let mut s = scene(200.0, Phase::Green);
        s.add(VehicleType::B, lane, 200.0 + 20.0, false);
        let cols = columns_of(Renderer::new().render(&s), VehicleType::B);
        assert!(cols.len() > 50, "lane {lane}: {} pixels", cols.len());
        let centre = WIDTH / 2;
        assert!(cols.iter().all(|&c| (c < centre) == left), "lane {lane}");
    }
}

#[test]
fn the_nearer_of_two_overlapping_vehicles_hides_the_other() {
    let road_cfg = road();
    let len = road_cfg.vehicle_length;
    let (near_rear, far_rear) = (300.0 + 12.0, 300.0 + 25.0);
    let mut one = scene(300.0, Phase::Green);
    one.add(VehicleType::C, EGO_LANE, near_rear + len, false)
        .add(VehicleType::F, EGO_LANE, far_rear + len, false);
    let mut other = scene(300.0, Phase::Green);
    other
        .add(VehicleType::F, EGO_LANE, far_rear + len, false)
        .add(VehicleType::C, EGO_LANE, near_rear + len, false);
    let frame = *Renderer::new().render(&one);
    assert_eq!(*Renderer::new().render(&other), frame, "draw order matters");
    let y = one.road.lane_centre(EGO_LANE);
    // Low down both are in line: the car wins; above the car's roof the truck shows.
    let low = at(&frame, &one, far_rear, y + 0.3, 0.5);
    assert_eq!(kind_of(low), Some(VehicleType::C), "{low:?}");
    let high = at(&frame, &one, far_rear, y + 0.3, 2.8);
    assert_eq!(kind_of(high), Some(VehicleType::F), "{high:?}");
    assert!(!columns_of(&frame, VehicleType::F).is_empty());
}

#[test]
fn a_vehicle_beside_the_ego_is_clipped_at_the_near_plane() {
    let mut s = scene(300.0, Phase::Green);
    s.add(VehicleType::A, EGO_LANE - 1, 302.5, false);
    let cols = columns_of(Renderer::new().render(&s), VehicleType::A);
    assert!(cols.len() > 500 && cols.iter().all(|&c| c < WIDTH / 2));
    assert!(cols.contains(&0), "it reaches the left edge");
}

/// The bytes of `Scene::reference()` rendered and resized; web/tests/camera.rs asserts the
/// same value in the browser. Change both together, and only for a deliberate change.
pub const GOLDEN: &str = "eb4778933c9c5296";

#[test]
fn the_reference_frame_has_its_golden_digest() {
    assert_eq!(reference_digest().hex(), GOLDEN);
}

#[test]
fn resize_averages_each_four_by_two_block() {
    let mut frame = [[0u8; 3]; FRAME_PIXELS];
    for (k, p) in frame.iter_mut().enumerate() {
        let (c, r) = (k % WIDTH, k / WIDTH);
        // Block (0, 0): values 0..8 in red; elsewhere a constant.
        *p = if c < 4 && r < 2 {
            [(c + 4 * r) as u8, 10, 200]
        } else {
            [7, 10, 200]
        };
    }
    let mut input = [0u8; 3 * INPUT_PLANE];
    preprocess::resize(&frame, &mut input);
    // (0 + 1 + ... + 7) / 8 = 3.5 rounds to 4.
    assert_eq!(input[0], 4);
    assert_eq!(input[1], 7);
    assert!(input[INPUT_PLANE..2 * INPUT_PLANE].iter().all(|&g| g == 10));
    assert!(input[2 * INPUT_PLANE..].iter().all(|&b| b == 200));
}
