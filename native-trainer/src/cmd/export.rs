//! `ecodrive export`: a run's trained network as the page and `eval --weights` load it —
//! `policy.safetensors` and `manifest.json`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use ecodrive_core::ego::sensors::ObsScaling;
use ecodrive_core::network::Manifest;
use ecodrive_core::network::weights::{Learning, tensors_to_safetensors};

use crate::train::Trainer;
use crate::train::checkpoint::{self, PolicyPart};

/// Weights file name inside a policy folder.
pub const WEIGHTS: &str = "policy.safetensors";
pub const MANIFEST: &str = "manifest.json";

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The run folder written by `ecodrive train`.
    #[arg(long)]
    pub run: PathBuf,
    /// Folder for policy.safetensors and manifest.json.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let ckpt = args.run.join(super::train::CHECKPOINT);
    let bytes = std::fs::read(&ckpt).with_context(|| format!("reading {}", ckpt.display()))?;
    let part = checkpoint::read_policy(&bytes)?;
    write(&part, &args.out)?;
    eprintln!(
        "exported step {} of {} -> {}",
        part.step,
        ckpt.display(),
        args.out.display()
    );
    Ok(())
}

fn write(part: &PolicyPart, out: &Path) -> Result<()> {
    let manifest = Manifest {
        reward: part.cfg.reward,
        decision_every: part.cfg.decision_every as u64,
        learning: Some(Learning {
            gamma: part.cfg.learn.gamma,
            n_step: part.cfg.n_step,
            demo: part.cfg.demo,
            demo_driver: part.cfg.demo_driver.name().to_string(),
            demo_price: part.cfg.demo_price,
            imitation: part.cfg.learn.imitation,
            queue_start: Some(part.cfg.queue_start),
            stop_rule: Some(part.cfg.stop_rule),
            shaping: (part.cfg.shaping > 0.0).then_some(part.cfg.shaping),
            dagger: (part.cfg.dagger > 0.0).then_some(part.cfg.dagger),
        }),
        ..Manifest::new(
            part.cfg.preset.name(),
            part.cfg.net.clone(),
            &ObsScaling::for_world(&part.cfg.env().world),
            part.step,
            part.seed,
            env!("ECODRIVE_COMMIT"),
        )
    };
    crate::io::write_atomic(&out.join(WEIGHTS), &tensors_to_safetensors(&part.tensors)?)?;
    crate::io::write_atomic(&out.join(MANIFEST), manifest.to_json()?.as_bytes())
}

/// The trainer's current network into `out` (the end of `ecodrive train`).
pub fn write_policy(t: &Trainer, out: &Path) -> Result<()> {
    let tensors = t.learner().online_map()?;
    let part = PolicyPart {
        cfg: t.cfg.clone(),
        seed: t.seed,
        step: t.step,
        tensors,
    };
    write(&part, out)
}
