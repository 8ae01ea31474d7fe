//! The safety-based rules (the paper's Algorithm 1) on the decision manager's output, plus
//! one guard the paper leaves implicit (no braking into the yellow dilemma).
//!
//! - w_f: the longitudinal command becomes the emergency brake.
//! - A lane change toward a side whose warning is set, into no lane, or within the no-change
//!   zone before the stop line (30 m, and anywhere past the line) is cancelled. Two more
//!   cancellations close holes the paper's rules leave: a change that would still be under
//!   way when the ego reaches the stop-in-red trigger area (the world allows no braking but
//!   EB during a change, so stop-in-red could not act), and one that would put the ego too
//!   close behind its new leader or its new follower too close behind it ([`TargetGaps`];
//!   the 2 m side warning alone lets the ego cut in 2.8 m behind a crawling car at 7 m/s).
//! - Yellow commitment: in yellow, an ego that still reaches the line before red at its
//!   current speed but can no longer stop before it at a_max (with [`YELLOW_MARGIN`]) must
//!   not brake: its deceleration is replaced by holding the speed. Without this, a learned
//!   policy that brakes late in yellow lands where it can neither clear nor stop, and stop-in-
//!   red would then carry it over the line on red. With it, W_SiR (which takes over only
//!   where the line is not reachable, always inside the trigger area) and this guard between
//!   them leave no yellow state from which a red entry follows (see docs/agent.md).
//! - Red glide cap: in red inside the trigger area, where only [`super::manager::StopRule::
//!   Arrival`] lets the learned policy drive, its acceleration is capped so that it still
//!   reaches the line after green ([`red_glide_cap`]).

use super::manager::{ARRIVAL_MARGIN, red_slack, trigger_distance};
use crate::ego::sensors::{Perception, forward_warning_distance};
use crate::world::{DT, EgoCommand, Phase, Side};

/// Slack on the stopping distance in the yellow guard, m. It exceeds what one physics step
/// can change the stopping margin by (at most 2 v dt, 0.56 m at the speed limit), so the
/// guard engages while stopping is still possible rather than one step too late.
pub const YELLOW_MARGIN: f64 = 1.0;

/// Why a lane change was cancelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CancelReason {
    /// The road has no lane on that side.
    NoLane,
    /// Within the no-change zone before the stop line, or past the line.
    NearStopLine,
    /// The change would not be done before the ego reaches the stop-in-red trigger area.
    UnfinishedBeforeTrigger,
    /// The side radar's warning (gap <= 2 m) is set.
    Warned,
    /// The gap to the new leader or follower is under its forward warning distance.
    Gap,
}

/// The vehicles the ego would have ahead and behind in the target lane, as (bumper gap,
/// speed); None when there is none within radar range.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TargetGaps {
    pub lead: Option<(f64, f64)>,
    pub follow: Option<(f64, f64)>,
}

impl TargetGaps {
    /// True when changing now would set a forward warning or the emergency brake: the
    /// ego's on the new leader (gap <= W_d(v, v_lead), or under the EB distance
    /// v^2 / (2 eb) + 2 m), or the new follower's on the ego (gap <= W_d(v_follow, v)).
    pub fn too_close(&self, v: f64, eb_decel: f64) -> bool {
        let lead = self.lead.is_some_and(|(gap, v_lead)| {
            gap <= forward_warning_distance(v, v_lead) || gap < v * v / (2.0 * eb_decel) + 2.0
        });
        let follow = self
            .follow
            .is_some_and(|(gap, v_follow)| gap <= forward_warning_distance(v_follow, v));
        lead || follow
    }
}

/// What the safety rules changed in one command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Overrides {
    /// w_f replaced the longitudinal command by the emergency brake.
    pub forward_brake: bool,
    /// A lane change was cancelled.
    pub lane_change: Option<(Side, CancelReason)>,
    /// Braking in yellow was replaced by holding the speed.
    pub yellow_no_brake: bool,
    /// Accelerating in red was cut to [`red_glide_cap`].
    pub red_glide: bool,
}

impl Overrides {
    pub fn any(&self) -> bool {
        self.forward_brake || self.lane_change.is_some() || self.yellow_no_brake || self.red_glide
    }
}

