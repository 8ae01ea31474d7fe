//! `ecodrive eval`: the paper's experiment. Every (scenario, policy, seed) is one episode;
//! with `--stress N`, N random entries and demands per policy are run beside the grid. The
//! episodes run on all cores, then `runs.csv`, `summary.md` (with every unsafe or
//! incomplete run and the command that reruns it) and the PNG plots are written into the
//! output folder.

mod args;
mod plots;
mod report;
mod runs;
mod stress;
mod summary;

use std::path::PathBuf;

use anyhow::{Context, Result};
use ecodrive_core::Scenario;

pub use args::{ScenarioList, Seeds};
pub(crate) use runs::{HEADER, Job, RunRecord, Sweep, progress_bar, row};

use crate::cmd::policies::{PolicyName, hrl_description, prepare_weights};
use crate::cmd::simulate::load_config;
use crate::io::write_atomic;
use stress::DemandRange;
use summary::Summary;

#[derive(clap::Args)]
pub struct Args {
    /// Policies to compare, comma-separated; each is set against those before it in the
    /// order idm, graph, hrl (improvements vs IDM, as in the paper).
    #[arg(long, value_enum, value_delimiter = ',', required = true)]
    policies: Vec<PolicyName>,
    /// `all` (the paper's 30-scenario grid), `none` (only a --stress sweep) or a comma
    /// list such as C0S10,C30S20.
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
    #[command(flatten)]
    stress: stress::StressArgs,
    /// `hrl` runs stepped together per thread, their decisions at the same physics step
    /// batched into one forward pass; 0 runs each alone, as `simulate` does (slower, the
    /// same runs.csv).
    #[arg(long, default_value_t = runs::LOCKSTEP_RUNS)]
    lockstep: usize,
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
    let mut jobs: Vec<Job> = scenarios
        .iter()
        .flat_map(|&scenario| {
            let seeds = &seeds;
            policies.iter().flat_map(move |&policy| {
                seeds
                    .iter()
                    .map(move |&seed| Job::grid(scenario, policy, seed))
            })
        })
        .collect();
    if args.stress.stress > 0 {
        // Before any run: a demand the world refuses would otherwise end the sweep midway.
        let DemandRange(lo, hi) = args.stress.stress_demand;
        for d in [lo, hi] {
            cfg.with_demand(d)
                .validate()
                .with_context(|| format!("--stress-demand {lo}..{hi}"))?;
        }
    }
    jobs.extend(stress::jobs(&args.stress, &policies));
    anyhow::ensure!(
        !jobs.is_empty(),
        "nothing to run: --scenarios none needs --stress N"
    );
    let started = std::time::Instant::now();
    let records: Vec<RunRecord> = runs::run_all(&cfg, &jobs, args.lockstep)?;
    let seconds = started.elapsed().as_secs_f64();
    write_atomic(&args.out.join("runs.csv"), runs::csv(&records).as_bytes())?;

    let (grid, swept): (Vec<RunRecord>, Vec<RunRecord>) = records
        .iter()
        .cloned()
        .partition(|r| r.job.sweep == Sweep::Grid);
    let summary = Summary::new(&grid);
    let mut markdown = if grid.is_empty() {
        String::from("# ecodrive eval: summary\n")
    } else {
        report::markdown(&summary, &scenarios, args.regen_report)
    };
    let config = args.config.as_ref().map(|p| p.display().to_string());
    let stress_totals = summary::totals(&swept);
    if !swept.is_empty() {
        let (lo, hi) = (args.stress.stress_demand.0, args.stress.stress_demand.1);
        markdown += &format!(
            "\n## Stress sweep\n\n{} random runs per policy (--stress-seed {}): entry cycle \
             second uniform in [0, 64), entry speed uniform in [10, 50] km/h, demand uniform in \
             [{lo}, {hi}] veh/h in every lane, a traffic seed each.\n\n",
            args.stress.stress, args.stress.stress_seed
        );
        markdown += &report::totals_table(&stress_totals);
    }
    let network = args
        .weights
        .as_ref()
        .zip(hrl_description())
        .map(|(path, about)| format!("{}: {about}", path.display()));
    if let Some(network) = &network {
        markdown += &format!("\n## The HRL network\n\n{network}.\n");
    }
    markdown += "\n## Unsafe or incomplete runs\n\n";
    markdown += &stress::troubles(&records, config.as_deref());
    write_atomic(&args.out.join("summary.md"), markdown.as_bytes())?;

    println!(
        "{} runs ({} grid, {} stress) in {seconds:.1} s -> {}",
        records.len(),
        grid.len(),
        swept.len(),
        args.out.display()
    );
    if let Some(network) = &network {
        println!("hrl: {network}");
    }
    if !grid.is_empty() {
        print!("{}", report::totals(&summary));
    }
    if !swept.is_empty() {
        println!("stress sweep:");
        print!("{}", report::totals_table(&stress_totals));
    }
    println!(
        "{} unsafe or incomplete runs (listed in summary.md)",
        stress::trouble_count(&records)
    );
    if grid.is_empty() {
        return Ok(());
    }
    let mut pngs = plots::heatmaps(&summary, &scenarios, &args.out)?;
    let first_seed = *seeds.first().context("no seeds")?;
    for &scenario in &dedup(&args.diagrams) {
        let (traces, phases) = runs::trajectories(&cfg, scenario, &policies, first_seed)?;
        let drawn = (traces.as_slice(), phases.as_slice());
        pngs.push(plots::diagram(
            &cfg, drawn, scenario, first_seed, &args.out,
        )?);
    }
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
