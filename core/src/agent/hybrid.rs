//! The hybrid agent as a [`Policy`]: any action source behind the decision manager and the
//! safety rules. Its physics step is the [`Pilot`]'s, which the training environment
//! ([`super::env::Env`]) runs too, so a trained network behaves in evaluation exactly as it
//! did in training.

use super::action::Action;
use super::controller::{Controller, Event, StepDecision};
use super::manager::{DecisionManager, Mode, StopRule};
use super::obs::{Obs, Observer};
use super::source::ActionSource;
use crate::ego::sensors::{Perception, perceive};
use crate::error::{Error, Result};
use crate::policy::Policy;
use crate::world::{EgoCommand, World};

/// The hybrid agent without its action source: per physics step it perceives once, lets
/// the [`Observer`] build the observation at decisions, and commands through the
/// [`Controller`]. The learned action comes from outside: an [`ActionSource`]
/// ([`HybridAgent`]) or the trainer's `Env::step(action)`.
#[derive(Debug, Clone)]
pub struct Pilot {
    observer: Observer,
    controller: Controller,
}

impl Pilot {
    pub fn new(observer: Observer) -> Self {
        Self {
            observer,
            controller: Controller::new(),
        }
    }

    /// The pilot with these manager rules (queue start on, the paper's stop rule in
    /// [`Pilot::new`]).
    pub fn with_rules(mut self, manager: DecisionManager) -> Self {
        self.controller = Controller::with_rules(manager);
        self
    }

    /// Forgets the episode; the next step is a first decision.
    pub fn reset(&mut self) {
        self.observer.reset();
        self.controller.reset();
    }

    /// The start of a physics step: what the ego perceives (None off the road) and whether
    /// this step is a decision, whose observation [`Pilot::obs`] then holds.
    pub fn perceive(&mut self, world: &World) -> Result<Option<(Perception, bool)>> {
        let Some(p) = perceive(world) else {
            return Ok(None);
        };
        let decides = self.observer.observe(world, &p)?.is_some();
        Ok(Some((p, decides)))
    }

    /// The observation of the latest decision.
    pub fn obs(&self) -> Result<&Obs> {
        self.observer
            .obs()
            .ok_or_else(|| Error::Env("no observation before the first decision".into()))
    }

    pub fn observer(&self) -> &Observer {
        &self.observer
    }

    pub fn observer_mut(&mut self) -> &mut Observer {
        &mut self.observer
    }

    /// Starts a decision with the learned action.
    pub fn decide(&mut self, action: Action) {
        self.controller.decide(action);
    }

    /// The command for the physics step about to run, perceived as `p`.
    pub fn command(&mut self, world: &World, p: &Perception) -> StepDecision {
        self.controller.command(world, p)
    }

    /// [`Controller::mode`].
    pub fn mode(&mut self, world: &World, p: &Perception) -> Mode {
        self.controller.mode(world, p)
    }

    /// [`Controller::command_in`].
    pub fn command_in(&mut self, mode: Mode, world: &World, p: &Perception) -> StepDecision {
        self.controller.command_in(mode, world, p)
    }

    /// [`Controller::decide_late`].
    pub fn decide_late(&mut self, action: Action) {
        self.controller.decide_late(action);
    }

    /// The learned action as the command, without the rules (raw control).
    pub fn command_raw(&mut self, world: &World) -> StepDecision {
        self.controller.command_raw(world)
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn take_events(&mut self) -> Vec<Event> {
        self.controller.take_events()
    }
}

/// The hybrid agent around an action source. One agent drives one episode (or call
/// [`HybridAgent::reset`] between episodes).
#[derive(Debug, Clone)]
pub struct HybridAgent<S> {
    source: S,
    pilot: Pilot,
    /// Decisions made since the agent was built.
    decisions: u64,
}

impl<S: ActionSource> HybridAgent<S> {
    /// The agent with the camera on when the source uses it, scaled as the source was
    /// trained (or as each world's configuration says, for an untrained source).
    pub fn new(source: S) -> Self {
        let observer = Observer::new(source.trained_scaling(), source.uses_camera())
            .deciding_every(source.trained_decision_every());
        Self {
            pilot: Pilot::new(observer)
                .with_rules(DecisionManager::new().with_stop_rule(source.trained_stop_rule())),
            source,
            decisions: 0,
        }
    }

    /// Forgets the episode; the next `act` is a first decision.
    pub fn reset(&mut self) {
        self.pilot.reset();
    }

    /// Decisions made since the agent was built (the page times them).
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// The stop-in-red variant it drives with (its source's).
    pub fn stop_rule(&self) -> StopRule {
        self.pilot.controller().manager().stop_rule()
    }

    /// The learned action held now.
    pub fn action(&self) -> Action {
        self.pilot.controller().action()
    }

    /// Every override since the episode began (or the last [`HybridAgent::take_events`]).
    pub fn events(&self) -> &[Event] {
        self.pilot.controller().events()
    }

    pub fn take_events(&mut self) -> Vec<Event> {
        self.pilot.take_events()
    }
}

impl<S: ActionSource> Policy for HybridAgent<S> {
    fn name(&self) -> &'static str {
        "hrl"
    }

    fn act(&mut self, world: &World) -> Result<EgoCommand> {
        let Some((p, decides)) = self.pilot.perceive(world)? else {
            return Ok(EgoCommand::default());
        };
        if decides {
            let action = self.source.pick(self.pilot.obs()?)?;
            self.pilot.decide(action);
            self.decisions += 1;
        }
        Ok(self.pilot.command(world, &p).cmd)
    }
}
