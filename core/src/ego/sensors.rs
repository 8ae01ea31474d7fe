//! The ego's sensors: three radars, the warnings built on them, V2I SPaT and OBD, and the
//! 13-value observation vector with its scales.

use crate::world::{Kind, Phase, Vehicle, World};

/// Radar range, m.
pub const RADAR_RANGE: f64 = 100.0;
/// Side-warning threshold W_l = W_r, m.
pub const SIDE_WARNING: f64 = 2.0;
/// Deceleration in the forward-warning distance, m/s^2.
pub const WARNING_DECEL: f64 = 3.0;
/// Length of the observation vector.
pub const OBS_LEN: usize = 13;

/// What the three radars measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radar {
    /// Bumper gap and speed of the nearest vehicle ahead in the ego's lane(s); 100 m and
    /// the speed limit when there is none within range.
    pub d_f: f64,
    pub v_f: f64,
    /// Smallest bumper gap to any vehicle in the left / right lane (0 when overlapping,
    /// 100 when there is none within range or no lane).
    pub d_l: f64,
    pub d_r: f64,
    pub has_left: bool,
    pub has_right: bool,
}

/// Warnings: forward, left, right, collision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Warnings {
    pub w_f: bool,
    pub w_l: bool,
    pub w_r: bool,
    pub w_c: bool,
}

/// Everything the ego perceives at one instant, unscaled (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perception {
    pub phase: Phase,
    /// Time left in the current phase, s.
    pub remaining: f64,
    pub radar: Radar,
    pub warnings: Warnings,
    /// Distance from the front bumper to the stop line, 0 after it.
    pub d_r: f64,
    pub v: f64,
    pub a: f64,
    pub lane: usize,
}

/// Divisors that bring each observation to about [0, 1], in vector order. Acceleration is
/// shifted by the EB deceleration first so [-5, 3] maps to [0, 1].
pub const OBS_SCALES: [f32; OBS_LEN] = [
    20.0, 3.0, 41.0, 1.0, 1.0, 1.0, 1.0, 510.0, 100.0, 13.889, 13.889, 8.0, 4.0,
];
/// Offsets added before scaling, in vector order.
pub const OBS_OFFSETS: [f32; OBS_LEN] = [
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0,
];
/// Names of the vector's entries, in order.
pub const OBS_NAMES: [&str; OBS_LEN] = [
    "t_g", "t_y", "t_r", "w_f", "w_l", "w_r", "w_c", "d_r", "d_f", "v_f", "v", "a", "lane",
];

/// The forward-warning distance W_d = 3 m + max(v - v_f, 0)^2 / (2 * 3 m/s^2).
pub fn forward_warning_distance(v: f64, v_f: f64) -> f64 {
    let dv = (v - v_f).max(0.0);
    3.0 + dv * dv / (2.0 * WARNING_DECEL)
}

/// Bumper gap between two vehicles along the road (0 when they overlap).
fn bumper_gap(a: &Vehicle, b: &Vehicle, len: f64) -> f64 {
    ((a.x - b.x).abs() - len).max(0.0)
}

/// Radars of the vehicle at index `i` of the world's vehicle list.
pub fn radar(world: &World, i: usize) -> Radar {
    let road = world.road();
    let (len, lanes, limit) = (road.vehicle_length, road.lanes, road.speed_limit);
    let me = &world.vehicles()[i];
    let (d_f, v_f) = match world.leader_of(i) {
        Some((gap, v, _)) if gap <= RADAR_RANGE => (gap.max(0.0), v),
        _ => (RADAR_RANGE, limit),
    };
    let lane = me.nearest_lane(road.lane_width);
    let side = |adjacent: Option<usize>| -> (f64, bool) {
        let Some(l) = adjacent else {
            return (RADAR_RANGE, false);
        };
        let d = world
            .vehicles()
            .iter()
            .enumerate()
            .filter(|&(j, o)| j != i && o.in_lane(l))
            .map(|(_, o)| bumper_gap(me, o, len))
            .fold(RADAR_RANGE, f64::min);
        (d, true)
    };
    let (d_l, has_left) = side(lane.checked_sub(1));
    let (d_r, has_right) = side((lane + 1 < lanes).then_some(lane + 1));
    Radar {
        d_f,
        v_f,
        d_l,
        d_r,
        has_left,
        has_right,
    }
}

/// Warnings from the radars; `collided` is the world's collision flag for the ego.
pub fn warnings(radar: &Radar, v: f64, collided: bool) -> Warnings {
    Warnings {
        w_f: radar.d_f <= forward_warning_distance(v, radar.v_f),
        w_l: radar.has_left && radar.d_l <= SIDE_WARNING,
        w_r: radar.has_right && radar.d_r <= SIDE_WARNING,
        w_c: collided,
    }
}

/// What the ego perceives now, or None before it has entered or after it has left.
pub fn perceive(world: &World) -> Option<Perception> {
    let i = world.vehicles().iter().position(|v| v.kind == Kind::Ego)?;
    let me = &world.vehicles()[i];
    let radar = radar(world, i);
    let collided = world.ego_run().is_some_and(|r| r.collisions > 0);
    let spat = world.spat();
    Some(Perception {
        phase: spat.phase,
        remaining: spat.remaining,
        warnings: warnings(&radar, me.v, collided),
        radar,
        d_r: (world.road().stop_line - me.x).max(0.0),
        v: me.v,
        a: me.a,
        lane: me.nearest_lane(world.road().lane_width),
    })
}

