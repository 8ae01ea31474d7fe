//! The learner's CPU path: the Double-DQN update as hand-written forward and backward
//! passes over one flat parameter buffer, every product a `gemm` call (candle's own CPU
//! kernel), no tensor graph and no buffer allocated per update once they are sized, Adam
//! as one fused loop. `QNetwork` (candle) stays the network's definition: initial weights,
//! checkpoints and exported policies are its named tensors, and `tests.rs` checks this
//! path's Q-values, loss and gradients against candle's composition of the same network.
//! Docs: docs/training.md ("The learner's speed").

mod camera;
mod gemm;
mod layout;
mod net;
mod ops;
mod shard;
#[cfg(test)]
mod tests;

use std::collections::HashMap;

use anyhow::{Context, Result, bail, ensure};
use candle_core::{Device, Tensor};
use ecodrive_core::agent::{ACTION_COUNT, Obs};
use ecodrive_core::network::agent::argmax;
use ecodrive_core::network::{NetConfig, QNetwork};
use rayon::prelude::*;

use super::adam::AdamParams;
use super::learner::{Batch, IMAGE_LEN, LearnConfig, Update, named_vars};
use camera::Prepared;
use layout::{Layout, VECTOR_LEN};
use net::{Input, Net, Pass};
use shard::{Shard, Step, bounds};

/// Adam over the flat buffer (the same update as `super::adam::Adam`).
#[derive(Debug)]
struct FlatAdam {
    params: AdamParams,
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
}

/// Parameters per parallel Adam chunk.
const ADAM_CHUNK: usize = 1 << 15;

impl FlatAdam {
    /// One step with the gradient that is the sum of `parts` (summed in order here, so
    /// the shards' gradients need no pass of their own).
    fn step(&mut self, p: &mut [f32], parts: &[&[f32]]) {
        self.t += 1;
        let a = self.params;
        let t = i32::try_from(self.t).unwrap_or(i32::MAX);
        let (b1, b2) = (a.beta1 as f32, a.beta2 as f32);
        let c1 = (1.0 - a.beta1.powi(t)) as f32;
        let c2 = (1.0 - a.beta2.powi(t)) as f32;
        let (lr, eps) = (a.lr as f32, a.eps as f32);
        p.par_chunks_mut(ADAM_CHUNK)
            .zip(self.m.par_chunks_mut(ADAM_CHUNK))
            .zip(self.v.par_chunks_mut(ADAM_CHUNK))
            .enumerate()
            .for_each(|(i, ((p, m), v))| {
                let at = i * ADAM_CHUNK..i * ADAM_CHUNK + p.len();
                let step = |(((p, m), v), g): (((&mut f32, &mut f32), &mut f32), f32)| {
                    *m = *m * b1 + g * (1.0 - b1);
                    *v = *v * b2 + g * g * (1.0 - b2);
                    *p -= lr * ((*m / c1) / ((*v / c2).sqrt() + eps));
                };
                let pmv = p.iter_mut().zip(m).zip(v);
                // One shard per core: two parts is the usual case, summed in a straight loop.
                match parts {
                    [a, b] => {
                        let g = a[at.clone()].iter().zip(&b[at]).map(|(x, y)| x + y);
                        pmv.zip(g).for_each(step);
                    }
                    _ => {
                        let g = (at.clone()).map(|j| parts.iter().map(|part| part[j]).sum());
                        pmv.zip(g).for_each(step);
                    }
                }
            });
    }
}

/// `parts[0][at] + parts[1][at] + ...` into `out`.
#[cfg(test)]
fn sum_into(out: &mut Vec<f32>, parts: &[&[f32]], at: std::ops::Range<usize>) {
    out.clear();
    out.extend_from_slice(&parts[0][at.clone()]);
    for part in &parts[1..] {
        ops::add_into(out, &part[at.clone()]);
    }
}

#[derive(Debug)]
pub struct FastLearner {
    cfg: LearnConfig,
    lay: Layout,
    online: Vec<f32>,
    target: Vec<f32>,
    /// Their convolution weights in product order, rederived whenever they change.
    online_conv: Prepared,
    target_conv: Prepared,
    adam: FlatAdam,
    /// The update's shards, and the pass of batch-1 actions.
    shards: Vec<Shard>,
    act: Pass,
}

/// Shards of a batch, and threads of a batch-1 product: one per core.
fn threads() -> usize {
    rayon::current_num_threads()
}

