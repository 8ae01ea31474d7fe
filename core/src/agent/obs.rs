//! What the agent sees at a decision ([`Obs`]): the 13-value vector select-stacked into a
//! sequence of [`STACK`] for the LSTM (oldest first), and, when the camera is on, its
//! select-stacked 12x80x80 tensor. [`Observer`] builds it, once per decision.
//!
//! The kept frames are the ones at the agent's decisions: `decision_every` is the paper's
//! N_select, so one frame in every N_select physics steps is kept and the last [`STACK`]
//! kept frames form the observation. An episode's first frame fills the stack.

use crate::camera::{Camera, INPUT_PLANE, Input};
use crate::ego::sensors::{OBS_LEN, ObsScaling, Perception};
use crate::error::Result;
use crate::world::World;

/// N_stack: kept frames per observation.
pub const STACK: usize = 4;
/// Bytes of the stacked camera input, (3 STACK)x80x80.
pub const IMAGE_LEN: usize = STACK * 3 * INPUT_PLANE;

/// What the action source sees at a decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Obs {
    /// The last [`STACK`] scaled observation vectors, oldest first.
    pub vectors: [[f32; OBS_LEN]; STACK],
    /// The camera's select-stacked (3 STACK)x80x80 u8 tensor ([`IMAGE_LEN`] bytes), oldest
    /// frame's planes first, when the camera is on.
    pub image: Option<Box<[u8]>>,
}

impl Obs {
    /// The newest observation vector.
    pub fn latest(&self) -> &[f32; OBS_LEN] {
        &self.vectors[STACK - 1]
    }

    /// The sequence flattened row by row (STACK x OBS_LEN), as a network input.
    pub fn vector_flat(&self) -> Vec<f32> {
        self.vectors.iter().flatten().copied().collect()
    }
}

/// The select-stack of observation vectors.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VectorStack {
    frames: Option<[[f32; OBS_LEN]; STACK]>,
}

impl VectorStack {
    /// Forgets the episode: the next push fills the stack.
    pub fn clear(&mut self) {
        self.frames = None;
    }

    /// Keeps one frame (the newest) and returns the stack.
    pub fn push(&mut self, v: [f32; OBS_LEN]) -> &[[f32; OBS_LEN]; STACK] {
        match &mut self.frames {
            Some(f) => {
                f.rotate_left(1);
                f[STACK - 1] = v;
                f
            }
            frames @ None => frames.insert([v; STACK]),
        }
    }

    /// The stacked frames, or None before the first push.
    pub fn frames(&self) -> Option<[[f32; OBS_LEN]; STACK]> {
        self.frames
    }
}

/// The select-stack of camera inputs.
///
/// Storage is a ring of STACK slots written twice (slot i and slot i + STACK), so the
/// last STACK frames, oldest first, are always one contiguous run: a push copies one
/// frame twice instead of shifting the whole stack.
#[derive(Debug, Clone)]
pub struct ImageStack {
    frames: Box<[u8; 2 * IMAGE_LEN]>,
    /// Ring slot of the newest frame.
    newest: usize,
}

impl Default for ImageStack {
    fn default() -> Self {
        Self {
            frames: Box::new([0; 2 * IMAGE_LEN]),
            newest: STACK - 1,
        }
    }
}

impl ImageStack {
    /// Episode start: every slot holds the first frame.
    pub fn reset(&mut self, input: &Input) {
        for slot in self.frames.chunks_exact_mut(input.len()) {
            slot.copy_from_slice(input);
        }
        self.newest = STACK - 1;
    }

    /// Appends a kept frame, dropping the oldest.
    pub fn push(&mut self, input: &Input) {
        let one = input.len();
        self.newest = (self.newest + 1) % STACK;
        for slot in [self.newest, self.newest + STACK] {
            self.frames[slot * one..(slot + 1) * one].copy_from_slice(input);
        }
    }

    /// The stack, [`IMAGE_LEN`] bytes, oldest frame's planes first.
    pub fn tensor(&self) -> &[u8] {
        let one = 3 * INPUT_PLANE;
        let oldest = self.newest + 1;
        &self.frames[oldest * one..(oldest + STACK) * one]
    }
}

