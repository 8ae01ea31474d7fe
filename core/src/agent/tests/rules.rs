//! The controller and the rules in the world.

use super::*;
use crate::Scenario;
use crate::agent::safety::CancelReason;
use crate::agent::*;
use crate::config::{InitialVehicle, VehicleParams};
use crate::ego::sensors::perceive;
use crate::world::{EgoStatus, Side};

#[test]
fn lane_change_is_requested_once_and_the_longitudinal_action_is_held() {
    let cfg = quiet().world;
    let world = entered(&cfg, "C0S30");
    let mut c = Controller::new();
    c.decide(Action::LEFT);
    let p = perceive(&world).unwrap();
    let first = c.command(&world, &p);
    assert_eq!(first.cmd.lane_change, Some(Side::Left));
    assert_eq!(first.cmd.accel, 0.0);
    let again = c.command(&world, &p);
    assert_eq!(again.cmd.lane_change, None, "one request per decision");
    c.decide(Action::from_index(2).unwrap());
    for _ in 0..4 {
        let d = c.command(&world, &p);
        assert_eq!((d.mode, d.cmd.accel), (Mode::Learned, 0.6 * 3.0));
    }
    assert!(c.events().is_empty());
}

#[test]
fn cutting_in_close_behind_a_slow_car_is_cancelled() {
    // A car crawling in lane 1, its rear bumper `gap` m ahead of the ego in lane 2.
    let command = |gap: f64| {
        let mut cfg = quiet().world;
        let x = 30.0 / 3.6 * crate::world::DT + 4.5 + gap;
        cfg.initial.push(InitialVehicle {
            kind: crate::world::VehicleType::F,
            lane: 1,
            x,
            v: 1.0,
            lane_changes: false,
        });
        let world = entered(&cfg, "C0S30");
        let mut c = Controller::new();
        c.decide(Action::LEFT);
        let p = perceive(&world).unwrap();
        assert!(!p.warnings.w_l, "the side radar alone does not warn");
        c.command(&world, &p)
    };
    // 30 km/h behind 1 m/s: W_d = 3 + 7.33^2 / 6 = 12 m.
    let d = command(8.0);
    assert_eq!(d.cmd.lane_change, None);
    assert_eq!(
        d.overrides.lane_change,
        Some((Side::Left, CancelReason::Gap))
    );
    assert!(d.dangerous);
    assert_eq!(command(20.0).cmd.lane_change, Some(Side::Left));
}

/// A quiet road with a crawling vehicle (1 m/s) `x` m down the ego's lane at the start.
fn behind_a_crawler(x: f64) -> Env {
    let mut cfg = quiet();
    cfg.world.vehicles.f = VehicleParams {
        a: 0.5,
        b: 1.5,
        s0: 5.0,
        t: 1.5,
        v_tar: 1.0,
        r_lat: 0.0,
    };
    cfg.world.initial.push(InitialVehicle {
        kind: crate::world::VehicleType::F,
        lane: 2,
        x,
        v: 1.0,
        lane_changes: false,
    });
    let mut env = Env::new(cfg).unwrap();
    env.reset(1, Some(scenario("C0S50"))).unwrap();
    env
}

fn brakes(steps: &[Step]) -> Vec<u64> {
    events(steps)
        .filter(|e| {
            matches!(
                e.kind,
                EventKind::Rule(Mode::Emergency) | EventKind::ForwardBrake { .. }
            )
        })
        .map(|e| e.step)
        .collect()
}

