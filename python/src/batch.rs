//! n training environments stepped together: `ecodrive.IntersectionEnv` is a batch of one,
//! `ecodrive.VectorEnv` a batch of n. One call steps (or resets) every environment, in
//! parallel on all cores with the GIL released, and returns one flat buffer per field, so
//! Python sees batched numpy arrays and no per-environment objects.

use ecodrive_core::agent::{Env, EnvConfig, Mode, Step};
use ecodrive_core::baselines::{GraphPolicy, IdmPolicy};
use ecodrive_core::camera::Camera;
use ecodrive_core::world::{DT, RunMetrics};
use ecodrive_core::{Error, Policy, Result, Scenario};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyTuple};
use rayon::prelude::*;

use crate::{py_err, py_err_at};

/// The info columns, in the order of each row of the info buffer, with the kind Python
/// gives them: `f` float, `i` integer, `b` bool. Reward terms are unweighted (the reward is
/// their weighted total); the run's measures are the run so far.
pub const INFO_KEYS: [(&str, &str); 31] = [
    ("reward_velocity", "f"),
    ("reward_energy", "f"),
    ("reward_time", "f"),
    ("reward_lanechange", "f"),
    ("reward_danger", "f"),
    ("reward_gp", "f"),
    ("reward_hold", "f"),
    ("reward_stand", "f"),
    ("energy_kj", "f"),
    ("energy_regen_kj", "f"),
    ("travel_time_s", "f"),
    ("stops", "i"),
    ("stopped_s", "f"),
    ("lane_changes", "i"),
    ("collisions", "i"),
    ("red_light_entries", "i"),
    ("completed", "b"),
    ("exit_speed_kph", "f"),
    ("exit_debt_kj", "f"),
    ("exit_debt_s", "f"),
    ("speed", "f"),
    ("overridden", "b"),
    ("collided", "b"),
    ("lane_change_started", "b"),
    ("action", "i"),
    ("physics_steps", "i"),
    ("rule_steps", "i"),
    ("entry_s", "f"),
    ("entry_speed_kph", "f"),
    ("entry_delay_s", "f"),
    ("crossing_eta_s", "f"),
];
const INFO_LEN: usize = INFO_KEYS.len();

/// A baseline driving decisions through [`Env::step_policy`].
#[derive(Clone)]
enum Baseline {
    Idm(IdmPolicy),
    Graph(Box<GraphPolicy>),
}

impl Baseline {
    fn policy(&mut self) -> &mut dyn Policy {
        match self {
            Baseline::Idm(p) => p,
            Baseline::Graph(p) => p.as_mut(),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Baseline::Idm(_) => "idm",
            Baseline::Graph(_) => "graph",
        }
    }
}

/// What one environment does in a batch call.
#[derive(Clone, Copy)]
enum Job {
    /// A decision with this action.
    Act(usize),
    /// A decision driven by the batch's baseline.
    Baseline,
    /// A new episode with this traffic seed (Gymnasium's next-step autoreset).
    Reset(u64),
    /// Nothing: the environment is only read back.
    Keep,
}

/// One environment of the batch.
struct Slot {
    env: Env,
    /// The entry of every episode (None: a random entry per episode).
    scenario: Option<Scenario>,
    /// The baseline driving `Job::Baseline` decisions, fresh at each reset.
    baseline: Option<Baseline>,
    /// Renders `render()` frames (built at the first one).
    render: Option<Camera>,
    /// The last call's reward, flags and info row.
    reward: f64,
    terminated: bool,
    truncated: bool,
    info: [f64; INFO_LEN],
}

impl Slot {
    fn run(&mut self, job: Job, proto: Option<&Baseline>) -> Result<()> {
        match job {
            Job::Reset(seed) => self.reset(seed),
            Job::Keep => Ok(()),
            Job::Act(a) => {
                let step = self.env.step(a)?;
                self.record(&step);
                Ok(())
            }
            Job::Baseline => {
                let base = match (&mut self.baseline, proto) {
                    (Some(b), _) => b,
                    (slot @ None, Some(p)) => slot.insert(p.clone()),
                    (None, None) => return Err(Error::Env("no baseline chosen".into())),
                };
                let step = self.env.step_policy(base.policy())?;
                self.record(&step);
                Ok(())
            }
        }
    }

