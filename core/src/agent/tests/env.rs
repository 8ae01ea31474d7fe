//! The environment's API: ends of episodes, errors, determinism, random resets, and its
//! equivalence with the agent run as a policy.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::Scenario;
use crate::agent::*;
use crate::config::InitialVehicle;
use crate::policy::run_episode;
use crate::world::{EgoStatus, World};

#[test]
fn exit_terminates_and_the_time_limit_truncates() {
    let mut env = Env::new(quiet()).unwrap();
    let steps = run(&mut env, "C0S50", FixedAction(Action::FULL_ACCEL));
    let last = steps.last().unwrap();
    assert!(last.terminated && !last.truncated);
    assert!(
        steps[..steps.len() - 1]
            .iter()
            .all(|s| !s.terminated && !s.truncated)
    );
    assert!(env.step(0).unwrap_err().to_string().contains("call reset"));

    let mut cfg = quiet();
    cfg.world.ego.time_limit = 4.0;
    let mut env = Env::new(cfg).unwrap();
    let steps = run(&mut env, "C0S10", FixedAction(Action::KEEP));
    let last = steps.last().unwrap();
    assert!(last.truncated && !last.terminated);
    assert_eq!(last.info.status, EgoStatus::TimedOut);
    // 200 physics steps: the entry step in reset, then 4 per decision, the last one cut.
    let physics: usize = steps.iter().map(|s| s.info.physics_steps).sum();
    assert_eq!(physics + 1, 200);
    assert_eq!(last.info.physics_steps, 3);
    assert!((last.info.terms.time + 4.0).abs() < 1e-9);
}

#[test]
fn a_collision_terminates_with_the_danger_term() {
    // A vehicle starting from rest just ahead of the entry, and an ego whose brakes are too
    // weak (0.5 m/s^2) to keep behind it once the world lets it enter.
    let mut cfg = quiet();
    (cfg.world.ego.max_accel, cfg.world.ego.eb_decel) = (0.5, 0.5);
    cfg.world.initial.push(InitialVehicle {
        kind: crate::world::VehicleType::F,
        lane: 2,
        x: 6.5,
        v: 0.0,
        lane_changes: false,
    });
    let mut env = Env::new(cfg).unwrap();
    let steps = run(&mut env, "C0S50", FixedAction(Action::KEEP));
    let last = steps.last().unwrap();
    assert!(last.terminated && !last.truncated && last.info.collided);
    assert_eq!(last.info.status, EgoStatus::Collided);
    assert_eq!(last.info.terms.danger, -0.5);
}

#[test]
fn bad_calls_are_errors_not_panics() {
    let mut env = Env::new(quiet()).unwrap();
    assert!(
        env.step(0)
            .unwrap_err()
            .to_string()
            .contains("before reset")
    );
    env.reset(1, None).unwrap();
    assert!(env.step(13).unwrap_err().to_string().contains("13"));
    let mut cfg = quiet();
    cfg.entry_speed_kph = [10.0, 80.0];
    assert!(
        Env::new(cfg)
            .unwrap_err()
            .to_string()
            .contains("env.entry_speed_kph")
    );
    for debt in [-0.1, 1.5, f64::NAN] {
        let mut cfg = quiet();
        cfg.weights.exit_debt = debt;
        let err = Env::new(cfg).unwrap_err().to_string();
        assert!(err.contains("env.weights.exit_debt"), "{debt}: {err}");
    }
    for offset in [-0.5, 2.0, f64::INFINITY] {
        let mut cfg = quiet();
        cfg.weights.velocity_offset = offset;
        let err = Env::new(cfg).unwrap_err().to_string();
        assert!(
            err.contains("env.weights.velocity_offset"),
            "{offset}: {err}"
        );
    }
}

/// With `exit_debt = 1` the exit's decision pays for the speed the ego leaves without:
/// its energy term is the paper reward's less the run's whole debt, and nothing else moves.
#[test]
fn the_exit_decision_pays_the_exit_debt_when_the_reward_asks() {
    let run = |debt: f64| {
        let mut cfg = quiet();
        cfg.weights.exit_debt = debt;
        let mut env = Env::new(cfg).unwrap();
        episode(&mut env, 4, None, RandomActions::new(7))
    };
    let (paper, charged) = (run(0.0), run(1.0));
    assert_eq!(paper.len(), charged.len());
    let (last_p, last_c) = (paper.last().unwrap(), charged.last().unwrap());
    assert!(last_c.terminated, "the run must reach the exit");
    let debt = last_c.info.metrics.exit_debt.energy_kj;
    assert!(debt > 0.0, "random actions leave below the limit");
    assert!((last_p.info.terms.energy - last_c.info.terms.energy - debt).abs() < 1e-9);
    for (p, c) in paper.iter().zip(&charged).take(paper.len() - 1) {
        assert_eq!(p.reward, c.reward);
    }
}