#[test]
fn emergency_rules_act_between_decisions_and_prevent_the_collision() {
    // The ego enters at 50 km/h 25 m behind the crawler, inside its forward warning
    // distance; the source floors it.
    let mut env = behind_a_crawler(30.0);
    let mut starts = Vec::new();
    let mut all = Vec::new();
    for _ in 0..200 {
        starts.push(env.world().unwrap().step_count());
        let s = env.step(Action::FULL_ACCEL.index()).unwrap();
        assert!(!s.terminated && !s.truncated);
        all.push(s);
    }
    assert_eq!(env.world().unwrap().collisions(), 0);
    let braking = brakes(&all);
    assert!(!braking.is_empty());
    assert!(
        braking.iter().any(|s| !starts.contains(s)),
        "some emergency braking acts between decisions: {braking:?}"
    );
    // Overriding the learned action is dangerous; the term says so.
    let flagged = all.iter().filter(|s| s.info.overridden).count();
    assert!(flagged > 0);
    assert!(
        all.iter()
            .all(|s| (s.info.terms.danger == -0.5) == (s.info.overridden || s.info.collided))
    );
}

#[test]
fn flooring_it_toward_a_slow_leader_is_held_to_idm_car_following() {
    // Full throttle from 75 m behind the crawler: the guard caps the learned acceleration
    // at the IDM ego's, so the ego settles behind it without one emergency brake, forward
    // warning or danger penalty (the policy is not charged for what the guard does).
    let mut env = behind_a_crawler(80.0);
    let mut all = Vec::new();
    for _ in 0..400 {
        let s = env.step(Action::FULL_ACCEL.index()).unwrap();
        all.push(s);
    }
    let world = env.world().unwrap();
    assert_eq!(world.collisions(), 0);
    assert_eq!(brakes(&all), Vec::<u64>::new());
    assert!(all.iter().all(|s| !s.info.overridden));
    let p = perceive(world).unwrap();
    assert!(
        p.v < 1.5 && p.radar.d_f < 20.0,
        "following: v {} gap {}",
        p.v,
        p.radar.d_f
    );
}

#[test]
fn a_red_light_is_stopped_for_and_left_on_green() {
    // Entering at cycle second 0 at 50 km/h reaches the line during red (about second 37).
    let mut env = Env::new(quiet()).unwrap();
    let steps = run(&mut env, "C0S50", FixedAction(Action::FULL_ACCEL));
    let last = steps.last().unwrap();
    assert!(last.terminated && !last.truncated);
    assert_eq!(last.info.status, EgoStatus::Exited);
    assert_eq!(last.info.metrics.red_light_violations, 0);
    assert_eq!(last.info.metrics.stops, 1, "{:?}", last.info.metrics);
    let kinds: Vec<EventKind> = events(&steps).map(|e| e.kind).collect();
    let sir = kinds
        .iter()
        .position(|k| *k == EventKind::Rule(Mode::StopInRed))
        .unwrap();
    let sig = kinds
        .iter()
        .position(|k| *k == EventKind::Rule(Mode::StartInGreen))
        .unwrap();
    assert!(sir < sig);
    // Start-in-green held the ego until 5 m/s or the line: by the end of its last
    // decision (after which the learned action drives) one of the two holds.
    let last_sig = steps
        .iter()
        .rposition(|s| s.info.steps_in(Mode::StartInGreen) > 0)
        .unwrap();
    let obs = steps[last_sig].obs.latest();
    let (d_r, v) = (obs[7] * 510.0, obs[10] * 13.889);
    assert!(v >= 5.0 || d_r <= 0.0, "v {v} d_r {d_r}");
    assert!(
        steps[last_sig + 1..]
            .iter()
            .all(|s| s.info.steps_in(Mode::Learned) == s.info.physics_steps as u32)
    );
}

