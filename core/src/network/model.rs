//! The multi-stream Dueling Q-network: a 3-layer CNN over the stacked camera frames and an
//! LSTM over the stacked observation vectors, concatenated and fed to two dense streams
//! that give V and A, combined as Q = V + A - mean(A).

use candle_core::{D, DType, Device, Module, Result, Tensor};
use candle_nn::rnn::{LSTM, LSTMConfig, RNN};
use candle_nn::{Linear, VarBuilder, VarMap};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::{CONV_GEOMETRY, IMAGE_CHANNELS, NetConfig};
use super::conv::Conv;
use crate::agent::action::ACTION_COUNT;
use crate::ego::sensors::OBS_LEN;

/// Q = V + A - mean(A): `v` is `[B, 1]`, `a` is `[B, actions]`.
pub fn dueling(v: &Tensor, a: &Tensor) -> Result<Tensor> {
    let mean = a.mean_keepdim(D::Minus1)?;
    a.broadcast_sub(&mean)?.broadcast_add(v)
}

/// A dense stream: hidden ReLU layers and a linear head.
#[derive(Debug, Clone)]
struct Stream {
    hidden: Vec<Linear>,
    head: Linear,
}

impl Stream {
    fn new(vb: VarBuilder, input: usize, widths: &[usize], out: usize) -> Result<Self> {
        let mut hidden = Vec::with_capacity(widths.len());
        let mut i = input;
        for (k, &w) in widths.iter().enumerate() {
            hidden.push(candle_nn::linear(i, w, vb.pp(format!("fc{k}")))?);
            i = w;
        }
        let head = candle_nn::linear(i, out, vb.pp("head"))?;
        Ok(Self { hidden, head })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut x = x.clone();
        for l in &self.hidden {
            x = l.forward(&x)?.relu()?;
        }
        self.head.forward(&x)
    }
}

/// The network. Inputs: camera stacks `[B, 12, 80, 80]` as f32 in [0, 1] (omitted by the
/// vector-only variant) and vector sequences `[B, 4, 13]`, oldest first. Output: Q `[B, 13]`.
#[derive(Debug, Clone)]
pub struct QNetwork {
    cfg: NetConfig,
    convs: Vec<Conv>,
    lstm: LSTM,
    value: Stream,
    advantage: Stream,
}

impl QNetwork {
    /// Builds the network from named parameters (a training VarMap or loaded weights).
    pub fn new(cfg: &NetConfig, vb: VarBuilder) -> Result<Self> {
        let mut convs = Vec::new();
        if let Some(channels) = cfg.conv {
            let mut in_c = IMAGE_CHANNELS;
            for (k, (&out_c, &(kernel, stride))) in channels.iter().zip(&CONV_GEOMETRY).enumerate()
            {
                convs.push(Conv::new(
                    vb.pp(format!("conv{k}")),
                    in_c,
                    out_c,
                    kernel,
                    stride,
                )?);
                in_c = out_c;
            }
        }
        let lstm_cfg = LSTMConfig::default();
        let lstm = candle_nn::rnn::lstm(OBS_LEN, cfg.lstm, lstm_cfg, vb.pp("lstm"))?;
        let features = cfg.features();
        Ok(Self {
            cfg: cfg.clone(),
            convs,
            lstm,
            value: Stream::new(vb.pp("value"), features, &cfg.dense, 1)?,
            advantage: Stream::new(vb.pp("advantage"), features, &cfg.dense, ACTION_COUNT)?,
        })
    }

