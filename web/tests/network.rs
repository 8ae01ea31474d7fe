//! The page's forward pass equals the native one, bit for bit: the `cpu` preset's network,
//! initialised from a fixed seed, travels as safetensors bytes + manifest (the page's
//! loading path) and gives the golden Q-values on a fixed camera stack and vector sequence
//! through the inference kernel the page acts with (`BatchNet`, whose summation order does
//! not depend on the SIMD width). The goldens were printed by this test natively; headless
//! Chromium (simd128) must give the same bits, and candle's composition the same values to
//! float rounding.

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

/// Q-values of the 13 actions, from the native run (`{:?}` prints the shortest decimal that
/// reads back as the same bits).
const GOLDEN: [f32; 13] = [
    -0.004331746,
    0.0028454575,
    0.0039202524,
    -0.004411954,
    -0.003989299,
    -0.00055510737,
    -0.0015064455,
    -0.0060289865,
    -0.006041957,
    0.001856935,
    -0.0092365015,
    -0.006375948,
    -0.0035051904,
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
    let candle = weights.net.q_values(&obs, &dev).unwrap();
    let mut net = weights.batch.clone();
    let q = net.q_values(&[&obs]).unwrap()[0].to_vec();
    let scale = candle.iter().fold(0.0f32, |m, g| m.max(g.abs()));
    for (a, b) in q.iter().zip(&candle) {
        assert!((a - b).abs() <= 1e-4 * scale, "{a} vs candle's {b}");
    }
    q
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn forward_pass_matches_the_native_golden() {
    let q = q_values();
    println!("{q:?}");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&q), bits(&GOLDEN));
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
