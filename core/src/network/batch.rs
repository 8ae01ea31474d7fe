//! The network's forward pass for inference, over any number of observations at once:
//! every evaluation, `simulate`, the Python bindings and the page act through it, one
//! observation or a lockstep batch at a time. Every product is the [`super::kernel`]'s, so
//! row i of a batch is bit for bit observation i alone, on any machine and in the browser;
//! candle's composition ([`super::QNetwork`], which the candle learner trains) gives the
//! same Q-values to float rounding (tested below).
//!
//! The layers, each laid out for the kernel once when the weights load:
//! - the camera stream: the 8x8/4 first convolution is a 2x2/1 convolution over the image
//!   cut into 4x4-pixel blocks (each block's 192 values contiguous), so its patches are two
//!   contiguous runs of the blocked image and nothing is unrolled; the other two read their
//!   patches' kernel rows straight from the HWC activations;
//! - the LSTM: per step one product of the observation vector and the previous hidden state
//!   side by side with `[W_ih W_hh]`, biases summed once;
//! - the two dense streams: their first layers (which read the same features) as one
//!   product, the camera features and the LSTM's state read in place as one row.
//!
//! Two shortcuts keep the bits: the first convolution computes each distinct patch once
//! ([`Convs`]), and every layer but that one skips zero inputs when they are most of its
//! input ([`kernel::Layer::apply`]; a trained network's ReLU outputs are 85-96 % zeros).

use candle_core::Tensor;
use candle_nn::VarBuilder;

use super::blocks::{self, BLOCK, BLOCK_LEN, BLOCKS, Distinct, IMAGE_BYTES};
use super::config::{CONV_GEOMETRY, IMAGE_CHANNELS, NetConfig};
use super::kernel::{self, Activation, Layer, Matrix, Pair, Patches, Rows, Subset};
use crate::agent::action::ACTION_COUNT;
use crate::agent::obs::{Obs, STACK};
use crate::ego::sensors::OBS_LEN;
use crate::error::{Error, Result};

fn weights_error(e: candle_core::Error) -> Error {
    Error::Weights(format!("inference network: {e}"))
}

fn forward_error(e: String) -> Error {
    Error::Weights(format!("forward pass: {e}"))
}

/// A tensor's values in row-major order.
fn values(t: &Tensor) -> Result<Vec<f32>> {
    t.flatten_all()
        .and_then(|t| t.to_vec1())
        .map_err(weights_error)
}

/// One convolution, its weight as `[out, depth]` rows in its patches' order.
#[derive(Debug, Clone)]
struct Conv {
    layer: Layer,
    /// Kernel and stride over the layer's input (for the first layer, over the blocks).
    kernel: usize,
    stride: usize,
}

/// The camera stream and the buffers one image's pass reuses.
///
/// The first layer (two thirds of the stream's multiply-adds) computes each distinct patch
/// once: a row's outputs depend on its values alone (the kernel's fixed order), so equal
/// patches, half of them in the sky and on the asphalt, give equal bits and are copied. A
/// block is numbered after its left or upper neighbour when their bytes are equal (equal
/// blocks elsewhere only cost a second computation), a patch by its four blocks' numbers.
/// (The second layer's patches are 9 in 10 distinct, the third's all: no gain there.)
#[derive(Debug, Clone)]
struct Convs {
    layers: Vec<Conv>,
    /// The image in blocks, as bytes, then as [0, 1] floats.
    bytes: Vec<u8>,
    blocks: Vec<f32>,
    /// Activations between layers (HWC), alternately written.
    acts: [Vec<f32>; 2],
    /// The blocks' numbers.
    ids: Vec<u32>,
    distinct: Distinct,
    /// The first layer's patches' numbers, the position of the first patch of each
    /// number, and their outputs.
    numbers: Vec<u32>,
    firsts: Vec<u32>,
    computed: Vec<f32>,
}

