//! `ecodrive eval`: the paper's experiment. Every (scenario, policy, seed) is one episode;
//! the episodes run on all cores, then `runs.csv`, `summary.md` and the PNG plots are
//! written into the output folder.

mod args;
mod plots;
mod report;
mod runs;
mod summary;

use std::path::PathBuf;

use anyhow::{Context, Result};
use ecodrive_core::Scenario;

pub use args::{ScenarioList, Seeds};

use crate::cmd::policies::{PolicyName, prepare_weights};
use crate::cmd::simulate::load_config;
use crate::io::write_atomic;
use runs::{Job, RunRecord};
use summary::Summary;

#[derive(clap::Args)]
pub struct Args {
    /// Policies to compare, comma-separated; each is set against those before it in the
    /// order idm, graph, hrl (improvements vs IDM, as in the paper).
    #[arg(long, value_enum, value_delimiter = ',', required = true)]
    policies: Vec<PolicyName>,
    /// `all` (the paper's 30-scenario grid) or a comma list such as C0S10,C30S20.
    #[arg(long, default_value = "all")]
    scenarios: ScenarioList,
    /// Traffic seeds: an inclusive range `1..10` or a comma list `1,4,7`.
    #[arg(long, default_value = "1..10")]
    seeds: Seeds,
    /// Also report the energy tables in the regen accounting (full VT-CPEM).
    #[arg(long)]
    regen_report: bool,
    /// Scenarios that get time-speed and time-distance diagrams (first seed).
    #[arg(long, value_delimiter = ',', default_value = "C30S20,C40S20,C50S20")]
    diagrams: Vec<Scenario>,
    /// World configuration (TOML); none means the spec's defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Trained network for the `hrl` policy: policy.safetensors (manifest.json beside it)
    /// or the folder holding both.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Output folder for runs.csv, summary.md and the plots.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let cfg = load_config(args.config.as_ref())?;
    let policies = args::canonical_order(&args.policies);
    prepare_weights(policies.contains(&PolicyName::Hrl), args.weights.as_deref())?;
    let scenarios = args.scenarios.0;
    let seeds = args.seeds.0;
    let jobs: Vec<Job> = scenarios
        .iter()
        .flat_map(|&scenario| {
            let seeds = &seeds;
            policies.iter().flat_map(move |&policy| {
                seeds.iter().map(move |&seed| Job {
                    scenario,
                    policy,
                    seed,
                })
            })
        })
        .collect();
    let records: Vec<RunRecord> = runs::run_all(&cfg, &jobs)?;
    write_atomic(&args.out.join("runs.csv"), runs::csv(&records).as_bytes())?;

    let summary = Summary::new(&records);
    let markdown = report::markdown(&summary, &scenarios, args.regen_report);
    write_atomic(&args.out.join("summary.md"), markdown.as_bytes())?;

    let mut pngs = plots::heatmaps(&summary, &scenarios, &args.out)?;
    let first_seed = *seeds.first().context("no seeds")?;
    for &scenario in &dedup(&args.diagrams) {
        let (traces, phases) = runs::trajectories(&cfg, scenario, &policies, first_seed)?;
        let drawn = (traces.as_slice(), phases.as_slice());
        pngs.push(plots::diagram(
            &cfg, drawn, scenario, first_seed, &args.out,
        )?);
    }
    println!(
        "{} runs ({} scenarios x {} policies x {} seeds) -> {}",
        records.len(),
        scenarios.len(),
        policies.len(),
        seeds.len(),
        args.out.display()
    );
    print!("{}", report::totals(&summary));
    for p in pngs {
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// `items` without repeats, first occurrence kept.
fn dedup<T: PartialEq + Copy>(items: &[T]) -> Vec<T> {
    let mut out: Vec<T> = Vec::with_capacity(items.len());
    for &x in items {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}
