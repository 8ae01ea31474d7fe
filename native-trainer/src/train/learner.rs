//! The Dueling (Double) DQN learner: online and target networks, Huber loss weighted by
//! the replay's importance weights, Adam. On the CPU it runs the fused path of
//! [`super::fast`]; on other devices candle's composition ([`super::candle`]). Both keep
//! the same named state, so checkpoints and exported weights mean the same on either.

use std::collections::HashMap;

use anyhow::Result;
use candle_core::{Device, Tensor, Var};
use candle_nn::VarMap;
use ecodrive_core::agent::Obs;
use ecodrive_core::network::NetConfig;

use super::candle::CandleLearner;
use super::fast::FastLearner;
/// Values in one camera stack (12x80x80).
pub use ecodrive_core::agent::obs::IMAGE_LEN;

/// The learner's hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnConfig {
    pub lr: f64,
    /// The learning rate at the end of the run, reached linearly from `lr` (None: `lr`
    /// throughout). A smaller step late damps the greedy policy's swings from one
    /// checkpoint to the next (docs/training.md).
    #[serde(default)]
    pub lr_end: Option<f64>,
    pub gamma: f64,
    /// Double-DQN targets: the online net picks the next action, the target net values it.
    pub double: bool,
    /// Weight of DQfD's large-margin loss on demonstrated decisions (Hester et al. 2018:
    /// `max_a [Q(s, a) + margin (a != a_E)] - Q(s, a_E)`, which pushes the demonstrated
    /// action's value above every other's by `margin`); 0: none.
    #[serde(default)]
    pub imitation: f64,
    /// That loss's margin, in the reward's units (DQfD's 0.8).
    #[serde(default = "dqfd_margin")]
    pub margin: f64,
}

fn dqfd_margin() -> f64 {
    0.8
}

/// DQfD's large-margin loss of one demonstrated decision's Q-values `q` (the demonstrated
/// action `a`) and the action where its max is reached: the gradient is +1 there and -1
/// at `a` (zero when they are the same).
pub fn margin_loss(q: &[f32], a: usize, margin: f32) -> (f32, usize) {
    let (best, top) = q
        .iter()
        .enumerate()
        .map(|(k, &v)| (k, if k == a { v } else { v + margin }))
        .fold(
            (a, f32::NEG_INFINITY),
            |m, (k, v)| if v > m.1 { (k, v) } else { m },
        );
    (top - q[a], best)
}

/// A batch of transitions as flat arrays (row-major, batch first).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// `[B, 12, 80, 80]`, the camera's bytes; empty for the vector-only network.
    pub images: Vec<u8>,
    pub next_images: Vec<u8>,
    /// `[B, 4, 13]`.
    pub vectors: Vec<f32>,
    pub next_vectors: Vec<f32>,
    pub actions: Vec<u32>,
    pub rewards: Vec<f32>,
    /// The target's bootstrap scale besides gamma: 0 for true ends, 1 for one-step
    /// transitions, gamma^(n-1) for n-step ones.
    pub not_done: Vec<f32>,
    pub weights: Vec<f32>,
    /// 1 for a demonstrated or labelled decision (the imitation loss applies), else 0;
    /// empty: none.
    pub demo: Vec<f32>,
    /// The action the imitation loss teaches per transition (a watching teacher's label,
    /// else the taken action); empty: the taken actions.
    pub labels: Vec<u32>,
}

impl Batch {
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// The action the imitation loss teaches at transition `i`.
    pub fn label(&self, i: usize) -> u32 {
        self.labels.get(i).copied().unwrap_or(self.actions[i])
    }
}

/// What one update did.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    pub loss: f32,
    /// TD errors of the batch, for the replay priorities.
    pub td: Vec<f32>,
}

/// The variables of a parameter map, sorted by name.
pub(super) fn named_vars(map: &VarMap) -> Result<Vec<(String, Var)>> {
    let data = map
        .data()
        .lock()
        .map_err(|_| anyhow::anyhow!("parameter map lock poisoned"))?;
    let mut v: Vec<(String, Var)> = data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(v)
}

