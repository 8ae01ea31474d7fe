//! The collisions issue 13 reported, each the world's fault, never again:
//! - traffic seed 20225, every C at S40 and S50: a type-B car changed from lane 1 into
//!   lane 2 a few metres ahead of the ego as it entered (holding back arrivals in the ego's
//!   lane did not stop lane changes into it);
//! - seed 20127 at C30S20 and C40S20 (Graph, 14.5 s after entry): a cut-in ahead of a type
//!   A made its IDM brake at 56 m/s^2, 5 m ahead of the ego;
//! - seed 20272 at C50S50 (Graph, 82 s after entry): the ego and a car two lanes over
//!   started changing into the lane between them on the same step;
//! - seed 20144, every C at S40 and S50 and C20-C50 at S30 (the shipped HRL, seventh
//!   session's 10,020-run grid sweep): the agent asked for a lane change at its first
//!   decision, and a type-D arrival appeared at x = 0 in the target lane on the same step,
//!   beside the ego, because arrivals were placed before the ego's change started.

use ecodrive_core::baselines::{GraphPolicy, IdmPolicy};
use ecodrive_core::policy::run_episode;
use ecodrive_core::world::{EgoCommand, Side, World};
use ecodrive_core::{Policy, Result, Scenario, WorldConfig};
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
    run_episode(&mut world, policy, |_| {}).unwrap();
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

#[test]
fn graph_never_meets_a_cut_in_it_cannot_brake_for_or_a_shared_lane_change() {
    let cfg = WorldConfig::default();
    for (name, seed) in [("C30S20", 20127), ("C40S20", 20127), ("C50S50", 20272)] {
        let scenario: Scenario = name.parse().unwrap();
        for policy in [
            &mut GraphPolicy::new(&cfg).unwrap() as &mut dyn Policy,
            &mut IdmPolicy::new(),
        ] {
            let (collisions, m) = run(&cfg, scenario, seed, policy);
            assert_eq!(collisions, 0, "{} {name} seed {seed}: {m}", policy.name());
        }
    }
}

/// IDM that asks for a change toward lane + 1 at its first step on the road, as the shipped
/// HRL did at seed 20144.
struct ChangesAtEntry {
    idm: IdmPolicy,
    asked: bool,
}

impl Policy for ChangesAtEntry {
    fn name(&self) -> &'static str {
        "changes-at-entry"
    }

    fn act(&mut self, world: &World) -> Result<EgoCommand> {
        let mut cmd = self.idm.act(world)?;
        if !std::mem::replace(&mut self.asked, true) {
            cmd.lane_change = Some(Side::Right);
        }
        Ok(cmd)
    }
}

#[test]
fn an_arrival_never_appears_in_the_lane_the_ego_is_changing_into() {
    let cfg = WorldConfig::default();
    for c in ecodrive_core::scenario::GRID_C {
        for s in [30.0, 40.0, 50.0] {
            let scenario = Scenario::new(c as f64, s);
            let policy = &mut ChangesAtEntry {
                idm: IdmPolicy::new(),
                asked: false,
            };
            let (collisions, m) = run(&cfg, scenario, 20144, policy);
            assert_eq!(collisions, 0, "{scenario}: {m}");
        }
    }
}
