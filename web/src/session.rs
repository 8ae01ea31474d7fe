//! The comparison session: one scenario and traffic seed driven by several egos in
//! lockstep, each in its own copy of the world, so every policy meets the same traffic.
//!
//! The warm-up (background traffic only) is the same for every run, so it is simulated once
//! and the world cloned at the ego's entry step: the bits are those of separate episodes,
//! which is what `ecodrive eval` runs. Plain Rust, tested natively; `api.rs` wraps it for JS.

use ecodrive_core::policy::step_with;
use ecodrive_core::world::{DT, EgoStatus, RunMetrics, World};
use ecodrive_core::{Policy, Result, Scenario, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Physics steps between two trace samples (0.1 s): fine enough for the charts, small
/// enough to copy to JS every frame.
pub const TRACE_EVERY: u64 = 5;

/// One sample of an ego's journey, t in seconds since its entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub x: f64,
    pub v: f64,
    pub energy_kj: f64,
    pub energy_regen_kj: f64,
}

/// One ego and its world.
pub struct Run {
    pub label: String,
    world: World,
    policy: Box<dyn Policy>,
    trace: Vec<Sample>,
    /// Every vehicle's (id, x, y) one step before the current state, for smooth drawing.
    prev: Vec<(u32, f64, f64)>,
}

impl Run {
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn trace(&self) -> &[Sample] {
        &self.trace
    }
    pub fn prev(&self) -> &[(u32, f64, f64)] {
        &self.prev
    }
    /// The policy's short name (`idm`, `graph`, `hrl`, `you`).
    pub fn policy_name(&self) -> &'static str {
        self.policy.name()
    }
    pub fn policy_mut(&mut self) -> &mut dyn Policy {
        self.policy.as_mut()
    }
    pub fn done(&self) -> bool {
        self.world.ego_run().is_some_and(|r| r.done())
    }
    pub fn status(&self) -> EgoStatus {
        self.world
            .ego_run()
            .map_or(EgoStatus::Running, |r| r.status)
    }
    pub fn metrics(&self) -> Option<RunMetrics> {
        self.world.ego_run().map(|r| r.metrics())
    }

    fn sample(&mut self) {
        let Some(run) = self.world.ego_run() else {
            return;
        };
        // The ego leaves the world on the step it passes the exit: its last speed stands.
        let v = self
            .world
            .ego_vehicle()
            .map(|e| e.v)
            .or(self.trace.last().map(|s| s.v))
            .unwrap_or(run.entry_speed);
        self.trace.push(Sample {
            t: run.steps as f64 * DT,
            // The ego enters at x = 0, so its distance driven is its position.
            x: run.distance,
            v,
            energy_kj: run.energy_truncated_j / 1000.0,
            energy_regen_kj: run.energy_regen_j / 1000.0,
        });
    }

    fn step(&mut self) -> Result<()> {
        step_with(&mut self.world, self.policy.as_mut())?;
        let sampled = self
            .world
            .ego_run()
            .is_some_and(|r| r.steps.is_multiple_of(TRACE_EVERY) || r.done());
        if sampled {
            self.sample();
        }
        Ok(())
    }
}

/// Several egos on the same scenario and traffic.
pub struct Comparison {
    scenario: Scenario,
    seed: u64,
    entry_step: u64,
    runs: Vec<Run>,
}

impl Comparison {
    /// Builds the worlds for `scenario` with traffic seed `seed` (ChaCha8, as every command
    /// uses) and simulates the warm-up; each `(label, policy)` then drives one ego.
    pub fn new(
        cfg: &WorldConfig,
        scenario: Scenario,
        seed: u64,
        drivers: Vec<(String, Box<dyn Policy>)>,
    ) -> Result<Self> {
        let mut world = World::new(
            cfg,
            Some(scenario.entry()),
            &mut ChaCha8Rng::seed_from_u64(seed),
        )?;
        // The world was made with an entry, so it has an entry step.
        let entry_step = world.ego_entry_step().unwrap_or(0);
        let mut idle = IdlePolicy;
        while world.step_count() < entry_step {
            step_with(&mut world, &mut idle)?;
        }
        let runs = drivers
            .into_iter()
            .map(|(label, policy)| {
                let world = world.clone();
                let prev = positions(&world);
                Run {
                    label,
                    world,
                    policy,
                    trace: Vec::new(),
                    prev,
                }
            })
            .collect();
        Ok(Self {
            scenario,
            seed,
            entry_step,
            runs,
        })
    }

