//! The GBTPA-driven ego: follows the planned speed profile to the stop line, then the speed
//! limit to the exit, under the IDM ego's car-following guard, emergency brake, lane-change
//! rule and signal obedience.

use std::sync::Arc;

use super::{GraphParams, KnownLeaders, MIN_PLAN_DISTANCE, Plan, Planner, green_windows};
use crate::baselines::idm::{BaselineRules, follow_guard, idm_accel};
use crate::config::WorldConfig;
use crate::ego::sensors::Perception;
use crate::error::Result;
use crate::policy::Policy;
use crate::world::{DT, EgoCommand, Idm, SignalCommit, World};

/// Feedback gains of plan tracking on speed (1/s) and position (1/s^2) errors beyond a dead
/// band: enough to absorb edge-timing errors, too little to chase a plan the traffic broke
/// (that is what replanning is for). Inside the band the ego applies the plan's
/// acceleration exactly: a cruise edge is a = 0, not a jitter of tiny decelerations that
/// the truncated accounting (energy only while a >= 0) would book as free.
const K_V: f64 = 1.0;
const K_X: f64 = 0.3;
const V_BAND: f64 = 0.2;
const X_BAND: f64 = 1.0;
/// Green windows handed to the planner (it uses the first reachable ones).
const WINDOWS: usize = 4;
/// The red guard steps in once braking at this deceleration would no longer keep the ego
/// behind the line until green, m/s^2 (below the ego's 3 m/s^2, so it can still hold).
const GUARD_DECEL: f64 = 2.0;
/// The guard aims this far before the line (m) and this long after the start of green (s).
const GUARD_ROOM: f64 = 0.5;
const GUARD_LATE: f64 = 0.2;

/// The GBTPA-driven ego. One policy per run: its planner is built for the configuration
/// given to [`GraphPolicy::new`].
#[derive(Debug, Clone)]
pub struct GraphPolicy {
    rules: BaselineRules,
    follower: Follower,
}

/// The longitudinal part: planning, replanning and following the plan.
#[derive(Debug, Clone)]
struct Follower {
    params: GraphParams,
    planner: Planner,
    /// The plan being followed and the world time it starts at.
    plan: Option<(f64, Plan)>,
    /// World time of the last planning attempt.
    last_plan: f64,
    /// The leaders a replay showed (the full-knowledge bound's planner); None: GBTPA,
    /// which knows only the signal.
    known: Option<Arc<KnownLeaders>>,
    plans_made: u32,
}

impl GraphPolicy {
    /// GBTPA with the default grid and costs for worlds of configuration `cfg`.
    pub fn new(cfg: &WorldConfig) -> Result<Self> {
        Self::with_params(cfg, &GraphParams::default())
    }

    pub fn with_params(cfg: &WorldConfig, params: &GraphParams) -> Result<Self> {
        Ok(Self {
            rules: BaselineRules::default(),
            follower: Follower {
                params: *params,
                planner: Planner::new(cfg, params)?,
                plan: None,
                last_plan: f64::NEG_INFINITY,
                known: None,
                plans_made: 0,
            },
        })
    }

    /// The same driver planning behind `leaders` (a recorded run's, sealed) instead of
    /// ignoring the traffic ahead: every plan keeps the following gap to them
    /// ([`Planner::plan_among`]); the guard, the brake and the rules are unchanged.
    /// A plan behind known leaders does not go stale (what it plans against will happen),
    /// so it is replaced only when the ego leaves it.
    pub fn behind(mut self, leaders: Arc<KnownLeaders>) -> Self {
        self.follower.known = Some(leaders);
        self.follower.params.replan_every = f64::INFINITY;
        self
    }

    /// The time price of its plans, J/s.
    pub fn time_weight(&self) -> f64 {
        self.follower.params.time_weight
    }

    /// The plan being followed, if any.
    pub fn plan(&self) -> Option<&Plan> {
        self.follower.plan.as_ref().map(|(_, p)| p)
    }

    /// Planning attempts so far (successful or not).
    pub fn plans_made(&self) -> u32 {
        self.follower.plans_made
    }
}

impl Follower {
    /// The acceleration: the plan (or the IDM fallback) before the line, then the speed
    /// limit to the exit behind whoever is ahead.
    fn accel(&mut self, world: &World, p: &Perception, idm: &Idm, commit: SignalCommit) -> f64 {
        if p.d_r > 0.0 {
            self.approach(world, p, idm, commit)
        } else {
            self.plan = None;
            idm_accel(idm, p, commit)
        }
    }

