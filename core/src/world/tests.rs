//! World tests on hand-made situations (no random arrivals).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::config::InitialVehicle;

fn empty_road() -> WorldConfig {
    let mut cfg = WorldConfig::default();
    cfg.traffic.demand = vec![0.0; 5];
    cfg
}

fn place(cfg: &mut WorldConfig, kind: &str, lane: usize, x: f64, v: f64, lane_changes: bool) {
    cfg.initial.push(InitialVehicle {
        kind: VehicleType::parse(kind).expect("a vehicle letter"),
        lane,
        x,
        v,
        lane_changes,
    });
}

fn world(cfg: &WorldConfig, seed: u64) -> World {
    World::new(cfg, None, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
}

fn run(w: &mut World, seconds: f64) {
    for _ in 0..(seconds / DT).round() as usize {
        w.step(&EgoCommand::default());
    }
}

fn by_id(w: &World, id: u32) -> &Vehicle {
    w.vehicles().iter().find(|v| v.id == id).unwrap()
}

#[test]
fn red_light_stops_a_vehicle_short_of_the_line() {
    let mut cfg = empty_road();
    // Signal offset 0: green until 20 s. A type-D vehicle 300 m out reaches the line in red.
    place(&mut cfg, "D", 1, 200.0, 9.72, false);
    let mut w = world(&cfg, 1);
    run(&mut w, 60.0);
    let v = by_id(&w, 1);
    assert!(v.v < 0.01, "still moving at {}", v.v);
    assert!(v.x < 510.0 && v.x > 500.0, "stopped at {}", v.x);
    assert_eq!(w.red_light_entries(), 0);
    // Green at 64 s: it goes and leaves.
    run(&mut w, 30.0);
    assert!(w.vehicles().is_empty());
    assert_eq!(w.red_light_entries(), 0);
}

#[test]
fn yellow_dilemma_vehicle_goes_through() {
    let mut cfg = empty_road();
    // At 20 s (yellow) this type-A vehicle is ~5 m from the line at 13.8 m/s: it cannot stop
    // at b = 6 (16 m needed), so it proceeds, and clears before red.
    place(&mut cfg, "A", 0, 510.0 - 5.0 - 13.8 * 20.0, 13.8, false);
    let mut w = world(&cfg, 1);
    run(&mut w, 21.0);
    assert!(by_id(&w, 1).x > 510.0);
    assert_eq!(w.red_light_entries(), 0);
}

#[test]
fn lane_change_needs_both_gaps() {
    // Type A (r_lat 0.3) in lane 0 can only go right. With a blocker beside it in lane 1 it
    // never changes; without, it eventually does, and moves at 1 m/s laterally.
    let mut blocked = empty_road();
    place(&mut blocked, "A", 0, 100.0, 10.0, true);
    place(&mut blocked, "A", 1, 102.0, 10.0, false);
    let mut w = world(&blocked, 3);
    for _ in 0..(20.0 / DT) as usize {
        w.step(&EgoCommand::default());
        assert!(by_id(&w, 1).target.is_none() && by_id(&w, 1).lane == 0);
    }
    let mut free = empty_road();
    place(&mut free, "A", 0, 50.0, 10.0, true);
    let mut w = world(&free, 3);
    let mut started = None;
    for k in 0..(30.0 / DT) as usize {
        w.step(&EgoCommand::default());
        if started.is_none() && by_id(&w, 1).target == Some(1) {
            started = Some(k);
        }
    }
    let k = started.expect("never changed lanes in 30 s at r_lat = 0.3");
    assert_eq!(k % 50, 0, "changes start on whole seconds");
    let v = by_id(&w, 1);
    assert!(v.lane >= 1, "lane {}", v.lane);
}

#[test]
fn gap_acceptance_threshold_is_s0_plus_two() {
    let mut cfg = empty_road();
    place(&mut cfg, "C", 2, 100.0, 10.0, true);
    place(&mut cfg, "C", 3, 100.0 + 4.5 + 3.9, 10.0, false);
    let w = world(&cfg, 1);
    let i = w.vehicles().iter().position(|v| v.id == 1).unwrap();
    let gap = gaps_in_lane(w.vehicles(), i, 3, 4.5);
    assert!((gap - 3.9).abs() < 1e-9);
    // C's s0 = 2: a 3.9 m gap is under s0 + 2 = 4 and must be refused.
    assert!(gap < w.idm_of(VehicleType::C).s0 + 2.0);
}

#[test]
fn no_cut_in_ahead_of_a_much_faster_follower() {
    // A slow car in lane 2, a fast one 12 m behind in lane 3: the gap (12 - 4.5 = 7.5 m)
    // passes s0 + 2 = 4 m but the follower would need (12 - 3)^2 / (2 * 6.5) = 6.2 m/s^2
    // of braking against its b = 5 (type C).
    let mut cfg = empty_road();
    place(&mut cfg, "C", 2, 100.0, 3.0, true);
    place(&mut cfg, "C", 3, 88.0, 12.0, false);
    let w = world(&cfg, 1);
    let i = w.vehicles().iter().position(|v| v.id == 1).unwrap();
    assert!(gaps_in_lane(w.vehicles(), i, 3, 4.5) >= 4.0);
    assert!(!lane_change_acceptable(w.vehicles(), i, 3, 4.5, None));
    // At equal speeds (10 m/s) a gap of 15.5 m is fine: the follower's IDM brakes at
    // 1.4 m/s^2. The same 7.5 m gap is not: its IDM would brake at 9.4 m/s^2.
    let mut cfg = empty_road();
    place(&mut cfg, "C", 2, 100.0, 10.0, true);
    place(&mut cfg, "C", 3, 88.0, 10.0, false);
    let w = world(&cfg, 1);
    assert!(!lane_change_acceptable(w.vehicles(), 0, 3, 4.5, None));
    let mut cfg = empty_road();
    place(&mut cfg, "C", 2, 100.0, 10.0, true);
    place(&mut cfg, "C", 3, 80.0, 10.0, false);
    let w = world(&cfg, 1);
    let i = w.vehicles().iter().position(|v| v.id == 1).unwrap();
    assert!(lane_change_acceptable(w.vehicles(), i, 3, 4.5, None));
}

#[test]
fn a_changing_vehicle_occupies_both_lanes() {
    let mut cfg = empty_road();
    place(&mut cfg, "C", 2, 100.0, 0.0, false);
    place(&mut cfg, "C", 3, 80.0, 0.0, false);
    let mut w = world(&cfg, 1);
    w.vehicles[0].target = Some(3);
    let follower = w.vehicles().iter().position(|v| v.id == 2).unwrap();
    let (gap, _, j) = w.leader_of(follower).unwrap();
    assert_eq!(w.vehicles()[j].id, 1);
    assert!((gap - 15.5).abs() < 1e-9);
}

#[test]
fn arrivals_wait_for_an_entry_gap() {
    let mut cfg = WorldConfig::default();
    cfg.traffic.demand = vec![0.0, 0.0, 3000.0, 0.0, 0.0];
    let mut w = world(&cfg, 9);
    let (mut seen, mut waited) = (0u32, false);
    for _ in 0..(120.0 / DT) as usize {
        w.step(&EgoCommand::default());
        waited |= w.waiting()[2] > 0;
        for (i, v) in w.vehicles().iter().enumerate() {
            if v.id <= seen {
                continue;
            }
            seen = v.id;
            let Kind::Background(t) = v.kind else {
                continue;
            };
            let need = w.idm_of(t).s0 + cfg.traffic.entry_margin;
            if let Some((gap, v_lead, _)) = w.leader_of(i) {
                // Entered one step ago at x = 0: the gap then was at least s0 + 5 m, and it
                // entered no faster than the vehicle ahead.
                assert!(
                    gap + DT * (v.v - v_lead).max(0.0) >= need - 1e-9,
                    "gap {gap}"
                );
            }
        }
    }
    assert!(waited, "3000 veh/h must make arrivals wait");
    assert!(seen > 30);
}

#[test]
fn the_ego_lane_is_held_clear_before_entry() {
    let mut cfg = WorldConfig::default();
    cfg.traffic.demand = vec![0.0, 0.0, 2000.0, 0.0, 0.0];
    for seed in 0..20 {
        let entry = EgoEntry {
            cycle_second: 10.0,
            speed: 50.0 / 3.6,
        };
        let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        while w.ego_vehicle().is_none() {
            w.step(&EgoCommand::default());
        }
        let i = w
            .vehicles()
            .iter()
            .position(|v| v.kind == Kind::Ego)
            .unwrap();
        let need = 2.0 + 1.5 * entry.speed;
        if let Some((gap, _, _)) = w.leader_of(i) {
            assert!(gap >= need, "seed {seed}: gap {gap} < {need}");
        }
    }
}

#[test]
fn ego_commands_are_held_to_its_limits() {
    let mut cfg = empty_road();
    cfg.traffic.warmup = 0.0;
    let entry = EgoEntry {
        cycle_second: 0.0,
        speed: 13.0,
    };
    let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    w.step(&EgoCommand {
        accel: 9.0,
        ..Default::default()
    });
    let ego = w.ego_vehicle().unwrap();
    assert!(ego.v <= cfg.road.speed_limit + 1e-12 && ego.a <= 3.0);
    w.step(&EgoCommand {
        accel: -9.0,
        ..Default::default()
    });
    assert!((w.ego_vehicle().unwrap().a + 3.0).abs() < 1e-12);
    w.step(&EgoCommand {
        accel: 1.0,
        emergency: true,
        ..Default::default()
    });
    assert!((w.ego_vehicle().unwrap().a + 5.0).abs() < 1e-12);
    // A lane change moves at 1.75 m/s with zero acceleration, 2 s per lane.
    w.step(&EgoCommand {
        accel: 2.0,
        lane_change: Some(Side::Left),
        ..Default::default()
    });
    for _ in 0..99 {
        let ego = w.ego_vehicle().unwrap();
        assert_eq!(ego.target, Some(1));
        w.step(&EgoCommand {
            accel: 2.0,
            ..Default::default()
        });
        assert_eq!(w.ego_vehicle().unwrap().a, 0.0);
    }
    let ego = w.ego_vehicle().unwrap();
    assert_eq!((ego.lane, ego.target), (1, None));
    assert_eq!(ego.y, 3.5 * 1.5);
    assert_eq!(w.ego_run().unwrap().lane_changes, 1);
}

#[test]
fn ego_collision_terminates_and_exit_completes() {
    let mut cfg = empty_road();
    cfg.traffic.warmup = 0.0;
    place(&mut cfg, "F", 2, 30.0, 0.0, false);
    let entry = EgoEntry {
        cycle_second: 0.0,
        speed: 13.0,
    };
    let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    for _ in 0..200 {
        w.step(&EgoCommand::default());
    }
    let run = w.ego_run().unwrap();
    assert_eq!(run.status, EgoStatus::Collided);
    assert!(run.terminated() && !run.truncated());
    assert_eq!(run.metrics().collisions, 1);
    assert!(!run.metrics().completed);

    let mut cfg = empty_road();
    cfg.traffic.warmup = 0.0;
    let entry = EgoEntry {
        cycle_second: 0.0,
        speed: 50.0 / 3.6,
    };
    let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    while !w.ego_run().is_some_and(|r| r.done()) {
        w.step(&EgoCommand::default());
    }
    let m = w.ego_run().unwrap().metrics();
    // A driverless ego cruises at the limit: 39.6 s, reaching the line at 36.7 s, in red.
    // The world does not stop it (obeying the signal is the driver's job) but counts it.
    assert!(
        m.completed && (m.travel_time_s - 550.0 / (50.0 / 3.6)).abs() < 0.01,
        "{m:?}"
    );
    assert_eq!((m.red_light_violations, m.stops, m.stopped_s), (1, 0, 0.0));
    let expected_kj = 3.972 * m.travel_time_s;
    assert!(
        (m.energy_kj - expected_kj).abs() < 0.05 * expected_kj,
        "{m:?}"
    );
    // Leaving at the limit owes nothing.
    assert!((m.exit_speed - 50.0 / 3.6).abs() < 1e-9, "{m:?}");
    assert_eq!(m.exit_debt, ExitDebt::default());
}

/// The exit debt is what makes trips that leave at different speeds comparable: from a
/// standstill it lies between the kinetic energy of the limit and that energy drawn through
/// the drivetrain (less, by the resistance a slower start saves over cruising), it
/// shrinks as the exit speed rises, and it never credits a slow exit.
#[test]
fn exit_debt_charges_the_kinetic_energy_a_slow_exit_leaves_unpaid() {
    let cfg = WorldConfig::default();
    let w = World::new(&cfg, None, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let (idm, limit) = (w.ego_idm(), cfg.road.speed_limit);
    let e = &cfg.energy;
    let kinetic_kj = 0.5 * e.mass * limit * limit / 1000.0;
    let through_drivetrain = kinetic_kj / (e.driveline_eff * e.motor_eff);
    let from_rest = exit_debt(e, &idm, 0.0);
    assert!(
        from_rest.energy_kj > kinetic_kj && from_rest.energy_kj < through_drivetrain,
        "{from_rest:?} vs {kinetic_kj} / {through_drivetrain} kJ"
    );
    // No start loses less time than one at a constant a: v / (2 a).
    assert!(from_rest.seconds > limit / (2.0 * idm.a), "{from_rest:?}");
    let mut last = from_rest;
    for kph in [10.0, 20.0, 30.0, 40.0, 49.0] {
        let d = exit_debt(e, &idm, kph / 3.6);
        assert!(
            d.energy_kj < last.energy_kj && d.seconds < last.seconds && d.energy_kj > 0.0,
            "{kph} km/h: {d:?} after {last:?}"
        );
        last = d;
    }
    assert_eq!(exit_debt(e, &idm, limit), ExitDebt::default());
}

#[test]
fn time_limit_truncates() {
    let mut cfg = empty_road();
    cfg.traffic.warmup = 0.0;
    cfg.ego.time_limit = 5.0;
    let entry = EgoEntry {
        cycle_second: 0.0,
        speed: 0.0,
    };
    let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    for _ in 0..300 {
        w.step(&EgoCommand::default());
    }
    let run = w.ego_run().unwrap();
    assert!(run.truncated() && !run.terminated());
    assert_eq!(run.steps, 250);
    // It never moved: every second was stood.
    assert!(
        (run.metrics().stopped_s - 5.0).abs() < 1e-9,
        "{:?}",
        run.metrics()
    );
}

#[test]
fn background_cars_do_not_change_in_just_ahead_of_the_entering_ego() {
    // A slow car in lane 1 would change into lane 2 with nobody behind it there; the ego,
    // due in 1 s at 50 km/h, counts as its follower (13.9 m back from the entry) and
    // would need (13.9 - 5)^2 / (2 (12.4 - 1)) = 3.5 m/s^2 of braking against its b = 3.
    let mut cfg = empty_road();
    place(&mut cfg, "B", 1, 3.0, 5.0, true);
    let w = world(&cfg, 1);
    assert!(lane_change_acceptable(w.vehicles(), 0, 2, 4.5, None));
    let ego = |x: f64| Approaching {
        lane: 2,
        x,
        v: 50.0 / 3.6,
        idm: w.ego_idm(),
    };
    assert!(!lane_change_acceptable(
        w.vehicles(),
        0,
        2,
        4.5,
        Some(ego(-50.0 / 3.6))
    ));
    // Farther back, or approaching another lane, it does not stand in the way.
    assert!(lane_change_acceptable(
        w.vehicles(),
        0,
        2,
        4.5,
        Some(ego(-60.0))
    ));
    let elsewhere = Approaching {
        lane: 3,
        ..ego(-1.0)
    };
    assert!(lane_change_acceptable(
        w.vehicles(),
        0,
        2,
        4.5,
        Some(elsewhere)
    ));
}

#[test]
fn the_ego_entry_waits_for_a_car_changing_into_its_lane() {
    // A car 8 m from the entry at 3 m/s, half-way from lane 1 into lane 2, as the ego is due
    // at 50 km/h: entering now would be a collision no braking avoids.
    let mut cfg = empty_road();
    cfg.traffic.warmup = 0.0;
    place(&mut cfg, "B", 1, 8.0, 3.0, false);
    let entry = EgoEntry {
        cycle_second: 0.0,
        speed: 50.0 / 3.6,
    };
    let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    w.vehicles[0].target = Some(2);
    w.vehicles[0].y = 3.5 * 2.0;
    let idm = w.ego_idm();
    assert!(!entry_acceptable(w.vehicles(), 2, entry.speed, &idm, 4.5));
    while w.ego_vehicle().is_none() {
        w.step(&EgoCommand::default());
    }
    assert!(w.ego_entry_delay() > 0, "the ego entered at once");
    let i = w
        .vehicles()
        .iter()
        .position(|v| v.kind == Kind::Ego)
        .unwrap();
    let (gap, v_lead, _) = w.leader_of(i).unwrap();
    let closing = entry.speed - v_lead;
    assert!(
        closing * closing <= 2.0 * 3.0 * (gap - 1.0) + 1.0,
        "gap {gap} at {closing} m/s closing"
    );
    let run = w.ego_run().unwrap();
    // The run starts when the ego is on the road: the step it entered is its first.
    assert_eq!(run.entry_step, w.ego_entry_step().unwrap());
    assert_eq!(run.steps, 1);
}

#[test]
fn an_entry_blocked_for_the_whole_time_limit_is_refused() {
    let mut cfg = empty_road();
    cfg.traffic.warmup = 0.0;
    // A car starting from rest 3 m from the entry needs 1.9 s to leave the ego 4 m.
    cfg.ego.time_limit = 1.0;
    place(&mut cfg, "C", 2, 3.0, 0.0, false);
    let entry = EgoEntry {
        cycle_second: 0.0,
        speed: 10.0,
    };
    let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let mut driver = crate::baselines::IdmPolicy::new();
    crate::policy::run_episode(&mut w, &mut driver, |w| {
        assert!(w.ego_vehicle().is_none() && w.collisions() == 0);
    })
    .unwrap();
    let run = w.ego_run().unwrap();
    assert!(run.truncated() && !run.metrics().completed);
    assert_eq!(w.ego_entry_delay(), 50);
}

#[test]
fn no_cut_in_that_makes_the_follower_brake_harder_than_b() {
    // Traffic seed 20127 at C30S20: a type-F car (8.2 m/s, lane 4) cut in 9.2 m ahead of a
    // type A at 13 m/s in lane 3. Matching speeds takes only 1.4 m/s^2, but the A's IDM
    // answers with -56 m/s^2, and the ego 5 m behind the A could not stop.
    let mut cfg = empty_road();
    place(&mut cfg, "F", 4, 189.41, 8.2, true);
    place(&mut cfg, "A", 3, 175.71, 13.04, false);
    let w = world(&cfg, 1);
    let follower = &w.vehicles()[1];
    assert!(follower.idm.interact(13.04, 8.2, 189.41 - 4.5 - 175.71) < -follower.idm.b);
    assert!(!lane_change_acceptable(w.vehicles(), 0, 3, 4.5, None));
    // Well ahead of the A the same change is fine.
    let mut cfg = empty_road();
    place(&mut cfg, "F", 4, 240.0, 8.2, true);
    place(&mut cfg, "A", 3, 175.71, 13.04, false);
    assert!(lane_change_acceptable(
        world(&cfg, 1).vehicles(),
        0,
        3,
        4.5,
        None
    ));
}

#[test]
fn a_car_beside_the_ego_does_not_take_the_lane_the_ego_changes_into() {
    // Traffic seed 20272 at C50S50: the ego (lane 2) and a car in lane 4 beside it both
    // started changing into lane 3 on the same whole second.
    let mut cfg = empty_road();
    cfg.traffic.warmup = 0.0;
    place(&mut cfg, "A", 4, 0.0, 10.0, true);
    let entry = EgoEntry {
        cycle_second: 0.0,
        speed: 10.0,
    };
    let mut w = World::new(&cfg, Some(entry), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    // A seed whose draws keep the car in its lane at second 0 and send it left at second 1.
    let seed = (0u64..)
        .find(|&s| {
            Side::from_draw(lane_change_draw(s, 0), 0.3).is_none()
                && Side::from_draw(lane_change_draw(s, 1), 0.3) == Some(Side::Left)
        })
        .unwrap();
    w.vehicles[0].seed = seed;
    let keep = EgoCommand::default();
    for _ in 0..50 {
        w.step(&keep);
    }
    w.step(&EgoCommand {
        lane_change: Some(Side::Right),
        ..keep
    });
    assert_eq!(w.ego_vehicle().unwrap().target, Some(3));
    assert_eq!(by_id(&w, 1).target, None, "the car took lane 3 too");
    for _ in 0..150 {
        w.step(&keep);
    }
    assert_eq!(w.collisions(), 0);
    assert_eq!(w.ego_vehicle().unwrap().lane, 3);
}