pub enum Learner {
    Fast(Box<FastLearner>),
    Candle(Box<CandleLearner>),
}

impl Learner {
    /// The seeded network (`QNetwork::init`) with its learner for `device`.
    pub fn new(net_cfg: &NetConfig, cfg: LearnConfig, seed: u64, device: &Device) -> Result<Self> {
        Ok(if device.is_cpu() {
            Self::Fast(Box::new(FastLearner::new(net_cfg, cfg, seed)?))
        } else {
            Self::Candle(Box::new(CandleLearner::new(net_cfg, cfg, seed, device)?))
        })
    }

    #[cfg(test)]
    pub fn updates(&self) -> u64 {
        match self {
            Self::Fast(l) => l.updates(),
            Self::Candle(l) => l.updates(),
        }
    }

    /// The online network's greedy action for one observation.
    pub fn greedy(&mut self, obs: &Obs) -> Result<usize> {
        match self {
            Self::Fast(l) => l.greedy(obs),
            Self::Candle(l) => l.greedy(obs),
        }
    }

    /// Q-values `[n, 13]` of the online network, row-major.
    #[cfg(test)]
    pub fn q_values(&mut self, images: &[u8], vectors: &[f32], n: usize) -> Result<Vec<f32>> {
        Ok(match self {
            Self::Fast(l) => l.q_values(images, vectors, n),
            Self::Candle(l) => l.q_values(images, vectors, n)?.concat(),
        })
    }

    /// The loss of a batch without updating.
    #[cfg(test)]
    pub fn eval_loss(&mut self, b: &Batch) -> Result<f32> {
        match self {
            Self::Fast(l) => l.eval_loss(b),
            Self::Candle(l) => l.eval_loss(b),
        }
    }

    /// One gradient step. A non-finite loss is an error and leaves the weights unchanged.
    pub fn update(&mut self, b: &Batch) -> Result<Update> {
        match self {
            Self::Fast(l) => l.update(b),
            Self::Candle(l) => l.update(b),
        }
    }

    /// The online network's parameters by name.
    pub fn online_map(&self) -> Result<HashMap<String, Tensor>> {
        match self {
            Self::Fast(l) => l.online_map(),
            Self::Candle(l) => l.online_map(),
        }
    }

    /// Adam's learning rate from the next update on.
    pub fn set_lr(&mut self, lr: f64) {
        match self {
            Self::Fast(l) => l.set_lr(lr),
            Self::Candle(l) => l.set_lr(lr),
        }
    }

    /// Copies the online weights into the target network.
    pub fn sync_target(&mut self) -> Result<()> {
        match self {
            Self::Fast(l) => {
                l.sync_target();
                Ok(())
            }
            Self::Candle(l) => l.sync_target(),
        }
    }

    /// Online (`online.*`), target (`target.*`) and Adam tensors, and Adam's step count.
    pub fn state(&self) -> Result<(HashMap<String, Tensor>, u64)> {
        match self {
            Self::Fast(l) => l.state(),
            Self::Candle(l) => l.state(),
        }
    }

    pub fn load_state(&mut self, tensors: &HashMap<String, Tensor>, t: u64) -> Result<()> {
        match self {
            Self::Fast(l) => l.load_state(tensors, t),
            Self::Candle(l) => l.load_state(tensors, t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::margin_loss;

    #[test]
    fn the_margin_loss_is_zero_once_the_demonstrated_action_leads_by_the_margin() {
        let q = [1.0, 2.0, 3.0];
        assert_eq!(margin_loss(&q, 2, 0.8), (0.0, 2));
        // Action 0 demonstrated: the max of [1, 2.8, 3.8] is at 2, 2.8 above Q(s, 0).
        let (j, best) = margin_loss(&q, 0, 0.8);
        assert!((j - 2.8).abs() < 1e-6 && best == 2, "{j} {best}");
        // Leading by less than the margin still costs.
        let (j, best) = margin_loss(&[2.5, 2.0, 3.0], 2, 0.8);
        assert!((j - 0.3).abs() < 1e-6 && best == 0, "{j} {best}");
    }
}
