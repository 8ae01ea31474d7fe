//! One physics step of the hybrid agent: the decision manager picks the driver, the chosen
//! driver's command goes through the safety rules, and every override is logged.
//!
//! The learned action is held between decisions: its longitudinal part for every physics
//! step of the decision, its lane change (a one-shot request) at the decision's first step
//! only. The manager and the safety rules, on the other hand, are evaluated at every
//! physics step (50 Hz), so an emergency or a red light never waits for the next decision.

use super::action::Action;
use super::manager::{DecisionManager, Mode, rule_accel};
use super::safety::{self, CancelReason, Overrides, SafetyParams, TargetGaps};
use crate::baselines::idm::follow_guard;
use crate::ego::sensors::{Perception, RADAR_RANGE};
use crate::world::{EgoCommand, Lanes, Place, Side, World, neighbours};

/// What overrode the learned action, at which world step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Event {
    /// The world step the override acted in.
    pub step: u64,
    pub kind: EventKind,
}

/// The overrides of the decision manager and the safety rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// A manager rule drove the ego instead of the learned policy (never `Mode::Learned`).
    Rule(Mode),
    /// w_f replaced the longitudinal command of `mode` by the emergency brake.
    ForwardBrake { mode: Mode },
    /// A lane change of the learned policy was cancelled.
    LaneChangeCancelled { side: Side, reason: CancelReason },
    /// Braking of the learned policy late in yellow was replaced by holding the speed.
    YellowNoBrake,
    /// Acceleration of the learned policy in red was cut to the red glide cap.
    RedGlide,
}

/// The outcome of one physics step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepDecision {
    /// The command for the world.
    pub cmd: EgoCommand,
    pub mode: Mode,
    pub overrides: Overrides,
    /// A safety rule overrode the learned policy's own action (R_danger's trigger; the
    /// rules' IDM being overridden is logged but is not the policy's doing).
    pub dangerous: bool,
}

/// The hybrid agent's per-step logic with its held action and event log.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    manager: DecisionManager,
    action: Action,
    lateral_pending: bool,
    events: Vec<Event>,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            manager: DecisionManager::new(),
            action: Action::KEEP,
            lateral_pending: false,
            events: Vec::new(),
        }
    }
}

impl Controller {
    pub fn new() -> Self {
        Self::default()
    }

    /// The controller with these manager rules (queue start on or off, the stop rule).
    pub fn with_rules(manager: DecisionManager) -> Self {
        Self {
            manager,
            ..Self::default()
        }
    }

    /// The manager's rules (which of them run and how).
    pub fn manager(&self) -> &DecisionManager {
        &self.manager
    }

    /// Forgets the episode (manager state, held action, events), keeping its rules.
    pub fn reset(&mut self) {
        *self = Self::with_rules(self.manager.fresh());
    }

    /// Starts a decision with the learned policy's action.
    pub fn decide(&mut self, action: Action) {
        self.action = action;
        self.lateral_pending = action.lateral().is_some();
    }

    /// The action held now.
    pub fn action(&self) -> Action {
        self.action
    }

    /// Every override logged since the last reset or [`Controller::take_events`].
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The command for the physics step about to run in `world`, given what the ego
    /// perceives in it (`p = perceive(world)`).
    pub fn command(&mut self, world: &World, p: &Perception) -> StepDecision {
        let mode = self.mode(world, p);
        self.command_in(mode, world, p)
    }

    /// The decision manager's mode for this physics step: [`Controller::command`]'s first
    /// half, to be called once per step and followed by [`Controller::command_in`]. The
    /// held action is used only in [`Mode::Learned`], so a caller may pick it lazily.
    pub fn mode(&mut self, world: &World, p: &Perception) -> Mode {
        self.manager.mode(p, world.config().ego.eb_decel)
    }

    /// Starts a decision whose first steps were driven by the rules: the action is held
    /// from now on, its lane change (a request of the decision's first step) dropped, as
    /// [`Controller::command`] drops it in a rule mode.
    pub fn decide_late(&mut self, action: Action) {
        self.action = action;
        self.lateral_pending = false;
    }

