//! The ego's entry is never into an unavoidable collision: traffic seed 20225 had a type-B
//! car change from lane 1 into lane 2 a few metres ahead of the ego as it entered at
//! 40-50 km/h, at every entry cycle second of the grid (holding back arrivals in the ego's
//! lane did not stop lane changes into it).

use ecodrive_core::baselines::{GraphPolicy, IdmPolicy};
use ecodrive_core::policy::run_episode;
use ecodrive_core::world::World;
use ecodrive_core::{Policy, Scenario, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Runs one episode; returns (the world's collisions, the ego's metrics).
fn run(cfg: &WorldConfig, scenario: Scenario, seed: u64, policy: &mut dyn Policy) -> (u64, String) {
    let mut world = World::new(
        cfg,
        Some(scenario.entry()),
        &mut ChaCha8Rng::seed_from_u64(seed),
    )
    .expect("valid configuration");
    run_episode(&mut world, policy, |_| {});
    let m = world.ego_run().expect("the ego entered").metrics();
    assert!(m.completed, "{scenario} seed {seed}: {m:?}");
    (world.collisions(), format!("{m:?}"))
}

#[test]
fn the_ego_never_enters_beside_a_car_changing_into_its_lane() {
    let cfg = WorldConfig::default();
    for c in ecodrive_core::scenario::GRID_C {
        for s in [40.0, 50.0] {
            let scenario = Scenario::new(c as f64, s);
            let (idm, m) = run(&cfg, scenario, 20225, &mut IdmPolicy::new());
            assert_eq!(idm, 0, "IDM {scenario}: {m}");
            let graph = &mut GraphPolicy::new(&cfg).unwrap();
            let (graph, m) = run(&cfg, scenario, 20225, graph);
            assert_eq!(graph, 0, "Graph {scenario}: {m}");
        }
    }
}
