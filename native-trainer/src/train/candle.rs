//! The learner as candle's composition of the network (autograd and tensor ops): the
//! path on other devices (CUDA), and the reference the CPU path is tested against.

use std::collections::HashMap;

use anyhow::{Context, Result, bail};
use candle_core::{D, Device, Tensor};
use candle_nn::VarMap;
use ecodrive_core::agent::{ACTION_COUNT, Obs, STACK};
use ecodrive_core::ego::sensors::OBS_LEN;
use ecodrive_core::network::agent::pixel_to_unit;
use ecodrive_core::network::config::{IMAGE_CHANNELS, IMAGE_SIDE};
use ecodrive_core::network::{NetConfig, QNetwork};

use super::adam::{Adam, AdamParams};
use super::learner::{Batch, LearnConfig, Update, named_vars};

pub struct CandleLearner {
    pub cfg: LearnConfig,
    device: Device,
    online: QNetwork,
    online_vars: VarMap,
    target: QNetwork,
    target_vars: VarMap,
    adam: Adam,
}

impl CandleLearner {
    pub fn new(net_cfg: &NetConfig, cfg: LearnConfig, seed: u64, device: &Device) -> Result<Self> {
        let (online, online_vars) = QNetwork::init(net_cfg, seed, device)?;
        let (target, target_vars) = QNetwork::init(net_cfg, seed, device)?;
        let adam = Adam::new(named_vars(&online_vars)?, AdamParams::new(cfg.lr))?;
        Ok(Self {
            cfg,
            device: device.clone(),
            online,
            online_vars,
            target,
            target_vars,
            adam,
        })
    }

    pub fn set_lr(&mut self, lr: f64) {
        self.adam.set_lr(lr);
    }

    #[cfg(test)]
    pub fn updates(&self) -> u64 {
        self.adam.steps()
    }

    fn inputs(&self, images: &[u8], vectors: &[f32], n: usize) -> Result<(Option<Tensor>, Tensor)> {
        let v = Tensor::from_slice(vectors, (n, STACK, OBS_LEN), &self.device)?;
        let img = if self.online.uses_camera() {
            let pixels: Vec<f32> = images.iter().copied().map(pixel_to_unit).collect();
            Some(Tensor::from_vec(
                pixels,
                (n, IMAGE_CHANNELS, IMAGE_SIDE, IMAGE_SIDE),
                &self.device,
            )?)
        } else {
            None
        };
        Ok((img, v))
    }

    /// Q-values of the online network for `n` states.
    #[cfg(test)]
    pub fn q_values(&self, images: &[u8], vectors: &[f32], n: usize) -> Result<Vec<Vec<f32>>> {
        let (img, v) = self.inputs(images, vectors, n)?;
        Ok(self.online.forward(img.as_ref(), &v)?.detach().to_vec2()?)
    }

    /// The online network's greedy action for one observation (the evaluation's own
    /// [`QNetwork::greedy`]).
    pub fn greedy(&self, obs: &Obs) -> Result<usize> {
        Ok(self.online.greedy(obs, &self.device)?.index())
    }

    /// The TD targets r + gamma (1 - done) Q_target(s', a*), a* by the online net (Double
    /// DQN) or the target net (plain DQN); no gradient flows through them.
    fn targets(&self, b: &Batch) -> Result<Tensor> {
        let n = b.len();
        let (img, v) = self.inputs(&b.next_images, &b.next_vectors, n)?;
        let q_target = self.target.forward(img.as_ref(), &v)?.detach();
        let next = if self.cfg.double {
            let best = self
                .online
                .forward(img.as_ref(), &v)?
                .detach()
                .argmax_keepdim(D::Minus1)?;
            q_target.gather(&best, 1)?.squeeze(1)?
        } else {
            q_target.max(D::Minus1)?
        };
        let r = Tensor::from_slice(&b.rewards, n, &self.device)?;
        let nd = Tensor::from_slice(&b.not_done, n, &self.device)?;
        Ok((r + (next * nd)?.affine(self.cfg.gamma, 0.0)?)?)
    }