impl Convs {
    fn new(vb: &VarBuilder, channels: [usize; 3]) -> Result<Self> {
        let mut layers = Vec::new();
        let mut in_c = IMAGE_CHANNELS;
        for (k, (&out_c, &(kernel, stride))) in channels.iter().zip(&CONV_GEOMETRY).enumerate() {
            let vb = vb.pp(format!("conv{k}"));
            let w = values(
                &vb.get((out_c, in_c, kernel, kernel), "weight")
                    .map_err(weights_error)?,
            )?;
            let bias = values(&vb.get(out_c, "bias").map_err(weights_error)?)?;
            // w[o][c][ky][kx] of the [out, in, k, k] tensor.
            let at = |o: usize, c: usize, ky: usize, kx: usize| {
                w[((o * in_c + c) * kernel + ky) * kernel + kx]
            };
            let depth = in_c * kernel * kernel;
            let mut weight = Vec::with_capacity(out_c * depth);
            if k == 0 {
                // Over the blocks: kernel rows ty, then tx, then the block's (py, px, c).
                let taps = kernel / BLOCK;
                for o in 0..out_c {
                    for ty in 0..taps {
                        for tx in 0..taps {
                            for py in 0..BLOCK {
                                for px in 0..BLOCK {
                                    for c in 0..in_c {
                                        weight.push(at(o, c, ty * BLOCK + py, tx * BLOCK + px));
                                    }
                                }
                            }
                        }
                    }
                }
                layers.push(Conv {
                    // Pixels, seldom zero: the dense product only.
                    layer: Layer::dense(weight, bias),
                    kernel: taps,
                    stride: 1,
                });
            } else {
                // Over HWC activations: (ky, kx, c).
                for o in 0..out_c {
                    for ky in 0..kernel {
                        for kx in 0..kernel {
                            for c in 0..in_c {
                                weight.push(at(o, c, ky, kx));
                            }
                        }
                    }
                }
                layers.push(Conv {
                    layer: Layer::new(weight, bias),
                    kernel,
                    stride,
                });
            }
            in_c = out_c;
        }
        Ok(Self {
            layers,
            bytes: vec![0; BLOCKS * BLOCKS * BLOCK_LEN],
            blocks: vec![0.0; BLOCKS * BLOCKS * BLOCK_LEN],
            acts: [Vec::new(), Vec::new()],
            ids: Vec::with_capacity(BLOCKS * BLOCKS),
            distinct: Distinct::default(),
            numbers: Vec::new(),
            firsts: Vec::new(),
            computed: Vec::new(),
        })
    }

    /// The features of one stacked image (`IMAGE_CHANNELS` planes of `IMAGE_SIDE`^2 bytes)
    /// into `out`, in HWC order (the model's `flatten_from(1)` of its NHWC output).
    fn features(&mut self, image: &[u8], out: &mut [f32]) -> Result<()> {
        if image.len() != IMAGE_BYTES {
            return Err(forward_error(format!(
                "a camera stack of {} bytes, not {IMAGE_BYTES}",
                image.len()
            )));
        }
        self.blocked(image);
        let Self {
            layers,
            blocks,
            acts: [a, b],
            ids,
            distinct,
            numbers,
            firsts,
            computed,
            ..
        } = self;
        let (mut side, mut channels) = (BLOCKS, BLOCK_LEN);
        let last = layers.len() - 1;
        for (i, conv) in layers.iter().enumerate() {
            let (src, dst): (&[f32], &mut Vec<f32>) = match i {
                0 => (blocks, a),
                _ if i % 2 == 1 => (&a[..], b),
                _ => (&b[..], a),
            };
            let patches = Patches {
                image: src,
                side,
                channels,
                kernel: conv.kernel,
                stride: conv.stride,
            };
            let layer = &conv.layer;
            let (o, n) = (patches.out(), layer.outputs());
            let dst: &mut [f32] = if i == last {
                &mut *out
            } else {
                dst.resize(o * o * n, 0.0);
                dst
            };
            if i > 0 {
                // After a ReLU: mostly zeros, taken by the sparse product.
                layer
                    .apply(&patches, Activation::Relu, dst)
                    .map_err(forward_error)?;
            } else {
                // The first layer's patches, numbered by their blocks' numbers: each
                // distinct one computed once, then copied to its every position.
                distinct.clear(o * o);
                firsts.clear();
                numbers.clear();
                for p in 0..o * o {
                    let at = p / o * BLOCKS + p % o;
                    let key = [ids[at], ids[at + 1], ids[at + BLOCKS], ids[at + BLOCKS + 1]];
                    let (id, new) = distinct.id(key);
                    if new {
                        firsts.push(p as u32);
                    }
                    numbers.push(id);
                }
                computed.resize(firsts.len() * n, 0.0);
                let rows = Subset {
                    inner: &patches,
                    rows: firsts,
                };
                layer
                    .apply(&rows, Activation::Relu, computed)
                    .map_err(forward_error)?;
                for (d, &id) in dst.chunks_exact_mut(n).zip(numbers.iter()) {
                    d.copy_from_slice(&computed[id as usize * n..][..n]);
                }
            }
            side = o;
            channels = n;
        }
        Ok(())
    }

