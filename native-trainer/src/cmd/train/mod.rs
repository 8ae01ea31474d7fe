//! `ecodrive train`: trains the hybrid agent's network, with a progress bar, a per-journey
//! CSV log, training curves, atomic checkpoints, Ctrl-C to save and stop, and `--resume`.

pub(crate) mod log;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use candle_core::Device;
use ecodrive_core::agent::RewardWeights;
use ecodrive_core::network::Preset;
use indicatif::{ProgressBar, ProgressStyle};

use crate::train::checkpoint;
use crate::train::{TrainConfig, Trainer};

/// Checkpoint file inside the run folder.
pub const CHECKPOINT: &str = "checkpoint.bin";
/// Folder of the run's policy snapshots, one subfolder per checkpoint's step.
pub const SNAPSHOTS: &str = "snapshots";

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Network and hyperparameter preset: paper, cpu, smoke, vector.
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Start from a whole training config instead of a preset: a run's own config.json,
    /// or a run recipe such as `recipes/vector-demo.json` (an ensemble recipe such as
    /// `recipes/shipped.json` is `ecodrive ensemble --recipe`'s); `--steps`,
    /// `--reward` and `--set` still apply over it.
    #[arg(long, value_name = "CONFIG.json", conflicts_with = "preset")]
    pub recipe: Option<PathBuf>,
    /// Run folder: checkpoint, journeys.csv, curves.png, weights.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Training steps (decisions); the preset's by default.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Plain DQN targets (the target network picks and values the next action) instead of
    /// Double-DQN targets, for the A/B comparison in docs/training.md.
    #[arg(long)]
    pub plain_dqn: bool,
    /// Reward weights to change, e.g. `energy=0.5,velocity=1` (the others stay the paper's:
    /// velocity 2, energy 0.1, time 0.002, lanechange 3, danger 1, gp 0.1), and
    /// `energy_unit=kw` to count the energy term as the decision's mean power in kW instead
    /// of its energy in kJ, `exit_debt=1` to charge the exit's debt (`debt_charge=decision`
    /// to charge its change decision by decision instead of in one lump at the exit),
    /// `velocity_offset=1` to make the velocity term the shortfall below the limit
    /// (docs/training.md).
    #[arg(long)]
    pub reward: Option<RewardWeights>,
    /// Any other training setting, as KEY=VALUE over config.json's fields (dotted for
    /// nested ones), e.g. `--set n_step=3,learn.gamma=0.995,decision_every=12,alpha=0`
    /// (alpha 0: uniform replay), `--set 'demand=[120,900]'` (each trip's demand drawn in
    /// that range, veh/h per lane), `--set learn.lr_end=0.00005` (the learning rate falls
    /// linearly to it). Applied after `--steps`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Continue from the run folder's checkpoint.
    #[arg(long, conflicts_with_all = ["plain_dqn", "reward", "sets"])]
    pub resume: bool,
    /// Run on CUDA device 0 (needs the `cuda` feature).
    #[arg(long)]
    pub cuda: bool,
}

fn device(cuda: bool) -> Result<Device> {
    if cuda {
        Device::new_cuda(0).context("CUDA device 0 (build with --features cuda)")
    } else {
        Ok(Device::Cpu)
    }
}

pub fn run(args: Args) -> Result<()> {
    let dev = device(args.cuda)?;
    let ckpt = args.out.join(CHECKPOINT);
    let mut trainer = if args.resume {
        let mut t = checkpoint::load(&ckpt, &dev)?;
        if let Some(steps) = args.steps {
            t.cfg.steps = steps;
        }
        eprintln!("resumed {} at step {}", ckpt.display(), t.step);
        t
    } else {
        if ckpt.exists() {
            bail!(
                "{} exists: pass --resume to continue it, or choose another --out",
                ckpt.display()
            );
        }
        let mut cfg = match &args.recipe {
            Some(path) => TrainConfig::read(path)?,
            None => TrainConfig::preset(Preset::parse(&args.preset)?),
        };
        if let Some(steps) = args.steps {
            cfg = cfg.with_steps(steps);
        }
        if args.plain_dqn {
            cfg.learn.double = false;
        }
        if let Some(reward) = args.reward {
            cfg.reward = reward;
        }
        let cfg = cfg.with_sets(&args.sets)?;
        Trainer::new(cfg, args.seed, &dev)?
    };
    let stop = stop_on_ctrl_c()?;
    run_to_end(&mut trainer, &args.out, &stop, &Progress::new("")?)?;
    if stop.load(Ordering::SeqCst) {
        eprintln!(
            "interrupted at step {}: saved, continue with --resume",
            trainer.step
        );
    } else {
        eprintln!(
            "trained {} steps in {} journeys -> {}",
            trainer.step,
            trainer.journeys.len(),
            args.out.display()
        );
    }
    Ok(())
}

