//! `ecodrive qvalues`: a trained network driving one run greedily, one CSV row per
//! decision with the state it decided in, its 13 Q-values, the reward's terms and the
//! discounted return that actually followed: what the network expected against what it
//! got (docs/training.md, "The exit debt charged as it accrues", found a stopped car's
//! Q-values this way). With `--driver graph` (or `idm`, `oracle`) a baseline drives the
//! run instead, rewarded as the network's training was: whether the reward prefers the
//! baseline's trip to the network's, and what the network expects along it.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use ecodrive_core::agent::action::ACTION_COUNT;
use ecodrive_core::agent::{Env, EnvConfig, RewardTerms};
use ecodrive_core::network::agent::argmax;
use ecodrive_core::world::DT;
use ecodrive_core::{Scenario, WorldConfig};

use crate::cmd::policies::{PolicyName, make_policy, read_weights};
use crate::io::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Trained network: policy.safetensors (manifest.json beside it) or the folder holding
    /// both. The run uses the reward and decision interval its manifest records.
    #[arg(long)]
    weights: PathBuf,
    /// The ego's entry, e.g. C30S20.
    #[arg(long)]
    scenario: Scenario,
    /// Traffic seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Arrivals in every lane, veh/h, as a stress run of `ecodrive eval` lists it.
    #[arg(long)]
    demand: Option<f64>,
    /// Discount of the realized return written beside the Q-values (the training's gamma;
    /// manifests do not record it).
    #[arg(long, default_value_t = 0.99)]
    gamma: f64,
    /// A baseline that drives instead of the network (its decisions' actions are the
    /// nearest of the 13; the Q-values are still the network's).
    #[arg(long, value_enum)]
    driver: Option<PolicyName>,
    /// CSV, one row per decision.
    #[arg(long)]
    out: PathBuf,
}

/// One decision: the state it was taken in, the Q-values, and what followed (the reward
/// and its terms before their weights).
struct Row {
    t: f64,
    x: f64,
    v: f64,
    lane: usize,
    q: [f32; ACTION_COUNT],
    action: usize,
    reward: f64,
    terms: RewardTerms,
    /// The earliest the ego could cross the line from the decision's state, s: a network
    /// trained with `shaping=K` expects about K times it above the return.
    eta: f64,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.gamma > 0.0 && args.gamma <= 1.0) {
        bail!("--gamma {} is not in (0, 1]", args.gamma);
    }
    if args.driver == Some(PolicyName::Hrl) {
        bail!("--driver is a baseline (idm, graph or oracle); the network drives without it");
    }
    let mut weights = read_weights(&args.weights)?;
    let m = &weights.manifest;
    let mut world = WorldConfig::default();
    if let Some(d) = args.demand {
        world = world.with_demand(d);
    }
    world.ego.decision_every =
        usize::try_from(m.decision_every).context("the manifest's decision_every")?;
    weights.scaling_for(&world)?;
    let mut driver = args
        .driver
        .map(|name| make_policy(name, &world))
        .transpose()?;
    let mut env = Env::new(EnvConfig {
        world,
        weights: m.reward,
        camera: weights.batch.uses_camera(),
        ..EnvConfig::default()
    })?;
    let mut obs = env.reset(args.seed, Some(args.scenario))?;
    let mut rows = Vec::new();
    let metrics = loop {
        let (t, x, v, lane) = {
            let w = env.world().context("the world is gone")?;
            let ego = w.ego_vehicle().context("the ego left the road")?;
            let run = w.ego_run().context("the ego's run is gone")?;
            (run.steps as f64 * DT, ego.x, ego.v, ego.lane)
        };
        let q = *weights
            .batch
            .q_values(&[&obs])?
            .first()
            .context("no Q-values")?;
        let eta = env.crossing_eta();
        let step = match &mut driver {
            Some(policy) => env.step_policy(policy.as_mut())?,
            None => env.step(argmax(&q))?,
        };
        let action = step.info.action.index();
        rows.push(Row {
            eta,
            t,
            x,
            v,
            lane,
            q,
            action,
            reward: step.reward,
            terms: step.info.terms,
        });
        if step.terminated || step.truncated {
            break step.info.metrics;
        }
        obs = step.obs;
    };
    write_atomic(&args.out, csv(&rows, args.gamma).as_bytes())?;
    eprintln!(
        "{} decisions, {} ({:.1} kJ, {:.2} s, {:.1} kJ / {:.2} s to the limit) -> {}",
        rows.len(),
        if metrics.completed {
            "completed"
        } else {
            "not completed"
        },
        metrics.energy_kj,
        metrics.travel_time_s,
        metrics.energy_to_limit_kj(),
        metrics.time_to_limit_s(),
        args.out.display()
    );
    Ok(())
}

/// The rows as CSV, each with the discounted return from its decision to the run's end
/// (the time limit truncates; nothing is bootstrapped past it).
fn csv(rows: &[Row], gamma: f64) -> String {
    let mut returns = vec![0.0; rows.len() + 1];
    for (i, r) in rows.iter().enumerate().rev() {
        returns[i] = r.reward + gamma * returns[i + 1];
    }
    let mut s = String::from(
        "decision,t_s,x_m,v_kph,lane,action,q_action,return,reward,\
         term_velocity,term_energy,term_time,term_lanechange,term_danger,term_gp,term_hold,term_stand,eta_s",
    );
    for a in 0..ACTION_COUNT {
        let _ = write!(s, ",q{a}");
    }
    s.push('\n');
    for (i, r) in rows.iter().enumerate() {
        let t = &r.terms;
        let _ = write!(
            s,
            "{i},{:.2},{:.3},{:.3},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.2}",
            r.t,
            r.x,
            r.v * 3.6,
            r.lane,
            r.action,
            r.q[r.action],
            returns[i],
            r.reward,
            t.velocity,
            t.energy,
            t.time,
            t.lanechange,
            t.danger,
            t.gp,
            t.hold,
            t.stand,
            r.eta
        );
        for q in r.q {
            let _ = write!(s, ",{q}");
        }
        s.push('\n');
    }
    s
}