/// Builds the agent's observation once per decision: it owns the decision clock, the
/// scaling, both stacks and the camera. The hybrid agent (evaluation, the page), the
/// training environment and the `camera` command all see the world through one.
#[derive(Debug, Clone)]
pub struct Observer {
    /// The scaling a trained network expects (None: whatever the world's is).
    trained: Option<ObsScaling>,
    /// The decision period a trained network acts at (None: the world's).
    trained_every: Option<u64>,
    /// The world's scaling and decision period, read at the episode's first observation
    /// (None before it).
    episode: Option<(ObsScaling, u64)>,
    /// Physics steps observed in this episode.
    steps: u64,
    vectors: VectorStack,
    camera: Option<(Camera, ImageStack)>,
    obs: Option<Obs>,
}

impl Observer {
    /// An observer scaling as `trained` says (checked against every world it observes) or,
    /// with None, as each world's configuration says; rendering the camera when `camera`.
    pub fn new(trained: Option<ObsScaling>, camera: bool) -> Self {
        Self {
            trained,
            trained_every: None,
            episode: None,
            steps: 0,
            vectors: VectorStack::default(),
            camera: camera.then(|| (Camera::new(), ImageStack::default())),
            obs: None,
        }
    }

    /// Decides every `every` physics steps whatever the world's `ego.decision_every` says
    /// (None: as the world says): a network acts at the period it was trained at.
    pub fn deciding_every(mut self, every: Option<u64>) -> Self {
        self.trained_every = every;
        self
    }

    /// Forgets the episode: the next observation is a first decision.
    pub fn reset(&mut self) {
        self.episode = None;
        self.steps = 0;
        self.vectors.clear();
        self.obs = None;
    }

    /// One physics step with the ego on the road, perceiving `p` in `world`: at the
    /// episode's first step and every `decision_every`-th after it, keeps this step's frame
    /// and returns the observation to decide on; None between decisions. An error when a
    /// trained scaling does not fit the world.
    pub fn observe(&mut self, world: &World, p: &Perception) -> Result<Option<&Obs>> {
        let (_, every) = self.episode(world)?;
        let decides = self.steps.is_multiple_of(every);
        self.steps += 1;
        if !decides {
            return Ok(None);
        }
        self.keep(world, p).map(Some)
    }

    /// The world's scaling and decision period, read (and a trained scaling checked
    /// against it) at the episode's first observation.
    fn episode(&mut self, world: &World) -> Result<(ObsScaling, u64)> {
        if let Some(e) = self.episode {
            return Ok(e);
        }
        let cfg = world.config();
        let scaling = ObsScaling::for_world(cfg);
        if let Some(trained) = &self.trained {
            trained.check_fits(&scaling)?;
        }
        let every = self.trained_every.unwrap_or(cfg.ego.decision_every as u64);
        let e = (scaling, every);
        self.episode = Some(e);
        Ok(e)
    }

    /// Keeps this step's frame outside the clock: the state an episode ends in.
    pub fn keep(&mut self, world: &World, p: &Perception) -> Result<&Obs> {
        let first = self.obs.is_none();
        let (scaling, _) = self.episode(world)?;
        let vectors = *self.vectors.push(scaling.apply(p));
        let image = match &mut self.camera {
            Some((camera, stack)) => {
                let input = camera.capture(world)?;
                if first {
                    stack.reset(input);
                } else {
                    stack.push(input);
                }
                Some(stack.tensor())
            }
            None => None,
        };
        let obs = match self.obs.take() {
            Some(mut obs) => {
                obs.vectors = vectors;
                if let (Some(dst), Some(src)) = (obs.image.as_deref_mut(), image) {
                    dst.copy_from_slice(src);
                }
                obs
            }
            None => Obs {
                vectors,
                image: image.map(Box::from),
            },
        };
        Ok(self.obs.insert(obs))
    }

    /// The observation of the latest decision (None before the episode's first).
    pub fn obs(&self) -> Option<&Obs> {
        self.obs.as_ref()
    }

