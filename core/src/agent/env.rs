//! The Gymnasium-style training environment: one `step` is one decision of the hybrid agent
//! (`decision_every` physics steps, the rules applied at every one of them), rewarded with
//! the LSTR reward, with `terminated` (exit or collision) and `truncated` (the time limit)
//! kept apart.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::action::Action;
use super::controller::Event;
use super::controller::StepDecision;
use super::hybrid::Pilot;
use super::manager::{DecisionManager, Mode, StopRule};
use super::obs::{Obs, Observer};
use super::reward::{
    DebtCharge, DecisionOutcome, RewardTerms, RewardWeights, earliest_crossing, lstr,
};
use super::safety::Overrides;
use crate::camera::Camera;
use crate::config::{ValidConfig, WorldConfig};
use crate::ego::sensors::{Perception, perceive};
use crate::error::{Error, Result};
use crate::policy::Policy;
use crate::scenario::Scenario;
use crate::world::{DT, EgoCommand, EgoStatus, RunMetrics, World};

/// The environment's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvConfig {
    pub world: WorldConfig,
    pub weights: RewardWeights,
    /// Range of the random entry speed of training resets, km/h (the spec's [10, 50]).
    pub entry_speed_kph: [f64; 2],
    /// Render the front camera and put its select-stacked tensor in every observation (the
    /// paper's agent); off for vector-only ablations and fast tests.
    pub camera: bool,
    /// The hybrid agent's decision manager and safety rules around the learned action (the
    /// paper's agent). Off: raw control, the action is the ego's command (ablations of the
    /// rules; the ego can then collide and enter on red).
    pub rules: bool,
    /// Range of the demand of resets without a given scenario, veh/h in every lane, drawn
    /// per reset to a whole veh/h (as the stress sweep draws it); None keeps the world's
    /// demand. Training at high demand meets the saturated queues the default 360 veh/h
    /// rarely builds.
    pub demand_vph: Option<[f64; 2]>,
    /// The manager's queue start (rule 3b) with `rules` on. It is part of the agent and
    /// runs in evaluation and on the page; off, training trips run as they did before the
    /// rule existed (the shipped policy was trained so).
    pub queue_start: bool,
    /// The stop-in-red variant with `rules` on (the paper's by default); a network trained
    /// under one drives under it in evaluation (its manifest records it).
    pub stop_rule: StopRule,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            world: WorldConfig::default(),
            weights: RewardWeights::default(),
            entry_speed_kph: [10.0, 50.0],
            camera: false,
            rules: true,
            demand_vph: None,
            queue_start: true,
            stop_rule: StopRule::Paper,
        }
    }
}

impl EnvConfig {
    /// Checks every field; the world's configuration comes back validated, for the resets.
    pub fn validate(&self) -> Result<ValidConfig> {
        let world = ValidConfig::try_from(self.world.clone())?;
        if let Some([lo, hi]) = self.demand_vph {
            if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo.ceil() <= hi.floor()) {
                return Err(Error::range(
                    "env.demand_vph",
                    format!("[{lo}, {hi}]"),
                    "0 <= low <= high, holding a whole number of veh/h",
                ));
            }
            // The world checks the highest demand as it checks its own.
            ValidConfig::try_from(self.world.with_demand(hi.floor()))?;
        }
        let limit_kph = self.world.road.speed_limit * 3.6;
        let [lo, hi] = self.entry_speed_kph;
        if !(lo.is_finite()
            && hi.is_finite()
            && 0.0 <= lo
            && lo <= hi
            && hi / 3.6 <= self.world.road.speed_limit)
        {
            return Err(Error::range(
                "env.entry_speed_kph",
                format!("[{lo}, {hi}]"),
                &format!("0 <= low <= high <= the speed limit ({limit_kph} km/h)"),
            ));
        }
        for (name, w) in [
            ("velocity", self.weights.velocity),
            ("energy", self.weights.energy),
            ("time", self.weights.time),
            ("lanechange", self.weights.lanechange),
            ("danger", self.weights.danger),
            ("gp", self.weights.gp),
        ] {
            if !w.is_finite() {
                return Err(Error::range(format!("env.weights.{name}"), w, "finite"));
            }
        }
        // Prices on waiting: a negative one would pay the agent to wait.
        for (name, w) in [("hold", self.weights.hold), ("stand", self.weights.stand)] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::range(format!("env.weights.{name}"), w, ">= 0"));
            }
        }
        let debt = self.weights.exit_debt;
        if !(debt.is_finite() && (0.0..=1.0).contains(&debt)) {
            return Err(Error::range("env.weights.exit_debt", debt, "[0, 1]"));
        }
        let offset = self.weights.velocity_offset;
        if !(offset.is_finite() && (0.0..=1.0).contains(&offset)) {
            return Err(Error::range(
                "env.weights.velocity_offset",
                offset,
                "[0, 1]",
            ));
        }
        Ok(world)
    }
}

