//! The camera as the agent uses it: render only the kept frames (one every N_select
//! physics steps, the agent's decision period), resize, and select-stack.

use super::preprocess::{FrameStack, INPUT_PLANE, Input, Sequence, resize};
use super::{Frame, Renderer, Scene};
use crate::config::RoadConfig;
use crate::ego::sensors::{OBS_LEN, perceive};
use crate::error::{Error, Result};
use crate::world::{Phase, World};

/// Renderer, scene and stack of one ego's camera.
#[derive(Debug, Clone)]
pub struct Camera {
    renderer: Renderer,
    scene: Scene,
    input: Box<Input>,
    stack: FrameStack,
    select: usize,
    /// Physics steps since the last kept frame.
    since: usize,
    rendered: u64,
}

impl Camera {
    /// A camera keeping one frame every `select` physics steps (the world config's
    /// `ego.decision_every`, the paper's N_select = 4); 0 counts as 1.
    pub fn new(select: usize) -> Self {
        Self {
            renderer: Renderer::new(),
            scene: Scene::new(&RoadConfig::default(), 0.0, 0, Phase::Green),
            input: Box::new([0; 3 * INPUT_PLANE]),
            stack: FrameStack::new(),
            select: select.max(1),
            since: 0,
            rendered: 0,
        }
    }

    /// Episode start: renders the first frame and fills the stack with it.
    pub fn reset(&mut self, world: &World) -> Result<()> {
        let obs = self.capture(world)?;
        self.stack.reset(&self.input, obs);
        self.since = 0;
        Ok(())
    }

    /// Call after every physics step: every `select`-th call renders and stacks a frame
    /// (returns true); the others render nothing.
    pub fn step(&mut self, world: &World) -> Result<bool> {
        self.since += 1;
        if self.since < self.select {
            return Ok(false);
        }
        self.keep(world)?;
        Ok(true)
    }

    /// Renders and stacks a frame now.
    pub fn keep(&mut self, world: &World) -> Result<()> {
        let obs = self.capture(world)?;
        self.stack.push(&self.input, obs);
        self.since = 0;
        Ok(())
    }

    fn capture(&mut self, world: &World) -> Result<[f32; OBS_LEN]> {
        let p = perceive(world).ok_or(Error::NoEgo)?;
        self.scene.update(world)?;
        resize(self.renderer.render(&self.scene), &mut self.input);
        self.rendered += 1;
        Ok(p.vector())
    }

    /// The stacked frames, (3 N_STACK)x80x80 u8, oldest first.
    pub fn tensor(&self) -> &[u8] {
        self.stack.tensor()
    }
    /// The stacked observation vectors, N_STACK x 13, oldest first.
    pub fn sequence(&self) -> Sequence {
        self.stack.sequence()
    }
    /// The last kept frame at full size.
    pub fn frame(&self) -> &Frame {
        self.renderer.frame()
    }
    /// The last kept frame resized, 3x80x80.
    pub fn input(&self) -> &Input {
        &self.input
    }
    /// Frames rendered since this camera was made.
    pub fn rendered(&self) -> u64 {
        self.rendered
    }
    /// The scene of the last kept frame.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
}
