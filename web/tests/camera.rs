//! The camera's golden digest (core/src/camera/tests.rs), asserted in headless Chromium:
//! the renderer and the resize give the same bytes in wasm as natively.

use wasm_bindgen_test::*;

wasm_bindgen_test_configure!(run_in_browser);

/// Same value as `GOLDEN` in core/src/camera/tests.rs.
const GOLDEN: &str = "eb4778933c9c5296";

#[wasm_bindgen_test]
fn camera_reference_frame_matches_native() {
    assert_eq!(ecodrive_core::camera::reference_digest().hex(), GOLDEN);
}
