//! The golden digest of tests/tests/determinism.rs, asserted in headless Chromium: the
//! world gives the same bits in wasm as natively.

use wasm_bindgen_test::*;

wasm_bindgen_test_configure!(run_in_browser);

/// Same value as the native golden in tests/tests/determinism.rs (C30S20, seed 7, IDM ego).
const GOLDEN: &str = "a039f50c1c037dee";

#[wasm_bindgen_test]
fn golden_digest_matches_native() {
    assert_eq!(ecodrive_web::scenario_digest("C30S20", 7).unwrap(), GOLDEN);
}

#[wasm_bindgen_test]
fn bad_scenario_is_an_error_not_an_abort() {
    assert!(ecodrive_web::scenario_digest("C99S20", 7).is_err());
}
