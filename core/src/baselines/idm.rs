//! The IDM baseline: the ego driven by its IDM (a = 3, b = 3, s0 = 2, T = 1.5, v_tar = the
//! speed limit) at every physics step, stopping for yellow/red like background vehicles,
//! with the rule-based lane change and the vehicle's emergency brake.

use super::LaneChangeRule;
use crate::ego::sensors::{Perception, RADAR_RANGE, perceive};
use crate::error::Result;
use crate::policy::Policy;
use crate::world::{EgoCommand, Idm, SignalCommit, World, signal_commit};

/// Emergency-brake trigger: d_f < v^2 / (2 * eb) + 2 m (the hybrid agent's rule (1), also
/// fitted to the baselines so that every policy has the same emergency brake).
pub fn emergency(p: &Perception, eb_decel: f64) -> bool {
    p.radar.d_f < p.v * p.v / (2.0 * eb_decel) + 2.0
}

/// IDM toward the radar's front vehicle and, when committed to stopping, the stop line.
pub fn idm_accel(idm: &Idm, p: &Perception, commit: SignalCommit) -> f64 {
    let mut a = if p.radar.d_f < RADAR_RANGE {
        idm.interact(p.v, p.radar.v_f, p.radar.d_f)
    } else {
        idm.free(p.v)
    };
    if commit == SignalCommit::Stop && p.d_r > 0.0 && p.d_r <= RADAR_RANGE {
        a = a.min(idm.interact(p.v, 0.0, p.d_r));
    }
    a
}

/// `accel`, never above the ego IDM's toward a radar leader (none in range: unchanged).
/// GBTPA's car-following guard over its plan, and the hybrid agent's over its learned
/// action (docs/agent.md says why the agent needs it).
pub fn follow_guard(accel: f64, idm: &Idm, p: &Perception) -> f64 {
    if p.radar.d_f < RADAR_RANGE {
        accel.min(idm.interact(p.v, p.radar.v_f, p.radar.d_f))
    } else {
        accel
    }
}

/// What the rule-driven baselines share around their longitudinal law: signal obedience
/// (the stop-or-go commitment), the rule-based lane change and the emergency brake.
#[derive(Debug, Clone, Default)]
pub struct BaselineRules {
    commit: SignalCommit,
    lane_rule: LaneChangeRule,
}

impl BaselineRules {
    /// The command for this step, with the acceleration from `accel(perception, the ego's
    /// IDM, the signal commitment)`; the default command while the ego is off the road.
    pub fn command(
        &mut self,
        world: &World,
        accel: impl FnOnce(&Perception, &Idm, SignalCommit) -> f64,
    ) -> EgoCommand {
        let Some(p) = perceive(world) else {
            return EgoCommand::default();
        };
        let idm = world.ego_idm();
        self.commit = signal_commit(self.commit, p.phase, p.d_r, idm.stopping_distance(p.v));
        let lane_change = self.lane_rule.update(world, &p, idm.v_tar);
        EgoCommand {
            accel: accel(&p, &idm, self.commit),
            lane_change,
            emergency: emergency(&p, world.config().ego.eb_decel),
        }
    }
}

/// The IDM-driven ego.
#[derive(Debug, Clone, Default)]
pub struct IdmPolicy {
    rules: BaselineRules,
}

impl IdmPolicy {
    pub fn new() -> Self {
        Self::default()
    }
}

impl Policy for IdmPolicy {
    fn name(&self) -> &'static str {
        "idm"
    }

    fn act(&mut self, world: &World) -> Result<EgoCommand> {
        Ok(self
            .rules
            .command(world, |p, idm, commit| idm_accel(idm, p, commit)))
    }
}
