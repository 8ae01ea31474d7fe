//! The training loop: the environment (with the camera when the network reads it),
//! epsilon-greedy actions, the replay memory and the learner, one decision at a time.

use anyhow::{Context, Result, bail};
use candle_core::Device;
use ecodrive_core::agent::{ACTION_COUNT, Action, Env, Mode, Obs, STACK};
use ecodrive_core::baselines::graph::GraphParams;
use ecodrive_core::baselines::{GraphPolicy, IdmPolicy, OraclePolicy};
use ecodrive_core::ego::sensors::OBS_LEN;
use ecodrive_core::policy::Policy;
use ecodrive_core::world::DT;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::{Teacher, TrainConfig};
use super::learner::{Batch, IMAGE_LEN, Learner};
use super::replay::{Replay, Transition};

/// The traffic seed of training episode `episode` of a run seeded `seed`: far from the
/// evaluation's small seeds, so training never sees the test traffic.
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    10_000_000 + seed.wrapping_mul(1_000_000) + episode
}

/// One finished training journey, as the CSV log and the curves show it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Journey {
    pub episode: u64,
    /// Training step at the journey's end.
    pub step: u64,
    pub scenario: String,
    pub epsilon: f64,
    pub avg_speed_kph: f64,
    pub energy_kj: f64,
    pub gp_sum: f64,
    pub lane_changes: u32,
    pub ret: f64,
    pub travel_time_s: f64,
    pub completed: bool,
    pub collisions: u32,
    pub red_light: u32,
    /// A baseline drove it (a demonstration), not the learner.
    #[serde(default)]
    pub demo: bool,
    /// Its drawn demand, veh/h per lane (`TrainConfig::demand`); None: the world's.
    #[serde(default)]
    pub demand_vph: Option<f64>,
    /// Seconds each of the decision manager's rules drove instead of the learned action,
    /// in [`RULES`] order (zero in logs written before they were counted).
    #[serde(default)]
    pub rule_s: [f64; RULES.len()],
}

/// The manager's modes other than the learned one, in the journey log's column order.
pub const RULES: [Mode; 4] = [
    Mode::Emergency,
    Mode::StopInRed,
    Mode::StartInGreen,
    Mode::QueueStart,
];

/// The running episode: enough to re-simulate it exactly on resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    pub seed: u64,
    pub actions: Vec<u8>,
    /// Replay frame ids of the current camera stack, oldest first.
    pub frames: [u64; STACK],
    pub ret: f64,
    pub gp: f64,
    pub v_sum: f64,
    /// The last decisions' one-step transitions not yet stored (fewer than `n_step`): each
    /// is stored as an n-step transition once the decisions after it are known.
    #[serde(default)]
    pub pending: Vec<Transition>,
    /// A baseline drives it (`TrainConfig::demo`); its actions are the baseline's.
    #[serde(default)]
    pub demo: bool,
    /// Physics steps driven by each mode so far, indexed by [`Mode::index`].
    #[serde(default)]
    pub mode_steps: [u32; Mode::ALL.len()],
}

/// Whether training episode `episode_seed` is a demonstration, for a run whose `demo`
/// share is `share`: a draw from stream 4 of ChaCha8 seeded with the episode's seed (the
/// traffic and the entry use streams 0 and 1), so it is the same on resume and does not
/// move the exploration's random numbers.
pub fn is_demo(episode_seed: u64, share: f64) -> bool {
    drawn(episode_seed, share, 4)
}

/// Whether the teacher watches learner episode `episode_seed`, for a run whose `dagger`
/// share is `share`: as [`is_demo`], from stream 5.
pub fn is_watched(episode_seed: u64, share: f64) -> bool {
    drawn(episode_seed, share, 5)
}

fn drawn(episode_seed: u64, share: f64, stream: u64) -> bool {
    let mut rng = ChaCha8Rng::seed_from_u64(episode_seed);
    rng.set_stream(stream);
    share > 0.0 && rng.random::<f64>() < share
}

