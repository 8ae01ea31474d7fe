//! The Q-network's forward and backward passes on flat buffers: the same maths as
//! `ecodrive_core::network::QNetwork` (checked against it in `tests.rs`), with every
//! activation kept in reused buffers and every product one `gemm` call. The camera stream
//! is in `camera.rs`; this file holds the LSTM, the dense streams and the dueling head.

use ecodrive_core::agent::{ACTION_COUNT, STACK};
use ecodrive_core::ego::sensors::OBS_LEN;
use ecodrive_core::network::config::IMAGE_CHANNELS;

use super::camera::{Camera, Prepared};
use super::gemm::{Mat, matmul};
use super::layout::{DenseLayer, Layout};
use super::ops::{bias_relu, colsum, relu_mask, sigmoid, sized, tanh, wide};

/// A batch of network inputs: camera stacks `[n, 12, 80, 80]` as the camera's bytes
/// (empty for the vector-only network) and vector stacks `[n, 4, 13]`.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    pub images: &'a [u8],
    pub vectors: &'a [f32],
    pub n: usize,
}

/// A network to run: its flat parameters and the convolution weights derived from them.
#[derive(Debug, Clone, Copy)]
pub struct Net<'a> {
    pub p: &'a [f32],
    pub conv: &'a Prepared,
}

/// One forward pass's activations, kept for the backward pass.
#[derive(Debug, Default)]
pub struct Pass {
    n: usize,
    /// Threads each product may use (1 inside a shard of the batch).
    threads: usize,
    camera: Camera,
    /// LSTM inputs, activated gates (i, f, g, o), cells, tanh(cells) and hidden states;
    /// rows ordered (step, sample).
    x: Vec<f32>,
    gates: Vec<f32>,
    c: Vec<f32>,
    tc: Vec<f32>,
    h: Vec<f32>,
    /// Camera features then the last hidden state, `[n, features]`.
    features: Vec<f32>,
    /// Every layer's output of the V and A streams (post-ReLU for the hidden ones).
    value: Vec<Vec<f32>>,
    advantage: Vec<Vec<f32>>,
    /// Q-values `[n, 13]`.
    q: Vec<f32>,
}

/// Scratch of the backward pass.
#[derive(Debug, Default)]
pub struct Scratch {
    d: [Vec<f32>; 2],
    spare: Vec<f32>,
    dfeatures: Vec<f32>,
    dgates: Vec<f32>,
    dh: Vec<f32>,
    dc: Vec<f32>,
}

impl Pass {
    /// Q-values `[n, 13]` of `input` under `net`, each product on up to `threads` threads;
    /// the activations stay for the backward pass.
    pub fn forward(&mut self, lay: &Layout, net: Net, input: Input, threads: usize) -> &[f32] {
        let p = net.p;
        let n = input.n;
        self.n = n;
        self.threads = threads;
        assert_eq!(
            input.vectors.len(),
            n * STACK * OBS_LEN,
            "vector batch size"
        );
        let f = lay.features();
        let features = sized(&mut self.features, n * f);
        if let Some(l0) = lay.convs.first() {
            assert_eq!(input.images.len(), n * IMAGE_CHANNELS * l0.side * l0.side);
            self.camera
                .forward(lay, p, net.conv, input.images, features, f);
        }
        self.lstm(lay, p, input.vectors);
        let hd = lay.lstm.hidden;
        let h_last = &self.h[(STACK - 1) * n * hd..STACK * n * hd];
        for (dst, src) in self
            .features
            .chunks_exact_mut(f)
            .zip(h_last.chunks_exact(hd))
        {
            dst[lay.image_features..].copy_from_slice(src);
        }
        stream_forward(&lay.value, p, &self.features, n, &mut self.value, threads);
        stream_forward(
            &lay.advantage,
            p,
            &self.features,
            n,
            &mut self.advantage,
            threads,
        );
        let v = &self.value[lay.value.len() - 1];
        let a = &self.advantage[lay.advantage.len() - 1];
        let q = sized(&mut self.q, n * ACTION_COUNT);
        for ((q, a), v) in q
            .chunks_exact_mut(ACTION_COUNT)
            .zip(a.chunks_exact(ACTION_COUNT))
            .zip(v)
        {
            let mean = a.iter().sum::<f32>() / ACTION_COUNT as f32;
            for (q, a) in q.iter_mut().zip(a) {
                *q = (a - mean) + v;
            }
        }
        &self.q
    }

