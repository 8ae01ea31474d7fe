//! The learner's CPU path: the Double-DQN update as hand-written forward and backward
//! passes over one flat parameter buffer, every product a `gemm` call (candle's own CPU
//! kernel), no tensor graph and no allocation per update once the buffers are sized, Adam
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
use std::ops::Range;

use anyhow::{Context, Result, bail, ensure};
use candle_core::{Device, Tensor};
use ecodrive_core::agent::{ACTION_COUNT, Obs};
use ecodrive_core::network::agent::argmax;
use ecodrive_core::network::{NetConfig, QNetwork};
use rayon::prelude::*;

use super::adam::AdamParams;
use super::learner::{Batch, IMAGE_LEN, LearnConfig, Update, named_vars};
use layout::{Layout, VECTOR_LEN};
use net::{Input, Pass};
use shard::Sharded;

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
    fn step(&mut self, p: &mut [f32], parts: &[Vec<f32>]) {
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
            .for_each_init(Vec::new, |g, (i, ((p, m), v))| {
                let at = i * ADAM_CHUNK..i * ADAM_CHUNK + p.len();
                sum_into(g, parts, at);
                for (((p, m), v), &g) in p.iter_mut().zip(m).zip(v).zip(g.iter()) {
                    *m = *m * b1 + g * (1.0 - b1);
                    *v = *v * b2 + g * g * (1.0 - b2);
                    *p -= lr * ((*m / c1) / ((*v / c2).sqrt() + eps));
                }
            });
    }
}

/// `parts[0][at] + parts[1][at] + ...` into `out`.
fn sum_into(out: &mut Vec<f32>, parts: &[Vec<f32>], at: Range<usize>) {
    out.clear();
    out.extend_from_slice(&parts[0][at.clone()]);
    for part in &parts[1..] {
        ops::add_into(out, &part[at.clone()]);
    }
}

/// The forward passes of an update, kept apart so their activations coexist.
#[derive(Debug, Default)]
struct Passes {
    target: Sharded,
    next: Sharded,
    now: Sharded,
    act: Pass,
    dq: Vec<f32>,
    targets: Vec<f32>,
}