pub struct Trainer {
    pub cfg: TrainConfig,
    pub seed: u64,
    pub(super) env: Env,
    pub(super) learner: Learner,
    pub(super) replay: Replay,
    pub(super) explore: ChaCha8Rng,
    pub(super) sampler: ChaCha8Rng,
    pub step: u64,
    pub episodes: u64,
    pub(super) ep: Episode,
    /// The observation of the pending decision.
    pub(super) obs: Obs,
    pub journeys: Vec<Journey>,
    pub last_loss: Option<f32>,
    /// The baseline driving the running episode, when it is a demonstration, or watching
    /// it (DAgger).
    teacher: Option<Box<dyn Policy>>,
}

impl Trainer {
    /// A fresh run: seeded networks, empty replay, first episode started.
    pub fn new(cfg: TrainConfig, seed: u64, device: &Device) -> Result<Self> {
        let learner = Learner::new(&cfg.net, cfg.learn, seed, device)?;
        let mut t = Self::parts(cfg, seed, learner)?;
        t.start_episode()?;
        Ok(t)
    }

    /// Everything but the episode (shared with resume).
    pub(super) fn parts(cfg: TrainConfig, seed: u64, learner: Learner) -> Result<Self> {
        let env = Env::new(cfg.env())?;
        let stream = |s| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(s);
            r
        };
        Ok(Self {
            replay: Replay::new(cfg.replay, cfg.alpha),
            cfg,
            seed,
            env,
            learner,
            explore: stream(2),
            sampler: stream(3),
            step: 0,
            episodes: 0,
            ep: Episode {
                seed: 0,
                actions: Vec::new(),
                frames: [0; STACK],
                ret: 0.0,
                gp: 0.0,
                v_sum: 0.0,
                pending: Vec::new(),
                demo: false,
                mode_steps: [0; Mode::ALL.len()],
            },
            obs: Obs {
                vectors: [[0.0; OBS_LEN]; STACK],
                image: None,
            },
            journeys: Vec::new(),
            last_loss: None,
            teacher: None,
        })
    }

    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    #[cfg(test)]
    pub fn replay(&self) -> &Replay {
        &self.replay
    }

    pub fn done(&self) -> bool {
        self.step >= self.cfg.steps
    }

    fn start_episode(&mut self) -> Result<()> {
        let seed = episode_seed(self.seed, self.episodes);
        let demo = is_demo(seed, self.cfg.demo);
        self.obs = self.env.reset(seed, None)?;
        let frames = match self.env.camera() {
            Some(cam) => [self.replay.push_frame(cam.input()); STACK],
            None => [0; STACK],
        };
        self.ep = Episode {
            seed,
            actions: Vec::new(),
            frames,
            ret: 0.0,
            gp: 0.0,
            v_sum: 0.0,
            pending: Vec::new(),
            demo,
            mode_steps: [0; Mode::ALL.len()],
        };
        self.teacher = self.teacher_for(demo || self.watched())?;
        Ok(())
    }

    /// Whether the teacher watches the running episode, labelling the learner's decisions
    /// (`TrainConfig::dagger`; a demonstration is the teacher's own).
    pub(super) fn watched(&self) -> bool {
        !self.ep.demo && is_watched(self.ep.seed, self.cfg.dagger)
    }

    /// A fresh baseline for a demonstrated or watched episode.
    fn teacher_for(&self, taught: bool) -> Result<Option<Box<dyn Policy>>> {
        if !taught {
            return Ok(None);
        }
        let world = &self.env.config().world;
        let params = GraphParams {
            time_weight: self
                .cfg
                .demo_price
                .unwrap_or(GraphParams::default().time_weight),
            ..GraphParams::default()
        };
        Ok(Some(match self.cfg.demo_driver {
            Teacher::Graph => Box::new(GraphPolicy::with_params(world, &params)?),
            Teacher::Idm => Box::new(IdmPolicy::new()),
            Teacher::Oracle => Box::new(OraclePolicy::with_params(world, &params)?),
        }))
    }

    /// Re-runs the current episode's recorded actions (resume): the environment and its
    /// camera end exactly where they were; no frames are stored again.
    pub(super) fn replay_episode(&mut self) -> Result<()> {
        self.teacher = self.teacher_for(self.ep.demo || self.watched())?;
        self.obs = self.env.reset(self.ep.seed, None)?;
        for k in 0..self.ep.actions.len() {
            let a = self.ep.actions[k];
            // The baseline sees every decision again, so it continues where it was (a
            // watching one's labels are in the pending transitions).
            if self.teacher.is_some() {
                let taught = self.demonstrate()?;
                if self.ep.demo && taught != usize::from(a) {
                    bail!(
                        "the checkpoint's demonstration does not match its re-simulated baseline"
                    );
                }
            }
            self.obs = self.env.step(usize::from(a))?.obs;
        }
        if let Some(image) = &self.obs.image {
            let stored = self.replay.stack_bytes(&self.ep.frames);
            if stored.as_deref() != Some(&image[..]) {
                bail!("the checkpoint's camera frames do not match the re-simulated episode");
            }
        }
        Ok(())
    }

    fn choose(&mut self) -> Result<usize> {
        if self.ep.demo {
            return self.demonstrate();
        }
        let eps = self.cfg.epsilon(self.step);
        if self.explore.random::<f64>() < eps {
            return Ok(self.explore.random_range(0..ACTION_COUNT));
        }
        self.learner.greedy(&self.obs)
    }

    /// The teaching baseline's action for the pending decision: the nearest to its
    /// command at the decision's first physics step.
    fn demonstrate(&mut self) -> Result<usize> {
        let (Some(teacher), Some(world)) = (self.teacher.as_mut(), self.env.world()) else {
            bail!("no teacher is running");
        };
        let cmd = teacher.act(world)?;
        Ok(Action::nearest(&cmd, world.config().ego.max_accel).index())
    }

    /// The shaping's potential at the current state: the earliest crossing, read only when
    /// the run is shaped (0 otherwise, which the weight 0 multiplies anyway).
    fn potential(&self) -> f64 {
        if self.cfg.shaping > 0.0 {
            self.env.crossing_eta()
        } else {
            0.0
        }
    }

    /// One decision: act, store, maybe learn. Returns the journey when an episode ended.
    pub fn step_once(&mut self) -> Result<Option<Journey>> {
        // A teacher outside a demonstration is a watching one.
        let expert = if self.teacher.is_some() && !self.ep.demo {
            Some(self.demonstrate()? as u8)
        } else {
            None
        };
        let action = self.choose()?;
        let eta = self.potential();
        let s = self.env.step(action)?;
        let eta_next = if s.terminated { 0.0 } else { self.potential() };
        let shaped = s.reward + self.cfg.shaping * (eta - self.cfg.learn.gamma * eta_next);
        let before = self.ep.frames;
        // After the exit the ego is off the road and no frame was kept: the next state is
        // terminal and its stack is never read.
        let on_road = self.env.world().is_some_and(|w| w.ego_vehicle().is_some());
        if let Some(cam) = self.env.camera()
            && on_road
        {
            let id = self.replay.push_frame(cam.input());
            self.ep.frames.rotate_left(1);
            self.ep.frames[STACK - 1] = id;
        }
        let done = s.terminated || s.truncated;
        self.ep.pending.push(Transition {
            frames: before,
            next_frames: self.ep.frames,
            vectors: self.obs.vectors,
            next_vectors: s.obs.vectors,
            action: action as u8,
            reward: shaped as f32,
            terminal: s.terminated,
            steps: 1,
            demo: self.ep.demo,
            expert,
        });
        self.store(done);
        self.ep.actions.push(action as u8);
        self.ep.ret += s.reward;
        self.ep.gp += s.info.terms.gp;
        self.ep.v_sum += s.info.speed;
        for (total, n) in self.ep.mode_steps.iter_mut().zip(s.info.mode_steps) {
            *total += n;
        }
        self.step += 1;
        self.learn()?;
        let m = s.info.metrics;
        self.obs = s.obs;
        if !done {
            return Ok(None);
        }
        let n = self.ep.actions.len().max(1) as f64;
        let journey = Journey {
            episode: self.episodes,
            step: self.step,
            scenario: self
                .env
                .scenario()
                .map(|c| format!("C{:.1}S{:.1}", c.cycle_second, c.speed_kph))
                .unwrap_or_default(),
            epsilon: self.cfg.epsilon(self.step),
            avg_speed_kph: self.ep.v_sum / n * 3.6,
            energy_kj: m.energy_kj,
            gp_sum: self.ep.gp,
            lane_changes: m.lane_changes,
            ret: self.ep.ret,
            travel_time_s: m.travel_time_s,
            completed: m.completed,
            collisions: m.collisions,
            red_light: m.red_light_violations,
            demo: self.ep.demo,
            demand_vph: self.env.demand(),
            rule_s: RULES.map(|m| f64::from(self.ep.mode_steps[m.index()]) * DT),
        };
        self.journeys.push(journey.clone());
        self.episodes += 1;
        self.start_episode()?;
        Ok(Some(journey))
    }

    /// Stores the pending decisions whose n-step returns are complete: the oldest once
    /// `n_step` are pending, all of them (with shorter returns) when the episode is `done`.
    fn store(&mut self, done: bool) {
        let n = self.cfg.n_step;
        while self.ep.pending.len() >= n || (done && !self.ep.pending.is_empty()) {
            let k = self.ep.pending.len().min(n);
            let t = Transition::n_step(&self.ep.pending[..k], self.cfg.learn.gamma);
            self.ep.pending.remove(0);
            // The oldest frame the running episode still needs: the oldest pending
            // decision's, else its current stack's.
            let keep = self
                .ep
                .pending
                .first()
                .map_or(self.ep.frames[0], |p| p.frames[0]);
            self.replay.push(t, keep);
        }
    }

    fn learn(&mut self) -> Result<()> {
        if self.cfg.learns_at(self.step) && self.replay.len() >= self.cfg.batch {
            let beta = self.cfg.beta(self.step);
            let sample = self.replay.sample(self.cfg.batch, beta, &mut self.sampler);
            let batch = self.batch(&sample.slots, sample.weights)?;
            self.learner.set_lr(self.cfg.lr(self.step));
            let u = self
                .learner
                .update(&batch)
                .with_context(|| format!("training stopped at step {}", self.step))?;
            self.replay.update(&sample.slots, &u.td);
            self.last_loss = Some(u.loss);
        }
        if self.step >= self.cfg.observe && self.step.is_multiple_of(self.cfg.target_every) {
            self.learner.sync_target()?;
        }
        Ok(())
    }

    /// The learner's batch for these replay slots.
    pub fn batch(&self, slots: &[usize], weights: Vec<f32>) -> Result<Batch> {
        let n = slots.len();
        let camera = self.env.camera().is_some();
        let img = if camera { n * IMAGE_LEN } else { 0 };
        let mut b = Batch {
            images: vec![0; img],
            next_images: vec![0; img],
            vectors: Vec::with_capacity(n * STACK * OBS_LEN),
            next_vectors: Vec::with_capacity(n * STACK * OBS_LEN),
            actions: Vec::with_capacity(n),
            rewards: Vec::with_capacity(n),
            not_done: Vec::with_capacity(n),
            weights,
            demo: Vec::with_capacity(n),
            labels: Vec::with_capacity(n),
        };
        let gamma = self.cfg.learn.gamma;
        for (k, &slot) in slots.iter().enumerate() {
            let t = self.replay.get(slot);
            if camera {
                let r = k * IMAGE_LEN..(k + 1) * IMAGE_LEN;
                self.replay
                    .stack_into(&t.frames, &mut b.images[r.clone()])?;
                if !t.terminal {
                    self.replay
                        .stack_into(&t.next_frames, &mut b.next_images[r])?;
                }
            }
            b.vectors.extend(t.vectors.iter().flatten());
            b.next_vectors.extend(t.next_vectors.iter().flatten());
            b.actions.push(u32::from(t.action));
            b.rewards.push(t.reward);
            b.demo.push(if t.demo || t.expert.is_some() {
                1.0
            } else {
                0.0
            });
            b.labels.push(u32::from(t.expert.unwrap_or(t.action)));
            // The learner bootstraps with gamma * not_done: an n-step return's gamma^n.
            b.not_done.push(if t.terminal {
                0.0
            } else {
                gamma.powi(i32::from(t.steps) - 1) as f32
            });
        }
        Ok(b)
    }
}