fn copy_in(
    lay: &Layout,
    tensors: &HashMap<String, Tensor>,
    prefix: &str,
    buf: &mut [f32],
) -> Result<()> {
    for e in &lay.entries {
        let key = format!("{prefix}{}", e.name);
        let t = tensors
            .get(&key)
            .with_context(|| format!("checkpoint lacks {key}"))?;
        ensure!(
            t.dims() == e.dims.as_slice(),
            "{key} has shape {:?}, the network needs {:?}",
            t.dims(),
            e.dims
        );
        let t = if e.transposed { t.t()? } else { t.clone() };
        let values: Vec<f32> = t.flatten_all()?.to_vec1()?;
        let cols = e.cols();
        for (dst, src) in buf[e.range.clone()]
            .chunks_mut(e.stride)
            .zip(values.chunks_exact(cols))
        {
            dst[..cols].copy_from_slice(src);
        }
    }
    Ok(())
}

fn copy_out(
    lay: &Layout,
    buf: &[f32],
    prefix: &str,
    out: &mut HashMap<String, Tensor>,
) -> Result<()> {
    for e in &lay.entries {
        // The stored rows without their padding.
        let values: Vec<f32> = buf[e.range.clone()]
            .chunks(e.stride)
            .flat_map(|row| &row[..e.cols()])
            .copied()
            .collect();
        let t = if e.transposed {
            Tensor::from_vec(values, (e.dims[1], e.dims[0]), &Device::Cpu)?
                .t()?
                .contiguous()?
        } else {
            Tensor::from_vec(values, e.dims.as_slice(), &Device::Cpu)?
        };
        out.insert(format!("{prefix}{}", e.name), t);
    }
    Ok(())
}

impl FastLearner {
    /// The network `QNetwork::init` makes for this seed, on the fast path.
    pub fn new(net: &NetConfig, cfg: LearnConfig, seed: u64) -> Result<Self> {
        let lay = Layout::new(net)?;
        let (_, map) = QNetwork::init(net, seed, &Device::Cpu)?;
        let init: HashMap<String, Tensor> = named_vars(&map)?
            .into_iter()
            .map(|(k, v)| (k, v.as_tensor().clone()))
            .collect();
        ensure!(
            init.len() == lay.entries.len(),
            "the network has {} tensors, the flat layout {}",
            init.len(),
            lay.entries.len()
        );
        let mut online = vec![0.0; lay.len];
        copy_in(&lay, &init, "", &mut online)?;
        let mut online_conv = Prepared::default();
        online_conv.refresh(&lay, &online);
        Ok(Self {
            cfg,
            target: online.clone(),
            target_conv: online_conv.clone(),
            online_conv,
            adam: FlatAdam {
                params: AdamParams::new(cfg.lr),
                m: vec![0.0; lay.len],
                v: vec![0.0; lay.len],
                t: 0,
            },
            online,
            lay,
            shards: Vec::new(),
            act: Pass::default(),
        })
    }

    #[cfg(test)]
    pub fn updates(&self) -> u64 {
        self.adam.t
    }

    fn camera(&self) -> bool {
        !self.lay.convs.is_empty()
    }

    /// The batch's inputs, with their sizes checked.
    fn check(&self, b: &Batch) -> Result<usize> {
        let n = b.len();
        let img = if self.camera() { n * IMAGE_LEN } else { 0 };
        ensure!(n > 0, "an empty batch");
        ensure!(
            b.images.len() == img && b.next_images.len() == img,
            "the batch holds {} and {} image values, the network needs {img}",
            b.images.len(),
            b.next_images.len()
        );
        ensure!(
            b.vectors.len() == n * VECTOR_LEN && b.next_vectors.len() == n * VECTOR_LEN,
            "the batch's vector stacks do not match its {n} transitions"
        );
        ensure!(
            b.rewards.len() == n && b.not_done.len() == n && b.weights.len() == n,
            "the batch's rewards, ends and weights do not match its {n} transitions"
        );
        ensure!(
            b.demo.is_empty() || b.demo.len() == n,
            "the batch's demonstration flags ({}) do not match its {n} transitions",
            b.demo.len()
        );
        ensure!(
            b.labels.is_empty() || b.labels.len() == n,
            "the batch's imitation labels ({}) do not match its {n} transitions",
            b.labels.len()
        );
        if let Some(a) = b
            .actions
            .iter()
            .chain(&b.labels)
            .find(|&&a| a as usize >= ACTION_COUNT)
        {
            bail!("action {a} is out of range 0..{ACTION_COUNT}");
        }
        Ok(n)
    }

    /// Q-values of the online network `[n, 13]`, row-major.
    #[cfg(test)]
    pub fn q_values(&mut self, images: &[u8], vectors: &[f32], n: usize) -> Vec<f32> {
        let input = Input { images, vectors, n };
        let online = Net {
            p: &self.online,
            conv: &self.online_conv,
        };
        self.act
            .forward(&self.lay, online, input, threads())
            .to_vec()
    }

