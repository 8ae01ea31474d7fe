//! Helpers shared by the cross-crate tests.

use ecodrive_core::Scenario;
use ecodrive_core::WorldConfig;
use ecodrive_core::baselines::IdmPolicy;
use ecodrive_core::digest::scenario_digest;

/// The scenario and seed whose whole-run digest is pinned natively and in wasm.
pub const GOLDEN_SCENARIO: &str = "C30S20";
pub const GOLDEN_SEED: u64 = 7;

/// Digest of the golden run with the IDM ego under the default configuration.
pub fn golden_digest() -> String {
    let scenario: Scenario = GOLDEN_SCENARIO.parse().expect("valid scenario name");
    scenario_digest(
        &WorldConfig::default(),
        scenario,
        GOLDEN_SEED,
        &mut IdmPolicy::new(),
    )
    .expect("default configuration is valid")
    .hex()
}