    /// The image cut into blocks, the blocks numbered and converted to floats: a block
    /// equal to its left or upper neighbour takes its number and is copied from it.
    fn blocked(&mut self, image: &[u8]) {
        blocks::gather(image, &mut self.bytes);
        let ids = &mut self.ids;
        ids.clear();
        for i in 0..BLOCKS * BLOCKS {
            let block = |j: usize| &self.bytes[j * BLOCK_LEN..][..BLOCK_LEN];
            let same = |j: usize| block(j) == block(i);
            let id = if i % BLOCKS > 0 && same(i - 1) {
                ids[i - 1]
            } else if i >= BLOCKS && same(i - BLOCKS) {
                ids[i - BLOCKS]
            } else {
                i as u32
            };
            ids.push(id);
            let at = i * BLOCK_LEN;
            if id as usize == i {
                // Arithmetic rather than a table, so it vectorises.
                for (f, &v) in self.blocks[at..at + BLOCK_LEN].iter_mut().zip(block(i)) {
                    *f = super::agent::pixel_to_unit(v);
                }
            } else {
                let from = id as usize * BLOCK_LEN;
                self.blocks.copy_within(from..from + BLOCK_LEN, at);
            }
        }
    }
}

/// The LSTM: `[W_ih W_hh]` rows (one per gate unit, PyTorch's gate order i, f, g, o) and
/// the two biases summed.
#[derive(Debug, Clone)]
struct Lstm {
    layer: Layer,
    hidden: usize,
}

/// Step `step` of the LSTM's input: the observations' vectors then their hidden states.
struct StepRows<'a> {
    obs: &'a [&'a Obs],
    step: usize,
    h: Matrix<'a>,
}

impl Rows for StepRows<'_> {
    fn count(&self) -> usize {
        self.obs.len()
    }

    fn segments(&self) -> usize {
        2
    }

    #[inline(always)]
    fn segment(&self, r: usize, s: usize) -> &[f32] {
        match s {
            0 => &self.obs[r].vectors[self.step],
            _ => self.h.segment(r, 0),
        }
    }
}

impl Lstm {
    fn new(vb: &VarBuilder, hidden: usize) -> Result<Self> {
        // The tensors `candle_nn::rnn::lstm` reads (a single forward layer).
        let vb = vb.pp("lstm");
        let get = |shape: (usize, usize), name: &str| {
            values(&vb.get(shape, name).map_err(weights_error)?)
        };
        let bias = |name: &str| values(&vb.get(4 * hidden, name).map_err(weights_error)?);
        let (w_ih, w_hh) = (
            get((4 * hidden, OBS_LEN), "weight_ih_l0")?,
            get((4 * hidden, hidden), "weight_hh_l0")?,
        );
        let weight = w_ih
            .chunks_exact(OBS_LEN)
            .zip(w_hh.chunks_exact(hidden))
            .flat_map(|(a, b)| a.iter().chain(b).copied())
            .collect();
        let bias = bias("bias_ih_l0")?
            .iter()
            .zip(bias("bias_hh_l0")?)
            .map(|(a, b)| a + b)
            .collect();
        Ok(Self {
            layer: Layer::new(weight, bias),
            hidden,
        })
    }

