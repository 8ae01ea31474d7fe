//! ecodrive-web: the trained policy against IDM and GBTPA in the browser. A thin shell over
//! `ecodrive-core`: a comparison session ([`session`]) that runs several egos in lockstep on
//! the same traffic, the road view's shapes ([`scene`]), the keyboard driver ([`you`]), and
//! the JavaScript surface ([`api`]; the wgpu view lives in `view`, browser only). Calls are
//! coarse, errors reach JavaScript as exceptions, nothing aborts the page.

pub mod api;
pub mod scene;
pub mod session;
pub mod timing;
#[cfg(target_arch = "wasm32")]
mod view;
pub mod you;

use ecodrive_core::baselines::IdmPolicy;
use ecodrive_core::digest;
use ecodrive_core::{Scenario, WorldConfig};
use wasm_bindgen::prelude::*;

/// Runs when the module is instantiated: panics go to the browser console with their
/// message and location instead of an opaque "unreachable".
#[cfg(target_arch = "wasm32")]
#[wasm_bindgen(start)]
fn start() {
    console_error_panic_hook::set_once();
}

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
