//! An update split into shards of the batch, one per thread. Every sample's TD target,
//! loss term and gradient depend on that sample alone, so each shard runs the whole
//! update on its samples (target and online passes on s', the online pass on s and its
//! backward pass) with single-threaded products — gemm's split of one small product costs
//! more than it saves — in one parallel region, and keeps its gradients until Adam sums
//! them in shard order.

use std::ops::Range;

use ecodrive_core::agent::ACTION_COUNT;
use ecodrive_core::network::agent::argmax;

use super::layout::{Layout, VECTOR_LEN};
use super::net::{Input, Net, Pass, Scratch};
use crate::train::learner::{Batch, LearnConfig, margin_loss};

/// What every shard of one update reads.
#[derive(Debug, Clone, Copy)]
pub struct Step<'a> {
    pub lay: &'a Layout,
    pub online: Net<'a>,
    pub target: Net<'a>,
    pub cfg: LearnConfig,
    pub batch: &'a Batch,
    /// Also compute the gradients (false: the loss alone).
    pub backward: bool,
}

#[derive(Debug, Default)]
pub struct Shard {
    target: Pass,
    next: Pass,
    now: Pass,
    scratch: Scratch,
    dq: Vec<f32>,
    /// This shard's gradient of the whole batch's loss, for every parameter.
    pub grads: Vec<f32>,
    /// Its samples' TD errors, and the sum of their weighted Huber terms.
    pub td: Vec<f32>,
    pub loss: f32,
}

/// Samples of shard `i` of `k` over `n`.
pub fn bounds(n: usize, k: usize, i: usize) -> Range<usize> {
    i * n / k..(i + 1) * n / k
}

fn input<'a>(images: &'a [u8], vectors: &'a [f32], n: usize, r: &Range<usize>) -> Input<'a> {
    let image = images.len().checked_div(n).unwrap_or(0);
    Input {
        images: &images[r.start * image..r.end * image],
        vectors: &vectors[r.start * VECTOR_LEN..r.end * VECTOR_LEN],
        n: r.len(),
    }
}

impl Shard {
    /// The update's share of samples `r`.
    pub fn run(&mut self, s: &Step, r: Range<usize>) {
        let (b, n, lay) = (s.batch, s.batch.len(), s.lay);
        let next = input(&b.next_images, &b.next_vectors, n, &r);
        // TD targets r + gamma (1 - done) Q_target(s', a*), a* by the online net (Double
        // DQN) or the target net.
        let qt = self.target.forward(lay, s.target, next, 1);
        let qo = if s.cfg.double {
            Some(self.next.forward(lay, s.online, next, 1))
        } else {
            None
        };
        let gamma = s.cfg.gamma as f32;
        let targets: Vec<f32> = (0..r.len())
            .map(|k| {
                let row = &qt[k * ACTION_COUNT..(k + 1) * ACTION_COUNT];
                let best = match qo {
                    Some(qo) => row[argmax(&qo[k * ACTION_COUNT..(k + 1) * ACTION_COUNT])],
                    None => row.iter().copied().fold(f32::NEG_INFINITY, f32::max),
                };
                let i = r.start + k;
                b.rewards[i] + (best * b.not_done[i]) * gamma
            })
            .collect();
        let now = input(&b.images, &b.vectors, n, &r);
        let q = self.now.forward(lay, s.online, now, 1);
        self.td.clear();
        self.loss = 0.0;
        // DQfD's large-margin term on demonstrated decisions: its value and where the
        // max is reached.
        let (lambda, margin) = (s.cfg.imitation as f32, s.cfg.margin as f32);
        let imitate = |k: usize| {
            let i = r.start + k;
            let demo = b.demo.get(i).copied().unwrap_or(0.0) * lambda;
            (demo != 0.0).then(|| {
                let row = &q[k * ACTION_COUNT..(k + 1) * ACTION_COUNT];
                (
                    demo * b.weights[i],
                    margin_loss(row, b.label(i) as usize, margin),
                )
            })
        };
        for (k, y) in targets.iter().enumerate() {
            let i = r.start + k;
            let d = y - q[k * ACTION_COUNT + b.actions[i] as usize];
            let (abs, quad) = (d.abs(), d.abs().min(1.0));
            self.loss += (quad * quad * 0.5 + (abs - quad)) * b.weights[i];
            if let Some((w, (j, _))) = imitate(k) {
                self.loss += w * j;
            }
            self.td.push(d);
        }
        if s.backward {
            self.dq.clear();
            self.dq.resize(r.len() * ACTION_COUNT, 0.0);
            let scale = 1.0 / n as f32;
            for (k, d) in self.td.iter().enumerate() {
                let i = r.start + k;
                let a = k * ACTION_COUNT + b.actions[i] as usize;
                // d(huber)/d(q) = -clamp(td, -1, 1), weighted and averaged over the batch.
                self.dq[a] = -b.weights[i] * d.clamp(-1.0, 1.0) * scale;
                if let Some((w, (_, best))) = imitate(k) {
                    self.dq[k * ACTION_COUNT + best] += w * scale;
                    self.dq[k * ACTION_COUNT + b.label(i) as usize] -= w * scale;
                }
            }
            self.grads.resize(lay.len, 0.0);
            self.now
                .backward(lay, s.online, &self.dq, &mut self.grads, &mut self.scratch);
        }
    }
}
