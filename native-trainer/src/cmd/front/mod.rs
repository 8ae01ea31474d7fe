//! `ecodrive front`: the energy-time front. On one fixed set of runs (scenarios x seeds),
//! IDM as a point, GBTPA and the oracle (the full-knowledge bound) at several time prices,
//! and any number of trained networks; then one PNG of mean energy against mean travel
//! time, and the table (`front.csv`, `front.md`) with each point's share of the oracle's
//! saving over IDM. docs/results.md explains the figure.

mod args;
mod select;
mod table;

use std::path::PathBuf;

use anyhow::{Context, Result};
use ecodrive_core::baselines::graph::GraphParams;
use ecodrive_core::baselines::{GraphPolicy, IdmPolicy, OraclePolicy};
use ecodrive_core::network::Weights;
use ecodrive_core::policy::run_episode;
use ecodrive_core::world::{EgoCommand, RunMetrics, World};
use ecodrive_core::{Policy, Scenario, WorldConfig};
use rayon::prelude::*;

pub use args::{HrlFolder, Prices};
pub use select::snapshot_folders;
pub use table::{Family, Measure, Point};

use crate::cmd::eval::{ScenarioList, Seeds, progress_bar};
use crate::cmd::policies::{read_weights, seeded};
use crate::cmd::simulate::load_config;
use crate::io::write_atomic;
use crate::paper;
use crate::plot::{FrontMark, FrontSeries, front};

#[derive(clap::Args)]
pub struct Args {
    /// `all` (the paper's 30-scenario grid) or a comma list such as C0S10,C30S20.
    #[arg(long, default_value = "all")]
    scenarios: ScenarioList,
    /// Traffic seeds: an inclusive range `1..5` or a comma list `1,4,7`.
    #[arg(long, default_value = "1..5")]
    seeds: Seeds,
    /// GBTPA's time prices, J/s (`none`: no Graph points).
    #[arg(long, default_value = "0,1000,2000,4000,8000")]
    graph_prices: Prices,
    /// The oracle's time prices, J/s (`none`: no oracle, and no shares).
    #[arg(long, default_value = "0,1000,2000,4000,8000")]
    oracle_prices: Prices,
    /// A trained network as LABEL:FOLDER (policy.safetensors and manifest.json, or the
    /// safetensors file itself); repeat for more.
    #[arg(long = "hrl", value_name = "LABEL:FOLDER")]
    hrl: Vec<HrlFolder>,
    /// A training run folder whose every policy snapshot (`snapshots/STEP/`, one per
    /// checkpoint) becomes an HRL point labelled by its step, e.g. `400k`; repeatable.
    #[arg(long = "snapshots", value_name = "RUN")]
    snapshots: Vec<PathBuf>,
    /// Pick the HRL point with the least energy + PRICE x travel time (PRICE in J/s: the
    /// recipe's own time price, 8000 for `recipes/camera-demo.json`, 6000 for
    /// `recipes/vector-demo.json`) among those whose every run completed safely; copy it
    /// to OUT/selected/ and the scores to OUT/selected.md.
    #[arg(long, value_name = "PRICE")]
    select: Option<f64>,
    /// World configuration (TOML); none means the spec's defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Count the paper's measure, entry to exit, instead of each trip to the speed limit
    /// (the trip plus its exit debt, which keeps slow exits from looking cheap).
    #[arg(long)]
    trip: bool,
    /// Output folder for front.png, front.csv and front.md.
    #[arg(long)]
    out: PathBuf,
}

/// Who drives one point's runs.
#[derive(Debug, Clone)]
enum Driver {
    Idm,
    Graph(GraphPolicy),
    Oracle(GraphPolicy),
    Hrl(usize),
}

/// A point to evaluate: its family, label, time price and driver.
struct Entry {
    family: Family,
    label: String,
    price: Option<f64>,
    driver: Driver,
}