    fn reset(&mut self, seed: u64) -> Result<()> {
        self.env.reset(seed, self.scenario)?;
        self.baseline = None;
        let world = self
            .env
            .world()
            .ok_or_else(|| Error::Env("no world".into()))?;
        let run = world
            .ego_run()
            .ok_or_else(|| Error::Env("the ego never entered".into()))?;
        let m = run.metrics();
        let entry = self.env.scenario().unwrap_or(Scenario::new(0.0, 0.0));
        self.reward = 0.0;
        self.terminated = false;
        self.truncated = false;
        self.info = [0.0; INFO_LEN];
        self.info[RUN].copy_from_slice(&run_values(&m));
        self.info[RUN.end] = run.entry_speed;
        // No decision yet: no action.
        self.info[18] = -1.0;
        let delay_s = world.ego_entry_delay() as f64 * DT;
        self.info[ENTRY].copy_from_slice(&[entry.cycle_second, entry.speed_kph, delay_s]);
        self.info[ETA] = self.env.crossing_eta();
        Ok(())
    }

    fn record(&mut self, s: &Step) {
        let (t, i) = (&s.info.terms, &s.info);
        self.reward = s.reward;
        self.terminated = s.terminated;
        self.truncated = s.truncated;
        let rule_steps = i.physics_steps as u32 - i.steps_in(Mode::Learned);
        self.info[..RUN.start].copy_from_slice(&[
            t.velocity,
            t.energy,
            t.time,
            t.lanechange,
            t.danger,
            t.gp,
            t.hold,
            t.stand,
        ]);
        self.info[RUN].copy_from_slice(&run_values(&i.metrics));
        let decision = [
            i.speed,
            flag(i.overridden),
            flag(i.collided),
            flag(i.lane_change_started),
            i.action.index() as f64,
            i.physics_steps as f64,
            f64::from(rule_steps),
        ];
        self.info[RUN.end..ENTRY.start].copy_from_slice(&decision);
        self.info[ETA] = self.env.crossing_eta();
    }
}

/// Where the run's measures and the entry sit in an info row (see [`INFO_KEYS`]).
const RUN: std::ops::Range<usize> = 8..20;
const ENTRY: std::ops::Range<usize> = 27..30;
/// The earliest crossing from the state the call ends in ([`Env::crossing_eta`]).
const ETA: usize = 30;

fn flag(b: bool) -> f64 {
    f64::from(u8::from(b))
}

/// The run's measures in info order: energy (truncated, regen), travel time, stops, seconds
/// stood, lane changes, collisions, red-light entries, completed, exit speed and exit debt.
fn run_values(m: &RunMetrics) -> [f64; 12] {
    [
        m.energy_kj,
        m.energy_regen_kj,
        m.travel_time_s,
        f64::from(m.stops),
        m.stopped_s,
        f64::from(m.lane_changes),
        f64::from(m.collisions),
        f64::from(m.red_light_violations),
        flag(m.completed),
        m.exit_speed * 3.6,
        m.exit_debt.energy_kj,
        m.exit_debt.seconds,
    ]
}

/// A batch of environments (`ecodrive._ecodrive.Batch`).
#[pyclass(module = "ecodrive._ecodrive")]
pub struct Batch {
    slots: Vec<Slot>,
    camera: bool,
    /// The baseline each slot clones at its first `Job::Baseline` of an episode (GBTPA's
    /// planner tables are built once).
    proto: Option<Baseline>,
}

/// Runs `jobs[i]` on `slots[i]`, in parallel when there are several (one environment runs
/// on the caller's thread: no pool hand-off on the single environment's hot path). An error
/// comes with the index of the environment it happened in.
fn run_jobs(
    slots: &mut [Slot],
    jobs: &[Job],
    proto: Option<&Baseline>,
) -> std::result::Result<(), (usize, Error)> {
    let one =
        |(k, (slot, job)): (usize, (&mut Slot, &Job))| slot.run(*job, proto).map_err(|e| (k, e));
    if slots.len() == 1 {
        slots.iter_mut().zip(jobs).enumerate().try_for_each(one)
    } else {
        slots
            .par_iter_mut()
            .zip(jobs.par_iter())
            .enumerate()
            .try_for_each(one)
    }
}

