//! `ecodrive bench`: the trainer's speed figures — environment steps/s, the machine's
//! matmul rate, each preset's learner update and batch-1 greedy action, and training
//! throughput (decisions/s while learning). docs/training.md compares them with
//! `shared/bench/torch_reference.py`, run in the same minute.

use std::time::Instant;

use anyhow::Result;
use candle_core::{Device, Tensor};
use ecodrive_core::agent::{ACTION_COUNT, Env, EnvConfig, Obs, STACK};
use ecodrive_core::ego::sensors::OBS_LEN;
use ecodrive_core::network::Preset;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::train::learner::{Batch, IMAGE_LEN, Learner};
use crate::train::{TrainConfig, Trainer};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Presets whose learner update and action to time.
    #[arg(long, value_delimiter = ',', default_value = "smoke,vector,cpu,paper")]
    pub presets: Vec<String>,
    /// Environment decisions to time.
    #[arg(long, default_value_t = 2000)]
    pub env_steps: u64,
    /// Decisions of the training-throughput run (cpu preset, after its replay warm-up;
    /// 0 skips it).
    #[arg(long, default_value_t = 2000)]
    pub train_steps: u64,
    /// Its update period in decisions (SB3's DQN default is 4).
    #[arg(long, default_value_t = 4)]
    pub train_every: u64,
}

/// Seconds per call of `f` over `n` calls after three warm-up calls: (min, median), as
/// shared/bench/torch_reference.py reports them.
fn timed<T>(n: usize, mut f: impl FnMut() -> Result<T>) -> Result<(f64, f64)> {
    for _ in 0..3 {
        f()?;
    }
    let mut times = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        f()?;
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    Ok((times[0], times[n / 2]))
}

pub fn run(args: Args) -> Result<()> {
    println!("threads: {}", rayon::current_num_threads());
    env_steps(args.env_steps)?;
    matmul()?;
    for name in &args.presets {
        learner(Preset::parse(name)?)?;
    }
    if args.train_steps > 0 {
        training(args.train_steps, args.train_every)?;
    }
    Ok(())
}

fn env_steps(n: u64) -> Result<()> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for camera in [false, true] {
        let mut env = Env::new(EnvConfig {
            camera,
            ..EnvConfig::default()
        })?;
        let (mut steps, mut episode) = (0u64, 0u64);
        let t = Instant::now();
        while steps < n {
            env.reset(100 + episode, None)?;
            loop {
                let s = env.step(rng.random_range(0..ACTION_COUNT))?;
                steps += 1;
                if s.terminated || s.truncated || steps >= n {
                    break;
                }
            }
            episode += 1;
        }
        let rate = steps as f64 / t.elapsed().as_secs_f64();
        let what = if camera {
            "with the camera"
        } else {
            "without camera"
        };
        println!("env: {rate:.0} decisions/s {what} (random actions, {steps} decisions)");
    }
    Ok(())
}

/// The machine's matmul rate through candle (gemm), the ceiling of every product.
fn matmul() -> Result<()> {
    let m = Tensor::randn(0f32, 1.0, (1024, 1024), &Device::Cpu)?;
    let (secs, _) = timed(10, || Ok(m.matmul(&m)?))?;
    println!(
        "matmul 1024^3: {:.1} GFLOP/s",
        2.0 * 1024f64.powi(3) / secs / 1e9
    );
    Ok(())
}

/// A batch of random transitions for `cfg`.
fn batch(cfg: &TrainConfig) -> Batch {
    let n = cfg.batch;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let img = if cfg.net.conv.is_some() {
        n * IMAGE_LEN
    } else {
        0
    };
    let mut bytes = |len: usize| -> Vec<u8> { (0..len).map(|_| rng.random()).collect() };
    let (images, next_images) = (bytes(img), bytes(img));
    let mut r = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random::<f32>()).collect() };
    Batch {
        images,
        next_images,
        vectors: r(n * STACK * OBS_LEN),
        next_vectors: r(n * STACK * OBS_LEN),
        actions: (0..n as u32).map(|i| i % ACTION_COUNT as u32).collect(),
        rewards: r(n),
        not_done: vec![1.0; n],
        weights: vec![1.0; n],
        demo: Vec::new(),
        labels: Vec::new(),
    }
}

fn learner(preset: Preset) -> Result<()> {
    let cfg = TrainConfig::preset(preset);
    let mut l = Learner::new(&cfg.net, cfg.learn, 1, &Device::Cpu)?;
    let b = batch(&cfg);
    let reps = if preset == Preset::Paper { 15 } else { 21 };
    let (fastest, update) = timed(reps, || l.update(&b))?;
    let obs = Obs {
        vectors: [[0.5; OBS_LEN]; STACK],
        image: cfg
            .net
            .conv
            .map(|_| vec![128; IMAGE_LEN].into_boxed_slice()),
    };
    let (_, act) = timed(51, || l.greedy(&obs))?;
    println!(
        "learner {:>6}: {} parameters, batch {}: update {:.1} ms min, {:.1} ms median ({:.1}/s); batch-1 action {:.3} ms",
        preset.name(),
        cfg.net.parameter_count(),
        cfg.batch,
        fastest * 1e3,
        update * 1e3,
        1.0 / update,
        act * 1e3,
    );
    Ok(())
}

/// Decisions per second of a `cpu` training run once it learns: world, camera, greedy
/// action, replay and one update (batch 32) every `every` decisions.
fn training(n: u64, every: u64) -> Result<()> {
    let mut cfg = TrainConfig::preset(Preset::Cpu);
    cfg.train_every = every;
    cfg.steps = cfg.observe + n;
    let mut t = Trainer::new(cfg.clone(), 1, &Device::Cpu)?;
    for _ in 0..cfg.observe {
        t.step_once()?;
    }
    let start = Instant::now();
    while !t.done() {
        t.step_once()?;
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "training cpu: {:.1} decisions/s while learning (one update per {every} decisions, batch {}, {n} decisions)",
        n as f64 / secs,
        cfg.batch
    );
    Ok(())
}
