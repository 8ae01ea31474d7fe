//! A full comparison run to completion gives the same metrics in wasm as natively, and the
//! same as `ecodrive eval` (whose episodes the lockstep session reproduces bit for bit:
//! see `session::tests::lockstep_runs_equal_separate_episodes`). Runs natively under
//! `cargo test` and in headless Chromium under `wasm-pack test`.

use ecodrive_core::world::RunMetrics;
use ecodrive_web::api::{Session, SessionOptions};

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
            lane_changes: 0,
            collisions: 0,
            red_light_violations: 0,
            completed: true,
        },
    ),
    (
        "idm",
        RunMetrics {
            energy_kj: IDM_ENERGY,
            energy_regen_kj: IDM_REGEN,
            travel_time_s: IDM_TIME,
            stops: 0,
            lane_changes: 0,
            collisions: 0,
            red_light_violations: 0,
            completed: true,
        },
    ),
];
const GRAPH_ENERGY: f64 = 320.70471837306127;
const GRAPH_REGEN: f64 = 271.3444353387296;
const GRAPH_TIME: f64 = 55.615984382526406;
const IDM_ENERGY: f64 = 348.2455011200537;
const IDM_REGEN: f64 = 282.6357343863635;
const IDM_TIME: f64 = 55.59300889007155;

fn run_to_completion() -> Vec<(&'static str, RunMetrics)> {
    let options = SessionOptions {
        scenario: "C30S20".into(),
        seed: 7,
        demand: None,
        drive: false,
    };
    let mut session = Session::build(&options, None).unwrap();
    // Batches of uneven size, as animation frames at top speed give.
    let mut n = 7;
    while !session.done() {
        session.step(n);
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
fn three_way_comparison_matches_the_native_evaluation() {
    let got = run_to_completion();
    for (p, m) in &got {
        println!("{p}: {m:?}");
    }
    assert_eq!(got, GOLDEN);
}