    /// The importance-weighted Huber loss of a batch and its TD errors.
    fn loss(&self, b: &Batch) -> Result<(Tensor, Tensor)> {
        let n = b.len();
        let y = self.targets(b)?;
        let (img, v) = self.inputs(&b.images, &b.vectors, n)?;
        let a = Tensor::from_slice(&b.actions, (n, 1), &self.device)?;
        let all = self.online.forward(img.as_ref(), &v)?;
        let q = all.gather(&a, 1)?.squeeze(1)?;
        let td = (y - &q)?;
        let abs = td.abs()?;
        let quad = abs.clamp(0f32, 1f32)?;
        let huber = ((quad.sqr()? * 0.5)? + (abs - quad)?)?;
        let w = Tensor::from_slice(&b.weights, n, &self.device)?;
        let mut per = huber;
        if self.cfg.imitation != 0.0 && b.demo.iter().any(|&d| d != 0.0) {
            // DQfD's large-margin term: max_a [Q(s, a) + margin (a != a_E)] - Q(s, a_E),
            // on demonstrated decisions only.
            let labels: Vec<u32> = (0..n).map(|i| b.label(i)).collect();
            let margins: Vec<f32> = labels
                .iter()
                .flat_map(|&ae| {
                    (0..ACTION_COUNT as u32).map(move |k| if k == ae { 0.0 } else { 1.0 })
                })
                .collect();
            let margins = Tensor::from_slice(&margins, (n, ACTION_COUNT), &self.device)?
                .affine(self.cfg.margin, 0.0)?;
            let labels = Tensor::from_slice(&labels, (n, 1), &self.device)?;
            let q_e = all.gather(&labels, 1)?.squeeze(1)?;
            let j = ((all + margins)?.max(D::Minus1)? - q_e)?;
            let demo = Tensor::from_slice(&b.demo, n, &self.device)?;
            per = (per + (j * demo)?.affine(self.cfg.imitation, 0.0)?)?;
        }
        Ok(((per * w)?.mean_all()?, td))
    }

    /// The loss of a batch without updating.
    #[cfg(test)]
    pub fn eval_loss(&self, b: &Batch) -> Result<f32> {
        Ok(self.loss(b)?.0.to_scalar()?)
    }

    /// The loss's gradient for every online parameter, by name.
    #[cfg(test)]
    pub fn gradients(&self, b: &Batch) -> Result<HashMap<String, Tensor>> {
        let grads = self.loss(b)?.0.backward()?;
        named_vars(&self.online_vars)?
            .into_iter()
            .map(|(name, var)| {
                let g = grads
                    .get(&var)
                    .with_context(|| format!("no gradient for {name}"))?;
                Ok((name, g.clone()))
            })
            .collect()
    }

    /// One gradient step. A non-finite loss is an error and leaves the weights unchanged.
    pub fn update(&mut self, b: &Batch) -> Result<Update> {
        let (loss, td) = self.loss(b)?;
        let value: f32 = loss.to_scalar()?;
        if !value.is_finite() {
            bail!("the loss is not finite ({value})");
        }
        let grads = loss.backward()?;
        self.adam.step(&grads)?;
        Ok(Update {
            loss: value,
            td: td.detach().to_vec1()?,
        })
    }

    /// The online network's parameters by name.
    pub fn online_map(&self) -> Result<HashMap<String, Tensor>> {
        Ok(named_vars(&self.online_vars)?
            .into_iter()
            .map(|(k, v)| (k, v.as_tensor().clone()))
            .collect())
    }

    /// Copies the online weights into the target network.
    pub fn sync_target(&mut self) -> Result<()> {
        let src = named_vars(&self.online_vars)?;
        let dst = named_vars(&self.target_vars)?;
        for ((_, s), (_, d)) in src.iter().zip(&dst) {
            d.set(s.as_tensor())?;
        }
        Ok(())
    }

    /// Online (`online.*`), target (`target.*`) and Adam tensors, and Adam's step count.
    pub fn state(&self) -> Result<(HashMap<String, Tensor>, u64)> {
        let (mut out, t) = self.adam.state();
        for (prefix, map) in [("online", &self.online_vars), ("target", &self.target_vars)] {
            for (name, var) in named_vars(map)? {
                out.insert(format!("{prefix}.{name}"), var.as_tensor().clone());
            }
        }
        Ok((out, t))
    }

    pub fn load_state(&mut self, tensors: &HashMap<String, Tensor>, t: u64) -> Result<()> {
        for (prefix, map) in [("online", &self.online_vars), ("target", &self.target_vars)] {
            for (name, var) in named_vars(map)? {
                let src = tensors
                    .get(&format!("{prefix}.{name}"))
                    .with_context(|| format!("checkpoint lacks {prefix}.{name}"))?;
                var.set(src)?;
            }
        }
        self.adam.load_state(tensors, t)
    }
}
