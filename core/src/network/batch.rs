//! The network's forward pass over many observations at once, each row bit for bit what
//! [`QNetwork::q_values`](super::QNetwork::q_values) gives for that observation alone.
//!
//! Why not `QNetwork::forward` on a batch: candle's CPU matmul (the `gemm` crate) picks its
//! kernel by shape. A single row goes through a dot-product kernel (gemv, or the
//! "horizontal" kernel while m * n <= 256) that sums in another order than the blocked
//! kernel a batch of rows gets, so about half the Q rows of a batch differ in their last
//! bits from the same observations alone, and some greedy actions with them. What is safe:
//! - the convolutions: a batch of images is one im2col matrix of B * Ho * Wo rows that the
//!   blocked kernel multiplies either way (a single image already has 361, 64 and 36 rows),
//!   and each output sums its patch in the same order; the test below and the evaluation's
//!   lockstep test check it;
//! - every elementwise step (bias, ReLU, the LSTM's gates, the dueling mean per row).
//!
//! So the elementwise steps run on the whole batch, the convolutions one image at a time
//! with the batch-1 pass's own `gemm` calls into reused buffers ([`ConvStack`]), and every
//! matmul of a single row (the LSTM's two per step, the dense streams') runs one row at a
//! time, layer by layer so that a layer's weights stay in cache across the rows.

use candle_core::{DType, IndexOp, Tensor};
use candle_nn::VarBuilder;

use super::config::{CONV_GEOMETRY, IMAGE_CHANNELS, NetConfig};
use super::model::dueling;
use super::unrolled::{ConvStack, times_transposed};
use crate::agent::action::ACTION_COUNT;
use crate::agent::obs::{Obs, STACK};
use crate::ego::sensors::OBS_LEN;
use crate::error::{Error, Result};

/// A dense stream as in the model: hidden ReLU layers and a linear head.
#[derive(Debug, Clone)]
struct Stream {
    hidden: Vec<Dense>,
    head: Dense,
}

/// The LSTM's parameters (PyTorch's names, as `candle_nn::rnn::lstm` reads them).
#[derive(Debug, Clone)]
struct Lstm {
    w_ih: Matrix,
    w_hh: Matrix,
    b_ih: Tensor,
    b_hh: Tensor,
    hidden: usize,
}

/// The network's parameters, read from the same names as [`super::QNetwork::new`], for the
/// batched forward pass.
#[derive(Debug, Clone)]
pub struct BatchNet {
    /// The camera stream (None: the vector-only variant).
    convs: Option<ConvStack>,
    lstm: Lstm,
    value: Stream,
    advantage: Stream,
}

fn forward_error(e: candle_core::Error) -> Error {
    Error::Weights(format!("batched forward pass: {e}"))
}

/// A weight matrix `[out, in]` (row-major, as stored) for products one row at a time.
#[derive(Debug, Clone)]
struct Matrix {
    w: Vec<f32>,
    out: usize,
    inp: usize,
}

impl Matrix {
    fn new(t: &Tensor) -> Result<Self> {
        let (out, inp) = t.dims2().map_err(forward_error)?;
        let w = t
            .flatten_all()
            .and_then(|t| t.to_vec1())
            .map_err(forward_error)?;
        Ok(Self { w, out, inp })
    }

    /// `x [B, in]` times the transposed matrix, `[B, out]`: for each row the `gemm` call
    /// candle makes for a `[1, in]` tensor times `W.t()` (same shape, strides, alpha and
    /// beta, so the same kernel and summation order), without candle's per-op overhead.
    fn rows(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let (b, inp) = x.dims2()?;
        if inp != self.inp {
            return Err(candle_core::Error::Msg(format!(
                "a row of {inp} for a matrix of {} inputs",
                self.inp
            )));
        }
        let x: Vec<f32> = x.flatten_all()?.to_vec1()?;
        let mut y = vec![0f32; b * self.out];
        for (src, dst) in x.chunks_exact(inp).zip(y.chunks_exact_mut(self.out)) {
            times_transposed(src, 1, &self.w, self.out, dst)?;
        }
        Tensor::from_vec(y, (b, self.out), &candle_core::Device::Cpu)
    }
}

/// A linear layer one row at a time, the bias added as `Linear::forward` adds it.
#[derive(Debug, Clone)]
struct Dense {
    weight: Matrix,
    bias: Tensor,
}