/// Everything about one decision besides the observation and the reward.
#[derive(Debug, Clone, PartialEq)]
pub struct StepInfo {
    /// The reward's terms, unweighted, and their weighted total.
    pub terms: RewardTerms,
    /// The learned action this decision held.
    pub action: Action,
    /// Physics steps run (fewer than `decision_every` when the episode ended inside).
    pub physics_steps: usize,
    /// Physics steps driven by each mode, indexed by [`Mode::index`].
    pub mode_steps: [u32; Mode::ALL.len()],
    /// The overrides of this decision.
    pub events: Vec<Event>,
    pub lane_change_started: bool,
    /// The ego's speed at the decision's end, m/s.
    pub speed: f64,
    /// A safety rule overrode the learned action.
    pub overridden: bool,
    pub collided: bool,
    pub status: EgoStatus,
    /// The run so far.
    pub metrics: RunMetrics,
}

impl StepInfo {
    /// Physics steps of this decision driven by `mode`.
    pub fn steps_in(&self, mode: Mode) -> u32 {
        self.mode_steps[mode.index()]
    }
}

/// The result of [`Env::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub obs: Obs,
    pub reward: f64,
    /// The ego passed the exit or collided: a true end of the episode.
    pub terminated: bool,
    /// The time limit ran out: the episode was cut, not finished.
    pub truncated: bool,
    pub info: StepInfo,
}

/// The training environment.
#[derive(Debug, Clone)]
pub struct Env {
    cfg: EnvConfig,
    /// `cfg.world`, validated once in [`Env::new`].
    valid: ValidConfig,
    world: Option<World>,
    scenario: Option<Scenario>,
    /// The current episode's drawn demand (`EnvConfig::demand_vph`), veh/h per lane.
    demand: Option<f64>,
    /// The hybrid agent's physics step, the same as in evaluation.
    pilot: Pilot,
    /// What the ego perceives at the pending decision (its last perception once it has
    /// left the road).
    at: Option<Perception>,
}

