//! Whole episodes under scripted action sources: the rules keep every one safe.

use super::*;
use crate::agent::manager::StopRule;
use crate::agent::*;
use crate::{Scenario, WorldConfig};

#[test]
fn scripted_sources_reach_the_exit_without_collisions_or_red_entries() {
    let limit = WorldConfig::default().road.speed_limit as f32;
    // Cruise: accelerate to 90% of the limit, then hold.
    let cruise = move |obs: &Obs| {
        if obs.latest()[10] * 13.889 < 0.9 * limit {
            Action::FULL_ACCEL
        } else {
            Action::KEEP
        }
    };
    for rule in [StopRule::Paper, StopRule::Arrival] {
        let mut env = Env::new(EnvConfig {
            stop_rule: rule,
            ..EnvConfig::default()
        })
        .unwrap();
        for name in ["C0S10", "C20S50", "C30S30", "C50S20"] {
            for seed in [1, 2] {
                let runs: [(&str, Vec<Step>); 3] = [
                    (
                        "full",
                        episode(
                            &mut env,
                            seed,
                            Some(scenario(name)),
                            FixedAction(Action::FULL_ACCEL),
                        ),
                    ),
                    (
                        "cruise",
                        episode(&mut env, seed, Some(scenario(name)), cruise),
                    ),
                    (
                        "random",
                        episode(
                            &mut env,
                            seed,
                            Some(scenario(name)),
                            RandomActions::new(seed),
                        ),
                    ),
                ];
                for (who, steps) in runs {
                    let m = steps.last().unwrap().info.metrics;
                    assert!(m.completed, "{rule:?} {name} seed {seed} {who}: {m:?}");
                    assert_eq!(
                        (m.collisions, m.red_light_violations),
                        (0, 0),
                        "{rule:?} {name} seed {seed} {who}"
                    );
                }
            }
        }
    }
}

/// Every rule against five action sources over the whole grid and 10 traffic seeds, under
/// each stop rule (3,000 episodes, about 30 s): `cargo test -p ecodrive-core --lib
/// agent::tests::episodes::rules_sweep -- --ignored --nocapture` prints the tables
/// docs/agent.md quotes.
#[test]
#[ignore = "slow: 3,000 episodes"]
fn rules_sweep_over_the_grid() {
    for rule in [StopRule::Paper, StopRule::Arrival] {
        println!("stop rule {}", rule.name());
        sweep(rule);
    }
}

fn sweep(stop_rule: StopRule) {
    let mut env = Env::new(EnvConfig {
        stop_rule,
        ..EnvConfig::default()
    })
    .unwrap();
    let names = ["full", "random", "brake_in_yellow", "weave", "weave_brake"];
    // (collisions, red-light entries, incomplete, episodes)
    let mut totals = [(0u32, 0u32, 0u32, 0u32); 5];
    for s in Scenario::grid() {
        for seed in 1..=10u64 {
            for (k, total) in totals.iter_mut().enumerate() {
                let steps = match k {
                    0 => episode(&mut env, seed, Some(s), FixedAction(Action::FULL_ACCEL)),
                    1 => episode(&mut env, seed, Some(s), RandomActions::new(seed)),
                    2 => episode(&mut env, seed, Some(s), brake_in_yellow),
                    // Lane changes two decisions in three, else full throttle (or braking).
                    _ => {
                        let mut r = RandomActions::new(seed + 100 * k as u64);
                        let kinds = if k == 3 { 3 } else { 4 };
                        let weave = move |o: &Obs| match r.pick(o).unwrap().index() % kinds {
                            0 => Action::LEFT,
                            1 => Action::RIGHT,
                            3 => Action::FULL_BRAKE,
                            _ => Action::FULL_ACCEL,
                        };
                        episode(&mut env, seed, Some(s), weave)
                    }
                };
                let m = steps.last().unwrap().info.metrics;
                total.0 += m.collisions;
                total.1 += m.red_light_violations;
                total.2 += u32::from(!m.completed);
                total.3 += 1;
                if m.collisions > 0 || m.red_light_violations > 0 {
                    println!("{s} seed {seed} {}: {m:?}", names[k]);
                }
            }
        }
    }
    println!("source           episodes collisions red_entries incomplete");
    for (name, t) in names.iter().zip(&totals) {
        println!("{name:<16} {:>8} {:>10} {:>11} {:>10}", t.3, t.0, t.1, t.2);
    }
    assert!(totals.iter().all(|t| t.1 == 0), "red-light entries");
    // Background cut-ins obey MOBIL's safety criterion toward the ego too, so no source
    // collides (before it, a weaver met a car cutting in 6.8 m ahead, 9 m/s slower).
    assert!(totals.iter().all(|t| t.0 == 0), "collisions");
}