    /// Replans when there is no plan, it is stale, or the ego has left it.
    fn maybe_replan(&mut self, world: &World, p: &Perception, now: f64) {
        let since = now - self.last_plan;
        let off_plan = self.plan.as_ref().is_none_or(|(t0, plan)| {
            let s = plan.sample(now - t0);
            (s.d - p.d_r).abs() > self.params.tol_x || (s.v - p.v).abs() > self.params.tol_v
        });
        let due =
            since >= self.params.replan_every || (off_plan && since >= self.params.min_replan);
        // Within the last metres there is nothing to replan: keep what is being followed.
        if !due || p.d_r < MIN_PLAN_DISTANCE {
            return;
        }
        let windows = green_windows(
            world.signal(),
            world.step_count(),
            self.params.green_buffer,
            WINDOWS,
        );
        let known = self.known.as_deref().map(|k| (k, now));
        self.plan = self
            .planner
            .plan_among(p.d_r, p.v, &windows, known)
            .map(|plan| (now, plan));
        self.last_plan = now;
        self.plans_made += 1;
    }

    /// Acceleration before the stop line.
    fn approach(&mut self, world: &World, p: &Perception, idm: &Idm, commit: SignalCommit) -> f64 {
        let now = world.time();
        self.maybe_replan(world, p, now);
        let a = match &self.plan {
            Some((t0, plan)) => {
                let s = plan.sample(now - t0);
                let track = s.a + K_V * band(s.v - p.v, V_BAND) + K_X * band(p.d_r - s.d, X_BAND);
                follow_guard(track, idm, p)
            }
            // No green window is reachable: drive (and stop) like the IDM ego.
            None => idm_accel(idm, p, commit),
        };
        if commit == SignalCommit::Stop {
            let to_green = world.signal().steps_to_green(world.step_count()) as f64 * DT;
            a.min(red_guard(
                p.v,
                p.d_r,
                to_green,
                world.config().ego.max_accel,
            ))
        } else {
            a
        }
    }
}

/// `e` shrunk towards 0 by `w` (0 inside the band).
fn band(e: f64, w: f64) -> f64 {
    e.signum() * (e.abs() - w).max(0.0)
}

/// Distance covered in `tau` seconds from `v` braking at `b` (and staying stopped).
fn covered(v: f64, tau: f64, b: f64) -> f64 {
    if v <= b * tau {
        v * v / (2.0 * b)
    } else {
        v * tau - 0.5 * b * tau * tau
    }
}

/// The most acceleration that keeps the ego behind the line `d` ahead until green starts in
/// `to_green` seconds; unbounded while braking at [`GUARD_DECEL`] would still do. The
/// plan arrives well after the start of green, so this only acts when the ego is ahead of
/// any safe plan (or the fallback brakes too late).
fn red_guard(v: f64, d: f64, to_green: f64, a_max: f64) -> f64 {
    let tau = to_green + GUARD_LATE;
    if covered(v, tau, GUARD_DECEL) < d - 2.0 * GUARD_ROOM {
        return f64::INFINITY;
    }
    let l = d - GUARD_ROOM;
    let b = if l <= 0.0 {
        a_max
    } else if 2.0 * l <= v * tau {
        v * v / (2.0 * l)
    } else {
        2.0 * (v * tau - l) / (tau * tau)
    };
    -b.clamp(0.0, a_max)
}

impl Policy for GraphPolicy {
    fn name(&self) -> &'static str {
        "graph"
    }

    fn act(&mut self, world: &World) -> Result<EgoCommand> {
        let follower = &mut self.follower;
        Ok(self.rules.command(world, |p, idm, commit| {
            follower.accel(world, p, idm, commit)
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::integrate;

    #[test]
    fn the_red_guard_only_acts_when_the_line_would_come_too_soon() {
        assert_eq!(red_guard(10.0, 200.0, 10.0, 3.0), f64::INFINITY);
        assert_eq!(red_guard(5.0, 60.0, 10.0, 3.0), f64::INFINITY);
        // 10 m/s, 20 m out, green in 10 s: hold back, within the ego's limit.
        let a = red_guard(10.0, 20.0, 10.0, 3.0);
        assert!((-3.0..0.0).contains(&a), "{a}");
    }

    #[test]
    fn following_the_red_guard_keeps_the_ego_behind_the_line_until_green() {
        for (v0, d0, green_in) in [(12.0, 30.0, 8.0), (13.889, 60.0, 3.0), (6.0, 10.0, 30.0)] {
            let (mut x, mut v) = (0.0, v0);
            let steps = (green_in / DT).round() as usize;
            for k in 0..steps {
                let to_green = green_in - k as f64 * DT;
                let a = red_guard(v, d0 - x, to_green, 3.0).min(3.0);
                (x, v, _) = integrate(x, v, a, DT);
                assert!(
                    x < d0,
                    "crossed at step {k} of {steps} ({v0}, {d0}, {green_in})"
                );
            }
        }
    }
}
