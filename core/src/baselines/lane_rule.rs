//! The paper's rule-based lane change for the IDM and Graph egos: change lanes when the
//! front gap has been under 5 m for over 3 s accumulated and the target speed exceeds the
//! leader's speed, to the adjacent lane with the larger front gap whose side gaps are safe.

use crate::ego::sensors::Perception;
use crate::world::{DT, STOPPED, Side, World, gaps_in_lane};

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
            world.vehicles()[..i]
                .iter()
                .rev()
                .find(|o| o.in_lane(lane))
                .map_or(f64::INFINITY, |o| o.x - len - me.x)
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