/// A flag Ctrl-C raises: training stops after the current step and saves. Installed once
/// per process.
pub fn stop_on_ctrl_c() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    Ok(stop)
}

/// A run's progress bar (rate and ETA) and the label that names it beside others, in
/// the bar and in the lines logged without a terminal.
pub struct Progress {
    pub bar: ProgressBar,
    label: String,
}

impl Progress {
    pub fn new(label: &str) -> Result<Self> {
        let bar = ProgressBar::new(0).with_prefix(label.to_string());
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix}{elapsed_precise} [{bar:30}] {pos}/{len} {per_sec} ETA {eta} {msg}",
            )?
            .progress_chars("=> "),
        );
        Ok(Self {
            bar,
            label: label.to_string(),
        })
    }
}

/// Trains to the end of the run or until `stop`, in the run folder `out`: its
/// config.json, checkpoints and snapshots, journey log, curves and final policy.
pub fn run_to_end(t: &mut Trainer, out: &Path, stop: &AtomicBool, p: &Progress) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::io::write_atomic(
        &out.join("config.json"),
        serde_json::to_string_pretty(&t.cfg)?.as_bytes(),
    )?;
    if let Err(e) = train(t, out, stop, p) {
        // Keep the last good checkpoint: write nothing from a failed state.
        return Err(e.context(format!(
            "the last good checkpoint is kept in {} (resume with --resume)",
            out.join(CHECKPOINT).display()
        )));
    }
    finish(t, out)
}

/// The loop: steps until done or interrupted, with checkpoints every `checkpoint_every`.
fn train(t: &mut Trainer, out: &Path, stop: &AtomicBool, p: &Progress) -> Result<()> {
    let (bar, label) = (&p.bar, &p.label);
    bar.set_length(t.cfg.steps);
    bar.set_position(t.step);
    let started = Instant::now();
    let first = t.step;
    while !t.done() && !stop.load(Ordering::SeqCst) {
        if let Some(_journey) = t.step_once()? {
            log::write_csv(&out.join("journeys.csv"), &t.journeys)?;
            bar.set_message(status(t));
        }
        if t.step.is_multiple_of(t.cfg.checkpoint_every) {
            save(t, out)?;
        }
        bar.set_position(t.step);
        if t.step.is_multiple_of(500) {
            bar.set_message(status(t));
            // Without a terminal (nohup, CI) the bar hides itself: log a line instead.
            if bar.is_hidden() && t.step.is_multiple_of(2_000) {
                let rate = (t.step - first) as f64 / started.elapsed().as_secs_f64().max(1e-9);
                eprintln!("{label}step {} ({rate:.1} steps/s) {}", t.step, status(t));
            }
        }
    }
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "{label}{} steps in {:.0} s ({:.1} steps/s)",
        t.step - first,
        secs,
        (t.step - first) as f64 / secs.max(1e-9)
    );
    Ok(())
}

fn status(t: &Trainer) -> String {
    // The learner's last ten journeys (demonstrations say nothing of what it learned).
    let recent: Vec<f64> = t
        .journeys
        .iter()
        .rev()
        .filter(|j| !j.demo)
        .take(10)
        .map(|j| j.ret)
        .collect();
    // `-` before the learner's first journey (and in a run of demonstrations only).
    let ret = if recent.is_empty() {
        "-".into()
    } else {
        format!("{:.1}", recent.iter().sum::<f64>() / recent.len() as f64)
    };
    format!(
        "ep {} eps {:.3} ret(10) {ret} loss {}",
        t.episodes,
        t.cfg.epsilon(t.step),
        t.last_loss.map_or("-".into(), |l| format!("{l:.4}"))
    )
}

fn save(t: &Trainer, out: &Path) -> Result<()> {
    checkpoint::save(t, &out.join(CHECKPOINT))?;
    // The policy of every checkpoint is kept: the last is not always the best (a run's
    // policies 50,000 decisions apart differ by 10 s a trip, docs/training.md), and
    // `ecodrive front --snapshots --select` picks among them.
    let snapshot = out.join(SNAPSHOTS).join(t.step.to_string());
    crate::cmd::export::write_policy(t, &snapshot)?;
    log::write_curves(&out.join("curves.png"), &t.journeys)
}

/// Final checkpoint, log, curves and the exported policy (`weights.safetensors` +
/// `manifest.json` in the run folder).
fn finish(t: &Trainer, out: &Path) -> Result<()> {
    save(t, out)?;
    log::write_csv(&out.join("journeys.csv"), &t.journeys)?;
    crate::cmd::export::write_policy(t, out)
}
