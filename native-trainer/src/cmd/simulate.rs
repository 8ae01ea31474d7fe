//! `ecodrive simulate`: run the world and write one CSV row per vehicle per physics step.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use ecodrive_core::digest::Digest;
use ecodrive_core::policy::step_with;
use ecodrive_core::world::World;
use ecodrive_core::{Scenario, WorldConfig};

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

/// The trajectory of a run as CSV text and its digest.
pub fn trajectory(
    cfg: &WorldConfig,
    scenario: Option<Scenario>,
    seed: u64,
    policy: PolicyName,
    duration: Option<f64>,
) -> Result<(String, Digest)> {
    if let Some(d) = duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration {d} must be a positive number of seconds"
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
    Ok((csv, digest))
}

pub fn run(args: Args) -> Result<()> {
    let cfg = load_config(args.config.as_ref())?;
    let policy = args.driver.load()?;
    let (csv, digest) = trajectory(&cfg, args.scenario, args.seed, policy, args.duration)?;
    write_atomic(&args.out, csv.as_bytes())?;
    if args.digest {
        println!("{}", digest.hex());
    }
    Ok(())
}