    fn lstm(&mut self, lay: &Layout, p: &[f32], vectors: &[f32]) {
        let (n, hd) = (self.n, lay.lstm.hidden);
        let g4 = 4 * hd;
        let x = sized(&mut self.x, STACK * n * OBS_LEN);
        for t in 0..STACK {
            for s in 0..n {
                x[(t * n + s) * OBS_LEN..][..OBS_LEN]
                    .copy_from_slice(&vectors[(s * STACK + t) * OBS_LEN..][..OBS_LEN]);
            }
        }
        sized(&mut self.gates, STACK * n * g4);
        for v in [&mut self.c, &mut self.tc, &mut self.h] {
            sized(v, STACK * n * hd);
        }
        let l = &lay.lstm;
        let (w_ih, w_hh) = (&p[l.w_ih.clone()], &p[l.w_hh.clone()]);
        let ws = l.stride;
        let (b_ih, b_hh) = (&p[l.b_ih.clone()], &p[l.b_hh.clone()]);
        let zeros = vec![0.0; hd];
        for t in 0..STACK {
            let step = t * n * hd..(t + 1) * n * hd;
            let g = &mut self.gates[t * n * g4..(t + 1) * n * g4];
            let xt = Mat::new(&self.x[t * n * OBS_LEN..][..n * OBS_LEN], n, OBS_LEN);
            let wi = Mat::strided(w_ih, OBS_LEN, g4, ws);
            matmul(g, g4, xt, wi, false, self.threads);
            let (done, now) = self.h.split_at_mut(step.start);
            if t > 0 {
                let hp = Mat::new(&done[(t - 1) * n * hd..], n, hd);
                matmul(
                    g,
                    g4,
                    hp,
                    Mat::strided(w_hh, hd, g4, ws),
                    true,
                    self.threads,
                );
            }
            let (c_done, c_now) = self.c.split_at_mut(step.start);
            let c_prev: &[f32] = if t > 0 {
                &c_done[(t - 1) * n * hd..]
            } else {
                &[]
            };
            let rows = g
                .chunks_exact_mut(g4)
                .zip(c_now[..n * hd].chunks_exact_mut(hd))
                .zip(self.tc[step.clone()].chunks_exact_mut(hd))
                .zip(now[..n * hd].chunks_exact_mut(hd))
                .enumerate();
            wide(
                #[inline(always)]
                || {
                    for (s, (((row, c), tc), h)) in rows {
                        for (v, (bi, bh)) in row.iter_mut().zip(b_ih.iter().zip(b_hh)) {
                            *v += bi + bh;
                        }
                        let (ifg, o) = row.split_at_mut(3 * hd);
                        let (i_f, g) = ifg.split_at_mut(2 * hd);
                        for v in i_f.iter_mut().chain(o.iter_mut()) {
                            *v = sigmoid(*v);
                        }
                        for v in g.iter_mut() {
                            *v = tanh(*v);
                        }
                        let prev = if t > 0 {
                            &c_prev[s * hd..(s + 1) * hd]
                        } else {
                            &zeros[..]
                        };
                        let (i, f) = i_f.split_at(hd);
                        for j in 0..hd {
                            c[j] = f[j] * prev[j] + i[j] * g[j];
                            tc[j] = tanh(c[j]);
                            h[j] = o[j] * tc[j];
                        }
                    }
                },
            );
        }
    }