    pub fn scenario(&self) -> Scenario {
        self.scenario
    }
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// The world step at which every ego enters.
    pub fn entry_step(&self) -> u64 {
        self.entry_step
    }
    pub fn runs(&self) -> &[Run] {
        &self.runs
    }
    pub fn runs_mut(&mut self) -> &mut [Run] {
        &mut self.runs
    }

    /// True when every ego's run has ended.
    pub fn done(&self) -> bool {
        self.runs.iter().all(Run::done)
    }

    /// Seconds since the egos' entry on the session's clock (the slowest run's world).
    pub fn time_since_entry(&self) -> f64 {
        let step = self
            .runs
            .iter()
            .map(|r| r.world.step_count())
            .max()
            .unwrap_or(self.entry_step);
        step.saturating_sub(self.entry_step) as f64 * DT
    }

    /// Advances every unfinished run by `steps` physics steps (a finished run stays as it
    /// ended). Remembers the state one step before the end for interpolated drawing. Stops
    /// at a policy's error (a network that fails).
    pub fn step(&mut self, steps: u32) -> Result<()> {
        for run in self.runs.iter_mut() {
            for k in 0..steps {
                if run.done() {
                    break;
                }
                if k + 1 == steps {
                    run.prev = positions(&run.world);
                }
                run.step()?;
            }
        }
        Ok(())
    }
}

/// Every vehicle's (id, x, y).
fn positions(world: &World) -> Vec<(u32, f64, f64)> {
    world.vehicles().iter().map(|v| (v.id, v.x, v.y)).collect()
}

/// Drives nothing: the warm-up has no ego on the road.
struct IdlePolicy;

impl Policy for IdlePolicy {
    fn name(&self) -> &'static str {
        "idle"
    }
    fn act(&mut self, _: &World) -> Result<ecodrive_core::world::EgoCommand> {
        Ok(ecodrive_core::world::EgoCommand::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecodrive_core::baselines::{GraphPolicy, IdmPolicy};
    use ecodrive_core::policy::run_episode;

    fn drivers(cfg: &WorldConfig) -> Vec<(String, Box<dyn Policy>)> {
        vec![
            ("Graph".into(), Box::new(GraphPolicy::new(cfg).unwrap())),
            ("IDM".into(), Box::new(IdmPolicy::new())),
        ]
    }

    /// The page's numbers are the evaluation's: lockstep runs sharing one warm-up end with
    /// exactly the metrics of separate episodes (what `ecodrive eval` runs).
    #[test]
    fn lockstep_runs_equal_separate_episodes() {
        let cfg = WorldConfig::default();
        let scenario: Scenario = "C30S20".parse().unwrap();
        let mut session = Comparison::new(&cfg, scenario, 7, drivers(&cfg)).unwrap();
        // Uneven batches, as a browser's frames give.
        let mut n = 1;
        while !session.done() {
            session.step(n).unwrap();
            n = n % 37 + 3;
        }
        let mut separate = drivers(&cfg);
        for (run, (_, policy)) in session.runs().iter().zip(separate.iter_mut()) {
            let mut world = World::new(
                &cfg,
                Some(scenario.entry()),
                &mut ChaCha8Rng::seed_from_u64(7),
            )
            .unwrap();
            run_episode(&mut world, policy.as_mut(), |_| {}).unwrap();
            let want = world.ego_run().unwrap().metrics();
            assert_eq!(run.metrics().unwrap(), want, "{}", run.label);
            assert!(want.completed);
        }
    }

    #[test]
    fn traces_start_at_entry_and_end_at_the_exit() {
        let cfg = WorldConfig::default();
        let scenario: Scenario = "C0S40".parse().unwrap();
        let idm: Vec<(String, Box<dyn Policy>)> = vec![("IDM".into(), Box::new(IdmPolicy::new()))];
        let mut session = Comparison::new(&cfg, scenario, 3, idm).unwrap();
        assert_eq!(session.time_since_entry(), 0.0);
        while !session.done() {
            session.step(16).unwrap();
        }
        let run = &session.runs()[0];
        let trace = run.trace();
        assert!(trace.len() > 10);
        assert!(
            trace
                .windows(2)
                .all(|w| w[1].t > w[0].t && w[1].x >= w[0].x)
        );
        let last = trace.last().unwrap();
        let m = run.metrics().unwrap();
        assert!(last.x >= cfg.road.exit);
        assert_eq!(last.energy_kj, m.energy_kj);
        // A finished run stays finished and its world stops.
        let steps = run.world().step_count();
        session.step(50).unwrap();
        assert_eq!(session.runs()[0].world().step_count(), steps);
    }
}