#[test]
fn the_waiting_terms_count_the_held_and_stood_seconds_and_their_weights_price_them() {
    let drive = |hold: f64, stand: f64| {
        let mut cfg = quiet();
        (cfg.weights.hold, cfg.weights.stand) = (hold, stand);
        run(
            &mut Env::new(cfg).unwrap(),
            "C0S50",
            FixedAction(Action::FULL_ACCEL),
        )
    };
    let (free, priced) = (drive(0.0, 0.0), drive(4.8, 2.0));
    let held: u32 = free.iter().map(|s| s.info.steps_in(Mode::StopInRed)).sum();
    assert!(held > 100, "the ego waits out a red: {held} steps");
    let sum = |f: fn(&RewardTerms) -> f64| free.iter().map(|s| f(&s.info.terms)).sum::<f64>();
    assert!((sum(|t| t.hold) + f64::from(held) * crate::world::DT).abs() < 1e-9);
    // It stood at the line for part of the hold (the rest was braking to it).
    let stood = free.last().unwrap().info.metrics.stopped_s;
    assert!(
        stood > 1.0 && stood < f64::from(held) * crate::world::DT,
        "{stood} s"
    );
    assert!((sum(|t| t.stand) + stood).abs() < 1e-9);
    // The prices change the reward and nothing the ego does.
    assert_eq!(free.len(), priced.len());
    for (a, b) in free.iter().zip(&priced) {
        assert_eq!(a.info.metrics, b.info.metrics);
        let (h, s) = (a.info.terms.hold, a.info.terms.stand);
        assert!((a.reward - b.reward + 4.8 * h + 2.0 * s).abs() < 1e-9);
    }
    let (mut nan, mut inf, mut paid) = (quiet(), quiet(), quiet());
    (nan.weights.hold, inf.weights.stand) = (f64::NAN, f64::INFINITY);
    paid.weights.stand = -1.0;
    for (bad, name) in [
        (nan, "env.weights.hold"),
        (inf, "env.weights.stand"),
        (paid, "env.weights.stand"),
    ] {
        let err = Env::new(bad).unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
    }
}

#[test]
fn a_stopped_ego_follows_its_queue_when_the_leader_pulls_away() {
    // A policy that only brakes, entering at 10 km/h with a car standing 15 m ahead that
    // drives off: it stops at once, and from then on only queue start moves it (unless
    // training switched the rule off).
    let distance = |leader: bool, queue_start: bool| {
        let mut cfg = quiet();
        cfg.queue_start = queue_start;
        if leader {
            cfg.world.initial.push(InitialVehicle {
                kind: crate::world::VehicleType::C,
                lane: 2,
                x: 15.0,
                v: 0.0,
                lane_changes: false,
            });
        }
        let mut env = Env::new(cfg).unwrap();
        let mut episode = || {
            env.reset(1, Some(scenario("C0S10"))).unwrap();
            (0..200)
                .map(|_| env.step(Action::FULL_BRAKE.index()).unwrap())
                .collect::<Vec<Step>>()
        };
        // The second episode is measured: a reset keeps the rules as configured.
        episode();
        let steps = episode();
        let world = env.world().unwrap();
        assert_eq!(world.collisions(), 0);
        let starts = events(&steps)
            .filter(|e| e.kind == EventKind::Rule(Mode::QueueStart))
            .count();
        (world.ego_vehicle().unwrap().x, starts)
    };
    let (alone, starts) = distance(false, true);
    assert!(alone < 2.0, "no leader, nothing to follow: {alone} m");
    assert_eq!(starts, 0);
    let (queued, starts) = distance(true, true);
    assert!(queued > 10.0, "followed the leader to {queued} m");
    assert!(starts > 0);
    // Switched off, the rule never takes the ego.
    let (stayed, starts) = distance(true, false);
    assert!(stayed < 2.0, "queue start is off: {stayed} m");
    assert_eq!(starts, 0);
}

#[test]
fn braking_late_in_yellow_is_held_off_so_the_ego_never_enters_on_red() {
    // Full speed until the light turns yellow, then full braking: the classic way into the
    // dilemma zone. At 50 km/h the ego meets the yellow onset 10 m (entry second 48) to
    // 38 m (second 50) before the line; braking at 3 m/s^2 from 28 to 32 m out would carry
    // it over the line just after the yellow ends (entries near second 49.5).
    let mut env = Env::new(quiet()).unwrap();
    let mut guarded = 0;
    for k in 0..=20 {
        let c = 48.0 + 0.1 * f64::from(k);
        let steps = episode(&mut env, 1, Some(Scenario::new(c, 50.0)), brake_in_yellow);
        let m = steps.last().unwrap().info.metrics;
        assert!(
            m.completed && m.red_light_violations == 0 && m.collisions == 0,
            "C{c}: {m:?}"
        );
        guarded += events(&steps)
            .filter(|e| e.kind == EventKind::YellowNoBrake)
            .count();
    }
    assert!(guarded > 0, "the guard acted in at least one entry");
}

