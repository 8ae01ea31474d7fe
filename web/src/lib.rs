//! ecodrive-web: the core world in the browser. A thin shell over `ecodrive-core`: calls
//! are coarse, errors reach JavaScript as exceptions, nothing aborts the page.

use ecodrive_core::baselines::IdmPolicy;
use ecodrive_core::digest;
use ecodrive_core::{Scenario, WorldConfig};
use wasm_bindgen::prelude::*;

/// Hex digest of a whole run of `scenario` (e.g. "C30S20") with traffic seed `seed` and the
/// IDM ego: the same value as `ecodrive simulate --digest`'s core digest natively.
#[wasm_bindgen(js_name = scenarioDigest)]
pub fn scenario_digest(scenario: &str, seed: u64) -> Result<String, JsError> {
    let scenario: Scenario = scenario.parse()?;
    let d = digest::scenario_digest(
        &WorldConfig::default(),
        scenario,
        seed,
        &mut IdmPolicy::new(),
    )?;
    Ok(d.hex())
}
