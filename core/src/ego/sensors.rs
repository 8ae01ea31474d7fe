//! The ego's sensors: three radars, the warnings built on them, V2I SPaT and OBD, and the
//! 13-value observation vector with its scales.

use serde::{Deserialize, Serialize};

use crate::config::WorldConfig;
use crate::error::{Error, Result};
use crate::world::{Kind, Lanes, Phase, Place, Vehicle, World, neighbours};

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
    /// 100 when there is none within range or no lane). Not the paper's d_r, which is
    /// [`Perception::d_r`], the distance to the stop line.
    pub gap_left: f64,
    pub gap_right: f64,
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

/// Names of the vector's entries, in order.
pub const OBS_NAMES: [&str; OBS_LEN] = [
    "t_g", "t_y", "t_r", "w_f", "w_l", "w_r", "w_c", "d_r", "d_f", "v_f", "v", "a", "lane",
];

/// How the 13 raw values are brought to about [0, 1]: `(raw + offset) / scale`, entry by
/// entry in vector order. The scales are the world's own figures (phase durations, stop
/// line, radar range, speed limit, acceleration range, lanes), so a network trained in one
/// world is fed correctly there, and [`ObsScaling::check_fits`] refuses to feed it another.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObsScaling {
    pub offsets: [f32; OBS_LEN],
    pub scales: [f32; OBS_LEN],
}

impl ObsScaling {
    /// The scaling of `cfg`'s world. Each figure is rounded to a thousandth of its unit (a
    /// scale needs no finer grain), which keeps the default world's speed limit at the
    /// 13.889 m/s that networks trained before the scaling was derived were fed with.
    pub fn for_world(cfg: &WorldConfig) -> Self {
        let (s, road, ego) = (&cfg.signal, &cfg.road, &cfg.ego);
        let figure = |x: f64| ((x * 1000.0).round() / 1000.0) as f32;
        let limit = figure(road.speed_limit);
        let mut offsets = [0.0; OBS_LEN];
        // Acceleration is shifted by the emergency deceleration, so [-eb, a_max] maps to [0, 1].
        offsets[11] = figure(ego.eb_decel);
        Self {
            offsets,
            scales: [
                figure(s.green),
                figure(s.yellow),
                // t_r counts down the red and the all-red that follows it.
                figure(s.red + s.all_red),
                1.0,
                1.0,
                1.0,
                1.0,
                figure(road.stop_line),
                figure(RADAR_RANGE),
                limit,
                limit,
                figure(ego.max_accel + ego.eb_decel),
                // Lane indices 0..lanes; a one-lane road keeps its 0.
                road.lanes.saturating_sub(1).max(1) as f32,
            ],
        }
    }

    /// The scaled observation vector of `p`.
    pub fn apply(&self, p: &Perception) -> [f32; OBS_LEN] {
        let raw = p.raw();
        std::array::from_fn(|k| (raw[k] as f32 + self.offsets[k]) / self.scales[k])
    }

    /// Ok when a network trained with `self` may be fed from a world scaled as `world`;
    /// otherwise an error naming the first entry that differs.
    pub fn check_fits(&self, world: &ObsScaling) -> Result<()> {
        let pairs = |s: &ObsScaling| std::iter::zip(s.offsets, s.scales);
        for ((name, mine), theirs) in OBS_NAMES.iter().zip(pairs(self)).zip(pairs(world)) {
            if mine != theirs {
                return Err(Error::Weights(format!(
                    "the network was trained for another world: its observation {name} is \
                     (x + {}) / {}, this world's is (x + {}) / {} (see ObsScaling::for_world)",
                    mine.0, mine.1, theirs.0, theirs.1
                )));
            }
        }
        Ok(())
    }
}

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
        // The nearest vehicles ahead and behind in the list are the nearest in x.
        let near = neighbours(world.vehicles(), Lanes::one(l), Place::Vehicle(i));
        let d = [near.ahead, near.behind]
            .into_iter()
            .flatten()
            .map(|j| bumper_gap(me, &world.vehicles()[j], len))
            .fold(RADAR_RANGE, f64::min);
        (d, true)
    };
    let (gap_left, has_left) = side(lane.checked_sub(1));
    let (gap_right, has_right) = side((lane + 1 < lanes).then_some(lane + 1));
    Radar {
        d_f,
        v_f,
        gap_left,
        gap_right,
        has_left,
        has_right,
    }
}