/// Safety limits the rules need from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyParams {
    /// Ordinary |a| limit, m/s^2.
    pub max_accel: f64,
    /// Emergency-brake deceleration, m/s^2.
    pub eb_decel: f64,
    /// No lane changes at or under this distance before the stop line, m.
    pub no_change_zone: f64,
    /// Duration of a lane change (lane width / lateral speed), s.
    pub change_time: f64,
}

/// True when braking now could leave the ego unable to either clear or stop: yellow, the
/// line reachable before red at the current speed, and the stopping distance at `max_accel`
/// plus [`YELLOW_MARGIN`] beyond it.
pub fn must_go(p: &Perception, max_accel: f64) -> bool {
    p.phase == Phase::Yellow
        && p.d_r > 0.0
        && p.d_r <= p.v * p.remaining
        && p.v * p.v / (2.0 * max_accel) + YELLOW_MARGIN > p.d_r
}

/// The most the learned policy may accelerate in this physics step, in red inside the
/// trigger area, m/s^2; None elsewhere. A step at acceleration a cuts the ego's
/// [`red_slack`] by a dt (remaining - dt/2) (the world integrates at constant a), so the cap
/// spends half the slack beyond [`ARRIVAL_MARGIN`]: an ego let through with more than the
/// margin keeps more than the margin and never reaches the line in red.
pub fn red_glide_cap(p: &Perception) -> Option<f64> {
    let slack = red_slack(p)?;
    (p.d_r > 0.0 && p.d_r <= trigger_distance(p.v)).then(|| {
        let spare = (slack - ARRIVAL_MARGIN).max(0.0);
        // In red `remaining` is at least one step, so the divisor is at least dt^2.
        spare / (2.0 * DT * (p.remaining - DT / 2.0).max(DT / 2.0))
    })
}

/// Why a lane change toward `side` may not start now, if it may not. `target` describes the
/// lane on that side.
pub fn lane_change_blocked(
    p: &Perception,
    side: Side,
    target: &TargetGaps,
    params: &SafetyParams,
) -> Option<CancelReason> {
    let (exists, warned) = match side {
        Side::Left => (p.radar.has_left, p.warnings.w_l),
        Side::Right => (p.radar.has_right, p.warnings.w_r),
    };
    if !exists {
        Some(CancelReason::NoLane)
    } else if p.d_r <= params.no_change_zone {
        Some(CancelReason::NearStopLine)
    } else if p.d_r - p.v * params.change_time <= trigger_distance(p.v) {
        Some(CancelReason::UnfinishedBeforeTrigger)
    } else if warned {
        Some(CancelReason::Warned)
    } else if target.too_close(p.v, params.eb_decel) {
        Some(CancelReason::Gap)
    } else {
        None
    }
}