/// The points of the arguments, in table order: IDM, Graph by price, the oracle by
/// price, the networks in the order given.
fn entries(cfg: &WorldConfig, a: &Args, hrl: &[HrlFolder]) -> Result<Vec<Entry>> {
    let graph = |price: f64| -> Result<GraphPolicy> {
        let params = GraphParams {
            time_weight: price,
            ..GraphParams::default()
        };
        GraphPolicy::with_params(cfg, &params).with_context(|| format!("time price {price} J/s"))
    };
    let mut out = vec![Entry {
        family: Family::Idm,
        label: String::new(),
        price: None,
        driver: Driver::Idm,
    }];
    for (family, prices) in [
        (Family::Graph, &a.graph_prices),
        (Family::Oracle, &a.oracle_prices),
    ] {
        for &price in &prices.0 {
            let g = graph(price)?;
            out.push(Entry {
                family,
                label: format!("{price} J/s"),
                price: Some(price),
                driver: match family {
                    Family::Oracle => Driver::Oracle(g),
                    _ => Driver::Graph(g),
                },
            });
        }
    }
    for (i, f) in hrl.iter().enumerate() {
        out.push(Entry {
            family: Family::Hrl,
            label: f.label.clone(),
            price: None,
            driver: Driver::Hrl(i),
        });
    }
    Ok(out)
}

/// A fresh policy for one run of `driver`.
fn make(driver: &Driver, networks: &[Weights], cfg: &WorldConfig) -> Result<Box<dyn Policy>> {
    Ok(match driver {
        Driver::Idm => Box::new(IdmPolicy::new()),
        Driver::Graph(g) => Box::new(g.clone()),
        Driver::Oracle(g) => Box::new(OraclePolicy::around(g.clone())),
        Driver::Hrl(i) => {
            let w = networks.get(*i).context("a network was not loaded")?;
            Box::new(w.agent(cfg)?)
        }
    })
}

/// Every point's runs: per (scenario, seed) the world is simulated to the ego's entry
/// once and cloned for each point, as `ecodrive eval` does (so each run is the one `eval`
/// and `simulate` give). Warm-ups run on all cores; the results come back in a fixed
/// order, [scenario x seed][point].
fn run_points(
    cfg: &WorldConfig,
    runs: &[(Scenario, u64)],
    entries: &[Entry],
    networks: &[Weights],
) -> Result<Vec<Vec<RunMetrics>>> {
    let bar = progress_bar(runs.len() * entries.len())?;
    // One task per (warm-up, point): rayon balances the slow oracle and camera runs.
    let warm: Vec<World> = runs
        .par_iter()
        .map(|&(scenario, seed)| {
            let mut world = World::new(cfg, Some(scenario.entry()), &mut seeded(seed))?;
            let entry = world.ego_entry_step().unwrap_or(0);
            while world.step_count() < entry {
                world.step(&EgoCommand::default());
            }
            Ok(world)
        })
        .collect::<Result<_>>()?;
    let tasks: Vec<(usize, usize)> = (0..runs.len())
        .flat_map(|r| (0..entries.len()).map(move |e| (r, e)))
        .collect();
    let done = tasks
        .par_iter()
        .map(|&(r, e)| {
            let (scenario, seed) = runs[r];
            let mut world = warm[r].clone();
            let mut policy = make(&entries[e].driver, networks, cfg)?;
            run_episode(&mut world, policy.as_mut(), |_| {})
                .with_context(|| format!("{} on {scenario} seed {seed}", entries[e].label))?;
            let metrics = world
                .ego_run()
                .map(|run| run.metrics())
                .with_context(|| format!("{scenario} seed {seed}: the ego never entered"))?;
            bar.inc();
            Ok(metrics)
        })
        .collect::<Result<Vec<_>>>();
    bar.finish();
    let flat = done?;
    Ok(flat
        .chunks(entries.len().max(1))
        .map(<[_]>::to_vec)
        .collect())
}

/// The paper's averages placed beside our IDM: its "Average performance" table gives
/// only improvements over its IDM (its energy unit is not ours, see `paper.rs`), so its
/// GBTPA and HRL are drawn at our IDM's energy and time times (1 - the improvement).
fn paper_marks(idm: &Point) -> Vec<FrontMark> {
    let avg = paper::AVERAGES[paper::AVERAGES.len() - 1];
    let at = |e: f64, t: f64| {
        (
            idm.travel_time_s * (1.0 - t / 100.0),
            idm.energy_kj * (1.0 - e / 100.0),
        )
    };
    vec![
        FrontMark {
            label: "paper IDM (= ours)".into(),
            at: (idm.travel_time_s, idm.energy_kj),
        },
        FrontMark {
            label: format!(
                "paper GBTPA ({:+.1} % E, {:+.1} % t)",
                -avg.energy_pct[0], -avg.travel_time_pct[0]
            ),
            at: at(avg.energy_pct[0], avg.travel_time_pct[0]),
        },
        FrontMark {
            label: format!(
                "paper HRL ({:+.1} % E, {:+.1} % t)",
                -avg.energy_pct[1], -avg.travel_time_pct[1]
            ),
            at: at(avg.energy_pct[1], avg.travel_time_pct[1]),
        },
    ]
}