    /// Gradients of every parameter into `grads` (overwritten) for `dq = dLoss/dQ`
    /// `[n, 13]`, after [`Pass::forward`] on the same `net`.
    pub fn backward(
        &mut self,
        lay: &Layout,
        net: Net,
        dq: &[f32],
        grads: &mut [f32],
        sc: &mut Scratch,
    ) {
        let (n, p) = (self.n, net.p);
        let f = lay.features();
        // Dueling: dV = sum of dQ; dA = dQ - its mean.
        let mut dv = std::mem::take(&mut sc.d[0]);
        let mut da = std::mem::take(&mut sc.d[1]);
        dv.resize(n, 0.0);
        da.resize(n * ACTION_COUNT, 0.0);
        for ((dq, da), dv) in dq
            .chunks_exact(ACTION_COUNT)
            .zip(da.chunks_exact_mut(ACTION_COUNT))
            .zip(dv.iter_mut())
        {
            let sum: f32 = dq.iter().sum();
            *dv = sum;
            let mean = sum / ACTION_COUNT as f32;
            for (a, q) in da.iter_mut().zip(dq) {
                *a = q - mean;
            }
        }
        let dfeat = sized(&mut sc.dfeatures, n * f);
        let (feats, spare) = (&self.features, &mut sc.spare);
        let th = self.threads;
        let dv = stream_backward(
            &lay.value,
            p,
            feats,
            &self.value,
            dv,
            n,
            grads,
            dfeat,
            false,
            spare,
            th,
        );
        let da = stream_backward(
            &lay.advantage,
            p,
            feats,
            &self.advantage,
            da,
            n,
            grads,
            dfeat,
            true,
            spare,
            th,
        );
        sc.d = [dv, da];
        self.lstm_backward(lay, p, grads, sc);
        if !lay.convs.is_empty() {
            self.camera.backward(lay, net.conv, &sc.dfeatures, f, grads);
        }
    }

    fn lstm_backward(&self, lay: &Layout, p: &[f32], grads: &mut [f32], sc: &mut Scratch) {
        let (n, hd) = (self.n, lay.lstm.hidden);
        let (g4, f, img) = (4 * hd, lay.features(), lay.image_features);
        let l = &lay.lstm;
        let dh = sized(&mut sc.dh, n * hd);
        for (d, row) in dh.chunks_exact_mut(hd).zip(sc.dfeatures.chunks_exact(f)) {
            d.copy_from_slice(&row[img..]);
        }
        sized(&mut sc.dc, n * hd).fill(0.0);
        let dg = sized(&mut sc.dgates, STACK * n * g4);
        let zeros = vec![0.0; hd];
        for t in (0..STACK).rev() {
            let step = t * n * hd..(t + 1) * n * hd;
            let c_prev: &[f32] = if t > 0 {
                &self.c[(t - 1) * n * hd..step.start]
            } else {
                &[]
            };
            let rows = dg[t * n * g4..(t + 1) * n * g4]
                .chunks_exact_mut(g4)
                .zip(self.gates[t * n * g4..(t + 1) * n * g4].chunks_exact(g4))
                .zip(self.tc[step].chunks_exact(hd))
                .zip(sc.dh.chunks_exact(hd))
                .zip(sc.dc.chunks_exact_mut(hd))
                .enumerate();
            wide(
                #[inline(always)]
                || {
                    for (s, ((((drow, gate), tc), dh), dc)) in rows {
                        let prev = if t > 0 {
                            &c_prev[s * hd..(s + 1) * hd]
                        } else {
                            &zeros[..]
                        };
                        for j in 0..hd {
                            let (i, fg, gg, o) =
                                (gate[j], gate[hd + j], gate[2 * hd + j], gate[3 * hd + j]);
                            let dcj = dc[j] + dh[j] * o * (1.0 - tc[j] * tc[j]);
                            drow[j] = dcj * gg * i * (1.0 - i);
                            drow[hd + j] = dcj * prev[j] * fg * (1.0 - fg);
                            drow[2 * hd + j] = dcj * i * (1.0 - gg * gg);
                            drow[3 * hd + j] = dh[j] * tc[j] * o * (1.0 - o);
                            dc[j] = dcj * fg;
                        }
                    }
                },
            );
            if t > 0 {
                let dgt = Mat::new(&dg[t * n * g4..][..n * g4], n, g4);
                matmul(
                    &mut sc.dh,
                    hd,
                    dgt,
                    Mat::strided(&p[l.w_hh.clone()], hd, g4, l.stride).t(),
                    false,
                    self.threads,
                );
            }
        }
        let all = Mat::new(dg, STACK * n, g4);
        let x = Mat::new(&self.x, STACK * n, OBS_LEN);
        matmul(
            &mut grads[l.w_ih.clone()],
            l.stride,
            x.t(),
            all,
            false,
            self.threads,
        );
        let later = Mat::new(&dg[n * g4..], (STACK - 1) * n, g4);
        let earlier = Mat::new(&self.h[..(STACK - 1) * n * hd], (STACK - 1) * n, hd);
        let th = self.threads;
        matmul(
            &mut grads[l.w_hh.clone()],
            l.stride,
            earlier.t(),
            later,
            false,
            th,
        );
        colsum(dg, g4, &mut grads[l.b_ih.clone()]);
        grads.copy_within(l.b_ih.clone(), l.b_hh.start);
    }
}

