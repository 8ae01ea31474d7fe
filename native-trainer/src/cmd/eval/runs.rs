//! The evaluation's episodes: one per (scenario, policy, seed), run in parallel, and the
//! ego trajectories behind the diagrams.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result};
use ecodrive_core::agent::lockstep::run_lockstep_fed;
use ecodrive_core::baselines::{GraphPolicy, OraclePolicy};
use ecodrive_core::network::BatchNetworkSource;
use ecodrive_core::policy::run_episode;
use ecodrive_core::world::{DT, EgoCommand, Phase, RunMetrics, World};
use ecodrive_core::{Policy, Scenario, WorldConfig};
use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use rayon::prelude::*;

use crate::cmd::policies::{PolicyName, hrl_batch_source, make_policy, seeded};
use crate::plot::{PhaseSpan, Trace};

/// Which part of an evaluation a run belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sweep {
    /// The scenario grid (`--scenarios`) x `--seeds`.
    Grid,
    /// The random entries and demands of `--stress`.
    Stress,
}

impl Sweep {
    pub fn name(self) -> &'static str {
        match self {
            Sweep::Grid => "grid",
            Sweep::Stress => "stress",
        }
    }
}

/// One episode to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    pub scenario: Scenario,
    pub policy: PolicyName,
    pub seed: u64,
    /// Arrivals in every lane, veh/h; None keeps the configuration's demand.
    pub demand: Option<f64>,
    pub sweep: Sweep,
}

impl Job {
    /// A run of the grid with the configuration's demand.
    pub fn grid(scenario: Scenario, policy: PolicyName, seed: u64) -> Self {
        Self {
            scenario,
            policy,
            seed,
            demand: None,
            sweep: Sweep::Grid,
        }
    }
}

/// One finished episode.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    pub job: Job,
    /// The policy's own short name (`idm`, `graph`, ...), as in tables and files.
    pub policy: &'static str,
    pub metrics: RunMetrics,
    /// How long the ego's entry waited for a safe gap, s.
    pub entry_delay_s: f64,
}

/// The configuration of one job: `cfg` with the job's demand, if it has one.
fn job_config<'a>(cfg: &'a WorldConfig, job: &Job) -> Cow<'a, WorldConfig> {
    match job.demand {
        Some(d) => Cow::Owned(cfg.with_demand(d)),
        None => Cow::Borrowed(cfg),
    }
}

/// The record of `job` from its world at the end of its run.
fn record(job: &Job, policy: &'static str, world: &World) -> Result<RunRecord> {
    let run = world.ego_run().ok_or_else(|| {
        anyhow::anyhow!(
            "{} seed {}: the ego never entered the road",
            job.scenario,
            job.seed
        )
    })?;
    Ok(RunRecord {
        job: *job,
        policy,
        metrics: run.metrics(),
        entry_delay_s: world.ego_entry_delay() as f64 * DT,
    })
}

/// Drives `world` (at any step before or at the ego's entry) to the end of the ego's run,
/// handing every state after a step to `observe`.
fn finish(
    mut world: World,
    job: &Job,
    mut policy: Box<dyn Policy>,
    observe: impl FnMut(&World),
) -> Result<(RunRecord, World)> {
    run_episode(&mut world, policy.as_mut(), observe)
        .with_context(|| format!("{} seed {}", job.scenario, job.seed))?;
    Ok((record(job, policy.name(), &world)?, world))
}

/// Runs one episode from a fresh world, handing every world state after a step to
/// `observe`.
fn episode(
    cfg: &WorldConfig,
    job: &Job,
    observe: impl FnMut(&World),
) -> Result<(RunRecord, World)> {
    let cfg = job_config(cfg, job);
    let world = World::new(&cfg, Some(job.scenario.entry()), &mut seeded(job.seed))?;
    finish(world, job, make_policy(job.policy, &cfg)?, observe)
}

/// Fresh policies for runs: GBTPA's planner tables (which depend on the road, the ego and
/// the signal, not on the traffic) are built once and cloned, for the oracle too; the
/// `hrl` runs share the
/// network's batched source when they run in lockstep.
struct Drivers {
    graph: Option<GraphPolicy>,
    hrl: Option<BatchNetworkSource>,
}

