//! The trained network as the hybrid agent's action source, and the one place that builds
//! the hybrid agent from loaded weights (evaluation, `simulate`, `camera`, the page).

use candle_core::{Device, Tensor};

use super::batch::BatchNet;
use super::config::{IMAGE_CHANNELS, IMAGE_SIDE};
use super::model::QNetwork;
use super::weights::Weights;
use crate::agent::action::{ACTION_COUNT, Action};
use crate::agent::hybrid::HybridAgent;
use crate::agent::manager::StopRule;
use crate::agent::obs::{Obs, STACK};
use crate::agent::source::{ActionSource, BatchSource};
use crate::config::WorldConfig;
use crate::ego::sensors::{OBS_LEN, ObsScaling};
use crate::error::{Error, Result};

/// A camera byte as the network reads it, in [0, 1].
pub fn pixel_to_unit(p: u8) -> f32 {
    f32::from(p) * (1.0 / 255.0)
}

/// Index of the largest value (the first on ties).
pub fn argmax(row: &[f32]) -> usize {
    let mut best = 0;
    for (i, &q) in row.iter().enumerate() {
        if q > row[best] {
            best = i;
        }
    }
    best
}

fn forward_error(e: candle_core::Error) -> Error {
    Error::Weights(format!("forward pass: {e}"))
}

impl QNetwork {
    /// Q-values of one observation (its camera stack is required when the network reads
    /// one).
    pub fn q_values(&self, obs: &Obs, device: &Device) -> Result<Vec<f32>> {
        let v = Tensor::from_vec(obs.vector_flat(), (1, STACK, OBS_LEN), device)
            .map_err(forward_error)?;
        let img = match (self.uses_camera(), obs.image.as_deref()) {
            (false, _) => None,
            (true, Some(stack)) => {
                let pixels: Vec<f32> = stack.iter().copied().map(pixel_to_unit).collect();
                let shape = (1, IMAGE_CHANNELS, IMAGE_SIDE, IMAGE_SIDE);
                Some(Tensor::from_vec(pixels, shape, device).map_err(forward_error)?)
            }
            (true, None) => {
                return Err(Error::Weights(
                    "the network reads the camera but the observation has no image".into(),
                ));
            }
        };
        self.forward(img.as_ref(), &v)
            .and_then(|q| q.squeeze(0)?.to_vec1())
            .map_err(forward_error)
    }

    /// The greedy action for one observation.
    pub fn greedy(&self, obs: &Obs, device: &Device) -> Result<Action> {
        Action::try_from_index(argmax(&self.q_values(obs, device)?))
    }
}

/// Greedy actions of a Q-network, one observation at a time (`simulate`, the page, the
/// Python bindings) through the inference kernel ([`BatchNet`]).
#[derive(Debug, Clone)]
pub struct NetworkSource {
    net: BatchNet,
    /// The scaling it was trained with (None: a network made for tests, fed any world's).
    scaling: Option<ObsScaling>,
    /// The decision period it was trained at (None: the world's).
    every: Option<u64>,
    /// The stop-in-red variant it was trained under.
    stop_rule: StopRule,
}

impl NetworkSource {
    pub fn new(net: BatchNet) -> Self {
        Self {
            net,
            scaling: None,
            every: None,
            stop_rule: StopRule::Paper,
        }
    }
}

/// The greedy actions of Q rows.
fn greedy_rows(q: &[[f32; ACTION_COUNT]]) -> Result<Vec<Action>> {
    q.iter()
        .map(|q| Action::try_from_index(argmax(q)))
        .collect()
}

impl ActionSource for NetworkSource {
    fn pick(&mut self, obs: &Obs) -> Result<Action> {
        let q = self.net.q_values(&[obs])?;
        greedy_rows(&q)?
            .first()
            .copied()
            .ok_or_else(|| Error::Weights("forward pass: no Q-values".into()))
    }

    fn uses_camera(&self) -> bool {
        self.net.uses_camera()
    }

    fn trained_scaling(&self) -> Option<ObsScaling> {
        self.scaling
    }

    fn trained_decision_every(&self) -> Option<u64> {
        self.every
    }

    fn trained_stop_rule(&self) -> StopRule {
        self.stop_rule
    }
}

/// Greedy actions of a Q-network for many observations at once, each the action
/// [`NetworkSource`] picks for that observation alone ([`BatchNet`]).
#[derive(Debug, Clone)]
pub struct BatchNetworkSource {
    net: BatchNet,
    scaling: ObsScaling,
    every: u64,
    stop_rule: StopRule,
}

impl BatchSource for BatchNetworkSource {
    fn pick_all(&mut self, obs: &[&Obs]) -> Result<Vec<Action>> {
        greedy_rows(&self.net.q_values(obs)?)
    }

    fn uses_camera(&self) -> bool {
        self.net.uses_camera()
    }

    fn trained_scaling(&self) -> Option<ObsScaling> {
        Some(self.scaling)
    }

    fn trained_decision_every(&self) -> Option<u64> {
        Some(self.every)
    }

    fn trained_stop_rule(&self) -> StopRule {
        self.stop_rule
    }
}

impl Weights {
    /// The network's scaling, checked against worlds configured as `world`: an error when
    /// the network was trained for another world (another signal plan, stop line, speed
    /// limit...), which would feed it wrongly scaled observations.
    pub fn scaling_for(&self, world: &WorldConfig) -> Result<ObsScaling> {
        let scaling = self.manifest.scaling()?;
        scaling.check_fits(&ObsScaling::for_world(world))?;
        Ok(scaling)
    }

    /// A fresh hybrid agent driving with this network in worlds configured as `world`.
    pub fn agent(&self, world: &WorldConfig) -> Result<HybridAgent<NetworkSource>> {
        Ok(HybridAgent::new(NetworkSource {
            scaling: Some(self.scaling_for(world)?),
            every: Some(self.manifest.decision_every),
            stop_rule: self.manifest.stop_rule(),
            ..NetworkSource::new(self.batch.clone())
        }))
    }

    /// The network as the source of many lockstep agents in worlds configured as `world`.
    pub fn batch_source(&self, world: &WorldConfig) -> Result<BatchNetworkSource> {
        Ok(BatchNetworkSource {
            net: self.batch.clone(),
            scaling: self.scaling_for(world)?,
            every: self.manifest.decision_every,
            stop_rule: self.manifest.stop_rule(),
        })
    }
}