    /// The hidden state `[B, hidden]` after the observations' vector sequences.
    fn last_h(&self, obs: &[&Obs]) -> Result<Vec<f32>> {
        let (b, n) = (obs.len(), self.hidden);
        let (mut h, mut c) = (vec![0f32; b * n], vec![0f32; b * n]);
        let mut gates = vec![0f32; b * 4 * n];
        for step in 0..STACK {
            let rows = StepRows {
                obs,
                step,
                h: Matrix::new(&h, n),
            };
            // The first step's hidden state is zero: the sparse product skips it.
            self.layer
                .apply(&rows, Activation::None, &mut gates)
                .map_err(forward_error)?;
            kernel::lstm_cells(&gates, &mut h, &mut c, n);
        }
        Ok(h)
    }
}

/// A linear layer: `[out, in]` weight rows and bias.
#[derive(Debug, Clone)]
struct Dense(Layer);

impl Dense {
    fn new(vb: VarBuilder, inp: usize, out: usize) -> Result<Self> {
        Ok(Self(Layer::new(
            values(&vb.get((out, inp), "weight").map_err(weights_error)?)?,
            values(&vb.get(out, "bias").map_err(weights_error)?)?,
        )))
    }

    fn outputs(&self) -> usize {
        self.0.outputs()
    }

    /// The camera's features and the hidden layers' inputs are ReLU outputs, mostly
    /// zeros: the sparse product takes them.
    fn forward(&self, x: &impl Rows, act: Activation) -> Result<Vec<f32>> {
        let mut y = vec![0f32; x.count() * self.outputs()];
        self.0.apply(x, act, &mut y).map_err(forward_error)?;
        Ok(y)
    }
}

/// The two dense streams (V and A): their first layers, which read the same features, as
/// one layer of both layers' rows; then each stream's own layers.
#[derive(Debug, Clone)]
struct Streams {
    first: Dense,
    /// Outputs of the value stream's first layer (the first of `first`'s).
    value_width: usize,
    value: Vec<Dense>,
    advantage: Vec<Dense>,
}

impl Streams {
    fn new(vb: &VarBuilder, cfg: &NetConfig) -> Result<Self> {
        let stream = |name: &str, out: usize| -> Result<Vec<Dense>> {
            let vb = vb.pp(name);
            let mut layers = Vec::new();
            let mut i = cfg.features();
            for (k, &w) in cfg.dense.iter().enumerate() {
                layers.push(Dense::new(vb.pp(format!("fc{k}")), i, w)?);
                i = w;
            }
            layers.push(Dense::new(vb.pp("head"), i, out)?);
            Ok(layers)
        };
        let (mut value, mut advantage) = (stream("value", 1)?, stream("advantage", ACTION_COUNT)?);
        let (v, a) = (value.remove(0), advantage.remove(0));
        let value_width = v.outputs();
        let first = Dense(Layer::new(
            [v.0.weight, a.0.weight].concat(),
            [v.0.bias, a.0.bias].concat(),
        ));
        Ok(Self {
            first,
            value_width,
            value,
            advantage,
        })
    }

    /// Q `[B, ACTIONS]` = V + A - mean(A) from the features' rows.
    fn q(&self, features: &impl Rows) -> Result<Vec<[f32; ACTION_COUNT]>> {
        let act = |hidden: bool| {
            if hidden {
                Activation::Relu
            } else {
                Activation::None
            }
        };
        // The first layers are hidden ones (ReLU) unless they were the heads.
        let both = self.first.forward(features, act(!self.value.is_empty()))?;
        let width = self.first.outputs();
        let rest = |layers: &[Dense], offset: usize, len: usize| -> Result<Vec<f32>> {
            let (mut x, mut len): (Option<Vec<f32>>, usize) = (None, len);
            for (k, l) in layers.iter().enumerate() {
                let rows = match &x {
                    Some(x) => Matrix::new(x, len),
                    None => Matrix {
                        data: &both,
                        stride: width,
                        offset,
                        len,
                    },
                };
                x = Some(l.forward(&rows, act(k + 1 < layers.len()))?);
                len = l.outputs();
            }
            // No layers after the first: its outputs are the stream's.
            Ok(x.unwrap_or_else(|| {
                both.chunks_exact(width)
                    .flat_map(|r| r[offset..offset + len].iter().copied())
                    .collect()
            }))
        };
        let v = rest(&self.value, 0, self.value_width)?;
        let a = rest(&self.advantage, self.value_width, width - self.value_width)?;
        Ok(v.iter()
            .zip(a.chunks_exact(ACTION_COUNT))
            .map(|(&v, a)| {
                let mean = a.iter().sum::<f32>() / ACTION_COUNT as f32;
                std::array::from_fn(|k| (a[k] - mean) + v)
            })
            .collect())
    }
}

