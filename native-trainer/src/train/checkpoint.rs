//! Checkpoints: everything a run needs to continue bit for bit — weights, target network,
//! Adam state, schedule position, RNG states, the replay memory, the running episode (as
//! its seed and actions, re-simulated on load) and the journey log — in one file written
//! atomically.
//!
//! Layout: magic, then three length-prefixed sections: JSON state, safetensors tensors,
//! the replay memory's binary encoding.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use candle_core::Device;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::bytes::{Reader, Writer};
use super::config::TrainConfig;
use super::learner::Learner;
use super::replay::Replay;
use super::run::{Episode, Journey, Trainer};

const MAGIC: &[u8; 16] = b"ecodrive-ckpt-2\n";
/// Checkpoints from before n-step returns (their transitions have no step count).
const MAGIC_1: &[u8; 16] = b"ecodrive-ckpt-1\n";

/// A ChaCha8 stream's exact position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct RngState {
    seed: [u8; 32],
    stream: u64,
    /// The 128-bit word position as two halves (JSON has no u128).
    word_hi: u64,
    word_lo: u64,
}

impl RngState {
    fn of(r: &ChaCha8Rng) -> Self {
        let w = r.get_word_pos();
        Self {
            seed: r.get_seed(),
            stream: r.get_stream(),
            word_hi: (w >> 64) as u64,
            word_lo: w as u64,
        }
    }

    fn restore(&self) -> ChaCha8Rng {
        use rand::SeedableRng;
        let mut r = ChaCha8Rng::from_seed(self.seed);
        r.set_stream(self.stream);
        r.set_word_pos((u128::from(self.word_hi) << 64) | u128::from(self.word_lo));
        r
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    cfg: TrainConfig,
    seed: u64,
    step: u64,
    episodes: u64,
    episode: Episode,
    explore: RngState,
    sampler: RngState,
    adam_steps: u64,
    journeys: Vec<Journey>,
    last_loss: Option<f32>,
}

/// The whole trainer as checkpoint bytes.
pub fn to_bytes(t: &Trainer) -> Result<Vec<u8>> {
    let (tensors, adam_steps) = t.learner.state()?;
    let state = State {
        cfg: t.cfg.clone(),
        seed: t.seed,
        step: t.step,
        episodes: t.episodes,
        episode: t.ep.clone(),
        explore: RngState::of(&t.explore),
        sampler: RngState::of(&t.sampler),
        adam_steps,
        journeys: t.journeys.clone(),
        last_loss: t.last_loss,
    };
    let json = serde_json::to_vec(&state)?;
    let st = ecodrive_core::network::weights::tensors_to_safetensors(&tensors)?;
    let mut w = Writer::default();
    w.bytes(MAGIC);
    w.u64(json.len() as u64);
    w.bytes(&json);
    w.u64(st.len() as u64);
    w.bytes(&st);
    t.replay.write(&mut w);
    Ok(w.into_inner())
}

/// The state and tensor sections.
fn header(
    r: &mut Reader,
    device: &Device,
) -> Result<(State, HashMap<String, candle_core::Tensor>)> {
    match r.bytes(MAGIC.len())? {
        m if m == MAGIC => {}
        m if m == MAGIC_1 => bail!(
            "a checkpoint of an earlier format (before n-step returns): resume it with the \
             build that wrote it, or start a new run"
        ),
        _ => bail!("not an ecodrive checkpoint"),
    }
    let n = r.usize()?;
    let state: State = serde_json::from_slice(r.bytes(n)?).context("checkpoint state")?;
    let n = r.usize()?;
    let tensors = candle_core::safetensors::load_buffer(r.bytes(n)?, device)?;
    Ok((state, tensors))
}

/// A trainer restored from checkpoint bytes, its running episode re-simulated.
pub fn from_bytes(bytes: &[u8], device: &Device) -> Result<Trainer> {
    let mut r = Reader::new(bytes);
    let (state, tensors) = header(&mut r, device)?;
    state.cfg.validate().context("checkpoint config")?;
    let replay = Replay::read(&mut r)?;
    let mut learner = Learner::new(&state.cfg.net, state.cfg.learn, state.seed, device)?;
    learner.load_state(&tensors, state.adam_steps)?;
    let mut t = Trainer::parts(state.cfg, state.seed, learner)?;
    t.replay = replay;
    t.explore = state.explore.restore();
    t.sampler = state.sampler.restore();
    t.step = state.step;
    t.episodes = state.episodes;
    t.ep = state.episode;
    t.journeys = state.journeys;
    t.last_loss = state.last_loss;
    t.replay_episode()?;
    Ok(t)
}

pub fn save(t: &Trainer, path: &Path) -> Result<()> {
    crate::io::write_atomic(path, &to_bytes(t)?)
}

pub fn load(path: &Path, device: &Device) -> Result<Trainer> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    from_bytes(&bytes, device).with_context(|| format!("loading {}", path.display()))
}

/// What a checkpoint says about its policy: the config, seed, step and the online
/// network's tensors (names without the `online.` prefix), read without the replay memory.
pub struct PolicyPart {
    pub cfg: TrainConfig,
    pub seed: u64,
    pub step: u64,
    pub tensors: HashMap<String, candle_core::Tensor>,
}

pub fn read_policy(bytes: &[u8]) -> Result<PolicyPart> {
    let (state, all) = header(&mut Reader::new(bytes), &Device::Cpu)?;
    let tensors = all
        .into_iter()
        .filter_map(|(k, v)| k.strip_prefix("online.").map(|k| (k.to_string(), v)))
        .collect();
    Ok(PolicyPart {
        cfg: state.cfg,
        seed: state.seed,
        step: state.step,
        tensors,
    })
}