#[derive(Debug)]
pub struct FastLearner {
    cfg: LearnConfig,
    lay: Layout,
    online: Vec<f32>,
    target: Vec<f32>,
    adam: FlatAdam,
    passes: Passes,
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
        buf[e.range.clone()].copy_from_slice(&values);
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
        let data = &buf[e.range.clone()];
        let t = if e.transposed {
            Tensor::from_slice(data, (e.dims[1], e.dims[0]), &Device::Cpu)?
                .t()?
                .contiguous()?
        } else {
            Tensor::from_slice(data, e.dims.as_slice(), &Device::Cpu)?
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
        Ok(Self {
            cfg,
            target: online.clone(),
            adam: FlatAdam {
                params: AdamParams::new(cfg.lr),
                m: vec![0.0; lay.len],
                v: vec![0.0; lay.len],
                t: 0,
            },
            online,
            lay,
            passes: Passes::default(),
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
        if let Some(a) = b.actions.iter().find(|&&a| a as usize >= ACTION_COUNT) {
            bail!("action {a} is out of range 0..{ACTION_COUNT}");
        }
        Ok(n)
    }

    /// Q-values of the online network `[n, 13]`, row-major.
    #[cfg(test)]
    pub fn q_values(&mut self, images: &[u8], vectors: &[f32], n: usize) -> Vec<f32> {
        let input = Input { images, vectors, n };
        self.passes
            .act
            .forward(&self.lay, &self.online, input, threads())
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
        let q = self
            .passes
            .act
            .forward(&self.lay, &self.online, input, threads());
        Ok(argmax(q))
    }

    /// The TD targets r + gamma (1 - done) Q_target(s', a*), a* by the online net (Double
    /// DQN) or the target net, into `passes.targets`.
    fn targets(&mut self, b: &Batch, n: usize) {
        let next = Input {
            images: &b.next_images,
            vectors: &b.next_vectors,
            n,
        };
        let ps = &mut self.passes;
        let qt = ps.target.forward(&self.lay, &self.target, next, threads());
        let qo = if self.cfg.double {
            Some(ps.next.forward(&self.lay, &self.online, next, threads()))
        } else {
            None
        };
        let gamma = self.cfg.gamma as f32;
        ps.targets.clear();
        for i in 0..n {
            let row = &qt[i * ACTION_COUNT..(i + 1) * ACTION_COUNT];
            let next = match qo {
                Some(qo) => row[argmax(&qo[i * ACTION_COUNT..(i + 1) * ACTION_COUNT])],
                None => row.iter().copied().fold(f32::NEG_INFINITY, f32::max),
            };
            ps.targets
                .push(b.rewards[i] + (next * b.not_done[i]) * gamma);
        }
    }

    /// Loss and TD errors of a batch; leaves the online pass ready for the backward pass.
    fn loss(&mut self, b: &Batch) -> Result<(f32, Vec<f32>)> {
        let n = self.check(b)?;
        self.targets(b, n);
        let now = Input {
            images: &b.images,
            vectors: &b.vectors,
            n,
        };
        let q = self
            .passes
            .now
            .forward(&self.lay, &self.online, now, threads());
        let mut total = 0.0f32;
        let mut td = Vec::with_capacity(n);
        for i in 0..n {
            let d = self.passes.targets[i] - q[i * ACTION_COUNT + b.actions[i] as usize];
            let abs = d.abs();
            let quad = abs.min(1.0);
            total += (quad * quad * 0.5 + (abs - quad)) * b.weights[i];
            td.push(d);
        }
        Ok((total / n as f32, td))
    }

    #[cfg(test)]
    pub fn eval_loss(&mut self, b: &Batch) -> Result<f32> {
        Ok(self.loss(b)?.0)
    }

    /// Gradients of the loss into the shards of `passes.now`, after [`Self::loss`].
    fn gradients(&mut self, b: &Batch, td: &[f32]) {
        let n = td.len();
        let ps = &mut self.passes;
        ps.dq.clear();
        ps.dq.resize(n * ACTION_COUNT, 0.0);
        for (i, d) in td.iter().enumerate() {
            // d(huber)/d(q) = -clamp(td, -1, 1), weighted and averaged.
            ps.dq[i * ACTION_COUNT + b.actions[i] as usize] =
                -b.weights[i] * d.clamp(-1.0, 1.0) / n as f32;
        }
        ps.now.backward(&self.lay, &self.online, &ps.dq);
    }

    /// The loss's gradient for every online parameter, by name.
    #[cfg(test)]
    pub fn gradients_map(&mut self, b: &Batch) -> Result<HashMap<String, Tensor>> {
        let (_, td) = self.loss(b)?;
        self.gradients(b, &td);
        let mut sum = Vec::new();
        sum_into(&mut sum, &self.passes.now.grads, 0..self.lay.len);
        let mut out = HashMap::new();
        copy_out(&self.lay, &sum, "", &mut out)?;
        Ok(out)
    }

    /// One gradient step. A non-finite loss is an error and leaves the weights unchanged.
    pub fn update(&mut self, b: &Batch) -> Result<Update> {
        let t0 = std::time::Instant::now();
        let (loss, td) = self.loss(b)?;
        if !loss.is_finite() {
            bail!("the loss is not finite ({loss})");
        }
        let t1 = t0.elapsed();
        self.gradients(b, &td);
        let t2 = t0.elapsed();
        self.adam.step(&mut self.online, &self.passes.now.grads);
        if std::env::var("PROF").is_ok() {
            eprintln!("loss {:?} grad {:?} adam {:?}", t1, t2, t0.elapsed());
        }
        Ok(Update { loss, td })
    }

    pub fn online_map(&self) -> Result<HashMap<String, Tensor>> {
        let mut out = HashMap::new();
        copy_out(&self.lay, &self.online, "", &mut out)?;
        Ok(out)
    }

    pub fn sync_target(&mut self) {
        self.target.copy_from_slice(&self.online);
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
        Ok(())
    }
}