/// With `debt_charge = decision` each decision pays the debt's change over it: the same
/// trip pays in all what the lump at the exit pays, less the debt of its entry speed, and
/// a decision that slows the ego pays for the speed it loses at once.
#[test]
fn decision_debt_charges_telescope_to_the_exit_lump() {
    let run = |charge: DebtCharge| {
        let mut cfg = quiet();
        cfg.weights.exit_debt = 1.0;
        cfg.weights.debt_charge = charge;
        let mut env = Env::new(cfg).unwrap();
        let s = Some(scenario("C20S30"));
        env.reset(4, s).unwrap();
        let entry = env.world().unwrap().ego_run().unwrap().debt_now();
        (entry, episode(&mut env, 4, s, RandomActions::new(7)))
    };
    let ((_, lump), (entry, spread)) = (run(DebtCharge::Exit), run(DebtCharge::Decision));
    assert_eq!(lump.len(), spread.len());
    assert!(
        spread.last().unwrap().terminated,
        "the run must reach the exit"
    );
    assert!(entry.energy_kj > 0.0, "C20S30 enters below the limit");
    let total = |steps: &[Step]| steps.iter().map(|s| s.info.terms.energy).sum::<f64>();
    assert!((total(&spread) - total(&lump) - entry.energy_kj).abs() < 1e-6);
    let mut slowed = 0;
    for (i, (l, s)) in lump.iter().zip(&spread).enumerate() {
        assert_eq!(l.info.speed, s.info.speed, "the same trip");
        assert_eq!(l.info.terms.velocity, s.info.terms.velocity);
        let before = if i == 0 {
            30.0 / 3.6
        } else {
            lump[i - 1].info.speed
        };
        if s.info.speed < before - 0.1 && i + 1 < lump.len() {
            assert!(s.info.terms.energy < l.info.terms.energy, "decision {i}");
            slowed += 1;
        }
    }
    assert!(slowed > 0, "random actions brake somewhere");
}

#[test]
fn same_seed_same_observations_and_rewards() {
    let run = |seed| {
        let mut env = Env::new(EnvConfig::default()).unwrap();
        let steps = episode(&mut env, seed, None, RandomActions::new(7));
        (env.scenario().unwrap(), steps)
    };
    let (s1, a) = run(3);
    let (s2, b) = run(3);
    assert_eq!(s1, s2);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        let bits = |s: &Step| {
            (
                s.obs
                    .vector_flat()
                    .iter()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>(),
                s.reward.to_bits(),
            )
        };
        assert_eq!(bits(x), bits(y));
    }
    let (s3, c) = run(4);
    assert!(s3 != s1 || c.len() != a.len());
}

#[test]
fn random_resets_draw_the_training_entry_range() {
    let env = Env::new(quiet()).unwrap();
    let entries: Vec<Scenario> = (0..200).map(|s| env.random_entry(s)).collect();
    assert!(
        entries
            .iter()
            .all(|e| (0.0..64.0).contains(&e.cycle_second) && (10.0..=50.0).contains(&e.speed_kph))
    );
    let early = entries.iter().filter(|e| e.cycle_second < 32.0).count();
    let slow = entries.iter().filter(|e| e.speed_kph < 30.0).count();
    assert!(
        (70..130).contains(&early) && (70..130).contains(&slow),
        "{early} {slow}"
    );
    assert_eq!(env.random_entry(5), env.random_entry(5));
}

#[test]
fn the_agent_as_a_policy_drives_exactly_as_the_environment() {
    let cfg = EnvConfig::default();
    let s = scenario("C20S30");
    let mut env = Env::new(cfg.clone()).unwrap();
    let steps = episode(&mut env, 2, Some(s), RandomActions::new(11));
    let from_env = steps.last().unwrap().info.metrics;

    let mut world = World::new(
        &cfg.world,
        Some(s.entry()),
        &mut ChaCha8Rng::seed_from_u64(2),
    )
    .unwrap();
    let mut agent = HybridAgent::new(RandomActions::new(11));
    run_episode(&mut world, &mut agent, |_| {}).unwrap();
    assert_eq!(world.ego_run().unwrap().metrics(), from_env);
    let env_events: Vec<Event> = events(&steps).copied().collect();
    assert_eq!(agent.events(), &env_events[..]);
}

#[test]
fn camera_observations_are_the_kept_frames_stacked() {
    use crate::agent::obs::{IMAGE_LEN, ImageStack};
    use crate::camera::Camera;
    let cfg = EnvConfig {
        camera: true,
        ..EnvConfig::default()
    };
    let mut env = Env::new(cfg).unwrap();
    let first = env.reset(3, Some("C30S20".parse().unwrap())).unwrap();
    let image = first
        .image
        .as_deref()
        .expect("camera on: an image in every observation");
    assert_eq!(image.len(), IMAGE_LEN);
    // The episode's first frame fills the stack.
    let frame = IMAGE_LEN / 4;
    assert!((1..4).all(|k| image[k * frame..(k + 1) * frame] == image[..frame]));
    // A camera driven beside the env on the same world keeps the same frames.
    let (mut beside, mut stack) = (Camera::new(), ImageStack::default());
    stack.reset(beside.capture(env.world().unwrap()).unwrap());
    for _ in 0..30 {
        let step = env.step(Action::KEEP.index()).unwrap();
        stack.push(beside.capture(env.world().unwrap()).unwrap());
        let image = step.obs.image.as_deref().unwrap();
        assert_eq!(image, stack.tensor());
        assert_eq!(
            &image[3 * frame..],
            env.camera().unwrap().input().as_slice()
        );
    }
    // Off by default: no rendering, no image.
    let mut env = Env::new(EnvConfig::default()).unwrap();
    assert!(env.reset(3, None).unwrap().image.is_none());
}