impl Dense {
    fn new(vb: VarBuilder, inp: usize, out: usize) -> Result<Self> {
        let layer = candle_nn::linear(inp, out, vb).map_err(forward_error)?;
        let bias = layer
            .bias()
            .cloned()
            .ok_or_else(|| Error::Weights("a dense layer without bias".into()))?;
        Ok(Self {
            weight: Matrix::new(layer.weight())?,
            bias,
        })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.weight.rows(x)?.broadcast_add(&self.bias)
    }
}

impl Stream {
    fn new(vb: VarBuilder, input: usize, widths: &[usize], out: usize) -> Result<Self> {
        let mut hidden = Vec::with_capacity(widths.len());
        let mut i = input;
        for (k, &w) in widths.iter().enumerate() {
            hidden.push(Dense::new(vb.pp(format!("fc{k}")), i, w)?);
            i = w;
        }
        let head = Dense::new(vb.pp("head"), i, out)?;
        Ok(Self { hidden, head })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut x = x.clone();
        for l in &self.hidden {
            x = l.forward(&x)?.relu()?;
        }
        self.head.forward(&x)
    }
}

impl Lstm {
    fn new(vb: VarBuilder, hidden: usize) -> Result<Self> {
        // The tensors `candle_nn::rnn::lstm` reads (a single forward layer).
        let get = |shape: (usize, usize), name: &str| vb.get(shape, name).map_err(forward_error);
        let bias = |name: &str| vb.get(4 * hidden, name).map_err(forward_error);
        Ok(Self {
            w_ih: Matrix::new(&get((4 * hidden, OBS_LEN), "weight_ih_l0")?)?,
            w_hh: Matrix::new(&get((4 * hidden, hidden), "weight_hh_l0")?)?,
            b_ih: bias("bias_ih_l0")?,
            b_hh: bias("bias_hh_l0")?,
            hidden,
        })
    }

    /// The last hidden state after the sequence `x [B, STACK, OBS_LEN]`: candle's
    /// `LSTM::step`, term for term, with its two matmuls one row at a time.
    fn last_h(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let b = x.dim(0)?;
        let zeros = Tensor::zeros((b, self.hidden), DType::F32, x.device())?;
        let (mut h, mut c) = (zeros.clone(), zeros);
        for s in 0..STACK {
            let input = x.i((.., s, ..))?.contiguous()?;
            let w_ih = self.w_ih.rows(&input)?.broadcast_add(&self.b_ih)?;
            let w_hh = self.w_hh.rows(&h)?.broadcast_add(&self.b_hh)?;
            let chunks = (&w_ih + &w_hh)?.chunk(4, 1)?;
            let in_gate = candle_nn::ops::sigmoid(&chunks[0])?;
            let forget_gate = candle_nn::ops::sigmoid(&chunks[1])?;
            let cell_gate = chunks[2].tanh()?;
            let out_gate = candle_nn::ops::sigmoid(&chunks[3])?;
            c = ((forget_gate * &c)? + (in_gate * cell_gate)?)?;
            h = (out_gate * c.tanh()?)?;
        }
        Ok(h)
    }
}

impl BatchNet {
    /// Reads the parameters of a network of shape `cfg` (the names [`super::QNetwork::new`]
    /// reads).
    pub fn new(cfg: &NetConfig, vb: VarBuilder) -> Result<Self> {
        let convs = match cfg.conv {
            Some(channels) => {
                // The tensors `conv::Conv::new` reads.
                let mut layers = Vec::new();
                let mut in_c = IMAGE_CHANNELS;
                for (k, (&out_c, &(kernel, stride))) in
                    channels.iter().zip(&CONV_GEOMETRY).enumerate()
                {
                    let vb = vb.pp(format!("conv{k}"));
                    let weight = vb.get((out_c, in_c, kernel, kernel), "weight");
                    let bias = vb.get(out_c, "bias");
                    layers.push((
                        weight.map_err(forward_error)?,
                        bias.map_err(forward_error)?,
                        stride,
                    ));
                    in_c = out_c;
                }
                let layers: Vec<_> = layers.iter().map(|(w, b, s)| (w, b, *s)).collect();
                Some(ConvStack::new(&layers).map_err(forward_error)?)
            }
            None => None,
        };
        let features = cfg.features();
        Ok(Self {
            convs,
            lstm: Lstm::new(vb.pp("lstm"), cfg.lstm)?,
            value: Stream::new(vb.pp("value"), features, &cfg.dense, 1)?,
            advantage: Stream::new(vb.pp("advantage"), features, &cfg.dense, ACTION_COUNT)?,
        })
    }

