//! The paper's rule-based lane change for the IDM and Graph egos: change lanes when the
//! front gap has been under 5 m for over 3 s accumulated and the target speed exceeds the
//! leader's speed, to the adjacent lane with the larger front gap whose side gaps are safe.

use crate::ego::sensors::Perception;
use crate::world::{DT, Lanes, Place, STOPPED, Side, World, gaps_in_lane, nearest_ahead};

/// Front gap under which time accumulates, m.
pub const CLOSE_GAP: f64 = 5.0;
/// Accumulated time that triggers a change, s.
pub const PATIENCE: f64 = 3.0;

/// The rule's state: time accumulated behind a close leader.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LaneChangeRule {
    pub accumulated: f64,
}

impl LaneChangeRule {
    /// Called every physics step; returns the side to change to, if the rule fires.
    /// A side is safe when both new gaps are at least the ego's s0 + 2 m, its side warning is
    /// off, the ego is moving and outside the no-change zone before the stop line.
    pub fn update(&mut self, world: &World, p: &Perception, v_target: f64) -> Option<Side> {
        if p.radar.d_f < CLOSE_GAP {
            self.accumulated += DT;
        }
        let me = world.ego_vehicle()?;
        let road = world.road();
        if self.accumulated <= PATIENCE
            || v_target <= p.radar.v_f
            || me.target.is_some()
            || p.v < STOPPED
            || me.x >= road.stop_line - road.no_change_zone
        {
            return None;
        }
        let i = world.vehicles().iter().position(|v| v.id == me.id)?;
        let min_gap = world.config().ego.idm_s0 + 2.0;
        let len = road.vehicle_length;
        let front_gap = |lane: usize| {
            nearest_ahead(world.vehicles(), Lanes::one(lane), Place::Vehicle(i))
                .map_or(f64::INFINITY, |j| world.vehicles()[j].x - len - me.x)
        };
        let candidates = [(Side::Left, p.warnings.w_l), (Side::Right, p.warnings.w_r)];
        let best = candidates
            .into_iter()
            .filter(|&(_, warned)| !warned)
            .filter_map(|(side, _)| side.of(me.lane, road.lanes).map(|l| (side, l)))
            .filter(|&(_, l)| gaps_in_lane(world.vehicles(), i, l, len) >= min_gap)
            .max_by(|a, b| front_gap(a.1).total_cmp(&front_gap(b.1)))?;
        self.accumulated = 0.0;
        Some(best.0)
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::config::{InitialVehicle, WorldConfig};
    use crate::ego::sensors::perceive;
    use crate::world::{EgoCommand, EgoEntry};

    /// The ego (lane 2, 2 m/s, just entered) 4 m behind a pinned 1 m/s car, plus `others`
    /// as (lane, x, v).
    fn close_behind(others: &[(usize, f64, f64)]) -> World {
        let mut cfg = WorldConfig::default();
        cfg.traffic.demand = vec![0.0; 5];
        cfg.traffic.warmup = 0.0;
        let cars = std::iter::once(&(2, 4.5 + 4.0, 1.0)).chain(others);
        for &(lane, x, v) in cars {
            cfg.initial.push(InitialVehicle {
                kind: crate::world::VehicleType::C,
                lane,
                x,
                v,
                lane_changes: false,
            });
        }
        let entry = EgoEntry {
            cycle_second: 0.0,
            speed: 2.0,
        };
        let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        w.step(&EgoCommand::default());
        w
    }

    /// Calls the rule on a frozen world until it fires; the number of calls, and the side.
    fn fire(world: &World, rule: &mut LaneChangeRule, v_target: f64) -> Option<(usize, Side)> {
        let p = perceive(world).unwrap();
        assert!(p.radar.d_f < CLOSE_GAP, "d_f = {}", p.radar.d_f);
        (1..=400).find_map(|k| rule.update(world, &p, v_target).map(|s| (k, s)))
    }

    #[test]
    fn fires_once_the_close_time_exceeds_three_seconds_then_restarts() {
        let w = close_behind(&[(1, 40.0, 5.0)]);
        let mut rule = LaneChangeRule::default();
        let (calls, side) = fire(&w, &mut rule, 13.9).expect("the rule never fired");
        // 3 s of 0.02 s steps is 150 calls; it fires on the first one past 3 s.
        assert!((150..=152).contains(&calls), "fired after {calls} steps");
        // Lane 1 has a car 40 m ahead, lane 3 none: the larger front gap is to the right.
        assert_eq!(side, Side::Right);
        assert_eq!(rule.accumulated, 0.0);
        let (again, _) = fire(&w, &mut rule, 13.9).unwrap();
        assert!((150..=152).contains(&again));
    }

    #[test]
    fn a_warned_or_tight_side_is_never_chosen() {
        // Lane 3 has a car alongside (side gap 0, warning on): only the left is possible.
        let w = close_behind(&[(3, 2.0, 2.0)]);
        let (_, side) = fire(&w, &mut LaneChangeRule::default(), 13.9).unwrap();
        assert_eq!(side, Side::Left);
        // Both sides blocked: the timer runs but no change is ever proposed.
        let w = close_behind(&[(3, 2.0, 2.0), (1, 1.0, 2.0)]);
        let mut rule = LaneChangeRule::default();
        assert_eq!(fire(&w, &mut rule, 13.9), None);
        assert!(rule.accumulated > PATIENCE);
    }

    #[test]
    fn no_change_when_the_leader_is_not_slower_than_the_target() {
        let w = close_behind(&[]);
        assert_eq!(fire(&w, &mut LaneChangeRule::default(), 1.0), None);
    }
}