#[pymethods]
impl Batch {
    /// `n` environments of one configuration: `config` a TOML text (None: the spec's
    /// world), `demand` veh/h/lane (one value or one per lane), `weights` the reward
    /// weights as `velocity=2,energy=0.35` (the paper's for those not named), `stop_rule`
    /// `paper` (None) or `arrival`, `queue_start` the manager's queue start (None: on).
    #[new]
    #[pyo3(signature = (n, camera, rules, config=None, demand=None, weights=None, entry_speed_kph=None, stop_rule=None, queue_start=None))]
    #[allow(clippy::too_many_arguments)] // Python's keywords, one per option
    fn new(
        n: usize,
        camera: bool,
        rules: bool,
        config: Option<&str>,
        demand: Option<Vec<f64>>,
        weights: Option<&str>,
        entry_speed_kph: Option<(f64, f64)>,
        stop_rule: Option<&str>,
        queue_start: Option<bool>,
    ) -> PyResult<Self> {
        if n == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let world = crate::config::world(config, demand.as_deref()).map_err(py_err)?;
        let mut cfg = EnvConfig {
            world,
            camera,
            rules,
            ..EnvConfig::default()
        };
        if let Some(w) = weights {
            cfg.weights = w.parse().map_err(py_err)?;
        }
        if let Some((lo, hi)) = entry_speed_kph {
            cfg.entry_speed_kph = [lo, hi];
        }
        if let Some(rule) = stop_rule {
            cfg.stop_rule = rule.parse().map_err(py_err)?;
        }
        if let Some(on) = queue_start {
            cfg.queue_start = on;
        }
        let env = Env::new(cfg).map_err(py_err)?;
        let slot = |env: Env| Slot {
            env,
            scenario: None,
            baseline: None,
            render: None,
            reward: 0.0,
            terminated: false,
            truncated: false,
            info: [0.0; INFO_LEN],
        };
        Ok(Self {
            slots: (0..n).map(|_| slot(env.clone())).collect(),
            camera,
            proto: None,
        })
    }

    /// Starts new episodes in the environments `envs` (with traffic seeds `seeds`), each
    /// entering as `scenario` says (`C30S20`; None: a random entry per episode), which
    /// their later autoresets keep. Returns the batch's outputs (see `step`).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        envs: Vec<usize>,
        seeds: Vec<u64>,
        scenario: Option<&str>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        if envs.len() != seeds.len() {
            return Err(PyValueError::new_err("one seed per environment to reset"));
        }
        let scenario = scenario
            .map(str::parse::<Scenario>)
            .transpose()
            .map_err(py_err)?;
        let n = self.slots.len();
        let mut jobs = vec![Job::Keep; n];
        for (&k, &seed) in envs.iter().zip(&seeds) {
            let (job, slot) = jobs
                .get_mut(k)
                .zip(self.slots.get_mut(k))
                .ok_or_else(|| PyValueError::new_err(format!("env {k} is not in 0..{n}")))?;
            *job = Job::Reset(seed);
            slot.scenario = scenario;
        }
        self.run(py, jobs, Vec::new())
    }

    /// One decision in every environment: `actions[i]` in 0..13 for environment i, except
    /// that the environments in `resets` (index, traffic seed) start a new episode instead
    /// (Gymnasium's next-step autoreset: reward 0, not done, the action ignored). Returns
    /// `(vectors, camera, rewards, terminated, truncated, info)` as bytearrays: f32
    /// (n, 4, 13), u8 (n, 12, 80, 80) or None, f64 (n,), bool (n,), bool (n,), f64
    /// (n, len(INFO_KEYS)).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: Vec<i64>,
        resets: Vec<(usize, u64)>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let n = self.slots.len();
        if actions.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} actions for {n} environments",
                actions.len()
            )));
        }
        let mut jobs = Vec::with_capacity(n);
        for (k, &a) in actions.iter().enumerate() {
            let a = usize::try_from(a)
                .ok()
                .filter(|&a| a < ecodrive_core::agent::ACTION_COUNT)
                .ok_or_else(|| {
                    let who = if n == 1 {
                        String::new()
                    } else {
                        format!(" (env {k})")
                    };
                    PyValueError::new_err(format!(
                        "action {a}{who} is not one of the agent's actions 0..13"
                    ))
                })?;
            jobs.push(Job::Act(a));
        }
        self.run(py, jobs, resets)
    }

    /// One decision in every environment driven by the baseline `name` (`idm` or `graph`)
    /// instead of an action, observed and rewarded as `step`; `resets` as in `step`.
    fn step_baseline<'py>(
        &mut self,
        py: Python<'py>,
        name: &str,
        resets: Vec<(usize, u64)>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        if self.proto.as_ref().map(Baseline::name) != Some(name) {
            let cfg = &self.slots[0].env.config().world;
            self.proto = Some(match name {
                "idm" => Baseline::Idm(IdmPolicy::new()),
                "graph" => Baseline::Graph(Box::new(GraphPolicy::new(cfg).map_err(py_err)?)),
                other => {
                    return Err(PyValueError::new_err(format!(
                        "unknown baseline {other:?}: 'idm' or 'graph'"
                    )));
                }
            });
            // A baseline changed mid-episode starts fresh.
            for slot in &mut self.slots {
                slot.baseline = None;
            }
        }
        let jobs = vec![Job::Baseline; self.slots.len()];
        self.run(py, jobs, resets)
    }

    /// The front camera's 320x160 RGB frame of environment `env` now, (160, 320, 3) u8.
    fn frame<'py>(&mut self, py: Python<'py>, env: usize) -> PyResult<Bound<'py, PyByteArray>> {
        let slot = self
            .slots
            .get_mut(env)
            .ok_or_else(|| PyValueError::new_err(format!("env {env} is out of range")))?;
        let world = slot
            .env
            .world()
            .ok_or_else(|| PyValueError::new_err("render before reset"))?;
        let camera = slot.render.get_or_insert_with(Camera::new);
        camera.capture(world).map_err(py_err)?;
        Ok(PyByteArray::new(py, camera.frame().as_flattened()))
    }

    /// The entry of environment `env`'s episode, as `C30S20` (`C12.5S33` for a random one).
    fn scenario(&self, env: usize) -> Option<String> {
        self.slots
            .get(env)
            .and_then(|s| s.env.scenario())
            .map(|s| s.to_string())
    }
}

