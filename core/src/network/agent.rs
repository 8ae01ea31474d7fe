//! The trained network as the hybrid agent's action source, and the hybrid agent with its
//! camera as a [`Policy`] (evaluation and the page).

use candle_core::{Device, Tensor};

use super::config::{IMAGE_CHANNELS, IMAGE_SIDE};
use super::model::QNetwork;
use crate::agent::action::Action;
use crate::agent::hybrid::HybridAgent;
use crate::agent::obs::{Obs, STACK};
use crate::agent::source::ActionSource;
use crate::camera::Camera;
use crate::ego::sensors::{OBS_LEN, perceive};
use crate::policy::Policy;
use crate::world::{EgoCommand, World};

/// A camera stack (u8, 12x80x80) as the network's input, f32 in [0, 1].
pub fn stack_to_f32(stack: &[u8]) -> Vec<f32> {
    stack
        .iter()
        .map(|&p| f32::from(p) * (1.0 / 255.0))
        .collect()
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

/// Greedy actions of a Q-network. The camera stack of the current decision is handed in
/// with [`NetworkSource::set_image`] (the observation carries only the vectors).
#[derive(Debug, Clone)]
pub struct NetworkSource {
    net: QNetwork,
    device: Device,
    image: Vec<f32>,
    /// Decisions where the forward pass failed and the source held the speed instead.
    pub failures: u64,
}

impl NetworkSource {
    pub fn new(net: QNetwork, device: Device) -> Self {
        Self {
            net,
            device,
            image: Vec::new(),
            failures: 0,
        }
    }

    pub fn uses_camera(&self) -> bool {
        self.net.uses_camera()
    }

    pub fn set_image(&mut self, stack: &[u8]) {
        self.image = stack_to_f32(stack);
    }

    /// Q-values of one observation.
    pub fn q_values(&self, vectors: &[[f32; OBS_LEN]; STACK]) -> candle_core::Result<Vec<f32>> {
        let flat: Vec<f32> = vectors.iter().flatten().copied().collect();
        let v = Tensor::from_vec(flat, (1, STACK, OBS_LEN), &self.device)?;
        let img = if self.uses_camera() {
            let shape = (1, IMAGE_CHANNELS, IMAGE_SIDE, IMAGE_SIDE);
            Some(Tensor::from_slice(&self.image, shape, &self.device)?)
        } else {
            None
        };
        self.net.forward(img.as_ref(), &v)?.squeeze(0)?.to_vec1()
    }
}

impl ActionSource for NetworkSource {
    fn pick(&mut self, obs: &Obs) -> Action {
        match self.q_values(&obs.vectors) {
            Ok(q) => Action::from_index(argmax(&q)).unwrap_or(Action::KEEP),
            Err(_) => {
                self.failures += 1;
                Action::KEEP
            }
        }
    }
}

/// The hybrid agent driven by a trained network, with the ego's camera: the camera keeps
/// a frame at exactly the physics steps where the agent decides, as in training.
#[derive(Debug, Clone)]
pub struct NetworkAgent {
    agent: HybridAgent<NetworkSource>,
    camera: Option<Camera>,
    /// Physics steps with the ego on the road (the agent's own count).
    steps: u64,
}

impl NetworkAgent {
    pub fn new(source: NetworkSource, decision_every: usize) -> Self {
        let camera = source.uses_camera().then(|| Camera::new(decision_every));
        Self {
            agent: HybridAgent::new(source),
            camera,
            steps: 0,
        }
    }

    pub fn agent(&self) -> &HybridAgent<NetworkSource> {
        &self.agent
    }
}

impl Policy for NetworkAgent {
    fn name(&self) -> &'static str {
        "hrl"
    }

    fn act(&mut self, world: &World) -> EgoCommand {
        if perceive(world).is_none() {
            return EgoCommand::default();
        }
        let every = world.config().ego.decision_every.max(1) as u64;
        if let Some(cam) = self.camera.as_mut()
            && self.steps.is_multiple_of(every)
        {
            let kept = if self.steps == 0 {
                cam.reset(world)
            } else {
                cam.keep(world)
            };
            if kept.is_ok() {
                self.agent.source_mut().set_image(cam.tensor());
            }
        }
        self.steps += 1;
        self.agent.act(world)
    }
}