/// One network's parameters, laid out for the kernel, and the camera stream's buffers.
#[derive(Debug, Clone)]
struct Member {
    /// The camera stream (None: the vector-only variant).
    convs: Option<Convs>,
    /// Length of one image's camera features.
    image_features: usize,
    lstm: Lstm,
    streams: Streams,
}

impl Member {
    fn new(cfg: &NetConfig, vb: &VarBuilder) -> Result<Self> {
        Ok(Self {
            convs: cfg.conv.map(|c| Convs::new(vb, c)).transpose()?,
            image_features: cfg.image_features(),
            lstm: Lstm::new(vb, cfg.lstm)?,
            streams: Streams::new(vb, cfg)?,
        })
    }

    fn q_values(&mut self, obs: &[&Obs]) -> Result<Vec<[f32; ACTION_COUNT]>> {
        let h = self.lstm.last_h(obs)?;
        let h = Matrix::new(&h, self.lstm.hidden);
        let Some(convs) = &mut self.convs else {
            return self.streams.q(&h);
        };
        let len = self.image_features;
        let mut features = vec![0f32; obs.len() * len];
        for (o, dst) in obs.iter().zip(features.chunks_exact_mut(len)) {
            let image = o.image.as_deref().ok_or_else(|| {
                Error::Weights(
                    "the network reads the camera but an observation has no image".into(),
                )
            })?;
            convs.features(image, dst)?;
        }
        self.streams.q(&Pair {
            a: Matrix::new(&features, len),
            b: h,
        })
    }
}

/// A trained network for inference, or an ensemble of several of one shape whose Q-values
/// are the mean of theirs (the members in order, so the bits do not depend on the batch).
#[derive(Debug, Clone)]
pub struct BatchNet {
    members: Vec<Member>,
}

impl BatchNet {
    /// Reads the parameters of a network of shape `cfg` (the names [`super::QNetwork::new`]
    /// reads).
    pub fn new(cfg: &NetConfig, vb: VarBuilder) -> Result<Self> {
        Self::ensemble(cfg, &[vb])
    }

    /// An ensemble of networks of shape `cfg`, one per builder (at least one).
    pub fn ensemble(cfg: &NetConfig, vbs: &[VarBuilder]) -> Result<Self> {
        cfg.validate()?;
        if vbs.is_empty() {
            return Err(Error::Weights("an ensemble needs a network".into()));
        }
        let members = vbs
            .iter()
            .map(|vb| Member::new(cfg, vb))
            .collect::<Result<_>>()?;
        Ok(Self { members })
    }

    pub fn uses_camera(&self) -> bool {
        self.members[0].convs.is_some()
    }