#[test]
fn without_the_rules_the_action_is_the_command_and_the_ego_can_collide() {
    // A vehicle standing 60 m ahead in the ego's lane: full throttle runs into it unless
    // the safety rules brake.
    let mut cfg = quiet();
    cfg.world.initial.push(InitialVehicle {
        kind: crate::world::VehicleType::F,
        lane: 2,
        x: 60.0,
        v: 0.0,
        lane_changes: false,
    });
    let full = FixedAction(Action::FULL_ACCEL);
    let mut ruled = Env::new(cfg.clone()).unwrap();
    let safe = run(&mut ruled, "C0S50", full);
    assert!(!safe.iter().any(|s| s.info.collided));
    cfg.rules = false;
    let mut raw = Env::new(cfg).unwrap();
    let steps = run(&mut raw, "C0S50", full);
    let last = steps.last().unwrap();
    assert!(last.terminated && last.info.collided, "{:?}", last.info);
    assert!(
        steps
            .iter()
            .all(|s| !s.info.overridden && s.info.events.is_empty())
    );
}

#[test]
fn a_policy_driving_the_environment_runs_exactly_as_in_evaluation() {
    use crate::baselines::{GraphPolicy, IdmPolicy};
    let cfg = EnvConfig::default();
    let make = |graph: bool| -> Box<dyn crate::Policy> {
        if graph {
            Box::new(GraphPolicy::new(&cfg.world).unwrap())
        } else {
            Box::new(IdmPolicy::new())
        }
    };
    let mut env = Env::new(cfg.clone()).unwrap();
    for (name, seed) in [("C30S20", 1), ("C0S50", 3)] {
        let s = scenario(name);
        for graph in [false, true] {
            let mut policy = make(graph);
            env.reset(seed, Some(s)).unwrap();
            let last = loop {
                let step = env.step_policy(policy.as_mut()).unwrap();
                if step.terminated || step.truncated {
                    break step;
                }
            };
            let mut world = World::new(
                &cfg.world,
                Some(s.entry()),
                &mut ChaCha8Rng::seed_from_u64(seed),
            )
            .unwrap();
            run_episode(&mut world, make(graph).as_mut(), |_| {}).unwrap();
            let m = world.ego_run().unwrap().metrics();
            assert_eq!(last.info.metrics, m, "{name} seed {seed} graph {graph}");
            assert!(m.completed);
        }
    }
}

/// `demand_vph` gives each random reset its own demand, drawn from the seed (the same
/// seed, the same demand and traffic), whole, within the range, into the world the
/// episode runs; a reset at a given scenario keeps the world's demand, as evaluation
/// does; a range the world cannot hold is refused by name.
#[test]
fn random_resets_draw_their_demand_from_the_seed() {
    let cfg = EnvConfig {
        demand_vph: Some([120.0, 900.0]),
        ..EnvConfig::default()
    };
    let mut env = Env::new(cfg.clone()).unwrap();
    let mut drawn = Vec::new();
    for seed in 0..40 {
        env.reset(seed, None).unwrap();
        let d = env.demand().expect("a random reset draws a demand");
        assert!((120.0..=900.0).contains(&d) && d.fract() == 0.0, "{d}");
        assert_eq!(env.world().unwrap().config().traffic.demand, vec![d; 5]);
        assert_eq!(env.random_demand(seed), Some(d));
        drawn.push(d);
    }
    assert!(drawn.iter().any(|&d| d < 300.0) && drawn.iter().any(|&d| d > 700.0));
    // The same seed replays the same traffic; a scenario's reset keeps 360 veh/h.
    let count = |env: &mut Env, seed, scenario| {
        env.reset(seed, scenario).unwrap();
        env.world().unwrap().vehicles().len()
    };
    let mut again = Env::new(cfg.clone()).unwrap();
    assert_eq!(count(&mut env, 7, None), count(&mut again, 7, None));
    env.reset(7, Some(scenario("C30S20"))).unwrap();
    assert_eq!(env.demand(), None);
    assert_eq!(env.world().unwrap().config().traffic.demand, vec![360.0; 5]);
    // Heavier demand, more vehicles on the road after the warm-up.
    let busy = |lo: f64| {
        let mut env = Env::new(EnvConfig {
            demand_vph: Some([lo, lo]),
            ..EnvConfig::default()
        })
        .unwrap();
        count(&mut env, 3, None)
    };
    assert!(busy(900.0) > busy(120.0));
    for bad in [
        [500.0, 100.0],
        [-1.0, 100.0],
        [f64::NAN, 100.0],
        [0.0, 1e9],
        [0.2, 0.8],
    ] {
        let err = Env::new(EnvConfig {
            demand_vph: Some(bad),
            ..EnvConfig::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("demand"), "{bad:?}: {err}");
    }
}