impl Drivers {
    fn new(cfg: &WorldConfig, jobs: &[Job], lockstep: usize) -> Result<Self> {
        let uses = |p: PolicyName| jobs.iter().any(|j| j.policy == p);
        let hrl = uses(PolicyName::Hrl) && lockstep > 0;
        Ok(Self {
            graph: (uses(PolicyName::Graph) || uses(PolicyName::Oracle))
                .then(|| GraphPolicy::new(cfg))
                .transpose()?,
            hrl: hrl.then(|| hrl_batch_source(cfg)).transpose()?,
        })
    }

    fn make(&self, name: PolicyName, cfg: &WorldConfig) -> Result<Box<dyn Policy>> {
        match (name, &self.graph) {
            (PolicyName::Graph, Some(g)) => Ok(Box::new(g.clone())),
            (PolicyName::Oracle, Some(g)) => Ok(Box::new(OraclePolicy::around(g.clone()))),
            _ => make_policy(name, cfg),
        }
    }
}

/// Indices of the jobs that share a warm-up (same scenario, seed and demand), each group in
/// the order of `jobs`.
fn warm_up_groups(jobs: &[Job]) -> Vec<Vec<usize>> {
    let key = |j: &Job| {
        let s = j.scenario;
        let demand = j.demand.map(f64::to_bits);
        (
            s.cycle_second.to_bits(),
            s.speed_kph.to_bits(),
            j.seed,
            demand,
        )
    };
    let mut index: HashMap<_, usize> = HashMap::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, job) in jobs.iter().enumerate() {
        let g = *index.entry(key(job)).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[g].push(i);
    }
    groups
}

/// Runs done out of a total: a progress bar on stderr, or, without a terminal (nohup into a
/// log, CI), where the bar hides itself, a line on stderr at every twentieth of the runs (at
/// most one per 10 s, so short evaluations stay quiet) with the rate and the time left.
pub struct Progress {
    bar: ProgressBar,
    total: u64,
    done: AtomicU64,
    started: Instant,
    /// When the last line was printed, ms after `started`.
    printed_ms: AtomicU64,
}

/// The progress of `runs` runs.
pub fn progress_bar(runs: usize) -> Result<Progress> {
    let bar = ProgressBar::new(runs as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs, {rate}, ETA {eta}",
        )?
        .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.1} runs/s", s.per_sec());
        })
        .progress_chars("=> "),
    );
    Ok(Progress {
        bar,
        total: runs as u64,
        done: AtomicU64::new(0),
        started: Instant::now(),
        printed_ms: AtomicU64::new(0),
    })
}

impl Progress {
    /// One more run done.
    pub fn inc(&self) {
        self.bar.inc(1);
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let twentieth = |k: u64| k * 20 / self.total.max(1);
        if !self.bar.is_hidden() || twentieth(n) == twentieth(n - 1) {
            return;
        }
        let ms = self.started.elapsed().as_millis() as u64;
        let last = self.printed_ms.load(Ordering::Relaxed);
        let other_thread_printed = || {
            self.printed_ms
                .compare_exchange(last, ms, Ordering::Relaxed, Ordering::Relaxed)
                .is_err()
        };
        if ms < last + 10_000 || other_thread_printed() {
            return;
        }
        let secs = ms as f64 / 1000.0;
        let rate = n as f64 / secs.max(1e-9);
        let left = (self.total - n.min(self.total)) as f64 / rate.max(1e-9);
        eprintln!(
            "{n}/{} runs in {secs:.0} s ({rate:.1} runs/s, about {left:.0} s left)",
            self.total
        );
    }

    pub fn finish(&self) {
        self.bar.finish();
    }
}

/// `hrl` runs stepped together by default: their decisions at the same physics step go
/// through one batched forward pass. 32 runs give batches of up to 32 observations.
pub const LOCKSTEP_RUNS: usize = 32;

