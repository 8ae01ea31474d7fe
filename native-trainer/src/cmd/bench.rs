//! `ecodrive bench`: the trainer's speed figures — environment steps/s with the camera,
//! learner updates/s per preset, and the camera convolution's GFLOP/s (im2col + matmul and
//! candle's conv2d) against a plain matmul's.

use std::time::Instant;

use anyhow::Result;
use candle_core::{Device, Module, Tensor};
use candle_nn::VarBuilder;
use ecodrive_core::agent::{ACTION_COUNT, Env, EnvConfig, Obs, STACK};
use ecodrive_core::ego::sensors::OBS_LEN;
use ecodrive_core::network::Preset;
use ecodrive_core::network::conv::Conv;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::train::TrainConfig;
use crate::train::learner::{Batch, IMAGE_LEN, Learner};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Presets whose learner update to time.
    #[arg(long, value_delimiter = ',', default_value = "smoke,vector,cpu,paper")]
    pub presets: Vec<String>,
    /// Environment decisions to time.
    #[arg(long, default_value_t = 2000)]
    pub env_steps: u64,
}

/// Seconds per call of `f`, over `n` calls after one warm-up.
fn time<T>(n: u32, mut f: impl FnMut() -> Result<T>) -> Result<f64> {
    f()?;
    let t = Instant::now();
    for _ in 0..n {
        f()?;
    }
    Ok(t.elapsed().as_secs_f64() / f64::from(n))
}

pub fn run(args: Args) -> Result<()> {
    env_steps(args.env_steps)?;
    convolution()?;
    for name in &args.presets {
        learner(Preset::parse(name)?)?;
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

fn convolution() -> Result<()> {
    let dev = Device::Cpu;
    let (b, c, o, k, s, side) = (64usize, 12usize, 32usize, 8usize, 4usize, 80usize);
    let out = (side - k) / s + 1;
    let flop = 2.0 * (b * out * out * o * c * k * k) as f64;
    let x = Tensor::randn(0f32, 1.0, (b, c, side, side), &dev)?;
    let wv = candle_core::Var::from_tensor(&Tensor::randn(0f32, 0.1, (o, c, k, k), &dev)?)?;
    let w = wv.as_tensor().clone();
    let mut map = std::collections::HashMap::new();
    map.insert("weight".to_string(), w.clone());
    map.insert(
        "bias".to_string(),
        Tensor::zeros(o, candle_core::DType::F32, &dev)?,
    );
    let conv = Conv::new(
        VarBuilder::from_tensors(map, candle_core::DType::F32, &dev),
        c,
        o,
        k,
        s,
    )?;
    let nhwc = x.permute((0, 2, 3, 1))?.contiguous()?;
    let ours = time(10, || Ok(conv.forward(&nhwc)?))?;
    let theirs = time(5, || Ok(x.conv2d(&w, 0, s, 1, 1)?))?;
    // Forward + backward to the weights (the input needs no gradient, as in training).
    let ours_bwd = time(5, || Ok(conv.forward(&nhwc)?.sum_all()?.backward()?))?;
    let theirs_bwd = time(3, || Ok(x.conv2d(&w, 0, s, 1, 1)?.sum_all()?.backward()?))?;
    let m = Tensor::randn(0f32, 1.0, (1024, 1024), &dev)?;
    let mm = time(10, || Ok(m.matmul(&m)?))?;
    let g = |flop: f64, secs: f64| flop / secs / 1e9;
    println!(
        "conv 8x8/4 12->32 on 64x80x80: im2col+matmul {:.1} ms ({:.1} GFLOP/s), candle conv2d {:.1} ms ({:.1} GFLOP/s); matmul 1024^3 {:.1} GFLOP/s",
        ours * 1e3,
        g(flop, ours),
        theirs * 1e3,
        g(flop, theirs),
        g(2.0 * 1024f64.powi(3), mm)
    );
    println!(
        "  forward + weight gradient: im2col+matmul {:.1} ms, candle conv2d {:.1} ms",
        ours_bwd * 1e3,
        theirs_bwd * 1e3
    );
    Ok(())
}

fn learner(preset: Preset) -> Result<()> {
    let cfg = TrainConfig::preset(preset);
    let dev = Device::Cpu;
    let mut l = Learner::new(&cfg.net, cfg.learn, 1, &dev)?;
    let n = cfg.batch;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut r = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random::<f32>()).collect() };
    let img = if cfg.net.conv.is_some() {
        n * IMAGE_LEN
    } else {
        0
    };
    let b = Batch {
        images: r(img),
        next_images: r(img),
        vectors: r(n * STACK * OBS_LEN),
        next_vectors: r(n * STACK * OBS_LEN),
        actions: (0..n as u32).map(|i| i % ACTION_COUNT as u32).collect(),
        rewards: r(n),
        not_done: vec![1.0; n],
        weights: vec![1.0; n],
    };
    let reps = if preset == Preset::Paper { 3 } else { 10 };
    let update = time(reps, || l.update(&b))?;
    let obs = Obs {
        vectors: [[0.5; OBS_LEN]; STACK],
        image: cfg
            .net
            .conv
            .map(|_| vec![128; IMAGE_LEN].into_boxed_slice()),
    };
    let act = time(20, || l.greedy(&obs))?;
    println!(
        "learner {:>6}: {} parameters, batch {n}: {:.1} updates/s ({:.0} ms each); batch-1 action {:.2} ms; one update per {} decisions",
        preset.name(),
        cfg.net.parameter_count(),
        1.0 / update,
        update * 1e3,
        act * 1e3,
        cfg.train_every
    );
    Ok(())
}