/// The table's points for the results of [`run_points`].
fn points(entries: &[Entry], results: &[Vec<RunMetrics>], measure: Measure) -> Vec<Point> {
    entries
        .iter()
        .enumerate()
        .map(|(e, entry)| {
            let runs: Vec<RunMetrics> = results.iter().map(|r| r[e]).collect();
            Point::new(
                entry.family,
                entry.label.clone(),
                entry.price,
                &runs,
                measure,
            )
        })
        .collect()
}

pub fn run(a: Args) -> Result<()> {
    let cfg = load_config(a.config.as_ref())?;
    let mut hrl = a.hrl.clone();
    hrl.extend(select::snapshot_folders(&a.snapshots)?);
    args::check_folders(&hrl)?;
    if let Some(price) = a.select {
        select::check(price, hrl.len())?;
    }
    anyhow::ensure!(
        !a.scenarios.0.is_empty(),
        "--scenarios none leaves nothing to run: the front needs scenarios"
    );
    let networks = hrl
        .iter()
        .map(|f| {
            let w = read_weights(&f.path).with_context(|| format!("--hrl {}", f.label))?;
            // Refuse a network trained for another world before any run.
            w.agent(&cfg)
                .with_context(|| format!("--hrl {}", f.label))?;
            Ok(w)
        })
        .collect::<Result<Vec<Weights>>>()?;
    let entries = entries(&cfg, &a, &hrl)?;
    let runs: Vec<(Scenario, u64)> = a
        .scenarios
        .0
        .iter()
        .flat_map(|&s| a.seeds.0.iter().map(move |&seed| (s, seed)))
        .collect();
    let started = std::time::Instant::now();
    let results = run_points(&cfg, &runs, &entries, &networks)?;
    let seconds = started.elapsed().as_secs_f64();
    let measure = if a.trip {
        Measure::Trip
    } else {
        Measure::ToLimit
    };
    let points = points(&entries, &results, measure);

    write_atomic(&a.out.join("front.csv"), table::csv(&points).as_bytes())?;
    let md = table::markdown(&points, runs.len(), measure);
    write_atomic(&a.out.join("front.md"), md.as_bytes())?;
    let series = [Family::Graph, Family::Oracle, Family::Hrl, Family::Idm]
        .into_iter()
        .map(|family| FrontSeries {
            name: family.name().to_string(),
            joined: matches!(family, Family::Graph | Family::Oracle),
            points: points
                .iter()
                .filter(|p| p.family == family)
                .map(|p| {
                    let label = match family {
                        Family::Graph | Family::Oracle => p
                            .price
                            .map_or(String::new(), |x| format!("{}k", x / 1000.0)),
                        _ => p.name(),
                    };
                    (p.travel_time_s, p.energy_kj, label)
                })
                .collect(),
        })
        .filter(|s| !s.points.is_empty())
        .collect::<Vec<_>>();
    let marks = points
        .iter()
        .find(|p| p.family == Family::Idm)
        .map(paper_marks)
        .unwrap_or_default();
    let png = a.out.join("front.png");
    let title = format!(
        "Energy-time front, {}: {} scenarios x {} seeds",
        measure.describe(),
        a.scenarios.0.len(),
        a.seeds.0.len()
    );
    front(&png, &title, &series, &marks)?;
    println!(
        "{} points x {} runs in {seconds:.1} s -> {}",
        points.len(),
        runs.len(),
        a.out.display()
    );
    print!("{md}");
    println!("wrote {}", png.display());
    if let Some(price) = a.select {
        print!("\n{}", select::select(&points, &hrl, price, &a.out)?);
    }
    Ok(())
}