/// Runs every job on all cores, with a progress bar on stderr (hidden when stderr is not a
/// terminal). Jobs that differ only in the policy share one warm-up: the world is simulated
/// to the ego's entry once and cloned for each policy (before the entry no policy acts, so
/// each run is bit for bit the one a fresh world gives). The `hrl` runs go in lockstep, up
/// to `lockstep` at a time per thread ([`run_lockstep_fed`]; each run's result is the one
/// it has alone, which `lockstep = 0` gives: every run alone, as `simulate` runs it). The
/// records come back in the order of `jobs`.
pub fn run_all(cfg: &WorldConfig, jobs: &[Job], lockstep: usize) -> Result<Vec<RunRecord>> {
    let bar = progress_bar(jobs.len())?;
    let drivers = Drivers::new(cfg, jobs, lockstep)?;
    let groups = warm_up_groups(jobs);
    let done = match &drivers.hrl {
        Some(source) => {
            // At most `lockstep` runs per thread, and no more than an even share of the
            // `hrl` runs, so that a small evaluation still uses every core.
            let hrl = jobs.iter().filter(|j| j.policy == PolicyName::Hrl).count();
            let width = lockstep.min(hrl.div_ceil(rayon::current_num_threads()));
            let queue = Queue {
                cfg,
                jobs,
                groups: &groups,
                drivers: &drivers,
                bar: &bar,
                next: AtomicUsize::new(0),
                failed: AtomicBool::new(false),
            };
            rayon::broadcast(|_| queue.work(source.clone(), width))
        }
        None => groups
            .par_iter()
            .map(|group| {
                let (cfg, world) = warm_up(cfg, &jobs[group[0]])?;
                group
                    .iter()
                    .map(|&i| {
                        let policy = drivers.make(jobs[i].policy, &cfg)?;
                        let (record, _) = finish(world.clone(), &jobs[i], policy, |_| {})?;
                        bar.inc();
                        Ok((i, record))
                    })
                    .collect()
            })
            .collect(),
    };
    bar.finish();
    let done = done.into_iter().collect::<Result<Vec<Vec<_>>>>();
    let mut records: Vec<(usize, RunRecord)> = done?.into_iter().flatten().collect();
    records.sort_by_key(|(i, _)| *i);
    Ok(records.into_iter().map(|(_, r)| r).collect())
}

/// A job's configuration and its world at the ego's entry.
fn warm_up(cfg: &WorldConfig, job: &Job) -> Result<(WorldConfig, World)> {
    let cfg = job_config(cfg, job);
    let mut world = World::new(&cfg, Some(job.scenario.entry()), &mut seeded(job.seed))?;
    let entry = world.ego_entry_step().unwrap_or(0);
    while world.step_count() < entry {
        world.step(&EgoCommand::default());
    }
    Ok((cfg.into_owned(), world))
}

/// The warm-up groups shared by the threads: each takes the next group when its lockstep
/// has room, runs the group's other policies there and then, and feeds its `hrl` runs in.
struct Queue<'a> {
    cfg: &'a WorldConfig,
    jobs: &'a [Job],
    groups: &'a [Vec<usize>],
    drivers: &'a Drivers,
    bar: &'a Progress,
    next: AtomicUsize,
    /// A thread failed: the others stop taking groups.
    failed: AtomicBool,
}

impl Queue<'_> {
    /// One thread's share: `hrl` runs in lockstep, `width` at a time, until the groups
    /// run out; the records of every run it made.
    fn work(
        &self,
        mut source: BatchNetworkSource,
        width: usize,
    ) -> Result<Vec<(usize, RunRecord)>> {
        let mut alone = Vec::new();
        let mut together = Vec::new();
        let mut pending: Vec<(usize, World)> = Vec::new();
        let jobs = self.jobs;
        let result = run_lockstep_fed(
            &mut source,
            width,
            || -> Result<Option<(usize, World)>> {
                while pending.is_empty() {
                    if self.failed.load(Ordering::Relaxed) {
                        return Ok(None);
                    }
                    let g = self.next.fetch_add(1, Ordering::Relaxed);
                    let Some(group) = self.groups.get(g) else {
                        return Ok(None);
                    };
                    let (cfg, world) = warm_up(self.cfg, &jobs[group[0]])?;
                    // Runs in the order of the group, the last one taken first.
                    for &i in group.iter().rev() {
                        let job = &jobs[i];
                        if job.policy == PolicyName::Hrl {
                            pending.push((i, world.clone()));
                            continue;
                        }
                        let policy = self.drivers.make(job.policy, &cfg)?;
                        let (record, _) = finish(world.clone(), job, policy, |_| {})?;
                        self.bar.inc();
                        alone.push((i, record));
                    }
                }
                Ok(pending.pop())
            },
            |i, world| {
                self.bar.inc();
                together.push((i, record(&jobs[i], "hrl", &world)?));
                Ok(())
            },
        )
        .context("hrl in lockstep");
        if result.is_err() {
            self.failed.store(true, Ordering::Relaxed);
        }
        result?;
        alone.extend(together);
        Ok(alone)
    }
}

