//! The oracle on the paper's scenarios with traffic: what must hold by its construction.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::scenario::Scenario;

fn run(cfg: &WorldConfig, s: Scenario, seed: u64, policy: &mut dyn Policy) -> RunMetrics {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world = World::new(cfg, Some(s.entry()), &mut rng).unwrap();
    run_episode(&mut world, policy, |_| {}).unwrap();
    world.ego_run().unwrap().metrics()
}

/// A fixed set: where GBTPA misses its green behind a queue (C40, seeds 2 and 6), where
/// it saves most (C0, C50), and a light one between.
const RUNS: [(f64, f64, u64); 5] = [
    (40.0, 10.0, 2),
    (40.0, 20.0, 6),
    (0.0, 30.0, 1),
    (50.0, 20.0, 3),
    (30.0, 40.0, 4),
];

fn priced(m: &RunMetrics, price: f64) -> f64 {
    m.energy_kj * 1000.0 + price * m.travel_time_s
}

#[test]
fn the_oracle_drives_exactly_the_replay_it_chose_and_never_costs_more_than_graph_or_idm() {
    let cfg = WorldConfig::default();
    for price in [1000.0, 4000.0] {
        let params = GraphParams {
            time_weight: price,
            ..GraphParams::default()
        };
        for (c, s, seed) in RUNS {
            let scenario = Scenario::new(c, s);
            let mut oracle = OraclePolicy::with_params(&cfg, &params).unwrap();
            let m = run(&cfg, scenario, seed, &mut oracle);
            let chosen = *oracle.chosen().expect("the oracle chose a replay");
            // The real run is its replay, bit for bit (the world is deterministic).
            assert_eq!(m, chosen.metrics, "{scenario} seed {seed}");
            assert!(chosen.safe(), "{scenario} seed {seed}: {chosen:?}");
            let graph = run(
                &cfg,
                scenario,
                seed,
                &mut GraphPolicy::with_params(&cfg, &params).unwrap(),
            );
            let idm = run(&cfg, scenario, seed, &mut IdmPolicy::new());
            // Its replays of GBTPA and IDM are those runs...
            assert_eq!(oracle.replays()[0].metrics, idm);
            assert_eq!(oracle.replays()[1].metrics, graph);
            // ...so at its own time price it never costs more than either.
            assert!(
                priced(&m, price) <= priced(&graph, price),
                "{scenario} seed {seed}"
            );
            assert!(
                priced(&m, price) <= priced(&idm, price),
                "{scenario} seed {seed}"
            );
        }
    }
}

#[test]
fn on_a_free_road_the_oracle_meets_no_leader_and_stops_after_one_round() {
    // No traffic: no replay meets a leader, so the first round behind the (no) leaders
    // meets nothing new and the rounds stop there. Its plan is GBTPA's search from the
    // entry without stale replans, which follows less closely (C0S50: 203.9 kJ against
    // GBTPA's 195.5); the oracle then drives GBTPA's replay.
    let mut cfg = WorldConfig::default();
    cfg.traffic.demand = vec![0.0; cfg.road.lanes];
    for (c, s) in [(0.0, 50.0), (30.0, 20.0), (50.0, 10.0)] {
        let scenario = Scenario::new(c, s);
        let mut oracle = OraclePolicy::new(&cfg).unwrap();
        let m = run(&cfg, scenario, 1, &mut oracle);
        let probes: Vec<Probe> = oracle.replays().iter().map(|r| r.probe).collect();
        assert_eq!(
            probes,
            [Probe::Idm, Probe::Graph, Probe::Behind(1)],
            "{scenario}"
        );
        let least = oracle
            .replays()
            .iter()
            .map(|r| r.cost)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(priced(&m, 4000.0), least, "{scenario}");
    }
}

#[test]
fn with_no_rounds_the_oracle_is_the_better_of_graph_and_idm_in_hindsight() {
    let cfg = WorldConfig::default();
    let (c, s, seed) = RUNS[0];
    let scenario = Scenario::new(c, s);
    let mut oracle = OraclePolicy::new(&cfg).unwrap().with_rounds(0);
    let m = run(&cfg, scenario, seed, &mut oracle);
    assert_eq!(oracle.replays().len(), 2);
    let best = oracle
        .replays()
        .iter()
        .map(|r| r.cost)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(priced(&m, 4000.0), best);
}