/// Algorithm 1 (and the yellow guard and red glide cap) on `cmd`, with `target` the gaps in
/// the lane a requested change would enter. The yellow guard and the cap apply to the
/// learned policy's own command only (`learned`); the rules' IDM never brakes into the
/// dilemma and never drives in red toward an arrival before green.
/// An override is reported only when it changes what the ego does: w_f on an ego standing
/// still with a non-positive command leaves it standing either way.
pub fn apply(
    mut cmd: EgoCommand,
    p: &Perception,
    params: &SafetyParams,
    learned: bool,
    target: &TargetGaps,
) -> (EgoCommand, Overrides) {
    let mut out = Overrides::default();
    if learned && !cmd.emergency && cmd.accel < 0.0 && must_go(p, params.max_accel) {
        cmd.accel = 0.0;
        out.yellow_no_brake = true;
    }
    if learned
        && !cmd.emergency
        && let Some(cap) = red_glide_cap(p)
        && cmd.accel > cap
    {
        cmd.accel = cap;
        out.red_glide = true;
    }
    if p.warnings.w_f && !cmd.emergency {
        out.forward_brake = !(p.v <= 0.0 && cmd.accel <= 0.0);
        cmd.emergency = true;
    }
    if let Some(side) = cmd.lane_change
        && let Some(reason) = lane_change_blocked(p, side, target, params)
    {
        cmd.lane_change = None;
        out.lane_change = Some((side, reason));
    }
    (cmd, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::manager::tests::perception;

    const PARAMS: SafetyParams = SafetyParams {
        max_accel: 3.0,
        eb_decel: 5.0,
        no_change_zone: 30.0,
        change_time: 2.0,
    };
    const OPEN: TargetGaps = TargetGaps {
        lead: None,
        follow: None,
    };

    fn accel(a: f64) -> EgoCommand {
        EgoCommand {
            accel: a,
            ..EgoCommand::default()
        }
    }

    fn change(side: Side) -> EgoCommand {
        EgoCommand {
            lane_change: Some(side),
            ..EgoCommand::default()
        }
    }

    #[test]
    fn forward_warning_replaces_the_longitudinal_command_by_the_emergency_brake() {
        let mut p = perception(Phase::Green, 10.0, 300.0, 8.0);
        let (cmd, o) = apply(accel(1.2), &p, &PARAMS, true, &OPEN);
        assert_eq!((cmd, o), (accel(1.2), Overrides::default()));
        p.warnings.w_f = true;
        let (cmd, o) = apply(accel(1.2), &p, &PARAMS, true, &OPEN);
        assert!(cmd.emergency && o.forward_brake && o.any());
        // Standing still, a non-positive command already keeps the ego where it is.
        p.v = 0.0;
        let (cmd, o) = apply(accel(-3.0), &p, &PARAMS, true, &OPEN);
        assert!(cmd.emergency && !o.any());
        let (_, o) = apply(accel(0.6), &p, &PARAMS, true, &OPEN);
        assert!(
            o.forward_brake,
            "pulling away into the leader is overridden"
        );
    }

    #[test]
    fn lane_changes_toward_a_warned_side_no_lane_or_near_the_line_are_cancelled() {
        let base = perception(Phase::Green, 10.0, 300.0, 8.0);
        assert_eq!(
            apply(change(Side::Left), &base, &PARAMS, true, &OPEN).1,
            Overrides::default()
        );

        let mut warned = base;
        warned.warnings.w_r = true;
        let (cmd, o) = apply(change(Side::Right), &warned, &PARAMS, true, &OPEN);
        assert_eq!(cmd.lane_change, None);
        assert_eq!(o.lane_change, Some((Side::Right, CancelReason::Warned)));
        // The other side's warning does not block.
        assert!(
            !apply(change(Side::Left), &warned, &PARAMS, true, &OPEN)
                .1
                .any()
        );

        let mut edge = base;
        edge.radar.has_left = false;
        let (cmd, o) = apply(change(Side::Left), &edge, &PARAMS, true, &OPEN);
        assert_eq!(
            (cmd.lane_change, o.lane_change),
            (None, Some((Side::Left, CancelReason::NoLane)))
        );

        for d_r in [30.0, 5.0, 0.0] {
            let near = perception(Phase::Green, 10.0, d_r, 8.0);
            let o = apply(change(Side::Left), &near, &PARAMS, true, &OPEN).1;
            assert_eq!(
                o.lane_change,
                Some((Side::Left, CancelReason::NearStopLine)),
                "{d_r}"
            );
        }
        // At 8 m/s the change covers 16 m and the trigger area starts 26 m out: a change
        // may start from 42 m on.
        let at = |d_r| {
            apply(
                change(Side::Left),
                &perception(Phase::Green, 10.0, d_r, 8.0),
                &PARAMS,
                true,
                &OPEN,
            )
            .1
        };
        let unfinished = Some((Side::Left, CancelReason::UnfinishedBeforeTrigger));
        assert_eq!(at(30.1).lane_change, unfinished);
        assert_eq!(at(42.0).lane_change, unfinished);
        assert!(!at(42.1).any());
        // A slow ego meets the 30 m zone first.
        let slow = perception(Phase::Green, 10.0, 30.1, 2.0);
        assert!(
            !apply(change(Side::Left), &slow, &PARAMS, true, &OPEN)
                .1
                .any()
        );
    }

    #[test]
    fn lane_changes_too_close_to_the_new_leader_or_follower_are_cancelled() {
        let p = perception(Phase::Green, 10.0, 300.0, 8.0);
        let cancelled = |target: TargetGaps| {
            apply(change(Side::Left), &p, &PARAMS, true, &target)
                .1
                .lane_change
        };
        let gap = Some((Side::Left, CancelReason::Gap));
        // v = 8 behind a crawler at 1 m/s: W_d = 3 + 49 / 6 = 11.2 m.
        assert_eq!(
            cancelled(TargetGaps {
                lead: Some((11.1, 1.0)),
                follow: None
            }),
            gap
        );
        assert_eq!(
            cancelled(TargetGaps {
                lead: Some((11.3, 1.0)),
                follow: None
            }),
            None
        );
        // A leader as fast as the ego still needs the EB distance: 64 / 10 + 2 = 8.4 m.
        assert_eq!(
            cancelled(TargetGaps {
                lead: Some((8.3, 8.0)),
                follow: None
            }),
            gap
        );
        assert_eq!(
            cancelled(TargetGaps {
                lead: Some((8.5, 8.0)),
                follow: None
            }),
            None
        );
        // A follower at 12 m/s closing on the ego at 8: W_d = 3 + 16 / 6 = 5.7 m.
        assert_eq!(
            cancelled(TargetGaps {
                lead: None,
                follow: Some((5.6, 12.0))
            }),
            gap
        );
        assert_eq!(
            cancelled(TargetGaps {
                lead: None,
                follow: Some((5.8, 12.0))
            }),
            None
        );
    }

    #[test]
    fn braking_into_the_yellow_dilemma_is_replaced_by_holding_speed() {
        // 10 m/s, 2 s of yellow: the line at 15 m is reachable; stopping takes 16.7 + 1 m.
        let p = perception(Phase::Yellow, 2.0, 15.0, 10.0);
        assert!(must_go(&p, 3.0));
        let (cmd, o) = apply(accel(-1.8), &p, &PARAMS, true, &OPEN);
        assert_eq!(cmd.accel, 0.0);
        assert!(o.yellow_no_brake);
        // Accelerating through is left alone; the rules' own IDM is not guarded.
        assert!(!apply(accel(0.6), &p, &PARAMS, true, &OPEN).1.any());
        assert!(!apply(accel(-1.8), &p, &PARAMS, false, &OPEN).1.any());
        // Far enough to stop: braking is allowed.
        let far = perception(Phase::Yellow, 2.0, 18.0, 10.0);
        assert!(!must_go(&far, 3.0));
        // Not reachable before red: stop-in-red's case, not this guard's.
        assert!(!must_go(&perception(Phase::Yellow, 1.0, 15.0, 10.0), 3.0));
        assert!(!must_go(&perception(Phase::Green, 2.0, 15.0, 10.0), 3.0));
    }

    #[test]
    fn in_red_the_learned_policy_may_not_speed_up_into_an_arrival_before_green() {
        // 10 m/s, 2 s of red, 25.05 m out: 5.05 m short at green, 5 cm beyond the margin.
        let p = perception(Phase::Red, 2.0, 25.05, 10.0);
        let cap = red_glide_cap(&p).unwrap();
        assert!(
            (cap - 0.05 / (2.0 * DT * (2.0 - DT / 2.0))).abs() < 1e-9,
            "{cap}"
        );
        let (cmd, o) = apply(accel(3.0), &p, &PARAMS, true, &OPEN);
        assert_eq!((cmd.accel, o.red_glide, o.any()), (cap, true, true));
        // With room to spare a step at full throttle spends little of it.
        let roomy = perception(Phase::Red, 2.0, 30.0, 10.0);
        assert!(!apply(accel(3.0), &roomy, &PARAMS, true, &OPEN).1.any());
        // Holding the speed or braking is left alone, and so are the rules' commands.
        assert!(!apply(accel(0.0), &p, &PARAMS, true, &OPEN).1.any());
        assert!(!apply(accel(-2.0), &p, &PARAMS, true, &OPEN).1.any());
        assert!(!apply(accel(3.0), &p, &PARAMS, false, &OPEN).1.any());
        // Outside the trigger area (35 m at 10 m/s), outside red, or past the line: no cap.
        assert_eq!(
            red_glide_cap(&perception(Phase::Red, 2.0, 36.0, 10.0)),
            None
        );
        assert_eq!(
            red_glide_cap(&perception(Phase::Yellow, 2.0, 30.0, 10.0)),
            None
        );
        assert_eq!(red_glide_cap(&perception(Phase::Red, 2.0, 0.0, 10.0)), None);
        // With no slack beyond the margin the ego may only hold its speed.
        assert_eq!(
            red_glide_cap(&perception(Phase::Red, 2.0, 24.0, 10.0)),
            Some(0.0)
        );
    }
}
