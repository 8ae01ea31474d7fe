//! IDM and GBTPA through the paper's protocol, for `ecodrive.evaluate`: each run is a fresh
//! world seeded as every `ecodrive` command seeds it, driven to the end of the ego's run by
//! `run_episode`, exactly as `ecodrive eval` runs it.

use ecodrive_core::baselines::{GraphPolicy, IdmPolicy};
use ecodrive_core::policy::run_episode;
use ecodrive_core::world::DT;
use ecodrive_core::{Error, Policy, Result, Scenario, World, WorldConfig};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::py_err;

/// One finished run: what a row of `runs.csv` holds besides its sweep and demand.
struct Run {
    policy: &'static str,
    scenario: Scenario,
    seed: u64,
    metrics: ecodrive_core::world::RunMetrics,
    entry_delay_s: f64,
}

fn run(cfg: &WorldConfig, s: Scenario, seed: u64, mut policy: Box<dyn Policy>) -> Result<Run> {
    let mut world = World::new(cfg, Some(s.entry()), &mut ChaCha8Rng::seed_from_u64(seed))?;
    run_episode(&mut world, policy.as_mut(), |_| {})?;
    let ego = world
        .ego_run()
        .ok_or_else(|| Error::Env(format!("{s} seed {seed}: the ego never entered the road")))?;
    Ok(Run {
        policy: policy.name(),
        scenario: s,
        seed,
        metrics: ego.metrics(),
        entry_delay_s: world.ego_entry_delay() as f64 * DT,
    })
}

/// Runs `policies` (`idm`, `graph`) on every scenario x seed on all cores, the GIL
/// released, and returns one dict per run in `ecodrive eval`'s order (scenario, then policy,
/// then seed) with `runs.csv`'s columns but the sweep and demand.
#[pyfunction]
#[pyo3(signature = (policies, scenarios, seeds, config=None, demand=None))]
pub fn run_baselines<'py>(
    py: Python<'py>,
    policies: Vec<String>,
    scenarios: Vec<String>,
    seeds: Vec<u64>,
    config: Option<&str>,
    demand: Option<Vec<f64>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let cfg = crate::config::world(config, demand.as_deref()).map_err(py_err)?;
    let scenarios = scenarios
        .iter()
        .map(|s| s.parse::<Scenario>())
        .collect::<Result<Vec<_>>>()
        .map_err(py_err)?;
    let mut graph = None;
    for p in &policies {
        match p.as_str() {
            "idm" => {}
            "graph" if graph.is_none() => graph = Some(GraphPolicy::new(&cfg).map_err(py_err)?),
            "graph" => {}
            other => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "unknown baseline {other:?}: 'idm' or 'graph'"
                )));
            }
        }
    }
    let jobs: Vec<(Scenario, &str, u64)> = scenarios
        .iter()
        .flat_map(|&s| {
            let seeds = &seeds;
            policies
                .iter()
                .flat_map(move |p| seeds.iter().map(move |&seed| (s, p.as_str(), seed)))
        })
        .collect();
    let runs = py
        .detach(|| {
            jobs.par_iter()
                .map(|&(s, name, seed)| {
                    let policy: Box<dyn Policy> = match (name, &graph) {
                        (_, Some(g)) if name == "graph" => Box::new(g.clone()),
                        _ => Box::new(IdmPolicy::new()),
                    };
                    run(&cfg, s, seed, policy)
                })
                .collect::<Result<Vec<_>>>()
        })
        .map_err(py_err)?;
    runs.iter().map(|r| row(py, r)).collect()
}

fn row<'py>(py: Python<'py>, r: &Run) -> PyResult<Bound<'py, PyDict>> {
    let (s, m) = (r.scenario, &r.metrics);
    let d = PyDict::new(py);
    d.set_item("policy", r.policy)?;
    d.set_item("scenario", s.to_string())?;
    d.set_item("entry_s", s.cycle_second)?;
    d.set_item("speed_kph", s.speed_kph)?;
    d.set_item("seed", r.seed)?;
    d.set_item("energy_kj", m.energy_kj)?;
    d.set_item("energy_regen_kj", m.energy_regen_kj)?;
    d.set_item("travel_time_s", m.travel_time_s)?;
    d.set_item("stops", m.stops)?;
    d.set_item("lane_changes", m.lane_changes)?;
    d.set_item("collisions", m.collisions)?;
    d.set_item("red_light_violations", m.red_light_violations)?;
    d.set_item("completed", m.completed)?;
    d.set_item("entry_delay_s", r.entry_delay_s)?;
    d.set_item("exit_speed_kph", m.exit_speed * 3.6)?;
    d.set_item("exit_debt_kj", m.exit_debt.energy_kj)?;
    d.set_item("exit_debt_s", m.exit_debt.seconds)?;
    d.set_item("stopped_s", m.stopped_s)?;
    Ok(d)
}
