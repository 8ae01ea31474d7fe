//! Action sources: whatever picks the learned action from an observation — the trained
//! network, or, for tests and demonstrations, a fixed action, seeded random actions or any
//! closure.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::action::{ACTION_COUNT, Action};
use super::manager::StopRule;
use super::obs::Obs;
use crate::ego::sensors::ObsScaling;
use crate::error::Result;

/// Picks the learned policy's action at each decision.
pub trait ActionSource {
    /// The action for this observation; an error (a failed forward pass) ends the run.
    fn pick(&mut self, obs: &Obs) -> Result<Action>;

    /// Whether the observations need the camera stack.
    fn uses_camera(&self) -> bool {
        false
    }

    /// The observation scaling the source was trained with, when it was trained for a
    /// particular world (the agent refuses other worlds); None: any world's own.
    fn trained_scaling(&self) -> Option<ObsScaling> {
        None
    }

    /// Physics steps per decision the source was trained at; None: the world's
    /// `ego.decision_every`.
    fn trained_decision_every(&self) -> Option<u64> {
        None
    }

    /// The stop-in-red variant the source was trained under, which the agent drives with.
    fn trained_stop_rule(&self) -> StopRule {
        StopRule::Paper
    }
}

/// Picks the learned actions of many agents at once: the evaluation steps many runs in
/// lockstep ([`super::lockstep`]) and answers the decisions due in a step with one call.
/// Answer i must be what the source would pick for `obs[i]` alone, so that a run's result
/// does not depend on which runs share its batch.
pub trait BatchSource {
    fn pick_all(&mut self, obs: &[&Obs]) -> Result<Vec<Action>>;

    /// Whether the observations need the camera stack.
    fn uses_camera(&self) -> bool {
        false
    }

    /// As [`ActionSource::trained_scaling`].
    fn trained_scaling(&self) -> Option<ObsScaling> {
        None
    }

    /// As [`ActionSource::trained_decision_every`].
    fn trained_decision_every(&self) -> Option<u64> {
        None
    }

    /// As [`ActionSource::trained_stop_rule`].
    fn trained_stop_rule(&self) -> StopRule {
        StopRule::Paper
    }
}

/// A closure is a source (scripted drivers in tests).
impl<F: FnMut(&Obs) -> Action> ActionSource for F {
    fn pick(&mut self, obs: &Obs) -> Result<Action> {
        Ok(self(obs))
    }
}

/// Always the same action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedAction(pub Action);

impl ActionSource for FixedAction {
    fn pick(&mut self, _: &Obs) -> Result<Action> {
        Ok(self.0)
    }
}

impl BatchSource for FixedAction {
    fn pick_all(&mut self, obs: &[&Obs]) -> Result<Vec<Action>> {
        Ok(vec![self.0; obs.len()])
    }
}

/// Uniformly random actions from a seeded ChaCha8 stream (the same on every platform).
#[derive(Debug, Clone)]
pub struct RandomActions {
    rng: ChaCha8Rng,
}

impl RandomActions {
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl ActionSource for RandomActions {
    fn pick(&mut self, _: &Obs) -> Result<Action> {
        use rand::RngExt;
        Action::try_from_index(self.rng.random_range(0..ACTION_COUNT))
    }
}