impl Batch {
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        mut jobs: Vec<Job>,
        resets: Vec<(usize, u64)>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let n = jobs.len();
        for (k, seed) in resets {
            let job = jobs.get_mut(k).ok_or_else(|| {
                PyValueError::new_err(format!("reset of env {k}, which is not in 0..{n}"))
            })?;
            *job = Job::Reset(seed);
        }
        let (slots, proto) = (&mut self.slots, self.proto.as_ref());
        py.detach(|| run_jobs(slots, &jobs, proto))
            .map_err(|(k, e)| py_err_at(e, (n > 1).then_some(k)))?;
        self.outputs(py)
    }

    /// The batch's outputs as flat bytearrays (see `step`), copied once from each
    /// environment into Python's memory.
    fn outputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let slots = &self.slots;
        let vectors = fill(py, slots, 4 * STACK_LEN, |s, out| {
            let Some(o) = s.env.obs() else {
                return;
            };
            for (dst, v) in out.chunks_exact_mut(4).zip(o.vectors.iter().flatten()) {
                dst.copy_from_slice(&v.to_ne_bytes());
            }
        })?;
        let camera = if self.camera {
            Some(fill(
                py,
                slots,
                ecodrive_core::agent::obs::IMAGE_LEN,
                |s, out| {
                    if let Some(img) = s.env.obs().and_then(|o| o.image.as_deref()) {
                        out.copy_from_slice(img);
                    }
                },
            )?)
        } else {
            None
        };
        let rewards = fill(py, slots, 8, |s, out| {
            out.copy_from_slice(&s.reward.to_ne_bytes())
        })?;
        let terminated = fill(py, slots, 1, |s, out| out[0] = u8::from(s.terminated))?;
        let truncated = fill(py, slots, 1, |s, out| out[0] = u8::from(s.truncated))?;
        let info = fill(py, slots, 8 * INFO_LEN, |s, out| {
            for (dst, v) in out.chunks_exact_mut(8).zip(&s.info) {
                dst.copy_from_slice(&v.to_ne_bytes());
            }
        })?;
        (vectors, camera, rewards, terminated, truncated, info).into_pyobject(py)
    }
}

/// Values of the stacked observation vector per environment (STACK x OBS_LEN).
const STACK_LEN: usize = ecodrive_core::agent::STACK * ecodrive_core::ego::sensors::OBS_LEN;

/// A bytearray of `per` bytes per slot, each slot's part written by `write`.
fn fill<'py>(
    py: Python<'py>,
    slots: &[Slot],
    per: usize,
    write: impl Fn(&Slot, &mut [u8]),
) -> PyResult<Bound<'py, PyByteArray>> {
    PyByteArray::new_with(py, per * slots.len(), |buf| {
        for (slot, out) in slots.iter().zip(buf.chunks_exact_mut(per)) {
            write(slot, out);
        }
        Ok(())
    })
}