    /// A freshly initialised network and its parameters, the same for the same seed: each
    /// weight uniform in +-1/sqrt(fan_in) (PyTorch's default bound), biases zero.
    pub fn init(cfg: &NetConfig, seed: u64, device: &Device) -> Result<(Self, VarMap)> {
        cfg.validate()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let map = VarMap::new();
        let net = Self::new(cfg, VarBuilder::from_varmap(&map, DType::F32, device))?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let data = map.data().lock().map_err(|_| poisoned())?;
        let mut names: Vec<&String> = data.keys().collect();
        names.sort();
        for name in names {
            let var = &data[name];
            let dims = var.dims();
            let values: Vec<f32> = if dims.len() == 1 {
                vec![0.0; dims[0]]
            } else {
                let fan_in: usize = dims[1..].iter().product();
                let bound = 1.0 / (fan_in as f32).sqrt();
                (0..var.elem_count())
                    .map(|_| rng.random_range(-bound..bound))
                    .collect()
            };
            var.set(&Tensor::from_vec(values, dims, device)?)?;
        }
        drop(data);
        Ok((net, map))
    }

    pub fn config(&self) -> &NetConfig {
        &self.cfg
    }

    /// Whether the network reads camera stacks.
    pub fn uses_camera(&self) -> bool {
        !self.convs.is_empty()
    }

    /// Q-values `[B, 13]`.
    pub fn forward(&self, images: Option<&Tensor>, vectors: &Tensor) -> Result<Tensor> {
        let states = self.lstm.seq(vectors)?;
        let last = states
            .last()
            .ok_or_else(|| candle_core::Error::Msg("empty vector sequence".into()))?;
        let mut features = last.h().clone();
        if self.uses_camera() {
            let images =
                images.ok_or_else(|| candle_core::Error::Msg("camera input missing".into()))?;
            // NCHW -> NHWC once, so every patch row is a few contiguous copies.
            let mut x = images.permute((0, 2, 3, 1))?.contiguous()?;
            for conv in &self.convs {
                x = conv.forward_nhwc(&x)?.relu()?;
            }
            let image = x.flatten_from(1)?;
            features = Tensor::cat(&[&image, &features], 1)?;
        }
        dueling(
            &self.value.forward(&features)?,
            &self.advantage.forward(&features)?,
        )
    }
}

fn poisoned() -> candle_core::Error {
    candle_core::Error::Msg("parameter map lock poisoned".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::config::{IMAGE_SIDE, Preset};

    #[test]
    fn dueling_adds_v_to_advantages_centred_on_their_mean() {
        let dev = Device::Cpu;
        let v = Tensor::new(&[[2.0f32], [-1.0]], &dev).unwrap();
        let a = Tensor::new(&[[1.0f32, 2.0, 3.0], [0.0, 0.0, 6.0]], &dev).unwrap();
        let q: Vec<Vec<f32>> = dueling(&v, &a).unwrap().to_vec2().unwrap();
        assert_eq!(q, vec![vec![1.0, 2.0, 3.0], vec![-3.0, -3.0, 3.0]]);
    }

    #[test]
    fn every_preset_maps_a_batch_to_thirteen_q_values_and_init_is_seeded() {
        let dev = Device::Cpu;
        let vectors = Tensor::ones((2, 4, OBS_LEN), DType::F32, &dev).unwrap();
        let images =
            Tensor::full(0.5f32, (2, IMAGE_CHANNELS, IMAGE_SIDE, IMAGE_SIDE), &dev).unwrap();
        for p in [Preset::Smoke, Preset::Vector] {
            let cfg = p.net();
            let (net, map) = QNetwork::init(&cfg, 3, &dev).unwrap();
            let q = net.forward(Some(&images), &vectors).unwrap();
            assert_eq!(q.dims(), &[2, ACTION_COUNT]);
            let n: usize = map.all_vars().iter().map(|v| v.elem_count()).sum();
            assert_eq!(n, cfg.parameter_count(), "{p:?}");
            let (again, _) = QNetwork::init(&cfg, 3, &dev).unwrap();
            let q2 = again.forward(Some(&images), &vectors).unwrap();
            let d: f32 = (q - q2)
                .unwrap()
                .abs()
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar()
                .unwrap();
            assert_eq!(d, 0.0);
        }
        let (net, _) = QNetwork::init(&Preset::Smoke.net(), 3, &dev).unwrap();
        assert!(
            net.forward(None, &vectors).is_err(),
            "camera input is required"
        );
    }
}