    pub fn uses_camera(&self) -> bool {
        self.convs.is_some()
    }

    /// The camera features `[B, F]` of the observations' stacks, one image at a time.
    fn image_features(convs: &mut ConvStack, obs: &[&Obs]) -> candle_core::Result<Tensor> {
        let len = convs.features_len();
        let mut features = vec![0f32; obs.len() * len];
        for (o, dst) in obs.iter().zip(features.chunks_exact_mut(len)) {
            let image = o.image.as_deref().ok_or_else(|| {
                candle_core::Error::Msg(
                    "the network reads the camera but an observation has no image".into(),
                )
            })?;
            convs.features(image, dst)?;
        }
        Tensor::from_vec(features, (obs.len(), len), &candle_core::Device::Cpu)
    }

    fn forward(&mut self, obs: &[&Obs]) -> candle_core::Result<Tensor> {
        let vectors: Vec<f32> = obs.iter().flat_map(|o| o.vector_flat()).collect();
        let vectors = Tensor::from_vec(
            vectors,
            (obs.len(), STACK, OBS_LEN),
            &candle_core::Device::Cpu,
        )?;
        let mut features = self.lstm.last_h(&vectors)?;
        if let Some(convs) = &mut self.convs {
            features = Tensor::cat(&[&Self::image_features(convs, obs)?, &features], 1)?;
        }
        dueling(
            &self.value.forward(&features)?,
            &self.advantage.forward(&features)?,
        )
    }

    /// Q-values of each observation, row i bit for bit `QNetwork::q_values(obs[i])`.
    /// Mutable for the convolutions' buffers, which live as long as the network.
    pub fn q_values(&mut self, obs: &[&Obs]) -> Result<Vec<[f32; ACTION_COUNT]>> {
        if obs.is_empty() {
            return Ok(Vec::new());
        }
        let q = self.forward(obs).map_err(forward_error)?;
        let rows: Vec<Vec<f32>> = q.to_vec2().map_err(forward_error)?;
        rows.into_iter()
            .map(|r| {
                <[f32; ACTION_COUNT]>::try_from(r)
                    .map_err(|_| Error::Weights("batched forward pass: not 13 Q-values".into()))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use candle_core::Device;
    use candle_nn::VarBuilder;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::agent::obs::IMAGE_LEN;
    use crate::network::QNetwork;
    use crate::network::config::Preset;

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

    /// Every row of every batch size equals the observation's forward pass alone, bit for
    /// bit, for the shipped policy's shape (`cpu`) and the others; one network answers all
    /// the batches in turn, so its convolutions' buffers are reused across them.
    #[test]
    fn each_row_of_a_batch_is_bit_for_bit_the_observation_alone() {
        let dev = Device::Cpu;
        for (preset, seed) in [(Preset::Cpu, 5), (Preset::Smoke, 6), (Preset::Vector, 7)] {
            let cfg = preset.net();
            let (net, map) = QNetwork::init(&cfg, seed, &dev).unwrap();
            let mut batch =
                BatchNet::new(&cfg, VarBuilder::from_varmap(&map, DType::F32, &dev)).unwrap();
            assert_eq!(batch.uses_camera(), net.uses_camera());
            let obs = observations(40, net.uses_camera(), seed);
            let alone: Vec<Vec<f32>> = obs.iter().map(|o| net.q_values(o, &dev).unwrap()).collect();
            let mut start = 0;
            for size in [1, 2, 3, 5, 8, 9, 12] {
                let group: Vec<&Obs> = obs[start..start + size].iter().collect();
                let q = batch.q_values(&group).unwrap();
                for (i, row) in q.iter().enumerate() {
                    let bits = |r: &[f32]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(row),
                        bits(&alone[start + i]),
                        "{preset:?}: row {i} of a batch of {size}"
                    );
                }
                start += size;
            }
            assert_eq!(start, obs.len());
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
