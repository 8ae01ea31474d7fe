//! `ecodrive simulate`: run the world and write one CSV row per vehicle per physics step.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use ecodrive_core::digest::Digest;
use ecodrive_core::policy::step_with;
use ecodrive_core::world::World;
use ecodrive_core::{Scenario, WorldConfig};

use crate::cmd::eval::{HEADER, Job, RunRecord, Sweep, row};
use crate::cmd::policies::{DriverArgs, PolicyName, make_policy, seeded};
use crate::io::write_atomic;

#[derive(clap::Args)]
pub struct Args {
    /// World configuration (TOML); none, or an empty file, means the spec's defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Let the ego enter, e.g. C30S20 (entry cycle second 30, 20 km/h).
    #[arg(long)]
    scenario: Option<Scenario>,
    /// Traffic seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Arrivals in every lane, veh/h (replaces the configuration's demand), as a stress
    /// run of `ecodrive eval` lists it.
    #[arg(long)]
    demand: Option<f64>,
    #[command(flatten)]
    driver: DriverArgs,
    /// Seconds of world time to run at most (default: until the ego's run ends, or 300 s
    /// without a scenario).
    #[arg(long)]
    duration: Option<f64>,
    /// Trajectory CSV: t,id,kind,lane,x,y,v,a,phase.
    #[arg(long)]
    out: PathBuf,
    /// Print a hex digest of the whole trajectory's bits.
    #[arg(long)]
    digest: bool,
    /// Print the ego's run as `ecodrive eval` writes it in runs.csv (header and row).
    #[arg(long)]
    metrics: bool,
}

/// Loads a configuration file, or the defaults.
pub fn load_config(path: Option<&PathBuf>) -> Result<WorldConfig> {
    let Some(path) = path else {
        return Ok(WorldConfig::default());
    };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    WorldConfig::from_toml(&text).with_context(|| format!("in {}", path.display()))
}

/// The longest `--duration`, s: a day.
const MAX_DURATION_S: f64 = 86_400.0;

/// A finished simulation: the trajectory as CSV text, its digest, the world at the end and
/// the driver's short name.
pub struct Simulated {
    pub csv: String,
    pub digest: Digest,
    pub world: World,
    pub policy: &'static str,
}

/// Runs the world and records its trajectory.
pub fn trajectory(
    cfg: &WorldConfig,
    scenario: Option<Scenario>,
    seed: u64,
    policy: PolicyName,
    duration: Option<f64>,
) -> Result<Simulated> {
    if let Some(d) = duration {
        // A day bounds the trajectory kept in memory (a run's ego is done in minutes).
        anyhow::ensure!(
            d.is_finite() && d > 0.0 && d <= MAX_DURATION_S,
            "--duration {d} must be a number of seconds in (0, {MAX_DURATION_S}]"
        );
    }
    let mut world = World::new(cfg, scenario.map(|s| s.entry()), &mut seeded(seed))?;
    let mut policy = make_policy(policy, cfg)?;
    let limit = duration.unwrap_or(if scenario.is_some() {
        f64::INFINITY
    } else {
        300.0
    });
    let steps = (limit / ecodrive_core::world::DT).round();
    let mut csv = String::from("t,id,kind,lane,x,y,v,a,phase\n");
    let mut digest = Digest::default();
    let lane_width = cfg.road.lane_width;
    while (world.step_count() as f64) < steps && world.ego_run().is_none_or(|r| !r.done()) {
        step_with(&mut world, policy.as_mut())?;
        digest.world_rows(&world);
        let phase = world.last_phase();
        let t = world.time();
        for v in world.vehicles() {
            let id = v.id;
            let (kind, lane) = (v.kind.name(), v.nearest_lane(lane_width));
            let (x, y, sp, a, ph) = (v.x, v.y, v.v, v.a, phase.name());
            writeln!(
                csv,
                "{t:.2},{id},{kind},{lane},{x:.4},{y:.4},{sp:.4},{a:.4},{ph}"
            )?;
        }
    }
    Ok(Simulated {
        csv,
        digest,
        world,
        policy: policy.name(),
    })
}

pub fn run(args: Args) -> Result<()> {
    let mut cfg = load_config(args.config.as_ref())?;
    if let Some(d) = args.demand {
        cfg = cfg.with_demand(d);
    }
    let policy = args.driver.load()?;
    let name = policy;
    let done = trajectory(&cfg, args.scenario, args.seed, policy, args.duration)?;
    write_atomic(&args.out, done.csv.as_bytes())?;
    if args.digest {
        println!("{}", done.digest.hex());
    }
    if args.metrics {
        let (Some(scenario), Some(run)) = (args.scenario, done.world.ego_run()) else {
            anyhow::bail!("--metrics needs a --scenario whose ego entered the road");
        };
        let sweep = if args.demand.is_some() {
            Sweep::Stress
        } else {
            Sweep::Grid
        };
        let record = RunRecord {
            job: Job {
                scenario,
                policy: name,
                seed: args.seed,
                demand: args.demand,
                sweep,
            },
            policy: done.policy,
            metrics: run.metrics(),
            entry_delay_s: done.world.ego_entry_delay() as f64 * ecodrive_core::world::DT,
        };
        println!("{HEADER}\n{}", row(&record));
    }
    Ok(())
}