/// Warnings from the radars; `collided` is the world's collision flag for the ego.
pub fn warnings(radar: &Radar, v: f64, collided: bool) -> Warnings {
    Warnings {
        w_f: radar.d_f <= forward_warning_distance(v, radar.v_f),
        w_l: radar.has_left && radar.gap_left <= SIDE_WARNING,
        w_r: radar.has_right && radar.gap_right <= SIDE_WARNING,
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
                kind: crate::world::VehicleType::C,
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
        assert!(!r.has_left && r.gap_left == RADAR_RANGE);
        assert!(
            r.has_right && r.gap_right == 0.0,
            "overlapping gives 0, got {}",
            r.gap_right
        );
        let (w, i) = scene((2, 100.0, 10.0), &[(1, 114.5, 5.0), (3, 80.0, 5.0)]);
        let r = radar(&w, i);
        assert_eq!((r.gap_left, r.gap_right), (10.0, 15.5));
    }

    #[test]
    fn warnings_follow_their_thresholds() {
        // v = 10, v_f = 4: W_d = 3 + 36 / 6 = 9 m.
        assert_eq!(forward_warning_distance(10.0, 4.0), 9.0);
        assert_eq!(forward_warning_distance(4.0, 10.0), 3.0);
        let base = Radar {
            d_f: 9.0,
            v_f: 4.0,
            gap_left: 2.0,
            gap_right: 2.1,
            has_left: true,
            has_right: true,
        };
        let w = warnings(&base, 10.0, false);
        assert!(w.w_f && w.w_l && !w.w_r && !w.w_c);
        let w = warnings(&Radar { d_f: 9.01, ..base }, 10.0, true);
        assert!(!w.w_f && w.w_c);
        let no_lane = Radar {
            gap_left: 0.0,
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
                gap_left: 100.0,
                gap_right: 100.0,
                has_left: true,
                has_right: true,
            },
            warnings: Warnings::default(),
            d_r: 510.0,
            v: 13.889,
            a: 3.0,
            lane: 4,
        };
        let scaling = ObsScaling::for_world(&WorldConfig::default());
        let v = scaling.apply(&p);
        assert_eq!(v.len(), OBS_LEN);
        assert_eq!(&v[..3], &[0.0, 0.0, 1.0]);
        for (k, x) in v.iter().enumerate() {
            assert!((0.0..=1.0 + 1e-6).contains(x), "{} = {x}", OBS_NAMES[k]);
        }
        assert_eq!(scaling.apply(&Perception { a: -5.0, ..p })[11], 0.0);
    }

    #[test]
    fn the_default_world_keeps_the_scaling_early_networks_were_trained_with() {
        let legacy = ObsScaling {
            offsets: [
                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0,
            ],
            scales: [
                20.0, 3.0, 41.0, 1.0, 1.0, 1.0, 1.0, 510.0, 100.0, 13.889, 13.889, 8.0, 4.0,
            ],
        };
        assert_eq!(ObsScaling::for_world(&WorldConfig::default()), legacy);
    }

    #[test]
    fn a_network_scaled_for_another_signal_plan_does_not_fit() {
        let default = ObsScaling::for_world(&WorldConfig::default());
        default.check_fits(&default).unwrap();
        let mut cfg = WorldConfig::default();
        cfg.signal.green = 30.0;
        let err = default
            .check_fits(&ObsScaling::for_world(&cfg))
            .unwrap_err()
            .to_string();
        assert!(err.contains("t_g") && err.contains("30"), "{err}");
        cfg = WorldConfig::default();
        cfg.road.stop_line = 300.0;
        let err = default
            .check_fits(&ObsScaling::for_world(&cfg))
            .unwrap_err();
        assert!(err.to_string().contains("d_r"), "{err}");
    }
}
