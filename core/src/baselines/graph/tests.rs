//! GBTPA on hand-checkable cases, and on the paper's scenarios with traffic.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::baselines::IdmPolicy;
use crate::config::WorldConfig;
use crate::policy::{Policy, run_episode};
use crate::scenario::Scenario;
use crate::world::{DT, Phase, RunMetrics, Signal, World};

fn no_traffic() -> WorldConfig {
    let mut cfg = WorldConfig::default();
    cfg.traffic.demand = vec![0.0; 5];
    cfg
}

/// A run's metrics and, per step after entry, the ego's (x, v) after the step and the phase
/// during it.
struct Trace {
    metrics: RunMetrics,
    states: Vec<(f64, f64, Phase)>,
}

impl Trace {
    /// The phase during the step in which the ego crossed `line`.
    fn crossing_phase(&self, line: f64) -> Phase {
        self.states
            .iter()
            .find(|s| s.0 >= line)
            .expect("ego crossed")
            .2
    }
}

fn drive(cfg: &WorldConfig, s: Scenario, seed: u64, policy: &mut dyn Policy) -> Trace {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world = World::new(cfg, Some(s.entry()), &mut rng).unwrap();
    let mut states = Vec::new();
    let mut phase = world.spat().phase;
    run_episode(&mut world, policy, |w| {
        if let Some(e) = w.ego_vehicle() {
            states.push((e.x, e.v, phase));
        }
        phase = w.spat().phase;
    })
    .unwrap();
    Trace {
        metrics: world.ego_run().unwrap().metrics(),
        states,
    }
}

fn windows_at(cfg: &WorldConfig, cycle_second: f64) -> Vec<Window> {
    let signal = Signal::new(&cfg.signal, DT, cycle_second);
    green_windows(&signal, 0, GraphParams::default().green_buffer, 4)
}

#[test]
fn green_windows_are_shrunk_by_the_buffer_and_clipped_to_the_future() {
    let cfg = WorldConfig::default();
    let w = windows_at(&cfg, 0.0);
    assert_eq!(
        w[0],
        Window {
            open: 1.0,
            close: 19.0
        }
    );
    assert_eq!(
        w[1],
        Window {
            open: 65.0,
            close: 83.0
        }
    );
    // Mid-green the window opens now; in its last second it is gone.
    assert_eq!(
        windows_at(&cfg, 10.0)[0],
        Window {
            open: 0.0,
            close: 9.0
        }
    );
    let late = windows_at(&cfg, 19.5);
    assert!(
        (late[0].open - 45.5).abs() < 1e-9 && late.len() == 4,
        "{late:?}"
    );
    // In red the next green is the first window.
    assert_eq!(
        windows_at(&cfg, 30.0)[0],
        Window {
            open: 35.0,
            close: 53.0
        }
    );
}

#[test]
fn plans_respect_the_limits_and_arrive_inside_green() {
    let cfg = WorldConfig::default();
    let mut planner = Planner::new(&cfg, &GraphParams::default()).unwrap();
    let limit = cfg.road.speed_limit;
    let cases = [
        (0.0, 510.0, 13.889),
        (20.0, 510.0, 2.8),
        (50.0, 300.0, 8.0),
        (40.0, 123.4, 0.0),
    ];
    for (c, d0, v0) in cases {
        let plan = planner.plan(d0, v0, &windows_at(&cfg, c)).unwrap();
        let nodes = plan.nodes();
        assert_eq!((nodes[0].d, nodes[0].t), (d0, 0.0));
        for e in nodes.windows(2) {
            let a = (e[1].v - e[0].v) / (e[1].t - e[0].t);
            assert!(a.abs() <= cfg.ego.max_accel + 1e-9, "C{c}: a = {a}");
            assert!(
                e[1].v > 0.0 && e[1].v <= limit + 1e-9,
                "C{c}: v = {}",
                e[1].v
            );
            assert!(e[1].d < e[0].d && e[1].t > e[0].t);
            // The edge's kinematics: constant acceleration covers its length.
            let len = 0.5 * (e[0].v + e[1].v) * (e[1].t - e[0].t);
            assert!((len - (e[0].d - e[1].d)).abs() < 1e-9);
        }
        let arrival = plan.arrival();
        assert_eq!(arrival.d, 0.0);
        let second = (c + arrival.t).rem_euclid(64.0);
        assert!(
            (1.0..=19.0).contains(&second),
            "C{c}: arrives at cycle second {second}"
        );
    }
}

#[test]
fn an_open_green_is_driven_at_the_speed_limit() {
    // The time weight prices a second like cruising at the limit, so with the light green
    // all the way there is nothing to gain from going slower.
    let cfg = WorldConfig::default();
    let mut planner = Planner::new(&cfg, &GraphParams::default()).unwrap();
    let window = [Window {
        open: 0.0,
        close: 60.0,
    }];
    let plan = planner.plan(510.0, 8.0, &window).unwrap();
    let limit = cfg.road.speed_limit;
    // Up to the limit within about the 21.5 m that 3 m/s^2 needs, then held to the line.
    let nodes = plan.nodes();
    let reached = nodes.iter().position(|n| n.v == limit).unwrap();
    assert!(nodes[reached].d >= 480.0, "{nodes:?}");
    assert!(nodes[reached..].iter().all(|n| n.v == limit), "{nodes:?}");
}