impl Env {
    pub fn new(cfg: EnvConfig) -> Result<Self> {
        let valid = cfg.validate()?;
        let rules =
            DecisionManager::with_queue_start(cfg.queue_start).with_stop_rule(cfg.stop_rule);
        let pilot = Pilot::new(Observer::new(None, cfg.camera)).with_rules(rules);
        Ok(Self {
            cfg,
            valid,
            world: None,
            scenario: None,
            demand: None,
            pilot,
            at: None,
        })
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The camera, when on: its newest kept frame ([`Camera::input`]) is what a replay
    /// memory stores once and shares between overlapping stacks.
    pub fn camera(&self) -> Option<&Camera> {
        self.pilot.observer().camera()
    }

    /// The observation of the pending decision (None before the first reset).
    pub fn obs(&self) -> Option<&Obs> {
        self.pilot.observer().obs()
    }

    /// The world of the current episode.
    pub fn world(&self) -> Option<&World> {
        self.world.as_ref()
    }

    /// The earliest the ego could cross the stop line from the pending decision's state
    /// with the road to itself, s ([`earliest_crossing`]; 0 past the line or before the
    /// first reset): the potential of the trainer's shaping.
    pub fn crossing_eta(&self) -> f64 {
        let (Some(world), Some(p)) = (&self.world, &self.at) else {
            return 0.0;
        };
        let cfg = &self.cfg.world;
        earliest_crossing(
            world.signal(),
            world.step_count(),
            p.d_r,
            p.v,
            cfg.road.speed_limit,
            cfg.ego.max_accel,
        )
    }

    /// The entry of the current episode (drawn, for a random reset).
    pub fn scenario(&self) -> Option<Scenario> {
        self.scenario
    }

    /// The current episode's drawn demand, veh/h in every lane (None: the world's own).
    pub fn demand(&self) -> Option<f64> {
        self.demand
    }

    /// The random entry of a training reset: cycle second uniform in [0, cycle), entry
    /// speed uniform in `entry_speed_kph`. Drawn from stream 1 of ChaCha8 seeded with
    /// `seed`, so it does not shift the traffic drawn from stream 0 of the same seed.
    pub fn random_entry(&self, seed: u64) -> Scenario {
        let s = &self.cfg.world.signal;
        let cycle = s.green + s.yellow + s.red + s.all_red;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let [lo, hi] = self.cfg.entry_speed_kph;
        let c = rng.random_range(0.0..cycle);
        let v = rng.random_range(lo..=hi);
        Scenario::new(c, v)
    }

    /// The reset's demand in every lane, veh/h: drawn from `seed`'s stream 2 (the entry
    /// has stream 1, the traffic stream 0) within `demand_vph`, else None.
    pub fn random_demand(&self, seed: u64) -> Option<f64> {
        let [lo, hi] = self.cfg.demand_vph?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(2);
        Some(rng.random_range(lo.ceil() as u64..=hi.floor() as u64) as f64)
    }

    /// Starts an episode: traffic from ChaCha8 seeded with `seed` (as every command seeds
    /// it, so a scenario here meets the same traffic as in evaluation), the ego entering
    /// as `scenario` says or, with None, at [`Env::random_entry`] and in the demand of
    /// [`Env::random_demand`]. Runs the warm-up and the ego's entry step and returns the
    /// first observation.
    pub fn reset(&mut self, seed: u64, scenario: Option<Scenario>) -> Result<Obs> {
        let demand = scenario
            .is_none()
            .then(|| self.random_demand(seed))
            .flatten();
        let scenario = scenario.unwrap_or_else(|| self.random_entry(seed));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let drawn;
        let valid = match demand {
            Some(d) => {
                drawn = ValidConfig::try_from(self.cfg.world.with_demand(d))?;
                &drawn
            }
            None => &self.valid,
        };
        let mut world = World::from_valid(valid, Some(scenario.entry()), &mut rng)?;
        while world.ego_run().is_none() {
            world.step(&EgoCommand::default());
        }
        self.pilot.reset();
        let (p, _) = self
            .pilot
            .perceive(&world)?
            .ok_or_else(|| Error::Env("the ego left the road in its entry step".into()))?;
        self.at = Some(p);
        self.world = Some(world);
        self.scenario = Some(scenario);
        self.demand = demand;
        self.pilot.obs().cloned()
    }

    /// Runs one decision with the learned action `action` (an index in 0..13).
    pub fn step(&mut self, action: usize) -> Result<Step> {
        let action = Action::try_from_index(action)?;
        let driver = if self.cfg.rules {
            Driver::Agent
        } else {
            Driver::Raw
        };
        self.decision(Some(action), driver)
    }

    /// Runs one decision with `policy` (IDM, GBTPA, ...) driving the ego at each of its
    /// physics steps instead of the learned action, observed and rewarded as [`Env::step`].
    /// A policy that drives a whole episode this way runs it exactly as
    /// [`crate::policy::run_episode`] does (the same commands on the same world), so the
    /// run's metrics equal evaluation's; its decisions are demonstrations for imitation.
    /// `info.action` is the learned action nearest to what the policy did (its lane change,
    /// else its mean acceleration rounded to the nearest of the 11 levels).
    pub fn step_policy(&mut self, policy: &mut dyn Policy) -> Result<Step> {
        self.decision(None, Driver::Policy(policy))
    }

    fn decision(&mut self, action: Option<Action>, mut driver: Driver) -> Result<Step> {
        let world = self
            .world
            .as_mut()
            .ok_or_else(|| Error::Env("step before reset".into()))?;
        let run0 = match world.ego_run() {
            Some(r) if !r.done() => r.clone(),
            _ => return Err(Error::Env("the episode is over: call reset".into())),
        };
        let start = self
            .at
            .ok_or_else(|| Error::Env("the ego was never perceived".into()))?;
        // A driven decision holds no learned action: the controller keeps idling on KEEP.
        self.pilot.decide(action.unwrap_or(Action::KEEP));
        let mut mode_steps = [0u32; Mode::ALL.len()];
        let (mut overridden, mut physics_steps) = (false, 0);
        let (mut accel_sum, mut accel_n) = (0.0, 0u32);
        let mut p = start;
        // The decision's physics steps, until the observer's clock calls the next decision
        // or the episode ends.
        let decided = loop {
            let d = match &mut driver {
                Driver::Agent => self.pilot.command(world, &p),
                Driver::Raw => self.pilot.command_raw(world),
                Driver::Policy(policy) => StepDecision {
                    cmd: policy.act(world)?,
                    mode: Mode::Learned,
                    overrides: Overrides::default(),
                    dangerous: false,
                },
            };
            mode_steps[d.mode.index()] += 1;
            overridden |= d.dangerous;
            world.step(&d.cmd);
            physics_steps += 1;
            if let Some(ego) = world.ego_vehicle() {
                accel_sum += ego.a;
                accel_n += 1;
            }
            if world.ego_run().is_none_or(|r| r.done()) {
                break false;
            }
            match self.pilot.perceive(world)? {
                Some((next, decides)) => {
                    p = next;
                    if decides {
                        break true;
                    }
                }
                None => break false,
            }
        };
        // An episode that ends inside a decision still shows the state it ended in, while
        // the ego is on the road. After the exit the decision's first perception stands in
        // (past the line, so R_GP is 0 and only its speed matters).
        let end = if decided {
            p
        } else if let Some(last) = perceive(world) {
            self.pilot.observer_mut().keep(world, &last)?;
            last
        } else {
            start
        };
        self.at = Some(end);
        let run = world
            .ego_run()
            .cloned()
            .ok_or_else(|| Error::Env("the ego's run record is gone".into()))?;
        let collided = run.collisions > run0.collisions;
        let lane_change_started = run.lane_changes > run0.lane_changes;
        let a = if accel_n > 0 {
            accel_sum / f64::from(accel_n)
        } else {
            0.0
        };
        let action = action.unwrap_or_else(|| {
            let turn = world.ego_vehicle().filter(|_| lane_change_started);
            match turn.and_then(|e| e.target.map(|t| t < e.lane)) {
                // Lane 0 is the leftmost.
                Some(true) => Action::LEFT,
                Some(false) => Action::RIGHT,
                None => Action::nearest_accel(a / self.cfg.world.ego.max_accel),
            }
        });
        let outcome = DecisionOutcome {
            v: end.v,
            v_limit: self.cfg.world.road.speed_limit,
            a,
            d_r: end.d_r,
            phase: end.phase,
            remaining: end.remaining,
            energy_j: run.energy_truncated_j - run0.energy_truncated_j,
            exit_debt_j: match self.cfg.weights.debt_charge {
                DebtCharge::Exit if run.status == EgoStatus::Exited => {
                    run.exit_debt.energy_kj * 1000.0
                }
                DebtCharge::Exit => 0.0,
                DebtCharge::Decision => {
                    (run.debt_now().energy_kj - run0.debt_now().energy_kj) * 1000.0
                }
            },
            seconds: physics_steps as f64 * DT,
            since_entry: run.steps as f64 * DT,
            held_s: f64::from(mode_steps[Mode::StopInRed.index()]) * DT,
            stood_s: (run.stopped_steps - run0.stopped_steps) as f64 * DT,
            lane_change_started,
            overridden,
            collided,
        };
        let terms = lstr(&outcome, &self.cfg.weights);
        Ok(Step {
            obs: self.pilot.obs()?.clone(),
            reward: terms.total,
            terminated: run.terminated(),
            truncated: run.truncated(),
            info: StepInfo {
                terms,
                action,
                physics_steps,
                mode_steps,
                events: self.pilot.take_events(),
                lane_change_started,
                speed: end.v,
                overridden,
                collided,
                status: run.status,
                metrics: run.metrics(),
            },
        })
    }
}

/// Who drives the ego's physics steps in a decision.
enum Driver<'a> {
    /// The hybrid agent: the manager and the safety rules around the learned action.
    Agent,
    /// The learned action as the command (`EnvConfig::rules` off).
    Raw,
    /// A whole policy ([`Env::step_policy`]).
    Policy(&'a mut dyn Policy),
}
