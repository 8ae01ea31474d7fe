//! Invariants of the world over all 30 scenarios and many seeds with the IDM ego: no
//! collisions, no vehicle crosses the stop line on red, no negative speeds, every vehicle
//! leaves, and the ego completes.

use std::collections::HashMap;

use ecodrive_core::baselines::IdmPolicy;
use ecodrive_core::policy::step_with;
use ecodrive_core::world::{DT, World};
use ecodrive_core::{Scenario, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const SEEDS: u64 = 8;
/// A vehicle on the road longer than this is stuck (the longest trip is one red plus queue).
const MAX_DWELL_S: f64 = 200.0;

#[test]
fn all_scenarios_many_seeds_idm_ego() {
    let cfg = WorldConfig::default();
    for scenario in Scenario::grid() {
        for seed in 0..SEEDS {
            check_run(&cfg, scenario, seed);
        }
    }
}

fn check_run(cfg: &WorldConfig, scenario: Scenario, seed: u64) {
    let tag = format!("{scenario} seed {seed}");
    let mut world = World::new(
        cfg,
        Some(scenario.entry()),
        &mut ChaCha8Rng::seed_from_u64(seed),
    )
    .unwrap();
    let mut policy = IdmPolicy::new();
    let mut entered: HashMap<u32, f64> = HashMap::new();
    let mut left = 0usize;
    let mut extra_steps = (100.0 / DT) as usize;
    while extra_steps > 0 {
        step_with(&mut world, &mut policy).unwrap();
        if world.ego_run().is_some_and(|r| r.done()) {
            extra_steps -= 1;
        }
        let t = world.time();
        let mut on_road = 0;
        for v in world.vehicles() {
            assert!(
                v.v >= 0.0 && v.v.is_finite() && v.x.is_finite(),
                "{tag}: bad state {v:?}"
            );
            entered.entry(v.id).or_insert(t);
            on_road += 1;
            assert!(
                t - entered[&v.id] < MAX_DWELL_S,
                "{tag}: vehicle {} stuck since {}",
                v.id,
                entered[&v.id]
            );
        }
        left = entered.len() - on_road;
        assert_eq!(world.collisions(), 0, "{tag}: collision at t = {t}");
        assert_eq!(
            world.red_light_entries(),
            0,
            "{tag}: red-light entry at t = {t}"
        );
    }
    assert!(left > 20, "{tag}: only {left} vehicles left the road");
    let m = world.ego_run().unwrap().metrics();
    assert!(m.completed, "{tag}: ego did not complete: {m:?}");
    assert!(
        m.energy_kj > 0.0 && m.travel_time_s > 550.0 / 13.9,
        "{tag}: {m:?}"
    );
}