impl Perception {
    /// The 13 raw values in the order t_g, t_y, t_r, w_f, w_l, w_r, w_c, d_r, d_f, v_f, v,
    /// a, lane.
    pub fn raw(&self) -> [f64; OBS_LEN] {
        let t = |p: Phase| if self.phase == p { self.remaining } else { 0.0 };
        let b = |w: bool| f64::from(u8::from(w));
        let w = &self.warnings;
        [
            t(Phase::Green),
            t(Phase::Yellow),
            t(Phase::Red),
            b(w.w_f),
            b(w.w_l),
            b(w.w_r),
            b(w.w_c),
            self.d_r,
            self.radar.d_f,
            self.radar.v_f,
            self.v,
            self.a,
            self.lane as f64,
        ]
    }

    /// The observation vector scaled with [`OBS_OFFSETS`] and [`OBS_SCALES`].
    pub fn vector(&self) -> [f32; OBS_LEN] {
        let raw = self.raw();
        std::array::from_fn(|k| (raw[k] as f32 + OBS_OFFSETS[k]) / OBS_SCALES[k])
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::config::{InitialVehicle, WorldConfig};

    /// A world with vehicle id 1 (the "sensor carrier") at (lane, x, v) and others around.
    fn scene(me: (usize, f64, f64), others: &[(usize, f64, f64)]) -> (World, usize) {
        let mut cfg = WorldConfig::default();
        cfg.traffic.demand = vec![0.0; 5];
        for &(lane, x, v) in std::iter::once(&me).chain(others) {
            cfg.initial.push(InitialVehicle {
                kind: "C".into(),
                lane,
                x,
                v,
                lane_changes: false,
            });
        }
        let w = World::new(&cfg, None, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        let i = w.vehicles().iter().position(|v| v.id == 1).unwrap();
        (w, i)
    }

    #[test]
    fn front_radar_sees_the_nearest_vehicle_ahead_within_range() {
        let (w, i) = scene(
            (2, 100.0, 10.0),
            &[(2, 124.5, 5.0), (2, 160.0, 1.0), (1, 110.0, 3.0)],
        );
        let r = radar(&w, i);
        assert_eq!((r.d_f, r.v_f), (20.0, 5.0));
        let (w, i) = scene((2, 100.0, 10.0), &[(2, 205.0, 5.0)]);
        let r = radar(&w, i);
        assert_eq!((r.d_f, r.v_f), (RADAR_RANGE, w.road().speed_limit));
    }

    #[test]
    fn side_radars_measure_bumper_gaps_and_missing_lanes() {
        let (w, i) = scene((0, 100.0, 10.0), &[(1, 102.0, 5.0), (1, 150.0, 5.0)]);
        let r = radar(&w, i);
        assert!(!r.has_left && r.d_l == RADAR_RANGE);
        assert!(
            r.has_right && r.d_r == 0.0,
            "overlapping gives 0, got {}",
            r.d_r
        );
        let (w, i) = scene((2, 100.0, 10.0), &[(1, 114.5, 5.0), (3, 80.0, 5.0)]);
        let r = radar(&w, i);
        assert_eq!((r.d_l, r.d_r), (10.0, 15.5));
    }

    #[test]
    fn warnings_follow_their_thresholds() {
        // v = 10, v_f = 4: W_d = 3 + 36 / 6 = 9 m.
        assert_eq!(forward_warning_distance(10.0, 4.0), 9.0);
        assert_eq!(forward_warning_distance(4.0, 10.0), 3.0);
        let base = Radar {
            d_f: 9.0,
            v_f: 4.0,
            d_l: 2.0,
            d_r: 2.1,
            has_left: true,
            has_right: true,
        };
        let w = warnings(&base, 10.0, false);
        assert!(w.w_f && w.w_l && !w.w_r && !w.w_c);
        let w = warnings(&Radar { d_f: 9.01, ..base }, 10.0, true);
        assert!(!w.w_f && w.w_c);
        let no_lane = Radar {
            d_l: 0.0,
            has_left: false,
            ..base
        };
        assert!(!warnings(&no_lane, 10.0, false).w_l);
    }

    #[test]
    fn observation_vector_is_scaled_to_about_unit_range() {
        let p = Perception {
            phase: Phase::Red,
            remaining: 41.0,
            radar: Radar {
                d_f: 100.0,
                v_f: 13.889,
                d_l: 100.0,
                d_r: 100.0,
                has_left: true,
                has_right: true,
            },
            warnings: Warnings::default(),
            d_r: 510.0,
            v: 13.889,
            a: 3.0,
            lane: 4,
        };
        let v = p.vector();
        assert_eq!(v.len(), OBS_LEN);
        assert_eq!(&v[..3], &[0.0, 0.0, 1.0]);
        for (k, x) in v.iter().enumerate() {
            assert!((0.0..=1.0 + 1e-6).contains(x), "{} = {x}", OBS_NAMES[k]);
        }
        assert_eq!(Perception { a: -5.0, ..p }.vector()[11], 0.0);
    }
}
