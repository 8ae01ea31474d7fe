//! The camera as the agent uses it: render a frame of the world and resize it to the
//! network's 3x80x80 input. It renders only when asked: the agent's
//! [`Observer`](crate::agent::obs::Observer) asks at its decisions and stacks the inputs.

use super::preprocess::{INPUT_PLANE, Input, resize};
use super::{Frame, Renderer, Scene};
use crate::config::RoadConfig;
use crate::error::Result;
use crate::world::{Phase, World};

/// Renderer, scene and resized input of one ego's camera.
#[derive(Debug, Clone)]
pub struct Camera {
    renderer: Renderer,
    scene: Scene,
    input: Box<Input>,
    rendered: u64,
}

impl Default for Camera {
    fn default() -> Self {
        Self::new()
    }
}

impl Camera {
    pub fn new() -> Self {
        Self {
            renderer: Renderer::new(),
            scene: Scene::new(&RoadConfig::default(), 0.0, 0, Phase::Green),
            input: Box::new([0; 3 * INPUT_PLANE]),
            rendered: 0,
        }
    }

    /// Renders the world from the ego's seat now and returns the resized frame; an error
    /// when the ego is not on the road.
    pub fn capture(&mut self, world: &World) -> Result<&Input> {
        self.scene.update(world)?;
        resize(self.renderer.render(&self.scene), &mut self.input);
        self.rendered += 1;
        Ok(&self.input)
    }

    /// The last captured frame at full size.
    pub fn frame(&self) -> &Frame {
        self.renderer.frame()
    }
    /// The last captured frame resized, 3x80x80.
    pub fn input(&self) -> &Input {
        &self.input
    }
    /// Frames rendered since this camera was made.
    pub fn rendered(&self) -> u64 {
        self.rendered
    }
    /// The scene of the last captured frame.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
}
