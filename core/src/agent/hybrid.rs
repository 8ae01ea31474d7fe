//! The hybrid agent as a [`Policy`]: any action source behind the decision manager and the
//! safety rules, deciding every `decision_every` physics steps. Evaluation and the page
//! drive it like any other policy; the training environment ([`super::env::Env`]) runs the
//! very same [`Controller`], so a trained network behaves in evaluation as it did in training.

use super::action::Action;
use super::controller::{Controller, Event};
use super::obs::{Obs, VectorStack};
use super::source::ActionSource;
use crate::ego::sensors::perceive;
use crate::policy::Policy;
use crate::world::{EgoCommand, World};

/// The hybrid agent around an action source. One agent drives one episode (or call
/// [`HybridAgent::reset`] between episodes).
#[derive(Debug, Clone)]
pub struct HybridAgent<S> {
    source: S,
    controller: Controller,
    stack: VectorStack,
    /// Physics steps driven in this episode.
    steps: u64,
}

impl<S: ActionSource> HybridAgent<S> {
    pub fn new(source: S) -> Self {
        Self {
            source,
            controller: Controller::new(),
            stack: VectorStack::default(),
            steps: 0,
        }
    }

    /// Forgets the episode; the next `act` is a first decision.
    pub fn reset(&mut self) {
        self.controller.reset();
        self.stack.clear();
        self.steps = 0;
    }

    pub fn source(&self) -> &S {
        &self.source
    }

    pub fn source_mut(&mut self) -> &mut S {
        &mut self.source
    }

    /// The learned action held now.
    pub fn action(&self) -> Action {
        self.controller.action()
    }

    /// Every override since the episode began (or the last [`HybridAgent::take_events`]).
    pub fn events(&self) -> &[Event] {
        self.controller.events()
    }

    pub fn take_events(&mut self) -> Vec<Event> {
        self.controller.take_events()
    }
}

impl<S: ActionSource> Policy for HybridAgent<S> {
    fn name(&self) -> &'static str {
        "hrl"
    }

    fn act(&mut self, world: &World) -> EgoCommand {
        let Some(p) = perceive(world) else {
            return EgoCommand::default();
        };
        let every = world.config().ego.decision_every as u64;
        if self.steps.is_multiple_of(every) {
            self.stack.push(p.vector());
            if let Some(vectors) = self.stack.frames() {
                let action = self.source.pick(&Obs {
                    vectors,
                    image: None,
                });
                self.controller.decide(action);
            }
        }
        self.steps += 1;
        self.controller.command(world, &p).cmd
    }
}