    pub fn greedy(&mut self, obs: &Obs) -> Result<usize> {
        let images: &[u8] = match (self.camera(), obs.image.as_deref()) {
            (false, _) => &[],
            (true, Some(stack)) => stack,
            (true, None) => bail!("the network reads the camera but the observation has no image"),
        };
        let input = Input {
            images,
            vectors: obs.vectors.as_flattened(),
            n: 1,
        };
        let online = Net {
            p: &self.online,
            conv: &self.online_conv,
        };
        let q = self.act.forward(&self.lay, online, input, threads());
        Ok(argmax(q))
    }

    /// Runs every shard of an update on `b`; returns the loss and the TD errors.
    fn run(&mut self, b: &Batch, backward: bool) -> Result<(f32, Vec<f32>)> {
        let n = self.check(b)?;
        let step = Step {
            lay: &self.lay,
            online: Net {
                p: &self.online,
                conv: &self.online_conv,
            },
            target: Net {
                p: &self.target,
                conv: &self.target_conv,
            },
            cfg: self.cfg,
            batch: b,
            backward,
        };
        let k = threads().clamp(1, n);
        self.shards.resize_with(k, Shard::default);
        self.shards
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, shard)| shard.run(&step, bounds(n, k, i)));
        let total: f32 = self.shards.iter().map(|s| s.loss).sum();
        let td = self
            .shards
            .iter()
            .flat_map(|s| s.td.iter().copied())
            .collect();
        Ok((total / n as f32, td))
    }

    #[cfg(test)]
    pub fn eval_loss(&mut self, b: &Batch) -> Result<f32> {
        Ok(self.run(b, false)?.0)
    }

    /// The loss's gradient for every online parameter, by name.
    #[cfg(test)]
    pub fn gradients_map(&mut self, b: &Batch) -> Result<HashMap<String, Tensor>> {
        self.run(b, true)?;
        let parts: Vec<&[f32]> = self.shards.iter().map(|s| &s.grads[..]).collect();
        let mut sum = Vec::new();
        sum_into(&mut sum, &parts, 0..self.lay.len);
        let mut out = HashMap::new();
        copy_out(&self.lay, &sum, "", &mut out)?;
        Ok(out)
    }

    /// One gradient step. A non-finite loss is an error and leaves the weights unchanged.
    pub fn update(&mut self, b: &Batch) -> Result<Update> {
        let (loss, td) = self.run(b, true)?;
        if !loss.is_finite() {
            bail!("the loss is not finite ({loss})");
        }
        let parts: Vec<&[f32]> = self.shards.iter().map(|s| &s.grads[..]).collect();
        self.adam.step(&mut self.online, &parts);
        self.online_conv.refresh(&self.lay, &self.online);
        Ok(Update { loss, td })
    }

    pub fn online_map(&self) -> Result<HashMap<String, Tensor>> {
        let mut out = HashMap::new();
        copy_out(&self.lay, &self.online, "", &mut out)?;
        Ok(out)
    }

    pub fn sync_target(&mut self) {
        self.target.copy_from_slice(&self.online);
        self.target_conv.clone_from(&self.online_conv);
    }

    pub fn set_lr(&mut self, lr: f64) {
        self.adam.params.lr = lr;
    }

    /// The same names as the candle learner's state: `online.*`, `target.*`, `adam.m.*`,
    /// `adam.v.*`, and Adam's step count.
    pub fn state(&self) -> Result<(HashMap<String, Tensor>, u64)> {
        let mut out = HashMap::new();
        copy_out(&self.lay, &self.online, "online.", &mut out)?;
        copy_out(&self.lay, &self.target, "target.", &mut out)?;
        copy_out(&self.lay, &self.adam.m, "adam.m.", &mut out)?;
        copy_out(&self.lay, &self.adam.v, "adam.v.", &mut out)?;
        Ok((out, self.adam.t))
    }

    pub fn load_state(&mut self, tensors: &HashMap<String, Tensor>, t: u64) -> Result<()> {
        copy_in(&self.lay, tensors, "online.", &mut self.online)?;
        copy_in(&self.lay, tensors, "target.", &mut self.target)?;
        copy_in(&self.lay, tensors, "adam.m.", &mut self.adam.m)?;
        copy_in(&self.lay, tensors, "adam.v.", &mut self.adam.v)?;
        self.adam.t = t;
        self.online_conv.refresh(&self.lay, &self.online);
        self.target_conv.refresh(&self.lay, &self.target);
        Ok(())
    }
}
