//! Policy names on the command line, and the seeded RNG every command uses.

use anyhow::Result;
use ecodrive_core::baselines::IdmPolicy;
use ecodrive_core::{Policy, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Drivers of the ego that the command line knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PolicyName {
    Idm,
}

/// A fresh policy for one run.
pub fn make_policy(name: PolicyName, _cfg: &WorldConfig) -> Result<Box<dyn Policy>> {
    Ok(match name {
        PolicyName::Idm => Box::new(IdmPolicy::new()),
    })
}

/// The traffic RNG for a seed (ChaCha8: the same stream on every platform).
pub fn seeded(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}