    /// [`Controller::command`]'s second half, in the `mode` of this step.
    pub fn command_in(&mut self, mode: Mode, world: &World, p: &Perception) -> StepDecision {
        let cfg = world.config();
        let lateral = self.take_lateral(world);
        let cmd = match mode {
            Mode::Emergency => EgoCommand {
                accel: -cfg.ego.eb_decel,
                lane_change: None,
                emergency: true,
            },
            Mode::StopInRed | Mode::StartInGreen | Mode::QueueStart => EgoCommand {
                accel: rule_accel(mode, &world.ego_idm(), p).unwrap_or(0.0),
                ..EgoCommand::default()
            },
            // Capped by the IDM ego toward the leader: without the cap the paper's reward
            // pays for racing up to a queue and hovering at the emergency-brake distance
            // (the velocity term earns more than R_danger costs; docs/agent.md).
            Mode::Learned => EgoCommand {
                accel: follow_guard(
                    self.action.accel_fraction() * cfg.ego.max_accel,
                    &world.ego_idm(),
                    p,
                ),
                lane_change: lateral,
                emergency: false,
            },
        };
        let params = SafetyParams {
            max_accel: cfg.ego.max_accel,
            eb_decel: cfg.ego.eb_decel,
            no_change_zone: cfg.road.no_change_zone,
            change_time: cfg.road.lane_width / cfg.ego.lateral_speed,
        };
        let target = cmd
            .lane_change
            .map(|side| target_gaps(world, side))
            .unwrap_or_default();
        let learned = mode == Mode::Learned;
        let (cmd, overrides) = safety::apply(cmd, p, &params, learned, &target);
        self.log(world.step_count(), mode, &overrides);
        StepDecision {
            cmd,
            mode,
            overrides,
            dangerous: learned && overrides.any(),
        }
    }

    /// The learned action as the command, with no manager and no safety rules (raw
    /// control, `EnvConfig::rules` off): its acceleration for the whole decision, its lane
    /// change at the decision's first step (dropped during a change, as the world would).
    pub fn command_raw(&mut self, world: &World) -> StepDecision {
        let lane_change = self.take_lateral(world);
        StepDecision {
            cmd: EgoCommand {
                accel: self.action.accel_fraction() * world.config().ego.max_accel,
                lane_change,
                emergency: false,
            },
            mode: Mode::Learned,
            overrides: Overrides::default(),
            dangerous: false,
        }
    }

    /// The lane-change request is one-shot: consumed at the decision's first step whoever
    /// drives; during a change the world would ignore it, so it is dropped.
    fn take_lateral(&mut self, world: &World) -> Option<Side> {
        std::mem::take(&mut self.lateral_pending)
            .then(|| self.action.lateral())
            .flatten()
            .filter(|_| world.ego_vehicle().is_some_and(|e| e.target.is_none()))
    }

    fn log(&mut self, step: u64, mode: Mode, o: &Overrides) {
        let mut push = |kind| self.events.push(Event { step, kind });
        if mode != Mode::Learned {
            push(EventKind::Rule(mode));
        }
        if o.forward_brake {
            push(EventKind::ForwardBrake { mode });
        }
        if let Some((side, reason)) = o.lane_change {
            push(EventKind::LaneChangeCancelled { side, reason });
        }
        if o.yellow_no_brake {
            push(EventKind::YellowNoBrake);
        }
        if o.red_glide {
            push(EventKind::RedGlide);
        }
    }
}

/// The ego's would-be leader and follower in the lane on `side` (within radar range).
fn target_gaps(world: &World, side: Side) -> TargetGaps {
    let vehicles = world.vehicles();
    let road = world.road();
    let Some(i) = vehicles.iter().position(|v| v.id == crate::world::EGO_ID) else {
        return TargetGaps::default();
    };
    let me = &vehicles[i];
    let Some(lane) = side.of(me.lane, road.lanes) else {
        return TargetGaps::default();
    };
    let len = road.vehicle_length;
    let within = |(gap, v): (f64, f64)| (gap <= RADAR_RANGE).then_some((gap, v));
    let near = neighbours(vehicles, Lanes::one(lane), Place::Vehicle(i));
    TargetGaps {
        lead: near
            .ahead
            .and_then(|k| within((vehicles[k].x - len - me.x, vehicles[k].v))),
        follow: near
            .behind
            .and_then(|k| within((me.x - len - vehicles[k].x, vehicles[k].v))),
    }
}
