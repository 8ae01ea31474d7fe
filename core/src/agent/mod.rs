//! The hybrid agent (the paper's HRL): rules around a learned policy.
//!
//! - [`action`]: the 13 discrete actions.
//! - [`manager`]: the decision manager (emergency brake, stop-in-red, start-in-green, else
//!   the learned action).
//! - [`safety`]: the safety-based rules of Algorithm 1 on the manager's output.
//! - [`controller`]: both per physics step, with the held action and the override log.
//! - [`reward`]: the LSTR reward, term by term.
//! - [`obs`]: the select-stacked observation.
//! - [`source`]: what picks the learned action ([`ActionSource`]).
//! - [`hybrid`]: the agent as a [`crate::Policy`]; [`env`]: the Gymnasium-style training
//!   environment. Both run the same [`Controller`].
//! - [`lockstep`]: many agents' episodes stepped together, their decisions batched
//!   ([`BatchSource`]).
//!
//! docs/agent.md describes the rules, the reward and the environment, and the choices made
//! where the paper is silent.

pub mod action;
pub mod controller;
pub mod env;
pub mod hybrid;
pub mod lockstep;
pub mod manager;
pub mod obs;
pub mod reward;
pub mod safety;
pub mod source;

pub use action::{ACTION_COUNT, Action};
pub use controller::{Controller, Event, EventKind};
pub use env::{Env, EnvConfig, Step, StepInfo};
pub use hybrid::HybridAgent;
pub use manager::Mode;
pub use obs::{Obs, STACK};
pub use reward::{DebtCharge, EnergyUnit, RewardTerms, RewardWeights};
pub use source::{ActionSource, BatchSource, FixedAction, RandomActions};

#[cfg(test)]
mod tests;
