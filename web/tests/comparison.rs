//! A full comparison run to completion gives the same metrics in wasm as natively, and the
//! same as `ecodrive eval` (whose episodes the lockstep session reproduces bit for bit:
//! see `session::tests::lockstep_runs_equal_separate_episodes`). Runs natively under
//! `cargo test` and in headless Chromium under `wasm-pack test`.

use ecodrive_core::WorldConfig;
use ecodrive_core::ego::sensors::ObsScaling;
use ecodrive_core::network::weights::to_safetensors;
use ecodrive_core::network::{Manifest, Preset, QNetwork};
use ecodrive_core::world::{ExitDebt, RunMetrics};
use ecodrive_web::api::{PolicyWeights, Session, SessionOptions, load_weights};

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::*;
#[cfg(target_arch = "wasm32")]
wasm_bindgen_test_configure!(run_in_browser);

/// `ecodrive eval --policies idm,graph --scenarios C30S20 --seeds 7` gives these (runs.csv
/// prints them rounded: energy to 4 decimals, travel time to 3). Full precision here, as
/// the native run prints them with `{:?}`.
const GOLDEN: [(&str, RunMetrics); 2] = [
    (
        "graph",
        RunMetrics {
            energy_kj: GRAPH_ENERGY,
            energy_regen_kj: GRAPH_REGEN,
            travel_time_s: GRAPH_TIME,
            stops: 0,
            stopped_s: 0.0,
            lane_changes: 0,
            collisions: 0,
            red_light_violations: 0,
            completed: true,
            exit_speed: 11.30860090947438,
            exit_debt: ExitDebt {
                energy_kj: 57.49450733320151,
                seconds: 0.4479375923964515,
            },
        },
    ),
    (
        "idm",
        RunMetrics {
            energy_kj: IDM_ENERGY,
            energy_regen_kj: IDM_REGEN,
            travel_time_s: IDM_TIME,
            stops: 0,
            stopped_s: 0.0,
            lane_changes: 0,
            collisions: 0,
            red_light_violations: 0,
            completed: true,
            exit_speed: 13.287890499929707,
            exit_debt: ExitDebt {
                energy_kj: 14.266708957641022,
                seconds: 0.09918499595289454,
            },
        },
    ),
];
/// The HRL ego driven by [`seeded_policy`]'s network, natively.
const HRL_SEEDED: RunMetrics = RunMetrics {
    energy_kj: 561.2221010070772,
    energy_regen_kj: 365.72891461508607,
    travel_time_s: 54.73405370872924,
    stops: 0,
    stopped_s: 0.0,
    lane_changes: 0,
    collisions: 0,
    red_light_violations: 0,
    completed: true,
    exit_speed: 13.508456663651328,
    exit_debt: ExitDebt {
        energy_kj: 9.014937060087075,
        seconds: 0.06191340091884534,
    },
};
const GRAPH_ENERGY: f64 = 328.80576328711015;
const GRAPH_REGEN: f64 = 265.32774736853395;
const GRAPH_TIME: f64 = 52.92206281898764;
const IDM_ENERGY: f64 = 350.7052845979146;
const IDM_REGEN: f64 = 293.55298082510046;
const IDM_TIME: f64 = 57.316356390196916;

/// A network that drives the same everywhere: the `cpu` preset initialised from a fixed
/// seed (ChaCha8), through the page's loading path.
fn seeded_policy() -> PolicyWeights {
    let cfg = Preset::Cpu.net();
    let (_, map) = QNetwork::init(&cfg, 99, &candle_core::Device::Cpu).unwrap();
    let scaling = ObsScaling::for_world(&WorldConfig::default());
    let manifest = Manifest::new("cpu", cfg, &scaling, 0, 99, "test")
        .to_json()
        .unwrap();
    let bytes = to_safetensors(&map).unwrap();
    PolicyWeights::from_weights(load_weights(&manifest, &bytes).unwrap())
}

fn run_to_completion(policy: Option<&PolicyWeights>) -> Vec<(&'static str, RunMetrics)> {
    let options = SessionOptions {
        scenario: "C30S20".into(),
        seed: 7,
        demand: None,
        drive: false,
    };
    let mut session = Session::build(&options, policy).unwrap();
    // Batches of uneven size, as animation frames at top speed give.
    let mut n = 7;
    while !session.done() {
        session.step(n).unwrap();
        n = n % 50 + 13;
    }
    session
        .comparison()
        .runs()
        .iter()
        .map(|r| (r.policy_name(), r.metrics().unwrap()))
        .collect()
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn baselines_match_the_native_evaluation() {
    assert_eq!(run_to_completion(None), GOLDEN);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn three_way_comparison_with_a_network_matches_the_native_run() {
    let got = run_to_completion(Some(&seeded_policy()));
    for (p, m) in &got {
        println!("{p}: {m:?}");
    }
    assert_eq!(got[0], ("hrl", HRL_SEEDED));
    assert_eq!(got[1..], GOLDEN);
}