#[test]
fn the_arrival_rule_lets_through_glides_the_papers_stops_and_never_enters_on_red() {
    use crate::agent::manager::StopRule;
    // Holding the entry speed, or flooring it, from every other second of the 64 s cycle.
    let mut envs = [StopRule::Paper, StopRule::Arrival].map(|stop_rule| {
        Env::new(EnvConfig {
            stop_rule,
            ..quiet()
        })
        .unwrap()
    });
    let (mut glides, mut capped) = (0, 0);
    for c in (0..64).step_by(2) {
        for kph in [30.0, 40.0] {
            for action in [Action::KEEP, Action::FULL_ACCEL] {
                let s = Some(Scenario::new(f64::from(c), kph));
                let [paper, arrival] = envs
                    .each_mut()
                    .map(|env| episode(env, 1, s, FixedAction(action)));
                let (p, a) = (
                    paper.last().unwrap().info.metrics,
                    arrival.last().unwrap().info.metrics,
                );
                for m in [p, a] {
                    assert!(
                        m.completed && m.red_light_violations == 0 && m.collisions == 0,
                        "C{c}S{kph} {action:?}: {m:?}"
                    );
                }
                // Only a stop the paper's rule made can go: the arrival rule adds none.
                assert!(a.stops <= p.stops, "C{c}S{kph} {action:?}: {p:?} {a:?}");
                glides += usize::from(a.travel_time_s < p.travel_time_s - 0.5);
                capped += events(&arrival)
                    .filter(|e| e.kind == EventKind::RedGlide)
                    .count();
                if action == Action::KEEP {
                    // Holding the speed, the let-through ego is never capped.
                    assert!(!events(&arrival).any(|e| e.kind == EventKind::RedGlide));
                }
            }
        }
    }
    assert!(glides > 0, "some entries glide through on green, faster");
    assert!(
        capped > 0,
        "flooring it in red is held to an arrival after green"
    );
}

#[test]
fn cancelled_lane_changes_are_dangerous_and_started_ones_cost_lanechange() {
    let mut env = Env::new(quiet()).unwrap();
    env.reset(1, Some(scenario("C0S30"))).unwrap();
    let s = env.step(Action::LEFT.index()).unwrap();
    assert!(s.info.lane_change_started && !s.info.overridden);
    assert_eq!((s.info.terms.lanechange, s.info.terms.danger), (-0.1, 0.0));
    // From the leftmost lane there is no lane to the left.
    let mut cfg = quiet();
    cfg.world.ego.lane = 0;
    let mut env = Env::new(cfg).unwrap();
    env.reset(1, Some(scenario("C0S30"))).unwrap();
    let s = env.step(Action::LEFT.index()).unwrap();
    assert!(!s.info.lane_change_started && s.info.overridden);
    assert_eq!(s.info.terms.danger, -0.5);
    let cancel = EventKind::LaneChangeCancelled {
        side: Side::Left,
        reason: CancelReason::NoLane,
    };
    assert_eq!(
        s.info.events.iter().map(|e| e.kind).collect::<Vec<_>>(),
        vec![cancel]
    );
    // From 30 m before the stop line on, every change is cancelled.
    let mut env = Env::new(quiet()).unwrap();
    let late_change = |obs: &Obs| {
        if obs.latest()[7] * 510.0 <= 30.0 {
            Action::LEFT
        } else {
            Action::KEEP
        }
    };
    let steps = run(&mut env, "C0S50", late_change);
    let near = CancelReason::NearStopLine;
    assert!(events(&steps).any(|e| e.kind
        == EventKind::LaneChangeCancelled {
            side: Side::Left,
            reason: near
        }));
    assert_eq!(steps.last().unwrap().info.metrics.lane_changes, 0);
}