    /// The camera, when on: its newest kept frame ([`Camera::input`]) is what a replay
    /// memory stores once and shares between overlapping stacks.
    pub fn camera(&self) -> Option<&Camera> {
        self.camera.as_ref().map(|(c, _)| c)
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::config::WorldConfig;
    use crate::ego::sensors::perceive;
    use crate::world::EgoCommand;

    fn frame(x: f32) -> [f32; OBS_LEN] {
        [x; OBS_LEN]
    }

    #[test]
    fn the_first_frame_fills_the_stack_then_frames_shift_oldest_first() {
        let mut s = VectorStack::default();
        assert_eq!(s.frames(), None);
        s.push(frame(1.0));
        assert_eq!(s.frames().unwrap(), [frame(1.0); STACK]);
        s.push(frame(2.0));
        s.push(frame(3.0));
        assert_eq!(
            s.frames().unwrap(),
            [frame(1.0), frame(1.0), frame(2.0), frame(3.0)]
        );
        s.push(frame(4.0));
        let obs = Obs {
            vectors: *s.push(frame(5.0)),
            image: None,
        };
        assert_eq!(
            obs.vectors,
            [frame(2.0), frame(3.0), frame(4.0), frame(5.0)]
        );
        assert_eq!(obs.latest(), &frame(5.0));
        assert_eq!(obs.vector_flat().len(), STACK * OBS_LEN);
        assert_eq!(obs.vector_flat()[OBS_LEN], 3.0);
        s.clear();
        s.push(frame(9.0));
        assert_eq!(s.frames().unwrap(), [frame(9.0); STACK]);
    }

    #[test]
    fn the_image_stack_keeps_the_last_frames_oldest_first() {
        let input = |x: u8| -> Input { [x; 3 * INPUT_PLANE] };
        let mut s = ImageStack::default();
        s.reset(&input(1));
        assert!(s.tensor().iter().all(|&b| b == 1));
        for x in 2..=6 {
            s.push(&input(x));
        }
        let planes: Vec<u8> = s
            .tensor()
            .chunks_exact(3 * INPUT_PLANE)
            .map(|f| f[0])
            .collect();
        assert_eq!(planes, [3, 4, 5, 6]);
        assert_eq!(s.tensor().len(), IMAGE_LEN);
    }

    #[test]
    fn the_observer_starts_full_and_keeps_one_frame_per_decision() {
        let cfg = WorldConfig::default();
        let scenario: crate::Scenario = "C30S20".parse().expect("valid");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut world = World::new(&cfg, Some(scenario.entry()), &mut rng).expect("world");
        while world.ego_vehicle().is_none() {
            world.step(&EgoCommand::default());
        }
        let drive = EgoCommand {
            accel: 1.0,
            ..EgoCommand::default()
        };
        let mut observer = Observer::new(None, true);
        let p = perceive(&world).expect("ego on the road");
        let obs = observer
            .observe(&world, &p)
            .unwrap()
            .expect("a first decision");
        let one = 3 * INPUT_PLANE;
        let image = obs.image.as_deref().expect("camera on");
        assert!(image.chunks_exact(one).all(|f| f == &image[..one]));
        assert_eq!(obs.vectors, [obs.vectors[0]; STACK]);
        let first = image[..one].to_vec();
        let mut kept = 0;
        for _ in 0..4 * cfg.ego.decision_every {
            let p = perceive(&world).expect("ego on the road");
            kept += usize::from(observer.observe(&world, &p).unwrap().is_some());
            world.step(&drive);
        }
        assert_eq!(kept, 4);
        let camera = observer.camera().unwrap();
        assert_eq!(camera.rendered(), 5, "only kept frames are rendered");
        let obs = observer.obs().unwrap();
        let image = obs.image.as_deref().unwrap();
        // The newest frame is last and the first frame has been pushed out.
        assert_eq!(&image[3 * one..], &camera.input()[..]);
        assert_ne!(&image[..one], &first[..]);
        let speeds: Vec<f32> = obs.vectors.iter().map(|o| o[10]).collect();
        assert!(speeds.windows(2).all(|w| w[0] < w[1]), "{speeds:?}");
    }

    #[test]
    fn a_network_scaled_for_another_world_is_refused_at_its_first_observation() {
        let mut cfg = WorldConfig::default();
        let trained = ObsScaling::for_world(&cfg);
        cfg.signal.green = 25.0;
        let scenario: crate::Scenario = "C30S20".parse().expect("valid");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut world = World::new(&cfg, Some(scenario.entry()), &mut rng).expect("world");
        while world.ego_vehicle().is_none() {
            world.step(&EgoCommand::default());
        }
        let p = perceive(&world).unwrap();
        let err = Observer::new(Some(trained), false)
            .observe(&world, &p)
            .unwrap_err();
        assert!(err.to_string().contains("another world"), "{err}");
        assert!(Observer::new(None, false).observe(&world, &p).is_ok());
    }
}