#[test]
fn the_bucketed_search_is_close_to_a_fine_one() {
    let cfg = WorldConfig::default();
    let fine = GraphParams {
        bucket: 0.1,
        ..GraphParams::default()
    };
    let mut coarse = Planner::new(&cfg, &GraphParams::default()).unwrap();
    let mut fine = Planner::new(&cfg, &fine).unwrap();
    for (c, v0) in [(0.0, 10.0), (50.0, 40.0), (40.0, 20.0)] {
        let w = windows_at(&cfg, c);
        let a = coarse.plan(510.0, v0 / 3.6, &w).unwrap().cost();
        let b = fine.plan(510.0, v0 / 3.6, &w).unwrap().cost();
        assert!(a <= b * 1.002, "C{c}S{v0}: {a} vs {b} with fine buckets");
    }
}

#[test]
fn samples_follow_each_edge_and_hold_the_arrival_speed() {
    let cfg = WorldConfig::default();
    let mut planner = Planner::new(&cfg, &GraphParams::default()).unwrap();
    let plan = planner.plan(200.0, 6.0, &windows_at(&cfg, 40.0)).unwrap();
    for n in plan.nodes() {
        let s = plan.sample(n.t);
        assert!(
            (s.d - n.d).abs() < 1e-6 && (s.v - n.v).abs() < 1e-9,
            "{n:?} {s:?}"
        );
    }
    let end = plan.arrival();
    let after = plan.sample(end.t + 2.0);
    assert_eq!((after.v, after.a), (end.v, 0.0));
    assert!((after.d + 2.0 * end.v).abs() < 1e-9);
}

#[test]
fn bad_parameters_are_rejected_by_name() {
    let cfg = WorldConfig::default();
    let bad = GraphParams {
        dx: 0.0,
        ..GraphParams::default()
    };
    let err = Planner::new(&cfg, &bad).unwrap_err().to_string();
    assert!(err.contains("graph.dx"), "{err}");
    let too_fine = GraphParams {
        dx: 1.0,
        dv: 0.1,
        bucket: 0.05,
        ..GraphParams::default()
    };
    let err = GraphPolicy::with_params(&cfg, &too_fine)
        .unwrap_err()
        .to_string();
    assert!(err.contains("graph grid"), "{err}");
}

#[test]
fn a_green_window_that_forces_slowing_is_met_without_a_stop_and_with_less_energy() {
    // C0S50: at the limit the ego would reach the line at 36.7 s, in red; IDM stops there
    // until the green at 64 s, GBTPA slows down to arrive just after it.
    let cfg = no_traffic();
    let s = Scenario::new(0.0, 50.0);
    let graph = drive(&cfg, s, 1, &mut GraphPolicy::new(&cfg).unwrap());
    let idm = drive(&cfg, s, 1, &mut IdmPolicy::new());
    assert!(
        idm.metrics.stops >= 1,
        "IDM should have to stop: {:?}",
        idm.metrics
    );
    let m = graph.metrics;
    assert!(
        m.completed && m.stops == 0 && m.red_light_violations == 0,
        "{m:?}"
    );
    assert_eq!(graph.crossing_phase(cfg.road.stop_line), Phase::Green);
    assert!(
        m.energy_kj < idm.metrics.energy_kj,
        "graph {m:?} vs idm {:?}",
        idm.metrics
    );
    // It arrives soon after the green starts rather than dawdling through it.
    assert!(m.travel_time_s < idm.metrics.travel_time_s + 2.0, "{m:?}");
}

#[test]
fn with_no_reachable_window_it_stops_at_the_line_and_waits_for_green() {
    // 50 m from the line at 50 km/h as the red begins: even braking to the slowest level
    // at once it would reach the line about 40 s later, before the green after 41 s.
    let mut cfg = no_traffic();
    cfg.road.stop_line = 50.0;
    cfg.road.exit = 90.0;
    let entry = Scenario::new(23.0, 50.0);
    let mut planner = Planner::new(&cfg, &GraphParams::default()).unwrap();
    let v0 = entry.entry().speed;
    assert!(planner.plan(50.0, v0, &windows_at(&cfg, 23.0)).is_none());
    let trace = drive(&cfg, entry, 1, &mut GraphPolicy::new(&cfg).unwrap());
    let m = trace.metrics;
    assert!(
        m.completed && m.stops == 1 && m.red_light_violations == 0,
        "{m:?}"
    );
    assert_eq!(trace.crossing_phase(cfg.road.stop_line), Phase::Green);
    let stopped_at = trace.states.iter().find(|s| s.1 < 0.5).unwrap().0;
    assert!(
        (45.0..50.0).contains(&stopped_at),
        "stopped at x = {stopped_at}"
    );
}

#[test]
fn with_traffic_it_never_collides_never_enters_on_red_and_saves_energy() {
    let cfg = WorldConfig::default();
    let (mut graph_kj, mut idm_kj) = (0.0, 0.0);
    for seed in 1..=3 {
        for s in Scenario::grid() {
            let g = drive(&cfg, s, seed, &mut GraphPolicy::new(&cfg).unwrap()).metrics;
            assert!(
                g.completed && g.collisions == 0 && g.red_light_violations == 0,
                "{s} seed {seed}: {g:?}"
            );
            graph_kj += g.energy_kj;
            idm_kj += drive(&cfg, s, seed, &mut IdmPolicy::new())
                .metrics
                .energy_kj;
        }
    }
    assert!(graph_kj < idm_kj, "graph {graph_kj} kJ vs idm {idm_kj} kJ");
}