    /// Q-values of each observation, row i bit for bit those of `obs[i]` alone. Mutable
    /// for the camera stream's buffers, which live as long as the network.
    pub fn q_values(&mut self, obs: &[&Obs]) -> Result<Vec<[f32; ACTION_COUNT]>> {
        if obs.is_empty() {
            return Ok(Vec::new());
        }
        let (first, rest) = self.members.split_first_mut().expect("one member at least");
        let mut q = first.q_values(obs)?;
        if rest.is_empty() {
            return Ok(q);
        }
        for member in rest {
            for (sum, row) in q.iter_mut().zip(member.q_values(obs)?) {
                sum.iter_mut().zip(row).for_each(|(s, r)| *s += r);
            }
        }
        let n = self.members.len() as f32;
        q.iter_mut().flatten().for_each(|s| *s /= n);
        Ok(q)
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{DType, Device};
    use candle_nn::VarBuilder;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::agent::obs::IMAGE_LEN;
    use crate::network::QNetwork;
    use crate::network::agent::pixel_to_unit;
    use crate::network::config::IMAGE_SIDE;
    use crate::network::config::{NetConfig, Preset};

    fn observations(n: usize, camera: bool, seed: u64) -> Vec<Obs> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| Obs {
                vectors: std::array::from_fn(|_| {
                    std::array::from_fn(|_| rng.random_range(-1.0f32..2.0))
                }),
                image: camera.then(|| (0..IMAGE_LEN).map(|_| rng.random::<u8>()).collect()),
            })
            .collect()
    }

    fn bits(r: &[f32]) -> Vec<u32> {
        r.iter().map(|x| x.to_bits()).collect()
    }

    /// Every row of every batch size equals the observation's forward pass alone, bit for
    /// bit, for the shipped policy's shape (`cpu`) and the others; one network answers all
    /// the batches in turn, so its convolutions' buffers are reused across them.
    #[test]
    fn each_row_of_a_batch_is_bit_for_bit_the_observation_alone() {
        let dev = Device::Cpu;
        // The last: an ensemble, whose mean is taken row by row.
        let cases = [
            (Preset::Cpu, 5, 1),
            (Preset::Smoke, 6, 1),
            (Preset::Vector, 7, 1),
            (Preset::Smoke, 8, 3),
        ];
        for (preset, seed, members) in cases {
            let cfg = preset.net();
            let inits: Vec<_> = (0..members)
                .map(|k| QNetwork::init(&cfg, seed + 100 * k, &dev).unwrap())
                .collect();
            let vbs: Vec<_> = inits
                .iter()
                .map(|(_, map)| VarBuilder::from_varmap(map, DType::F32, &dev))
                .collect();
            let net = &inits[0].0;
            let mut batch = BatchNet::ensemble(&cfg, &vbs).unwrap();
            assert_eq!(batch.uses_camera(), net.uses_camera());
            let obs = observations(40, net.uses_camera(), seed);
            let alone: Vec<Vec<u32>> = obs
                .iter()
                .map(|o| bits(&batch.q_values(&[o]).unwrap()[0]))
                .collect();
            let mut start = 0;
            for size in [1, 2, 3, 5, 8, 9, 12] {
                let group: Vec<&Obs> = obs[start..start + size].iter().collect();
                let q = batch.q_values(&group).unwrap();
                for (i, row) in q.iter().enumerate() {
                    assert_eq!(
                        bits(row),
                        alone[start + i],
                        "{preset:?}: row {i} of a batch of {size}"
                    );
                }
                start += size;
            }
            assert_eq!(start, obs.len());
        }
    }

    /// An image with the sky's and the road's repetition: bands of one colour per plane,
    /// a few random blocks, one block copied far from its original (numbered apart), one
    /// column of blocks equal only to the block above.
    fn banded(seed: u64) -> Vec<u8> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let side = IMAGE_SIDE;
        let mut image = vec![0u8; IMAGE_BYTES];
        for (c, plane) in image.chunks_exact_mut(side * side).enumerate() {
            for (y, row) in plane.chunks_exact_mut(side).enumerate() {
                row.fill((y / 12 * 40 + c * 7) as u8);
            }
        }
        let block = |image: &mut [u8], bx: usize, by: usize, v: &dyn Fn(usize) -> u8| {
            for (c, plane) in image.chunks_exact_mut(side * side).enumerate() {
                for py in 0..BLOCK {
                    for px in 0..BLOCK {
                        let at = (by * BLOCK + py) * side + bx * BLOCK + px;
                        plane[at] = v(c * 16 + py * 4 + px);
                    }
                }
            }
        };
        let noise: Vec<u8> = (0..BLOCK_LEN).map(|_| rng.random()).collect();
        for k in 0..12 {
            let (bx, by) = (rng.random_range(0..BLOCKS), rng.random_range(0..BLOCKS));
            block(&mut image, bx, by, &|i| noise[i].wrapping_add(k));
        }
        block(&mut image, 2, 3, &|i| noise[i]);
        block(&mut image, 17, 15, &|i| noise[i]);
        for by in 5..9 {
            block(&mut image, 11, by, &|i| noise[(i + 5) % BLOCK_LEN]);
        }
        image
    }

    /// Copying the first layer's repeated patches (and the sparse product of the others)
    /// gives the features, bit for bit, of computing every patch by the dense product, and
    /// the copying happens: the test's images repeat most patches.
    #[test]
    fn repeated_patches_are_computed_once_to_the_same_bits() {
        let dev = Device::Cpu;
        let cfg = Preset::Cpu.net();
        let (_, map) = QNetwork::init(&cfg, 4, &dev).unwrap();
        let vb = VarBuilder::from_varmap(&map, DType::F32, &dev);
        let mut convs = Convs::new(&vb, cfg.conv.unwrap()).unwrap();
        let len = cfg.image_features();
        for seed in 0..4 {
            let image = banded(seed);
            let mut fast = vec![0f32; len];
            convs.features(&image, &mut fast).unwrap();
            let patches = (BLOCKS - 1) * (BLOCKS - 1);
            assert!(
                convs.firsts.len() < patches / 2,
                "{} of {patches}",
                convs.firsts.len()
            );

            let mut bytes = vec![0; IMAGE_BYTES];
            blocks::gather(&image, &mut bytes);
            let mut x: Vec<f32> = bytes.iter().map(|&b| pixel_to_unit(b)).collect();
            let (mut side, mut channels) = (BLOCKS, BLOCK_LEN);
            for conv in &convs.layers {
                let patches = Patches {
                    image: &x,
                    side,
                    channels,
                    kernel: conv.kernel,
                    stride: conv.stride,
                };
                let (w, bias) = (&conv.layer.weight, &conv.layer.bias);
                let mut y = vec![0f32; patches.count() * bias.len()];
                kernel::linear(&patches, w, bias, Activation::Relu, &mut y).unwrap();
                (side, channels) = (patches.out(), bias.len());
                x = y;
            }
            assert_eq!(bits(&fast), bits(&x), "image {seed}");
        }
    }

    /// The kernel's forward pass is candle's composition (the network's definition, which
    /// the candle learner trains) to float rounding, for every preset's shape and a
    /// network with no hidden dense layer and odd channel counts.
    #[test]
    fn the_forward_pass_is_candles_to_float_rounding() {
        let dev = Device::Cpu;
        let odd = NetConfig {
            conv: Some([3, 5, 7]),
            lstm: 9,
            dense: vec![],
        };
        let shapes = [
            Preset::Cpu.net(),
            Preset::Smoke.net(),
            Preset::Vector.net(),
            Preset::Paper.net(),
            odd,
        ];
        for (k, cfg) in shapes.into_iter().enumerate() {
            let seed = 11 + k as u64;
            let (net, map) = QNetwork::init(&cfg, seed, &dev).unwrap();
            let mut batch =
                BatchNet::new(&cfg, VarBuilder::from_varmap(&map, DType::F32, &dev)).unwrap();
            let obs = observations(3, net.uses_camera(), seed);
            let refs: Vec<&Obs> = obs.iter().collect();
            for (o, fast) in obs.iter().zip(batch.q_values(&refs).unwrap()) {
                let want = net.q_values(o, &dev).unwrap();
                let scale = want.iter().fold(1e-3f32, |m, q| m.max(q.abs()));
                for (a, (f, w)) in fast.iter().zip(&want).enumerate() {
                    assert!(
                        (f - w).abs() <= 2e-5 * scale,
                        "{cfg:?} action {a}: {f} vs candle's {w}"
                    );
                }
            }
        }
    }

    #[test]
    fn an_empty_batch_is_empty_and_a_missing_image_is_an_error() {
        let dev = Device::Cpu;
        let cfg = Preset::Smoke.net();
        let (_, map) = QNetwork::init(&cfg, 1, &dev).unwrap();
        let mut batch =
            BatchNet::new(&cfg, VarBuilder::from_varmap(&map, DType::F32, &dev)).unwrap();
        assert!(batch.q_values(&[]).unwrap().is_empty());
        let obs = observations(2, false, 1);
        let err = batch.q_values(&[&obs[0], &obs[1]]).unwrap_err();
        assert!(err.to_string().contains("no image"), "{err}");
    }
}
