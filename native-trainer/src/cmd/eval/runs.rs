//! The evaluation's episodes: one per (scenario, policy, seed), run in parallel, and the
//! ego trajectories behind the diagrams.

use std::fmt::Write as _;

use anyhow::{Context, Result};
use ecodrive_core::policy::run_episode;
use ecodrive_core::world::{DT, Phase, RunMetrics, World};
use ecodrive_core::{Scenario, WorldConfig};
use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use rayon::prelude::*;

use crate::cmd::policies::{PolicyName, make_policy, seeded};
use crate::plot::{PhaseSpan, Trace};

/// One episode to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    pub scenario: Scenario,
    pub policy: PolicyName,
    pub seed: u64,
}

/// One finished episode.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    pub job: Job,
    /// The policy's own short name (`idm`, `graph`, ...), as in tables and files.
    pub policy: &'static str,
    pub metrics: RunMetrics,
}

/// Runs one episode, handing every world state after a step to `observe`.
fn episode(
    cfg: &WorldConfig,
    job: &Job,
    observe: impl FnMut(&World),
) -> Result<(RunRecord, World)> {
    let mut world = World::new(cfg, Some(job.scenario.entry()), &mut seeded(job.seed))?;
    let mut policy = make_policy(job.policy, cfg)?;
    run_episode(&mut world, policy.as_mut(), observe)
        .with_context(|| format!("{} seed {}", job.scenario, job.seed))?;
    let run = world.ego_run().ok_or_else(|| {
        anyhow::anyhow!(
            "{} seed {}: the ego never entered the road",
            job.scenario,
            job.seed
        )
    })?;
    let record = RunRecord {
        job: *job,
        policy: policy.name(),
        metrics: run.metrics(),
    };
    Ok((record, world))
}

/// Runs every job on all cores, with a progress bar on stderr (hidden when stderr is not a
/// terminal). The records come back in the order of `jobs`.
pub fn run_all(cfg: &WorldConfig, jobs: &[Job]) -> Result<Vec<RunRecord>> {
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs, {rate}, ETA {eta}",
        )?
        .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.1} runs/s", s.per_sec());
        })
        .progress_chars("=> "),
    );
    let records = jobs
        .par_iter()
        .map(|job| {
            let out = episode(cfg, job, |_| {}).map(|(record, _)| record);
            bar.inc(1);
            out
        })
        .collect::<Result<Vec<_>>>();
    bar.finish();
    records
}

/// `runs.csv`: one row per run.
pub fn csv(records: &[RunRecord]) -> String {
    let mut out = String::from(
        "policy,scenario,entry_s,speed_kph,seed,energy_kj,energy_regen_kj,travel_time_s,\
         stops,lane_changes,collisions,red_light_violations,completed\n",
    );
    for r in records {
        let (s, m) = (r.job.scenario, &r.metrics);
        // Writing into a String cannot fail.
        let _ = writeln!(
            out,
            "{},{},{},{},{},{:.4},{:.4},{:.3},{},{},{},{},{}",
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
            m.completed
        );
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
            let job = Job {
                scenario,
                policy,
                seed,
            };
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
