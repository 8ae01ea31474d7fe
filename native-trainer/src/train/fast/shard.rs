//! A pass split into shards of the batch, one per thread: each shard runs the whole network
//! on its samples with single-threaded products (gemm's split of one small product costs
//! more than it saves), and keeps its own gradients until Adam sums them in shard order.

use std::ops::Range;

use ecodrive_core::agent::ACTION_COUNT;
use rayon::prelude::*;

use super::layout::{Layout, VECTOR_LEN};
use super::net::{Input, Pass, Scratch};

#[derive(Debug, Default)]
pub struct Sharded {
    shards: Vec<Pass>,
    scratch: Vec<Scratch>,
    /// Each shard's gradient of every parameter.
    pub grads: Vec<Vec<f32>>,
    q: Vec<f32>,
    n: usize,
}

/// Samples of shard `i` of `k` over `n`.
fn bounds(n: usize, k: usize, i: usize) -> Range<usize> {
    i * n / k..(i + 1) * n / k
}

impl Sharded {
    /// Q-values `[n, 13]` of `input` in `shards` shards (at most one per sample).
    pub fn forward(&mut self, lay: &Layout, p: &[f32], input: Input, shards: usize) -> &[f32] {
        let n = input.n;
        let k = shards.clamp(1, n.max(1));
        self.n = n;
        self.shards.resize_with(k, Pass::default);
        let image = input.images.len().checked_div(n).unwrap_or(0);
        self.shards
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, pass)| {
                let r = bounds(n, k, i);
                let sub = Input {
                    images: &input.images[r.start * image..r.end * image],
                    vectors: &input.vectors[r.start * VECTOR_LEN..r.end * VECTOR_LEN],
                    n: r.len(),
                };
                pass.forward(lay, p, sub, 1);
            });
        self.q.clear();
        for pass in &self.shards {
            self.q.extend_from_slice(pass.q());
        }
        &self.q
    }

    /// Each shard's gradients into [`Sharded::grads`] for `dq = dLoss/dQ` `[n, 13]`
    /// (the whole batch's loss), after [`Sharded::forward`].
    pub fn backward(&mut self, lay: &Layout, p: &[f32], dq: &[f32]) {
        let (n, k) = (self.n, self.shards.len());
        self.grads.resize_with(k, Vec::new);
        self.scratch.resize_with(k, Scratch::default);
        self.shards
            .par_iter_mut()
            .zip(self.grads.par_iter_mut())
            .zip(self.scratch.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((pass, g), sc))| {
                g.resize(lay.len, 0.0);
                let r = bounds(n, k, i);
                let dq = &dq[r.start * ACTION_COUNT..r.end * ACTION_COUNT];
                pass.backward(lay, p, dq, g, sc);
            });
    }
}
