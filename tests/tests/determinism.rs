//! Same seed, same bits: the golden digest of a whole run, pinned. The same value is asserted
//! in headless Chromium by web/tests/determinism.rs.

use ecodrive_core::baselines::IdmPolicy;
use ecodrive_core::digest::scenario_digest;
use ecodrive_core::{Scenario, WorldConfig};
use ecodrive_tests::golden_digest;

/// Update only on a deliberate change of the model, together with web/tests/determinism.rs.
const GOLDEN: &str = "a039f50c1c037dee";

#[test]
fn golden_digest_of_c30s20_seed_7() {
    assert_eq!(golden_digest(), GOLDEN);
}

#[test]
fn same_seed_same_bits_other_seed_other_bits() {
    let cfg = WorldConfig::default();
    let s: Scenario = "C40S30".parse().unwrap();
    let run = |seed| scenario_digest(&cfg, s, seed, &mut IdmPolicy::new()).unwrap();
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
}
