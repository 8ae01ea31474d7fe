//! Property tests of the world's invariants over random configurations and seeds: demand
//! per lane, type mix, warm-up, with or without the IDM ego at a random entry, which asks
//! for lane changes at random as a learned policy may. After every step: no overlap created
//! by an arrival or by a background lane change (the ego's own changes are blind in the
//! world, the agent's rules judge them), every speed in [0, limit], the vehicles sorted
//! front-most first, every red-light entry counted, the ego's energy finite. Few cases, so
//! that the suite stays fast; failures shrink to a small config.

use std::collections::{HashMap, HashSet};

use ecodrive_core::baselines::IdmPolicy;
use ecodrive_core::policy::{Policy, step_with};
use ecodrive_core::world::{EgoCommand, Kind, Phase, Side, Vehicle, World};
use ecodrive_core::{Scenario, WorldConfig};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Simulated seconds per case after the warm-up.
const AFTER_ENTRY_S: f64 = 60.0;

#[derive(Debug, Clone)]
struct Case {
    demand: Vec<f64>,
    type_mix: [f64; 5],
    warmup: f64,
    entry: Option<(f64, f64)>,
    /// The chance per physics step that the ego asks for a lane change.
    change_rate: f64,
    seed: u64,
}

fn cases() -> impl Strategy<Value = Case> {
    (
        prop::collection::vec(0.0..1500.0f64, 5),
        prop::array::uniform5(0.0..1.0f64),
        0..90u32,
        prop::option::of((0.0..64.0f64, 10.0..50.0f64)),
        0.0..1.0f64,
        any::<u64>(),
    )
        .prop_map(|(demand, mut type_mix, warmup, entry, change_rate, seed)| {
            // At least one type can arrive.
            type_mix[seed as usize % 5] += 0.1;
            Case {
                demand,
                type_mix,
                // Whole seconds: the warm-up must be a whole number of physics steps.
                warmup: f64::from(warmup),
                entry,
                change_rate,
                seed,
            }
        })
}

/// IDM's acceleration, and a lane change to a random side at random steps.
struct Changer {
    idm: IdmPolicy,
    rate: f64,
    rng: ChaCha8Rng,
}

impl Policy for Changer {
    fn name(&self) -> &'static str {
        "changer"
    }

    fn act(&mut self, world: &World) -> ecodrive_core::Result<EgoCommand> {
        let mut cmd = self.idm.act(world)?;
        if self.rng.random::<f64>() < self.rate {
            cmd.lane_change = Some(if self.rng.random() {
                Side::Left
            } else {
                Side::Right
            });
        }
        Ok(cmd)
    }
}

/// True when `a` and `b` share a lane (either occupies both lanes during a change) and
/// their bodies overlap.
fn overlap(a: &Vehicle, b: &Vehicle, len: f64) -> bool {
    let share = a.in_lane(b.lane) || b.target.is_some_and(|t| a.in_lane(t));
    share && (a.x - b.x).abs() < len
}

fn check(case: &Case) -> Result<(), TestCaseError> {
    let mut cfg = WorldConfig::default();
    cfg.traffic.demand = case.demand.clone();
    cfg.traffic.type_mix = case.type_mix;
    cfg.traffic.warmup = case.warmup;
    let entry = case.entry.map(|(c, s)| Scenario::new(c, s).entry());
    let mut world = World::new(&cfg, entry, &mut ChaCha8Rng::seed_from_u64(case.seed))
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let mut driver = Changer {
        idm: IdmPolicy::new(),
        rate: case.change_rate,
        rng: ChaCha8Rng::seed_from_u64(case.seed ^ 0x5eed),
    };
    let (len, stop, limit) = (
        cfg.road.vehicle_length,
        cfg.road.stop_line,
        cfg.road.speed_limit,
    );
    let steps = ((case.warmup + AFTER_ENTRY_S) / ecodrive_core::world::DT) as usize;
    // Per id: (x, changing lanes) at the end of the last step, and the pairs of ids that
    // overlapped then (an ego's blind change may have made them).
    let mut before: HashMap<u32, (f64, bool)> = HashMap::new();
    let mut overlapping: HashSet<(u32, u32)> = HashSet::new();
    for _ in 0..steps {
        let red_before = world.red_light_entries();
        step_with(&mut world, &mut driver).unwrap();
        let vs = world.vehicles();
        let mut crossed_on_red = 0;
        for (i, v) in vs.iter().enumerate() {
            prop_assert!(
                v.v >= 0.0 && v.v <= limit + 1e-9 && v.x.is_finite(),
                "speed out of range: {v:?}"
            );
            if i > 0 {
                prop_assert!(vs[i - 1].x >= v.x, "not sorted at {i}");
            }
            let new = !before.contains_key(&v.id);
            let started_change = v.kind != Kind::Ego
                && before.get(&v.id).is_some_and(|b| !b.1)
                && v.target.is_some();
            if new || started_change {
                let hit = vs.iter().find(|o| {
                    o.id != v.id
                        && overlap(v, o, len)
                        && !overlapping.contains(&(v.id.min(o.id), v.id.max(o.id)))
                });
                prop_assert!(
                    hit.is_none(),
                    "{} created an overlap: {v:?} with {hit:?}",
                    if new { "an arrival" } else { "a lane change" }
                );
            }
            let x0 = before.get(&v.id).map(|b| b.0);
            if x0.is_some_and(|x0| x0 < stop && v.x >= stop) && world.last_phase() == Phase::Red {
                crossed_on_red += 1;
            }
        }
        prop_assert_eq!(world.red_light_entries() - red_before, crossed_on_red);
        if let Some(run) = world.ego_run() {
            prop_assert!(run.energy_truncated_j.is_finite() && run.energy_regen_j.is_finite());
        }
        before = vs
            .iter()
            .map(|v| (v.id, (v.x, v.target.is_some())))
            .collect();
        overlapping = vs
            .iter()
            .flat_map(|a| vs.iter().map(move |b| (a, b)))
            .filter(|(a, b)| a.id < b.id && (overlap(a, b, len) || overlap(b, a, len)))
            .map(|(a, b)| (a.id, b.id))
            .collect();
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn the_world_keeps_its_invariants(case in cases()) {
        check(&case)?;
    }
}