fn stream_forward(
    layers: &[DenseLayer],
    p: &[f32],
    input: &[f32],
    n: usize,
    outs: &mut Vec<Vec<f32>>,
    threads: usize,
) {
    outs.resize_with(layers.len(), Vec::new);
    for (k, l) in layers.iter().enumerate() {
        let (done, rest) = outs.split_at_mut(k);
        let x = if k == 0 { input } else { &done[k - 1] };
        let y = sized(&mut rest[0], n * l.out);
        let xm = Mat::new(&x[..n * l.inp], n, l.inp);
        matmul(
            y,
            l.out,
            xm,
            Mat::strided(&p[l.w.clone()], l.inp, l.out, l.stride),
            false,
            threads,
        );
        let b = &p[l.b.clone()];
        if k + 1 < layers.len() {
            bias_relu(y, b);
        } else {
            for row in y.chunks_exact_mut(l.out) {
                for (v, bb) in row.iter_mut().zip(b) {
                    *v += bb;
                }
            }
        }
    }
}

/// Backward through a stream from `d` (the gradient of its head's output); adds (or with
/// `acc` false, writes) its input gradient into `dinput`. Returns `d`'s buffer for reuse.
#[allow(clippy::too_many_arguments)]
fn stream_backward(
    layers: &[DenseLayer],
    p: &[f32],
    input: &[f32],
    outs: &[Vec<f32>],
    mut d: Vec<f32>,
    n: usize,
    grads: &mut [f32],
    dinput: &mut [f32],
    acc: bool,
    spare: &mut Vec<f32>,
    threads: usize,
) -> Vec<f32> {
    for k in (0..layers.len()).rev() {
        let l = &layers[k];
        if k + 1 < layers.len() {
            relu_mask(&mut d[..n * l.out], &outs[k]);
        }
        let x = if k == 0 { input } else { &outs[k - 1] };
        let dm = Mat::new(&d[..n * l.out], n, l.out);
        let x = Mat::new(&x[..n * l.inp], n, l.inp);
        matmul(&mut grads[l.w.clone()], l.stride, x.t(), dm, false, threads);
        colsum(&d[..n * l.out], l.out, &mut grads[l.b.clone()]);
        let w = Mat::strided(&p[l.w.clone()], l.inp, l.out, l.stride).t();
        if k == 0 {
            matmul(dinput, l.inp, dm, w, acc, threads);
        } else {
            let dx = sized(spare, n * l.inp);
            matmul(dx, l.inp, dm, w, false, threads);
            std::mem::swap(&mut d, spare);
        }
    }
    d
}
