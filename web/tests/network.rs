//! The page's forward pass equals the native one: the `cpu` preset's network, initialised
//! from a fixed seed, travels as safetensors bytes + manifest (the page's loading path) and
//! gives the golden Q-values on a fixed camera stack and vector sequence. The goldens were
//! printed by this test natively; in headless Chromium (candle with simd128) the values
//! must agree to float rounding (summation order differs between SIMD widths).

use candle_core::Device;
use ecodrive_core::WorldConfig;
use ecodrive_core::agent::{Obs, STACK};
use ecodrive_core::ego::sensors::{OBS_LEN, ObsScaling};
use ecodrive_core::network::weights::to_safetensors;
use ecodrive_core::network::{Manifest, Preset, QNetwork, Weights};

fn scaling() -> ObsScaling {
    ObsScaling::for_world(&WorldConfig::default())
}

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::*;
#[cfg(target_arch = "wasm32")]
wasm_bindgen_test_configure!(run_in_browser);

/// Q-values of the 13 actions, from the native run.
const GOLDEN: [f32; 13] = [
    -0.0043317466,
    0.0028454629,
    0.0039202524,
    -0.0044119516,
    -0.0039892998,
    -0.00055510923,
    -0.0015064456,
    -0.0060289856,
    -0.006041958,
    0.0018569408,
    -0.009236503,
    -0.00637595,
    -0.0035051876,
];

fn q_values() -> Vec<f32> {
    let dev = Device::Cpu;
    let cfg = Preset::Cpu.net();
    let (_, map) = QNetwork::init(&cfg, 20261214, &dev).unwrap();
    let manifest = Manifest::new("cpu", cfg, &scaling(), 0, 20261214, "test")
        .to_json()
        .unwrap();
    let bytes = to_safetensors(&map).unwrap();
    let weights = ecodrive_web::api::load_weights(&manifest, &bytes).unwrap();
    // A camera stack with structure in every channel, and a plausible vector sequence.
    let side = 80;
    let stack: Vec<u8> = (0..12 * side * side)
        .map(|i| {
            let (c, p) = (i / (side * side), i % (side * side));
            let (r, col) = (p / side, p % side);
            ((r * 3 + col * 5 + c * 17 + (r * col) % 7) % 256) as u8
        })
        .collect();
    let mut vectors = [[0.0f32; OBS_LEN]; STACK];
    for (k, v) in vectors.iter_mut().enumerate() {
        for (j, x) in v.iter_mut().enumerate() {
            *x = ((k * OBS_LEN + j) as f32 * 0.37).fract() - 0.2;
        }
    }
    let obs = Obs {
        vectors,
        image: Some(stack.into_boxed_slice()),
    };
    weights.net.q_values(&obs, &dev).unwrap()
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn forward_pass_matches_the_native_golden() {
    let q = q_values();
    println!("{q:?}");
    assert_eq!(q.len(), GOLDEN.len());
    // Relative to the values' scale: float rounding differs around 1e-7 of it.
    let scale = GOLDEN.iter().fold(0.0f32, |m, g| m.max(g.abs()));
    for (i, (&a, &b)) in q.iter().zip(&GOLDEN).enumerate() {
        assert!(
            (a - b).abs() <= 1e-4 * scale,
            "action {i}: {a} vs golden {b}"
        );
    }
    // The greedy action, what the agent acts on, is the same.
    let argmax = |v: &[f32]| ecodrive_core::network::agent::argmax(v);
    assert_eq!(argmax(&q), argmax(&GOLDEN));
}

/// Bytes that are not a policy are an error with a reason, not an abort.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn bad_weights_are_explained() {
    let cfg = Preset::Smoke.net();
    let manifest = Manifest::new("smoke", cfg, &scaling(), 0, 1, "test")
        .to_json()
        .unwrap();
    let err = ecodrive_web::api::load_weights(&manifest, b"not safetensors").unwrap_err();
    assert!(err.to_string().contains("safetensors"), "{err}");
    let err = ecodrive_web::api::load_weights("{}", b"").unwrap_err();
    assert!(err.to_string().contains("manifest"), "{err}");
    let _: fn(&str, &[u8]) -> ecodrive_core::Result<Weights> = ecodrive_web::api::load_weights;
}