/// The header of `runs.csv`.
pub const HEADER: &str = "policy,scenario,entry_s,speed_kph,seed,energy_kj,energy_regen_kj,\
                          travel_time_s,stops,lane_changes,collisions,red_light_violations,\
                          completed,sweep,demand_veh_h,entry_delay_s,exit_speed_kph,\
                          exit_debt_kj,exit_debt_s,stopped_s";

/// One run's row of `runs.csv` (no newline). The scenario, seed, policy and demand are all
/// `ecodrive simulate` needs to rerun it.
pub fn row(r: &RunRecord) -> String {
    let (s, m) = (r.job.scenario, &r.metrics);
    format!(
        "{},{},{},{},{},{:.4},{:.4},{:.3},{},{},{},{},{},{},{},{:.2},{:.3},{:.4},{:.3},{:.2}",
        r.policy,
        s,
        s.cycle_second,
        s.speed_kph,
        r.job.seed,
        m.energy_kj,
        m.energy_regen_kj,
        m.travel_time_s,
        m.stops,
        m.lane_changes,
        m.collisions,
        m.red_light_violations,
        m.completed,
        r.job.sweep.name(),
        // Empty: the configuration's demand.
        r.job.demand.map_or(String::new(), |d| d.to_string()),
        r.entry_delay_s,
        m.exit_speed * 3.6,
        m.exit_debt.energy_kj,
        m.exit_debt.seconds,
        m.stopped_s
    )
}

/// `runs.csv`: one row per run.
pub fn csv(records: &[RunRecord]) -> String {
    let mut out = format!("{HEADER}\n");
    for r in records {
        out += &row(r);
        out.push('\n');
    }
    out
}

/// The ego's (t, x, v) from its entry to its exit for each policy on one scenario and
/// seed, with the signal phases over the same time, t = 0 at the ego's entry.
pub fn trajectories(
    cfg: &WorldConfig,
    scenario: Scenario,
    policies: &[PolicyName],
    seed: u64,
) -> Result<(Vec<Trace>, Vec<PhaseSpan>)> {
    let runs = policies
        .par_iter()
        .map(|&policy| {
            let job = Job::grid(scenario, policy, seed);
            let entry = scenario.entry();
            let mut points = vec![(0.0, 0.0, entry.speed)];
            let (record, world) = episode(cfg, &job, |w| {
                if let (Some(ego), Some(run)) = (w.ego_vehicle(), w.ego_run()) {
                    points.push((run.steps as f64 * DT, ego.x, ego.v));
                }
            })?;
            let trace = Trace {
                label: super::summary::label(record.policy),
                points,
            };
            Ok((trace, world))
        })
        .collect::<Result<Vec<_>>>()?;
    let end = runs
        .iter()
        .filter_map(|(t, _)| t.points.last().map(|p| p.0))
        .fold(0.0, f64::max);
    let phases = runs
        .first()
        .and_then(|(_, w)| w.ego_entry_step().map(|e| phase_spans(w, e, end)))
        .unwrap_or_default();
    Ok((runs.into_iter().map(|(t, _)| t).collect(), phases))
}

/// The signal's phases from `entry` (a world step) for `duration` seconds, as spans in
/// seconds since the entry.
fn phase_spans(world: &World, entry: u64, duration: f64) -> Vec<PhaseSpan> {
    let signal = world.signal();
    let steps = (duration / DT).ceil() as u64;
    let mut spans: Vec<PhaseSpan> = Vec::new();
    for k in 0..=steps {
        let phase: Phase = signal.phase(entry + k);
        let t = k as f64 * DT;
        match spans.last_mut() {
            Some(span) if span.phase == phase => span.end = t + DT,
            _ => spans.push(PhaseSpan {
                start: t,
                end: t + DT,
                phase,
            }),
        }
    }
    spans
}
