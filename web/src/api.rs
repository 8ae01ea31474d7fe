//! The JavaScript surface: a [`Session`] (the comparison, coarse calls only) and plain data
//! handed over with serde-wasm-bindgen. Every fallible call returns `Result<_, JsError>`, so
//! a bad scenario, demand or weight file is an exception with a message, never an abort.

use std::cell::Cell;
use std::rc::Rc;

use ecodrive_core::baselines::{GraphPolicy, IdmPolicy};
use ecodrive_core::camera::{self, Renderer, Scene};
use ecodrive_core::network::{NetworkSource, Weights};
use ecodrive_core::world::{DT, EgoStatus, Phase, Side};
use ecodrive_core::{Policy, Scenario, WorldConfig};
use serde::Serialize;
use wasm_bindgen::prelude::*;

use crate::session::{Comparison, Run};
use crate::timing::{DecisionStats, Timed};
use crate::you::{KeyboardDriver, Pedals};

/// How each run is labelled and coloured, in the page's order (the charts, the legend and
/// the road view's ego highlight all use these).
pub const HRL: (&str, &str) = ("HRL", "#2ecc71");
pub const GRAPH: (&str, &str) = ("Graph (GBTPA)", "#f5a623");
pub const IDM: (&str, &str) = ("IDM", "#5dade2");
pub const YOU: (&str, &str) = ("You", "#ff5fa2");

/// A run's colour as linear-free sRGB floats, from its `#rrggbb`.
pub fn hex_color(hex: &str) -> [f32; 4] {
    let byte = |i: usize| {
        hex.get(i..i + 2)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .map_or(1.0, |b| b as f32 / 255.0)
    };
    [byte(1), byte(3), byte(5), 1.0]
}

/// The background types' body colours (`#rrggbb`, A B C D F), the camera's palette, for
/// the page's legend.
#[wasm_bindgen(js_name = vehicleColors)]
pub fn vehicle_colors() -> Vec<String> {
    ecodrive_core::world::VehicleType::ALL
        .iter()
        .map(|&t| {
            let [r, g, b] = ecodrive_core::camera::palette::body(t).map(|c| c.round() as u8);
            format!("#{r:02x}{g:02x}{b:02x}")
        })
        .collect()
}

/// What the page asks for.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct SessionOptions {
    /// `C30S20` or any `C{c}S{s}`.
    pub scenario: String,
    pub seed: u32,
    /// Background demand, veh/h per lane (every lane alike); none: the default 360.
    #[serde(default)]
    pub demand: Option<f64>,
    /// Adds the keyboard-driven ego.
    #[serde(default)]
    pub drive: bool,
}

/// What a session runs (`Session.info()`).
#[derive(Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct SessionInfo {
    pub scenario: String,
    pub cycle_second: f64,
    pub speed_kph: f64,
    pub seed: u64,
    pub demand: f64,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct RunInfo {
    label: String,
    policy: &'static str,
    color: String,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct RunState {
    t: f64,
    x: f64,
    v: f64,
    a: f64,
    lane: Option<usize>,
    energy_kj: f64,
    energy_regen_kj: f64,
    status: &'static str,
    done: bool,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct State {
    /// Seconds since the egos' entry.
    t: f64,
    phase: &'static str,
    remaining: f64,
    runs: Vec<RunState>,
}

/// One row of the results table.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct MetricsRow {
    label: String,
    policy: &'static str,
    energy_kj: f64,
    energy_regen_kj: f64,
    travel_time_s: f64,
    stops: u32,
    /// Seconds stood still.
    stopped_s: f64,
    lane_changes: u32,
    collisions: u32,
    red_light_violations: u32,
    completed: bool,
    /// Speed at the exit, and the energy still owed for leaving below the limit.
    exit_speed_kph: f64,
    exit_debt_kj: f64,
    status: &'static str,
}

fn status_name(s: EgoStatus) -> &'static str {
    match s {
        EgoStatus::Running => "running",
        EgoStatus::Exited => "exited",
        EgoStatus::Collided => "collided",
        EgoStatus::TimedOut => "timed out",
    }
}

fn to_js<T: Serialize>(value: &T) -> Result<JsValue, JsError> {
    // Plain objects (not Maps) so the page can read fields directly.
    let ser = serde_wasm_bindgen::Serializer::json_compatible();
    value
        .serialize(&ser)
        .map_err(|e| JsError::new(&e.to_string()))
}

/// The world configuration for `options` (the spec's defaults, the demand replaced).
pub fn config_for(demand: Option<f64>) -> WorldConfig {
    let mut cfg = WorldConfig::default();
    if let Some(d) = demand {
        cfg.traffic.demand = vec![d; cfg.road.lanes];
    }
    cfg
}

/// The drivers of a comparison, in the page's order: HRL (when a policy is given), Graph,
/// IDM, then the keyboard's ego when asked for.
pub fn drivers(
    cfg: &WorldConfig,
    hrl: Option<Box<dyn Policy>>,
    you: Option<KeyboardDriver>,
) -> ecodrive_core::Result<Vec<(String, Box<dyn Policy>)>> {
    let mut out: Vec<(String, Box<dyn Policy>)> = Vec::new();
    if let Some(p) = hrl {
        out.push((HRL.0.into(), p));
    }
    out.push((GRAPH.0.into(), Box::new(GraphPolicy::new(cfg)?)));
    out.push((IDM.0.into(), Box::new(IdmPolicy::new())));
    if let Some(d) = you {
        out.push((YOU.0.into(), Box::new(d)));
    }
    Ok(out)
}

/// The colour of a run by its policy's name.
pub fn color_of(policy: &str) -> &'static str {
    match policy {
        "hrl" => HRL.1,
        "graph" => GRAPH.1,
        "you" => YOU.1,
        _ => IDM.1,
    }
}

/// A trained policy loaded from the bytes the page fetched (`www/policy/`).
#[wasm_bindgen]
pub struct PolicyWeights {
    weights: Weights,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PolicyInfo {
    preset: String,
    steps: u64,
    seed: u64,
    commit: String,
    parameters: usize,
    uses_camera: bool,
    /// Seconds between its decisions (the physics steps it holds each action, times dt).
    decision_seconds: f64,
    /// The reward weights it was trained for.
    reward: ecodrive_core::agent::RewardWeights,
    /// Its discount, returns and demonstrations (null for early manifests).
    learning: Option<ecodrive_core::network::weights::Learning>,
    /// Networks whose mean Q-values it acts on (1: one network, not an ensemble).
    members: usize,
    /// An ensemble's members as its manifest lists them (null: one network).
    ensemble: Option<Vec<ecodrive_core::network::weights::EnsembleMember>>,
    /// The ensemble recipe it was built from (null: none recorded).
    recipe: Option<String>,
    /// The snapshots' steps its parameters are the mean of (null: as trained).
    averaged: Option<Vec<u64>>,
}

/// Loads a policy from its manifest (JSON text) and safetensors bytes; throws with the
/// reason when they do not fit this build.
#[wasm_bindgen(js_name = loadPolicy)]
pub fn load_policy(manifest: &str, safetensors: &[u8]) -> Result<PolicyWeights, JsError> {
    Ok(PolicyWeights {
        weights: load_weights(manifest, safetensors)?,
    })
}

/// The network of `loadPolicy`, on candle's CPU device (also used natively by tests).
pub fn load_weights(manifest: &str, safetensors: &[u8]) -> ecodrive_core::Result<Weights> {
    Weights::from_bytes(manifest, safetensors, &candle_core::Device::Cpu)
}

impl PolicyWeights {
    pub fn from_weights(weights: Weights) -> Self {
        Self { weights }
    }

    /// A fresh hybrid agent around this network, its decisions timed; an error when the
    /// network was trained for another world.
    fn agent(&self, cfg: &WorldConfig) -> ecodrive_core::Result<Timed<NetworkSource>> {
        Ok(Timed::new(self.weights.agent(cfg)?))
    }
}

#[wasm_bindgen]
impl PolicyWeights {
    /// `{ preset, steps, seed, commit, parameters, usesCamera, reward, learning, members,
    /// ensemble, recipe, averaged }` from the manifest (`reward`: `{ velocity, energy, time, lanechange,
    /// danger, gp, ... }`; `learning`: `{ gamma, n_step, demo, demo_driver, imitation,
    /// queue_start, stop_rule }`, absent in early ones; `queue_start` since the seventeenth
    /// session, `stop_rule` (`paper` or `arrival`) since the twenty-seventh;
    /// `members`: networks of an ensemble, 1 for one; `ensemble`: its members' `{ seed,
    /// steps, averaged, queue_start }`, or null; `recipe`: the ensemble recipe it was built
    /// from, or null; `averaged`: the snapshots' steps of a
    /// mean of parameters, or null). `parameters` counts every member's.
    pub fn describe(&self) -> Result<JsValue, JsError> {
        let m = &self.weights.manifest;
        let members = m.ensemble.as_ref().map_or(1, Vec::len);
        to_js(&PolicyInfo {
            preset: m.preset.clone(),
            steps: m.steps,
            seed: m.seed,
            commit: m.commit.clone(),
            parameters: m.net.parameter_count() * members,
            uses_camera: self.weights.net.uses_camera(),
            decision_seconds: m.decision_every as f64 * ecodrive_core::world::DT,
            reward: m.reward,
            learning: m.learning.clone(),
            members,
            ensemble: m.ensemble.clone(),
            recipe: m.recipe.clone(),
            averaged: m.averaged.clone(),
        })
    }
}

/// The comparison session the page drives: one call per animation frame to step, then
/// reads of state, traces, metrics and camera frames.
#[wasm_bindgen]
pub struct Session {
    inner: Comparison,
    keys: Option<Rc<Cell<Pedals>>>,
    decisions: Option<Rc<Cell<DecisionStats>>>,
    renderer: Renderer,
    scene: Option<Scene>,
    /// The worlds' background demand, veh/h per lane (every lane alike, `config_for`).
    demand: f64,
}

impl Session {
    /// Builds a session (also used natively by tests); HRL runs when `policy` is given.
    pub fn build(
        options: &SessionOptions,
        policy: Option<&PolicyWeights>,
    ) -> ecodrive_core::Result<Self> {
        let scenario: Scenario = options.scenario.parse()?;
        let cfg = config_for(options.demand);
        let (hrl, decisions) = match policy.map(|p| p.agent(&cfg)).transpose()? {
            Some(timed) => {
                let stats = timed.stats();
                (Some(Box::new(timed) as Box<dyn Policy>), Some(stats))
            }
            None => (None, None),
        };
        let (you, keys) = if options.drive {
            let (d, k) = KeyboardDriver::new();
            (Some(d), Some(k))
        } else {
            (None, None)
        };
        let inner = Comparison::new(
            &cfg,
            scenario,
            u64::from(options.seed),
            drivers(&cfg, hrl, you)?,
        )?;
        Ok(Self {
            inner,
            keys,
            decisions,
            renderer: Renderer::new(),
            scene: None,
            demand: cfg.traffic.demand.first().copied().unwrap_or(0.0),
        })
    }

    pub fn comparison(&self) -> &Comparison {
        &self.inner
    }

    pub fn run_info(&self) -> SessionInfo {
        let scenario = self.inner.scenario();
        SessionInfo {
            scenario: scenario.to_string(),
            cycle_second: scenario.cycle_second,
            speed_kph: scenario.speed_kph,
            seed: self.inner.seed(),
            demand: self.demand,
        }
    }

    fn run(&self, i: usize) -> Result<&Run, JsError> {
        self.inner.runs().get(i).ok_or_else(|| {
            JsError::new(&format!(
                "no run {i}: the session has {}",
                self.inner.runs().len()
            ))
        })
    }
}

#[wasm_bindgen]
impl Session {
    /// `options`: `{ scenario: "C30S20", seed: 7, demand?: 360, drive?: false }`; Graph and
    /// IDM (and the keyboard's ego when `drive`).
    #[wasm_bindgen(constructor)]
    pub fn new(options: JsValue) -> Result<Session, JsError> {
        Ok(Self::build(&parse_options(options)?, None)?)
    }

    /// As `new`, with the trained policy (from `loadPolicy`) driving a third, HRL ego.
    #[wasm_bindgen(js_name = withPolicy)]
    pub fn with_policy(options: JsValue, policy: &PolicyWeights) -> Result<Session, JsError> {
        Ok(Self::build(&parse_options(options)?, Some(policy))?)
    }

    /// The HRL policy's decision times so far: `{ count, meanMs, maxMs }`, or null without
    /// a policy. A decision is one physics step where the agent renders its camera frame,
    /// preprocesses it and runs the network.
    #[wasm_bindgen(js_name = decisionStats)]
    pub fn decision_stats(&self) -> Result<JsValue, JsError> {
        #[derive(Serialize)]
        #[serde(rename_all = "camelCase")]
        struct Out {
            count: u64,
            mean_ms: f64,
            max_ms: f64,
        }
        match &self.decisions {
            Some(d) => {
                let s = d.get();
                to_js(&Out {
                    count: s.count,
                    mean_ms: s.mean_ms(),
                    max_ms: s.max_ms,
                })
            }
            None => Ok(JsValue::NULL),
        }
    }

    /// Advances every unfinished run by `steps` physics steps of 0.02 s; throws when a
    /// policy fails (the trained network's forward pass).
    pub fn step(&mut self, steps: u32) -> Result<(), JsError> {
        Ok(self.inner.step(steps)?)
    }

    /// True when every run has ended.
    pub fn done(&self) -> bool {
        self.inner.done()
    }

    /// Seconds since the egos entered.
    pub fn time(&self) -> f64 {
        self.inner.time_since_entry()
    }

    /// The physics step, s.
    #[wasm_bindgen(js_name = stepSeconds)]
    pub fn step_seconds() -> f64 {
        DT
    }

    /// What this session runs, as it was built (so the page shows what ran, not what was
    /// typed): `{ scenario, cycleSecond, speedKph, seed, demand }`, demand in
    /// veh/h per lane.
    pub fn info(&self) -> Result<JsValue, JsError> {
        to_js(&self.run_info())
    }

    /// `[{ label, policy, color }]` in the session's order.
    pub fn runs(&self) -> Result<JsValue, JsError> {
        let runs: Vec<RunInfo> = self
            .inner
            .runs()
            .iter()
            .map(|r| RunInfo {
                label: r.label.clone(),
                policy: r.policy_name(),
                color: color_of(r.policy_name()).into(),
            })
            .collect();
        to_js(&runs)
    }

    /// The signal and every ego now.
    pub fn state(&self) -> Result<JsValue, JsError> {
        let runs = self.inner.runs();
        let world = runs
            .first()
            .ok_or_else(|| JsError::new("empty session"))?
            .world();
        let spat = world.spat();
        let state = State {
            t: self.inner.time_since_entry(),
            phase: spat.phase.name(),
            remaining: spat.remaining,
            runs: runs
                .iter()
                .map(|r| {
                    let w = r.world();
                    let ego = w.ego_vehicle();
                    let run = w.ego_run();
                    let last = r.trace().last();
                    RunState {
                        t: run.map_or(0.0, |e| e.steps as f64 * DT),
                        x: run.map_or(0.0, |e| e.distance),
                        v: ego.map(|e| e.v).or(last.map(|s| s.v)).unwrap_or(0.0),
                        a: ego.map_or(0.0, |e| e.a),
                        lane: ego.map(|e| e.nearest_lane(w.road().lane_width)),
                        energy_kj: run.map_or(0.0, |e| e.energy_truncated_j / 1000.0),
                        energy_regen_kj: run.map_or(0.0, |e| e.energy_regen_j / 1000.0),
                        status: status_name(r.status()),
                        done: r.done(),
                    }
                })
                .collect(),
        };
        to_js(&state)
    }

    /// The results table: one row per run (the numbers so far while runs are going).
    pub fn metrics(&self) -> Result<JsValue, JsError> {
        let rows: Vec<MetricsRow> = self
            .inner
            .runs()
            .iter()
            .map(|r| {
                let m = r.metrics().unwrap_or_default();
                MetricsRow {
                    label: r.label.clone(),
                    policy: r.policy_name(),
                    energy_kj: m.energy_kj,
                    energy_regen_kj: m.energy_regen_kj,
                    travel_time_s: m.travel_time_s,
                    stops: m.stops,
                    stopped_s: m.stopped_s,
                    lane_changes: m.lane_changes,
                    collisions: m.collisions,
                    red_light_violations: m.red_light_violations,
                    completed: m.completed,
                    exit_speed_kph: m.exit_speed * 3.6,
                    exit_debt_kj: m.exit_debt.energy_kj,
                    status: status_name(r.status()),
                }
            })
            .collect();
        to_js(&rows)
    }

    /// Run `i`'s trace from sample `from` on, flat: `[t, x, v, energy_kj, energy_regen_kj,
    /// ...]` (t in s since entry), so the page appends only what is new.
    pub fn trace(&self, i: usize, from: usize) -> Result<Vec<f64>, JsError> {
        let trace = self.run(i)?.trace();
        Ok(trace
            .get(from.min(trace.len())..)
            .unwrap_or_default()
            .iter()
            .flat_map(|s| [s.t, s.x, s.v, s.energy_kj, s.energy_regen_kj])
            .collect())
    }

    /// The signal's phases from the egos' entry for `seconds`, flat: `[start, end, phase,
    /// ...]` with phase 0 green, 1 yellow, 2 red (s since entry).
    pub fn phases(&self, seconds: f64) -> Result<Vec<f64>, JsError> {
        let world = self.run(0)?.world();
        Ok(phase_spans(
            world.signal(),
            self.inner.entry_step(),
            seconds,
        )?)
    }

    /// Run `i`'s front camera now: 320x160 RGBA, rows top to bottom — the frames the
    /// network sees before its resize to 80x80. Empty once the ego has left the road.
    #[wasm_bindgen(js_name = cameraRgba)]
    pub fn camera_rgba(&mut self, i: usize) -> Result<Vec<u8>, JsError> {
        let runs = self.inner.runs();
        let world = runs
            .get(i)
            .ok_or_else(|| JsError::new(&format!("no run {i}: the session has {}", runs.len())))?
            .world();
        if world.ego_vehicle().is_none() {
            return Ok(Vec::new());
        }
        let scene = match self.scene.as_mut() {
            Some(s) => {
                s.update(world)?;
                s
            }
            None => self.scene.insert(Scene::from_world(world)?),
        };
        let frame = self.renderer.render(scene);
        let mut rgba = Vec::with_capacity(camera::FRAME_PIXELS * 4);
        for p in frame.iter() {
            rgba.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
        Ok(rgba)
    }

    /// The keyboard's ego: `pedal` in [-1, 1] (+1 full acceleration), `lane` -1 left, +1
    /// right, 0 none (a lane change is asked once and starts when the ego can).
    #[wasm_bindgen(js_name = setPedals)]
    pub fn set_pedals(&mut self, pedal: f64, lane: i32) -> Result<(), JsError> {
        let keys = self
            .keys
            .as_ref()
            .ok_or_else(|| JsError::new("this session has no keyboard driver (drive: false)"))?;
        let mut p = keys.get();
        p.pedal = pedal;
        match lane {
            -1 => p.lane_change = Some(Side::Left),
            1 => p.lane_change = Some(Side::Right),
            _ => {}
        }
        keys.set(p);
        Ok(())
    }
}

fn parse_options(options: JsValue) -> Result<SessionOptions, JsError> {
    serde_wasm_bindgen::from_value(options)
        .map_err(|e| JsError::new(&format!("session options: {e}")))
}

/// The longest span of phases the page may ask for, s (a day: far past any run).
const MAX_PHASE_SECONDS: f64 = 86_400.0;

/// Phase spans from world step `entry` for `seconds`, jumping phase to phase; an error for
/// a span that is not a finite number of seconds in [0, a day].
pub fn phase_spans(
    signal: &ecodrive_core::world::Signal,
    entry: u64,
    seconds: f64,
) -> ecodrive_core::Result<Vec<f64>> {
    if !(0.0..=MAX_PHASE_SECONDS).contains(&seconds) {
        return Err(ecodrive_core::Error::OutOfRange {
            field: "phases(seconds)".into(),
            value: seconds.to_string(),
            range: format!("[0, {MAX_PHASE_SECONDS}]"),
        });
    }
    let end = entry + (seconds / DT).ceil() as u64;
    let mut out = Vec::new();
    let mut step = entry;
    while step < end {
        let spat = signal.spat(step);
        let len = ((spat.remaining / DT).round() as u64).max(1);
        let stop = (step + len).min(end);
        let code = match spat.phase {
            Phase::Green => 0.0,
            Phase::Yellow => 1.0,
            Phase::Red => 2.0,
        };
        out.extend([(step - entry) as f64 * DT, (stop - entry) as f64 * DT, code]);
        step = stop;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(scenario: &str) -> SessionOptions {
        SessionOptions {
            scenario: scenario.into(),
            seed: 7,
            demand: None,
            drive: false,
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(Session::build(&options("C99S20"), None).is_err());
        let mut o = options("C30S20");
        o.demand = Some(-5.0);
        assert!(Session::build(&o, None).is_err());
    }

    #[test]
    fn info_names_what_the_session_runs() {
        let mut o = options("C12.5S33");
        o.seed = 4_294_967_295;
        o.demand = Some(480.0);
        let info = Session::build(&o, None).unwrap().run_info();
        let want = SessionInfo {
            scenario: "C12.5S33".into(),
            cycle_second: 12.5,
            speed_kph: 33.0,
            seed: 4_294_967_295,
            demand: 480.0,
        };
        assert_eq!(info, want);
        let info = Session::build(&options("C30S20"), None).unwrap().run_info();
        assert_eq!((info.seed, info.demand), (7, 360.0));
    }

    #[test]
    fn phases_tile_time_and_follow_the_cycle() {
        let s = Session::build(&options("C30S20"), None).unwrap();
        let w = s.comparison().runs()[0].world();
        let spans = phase_spans(w.signal(), s.comparison().entry_step(), 130.0).unwrap();
        for bad in [f64::INFINITY, f64::NAN, -1.0, 1e12] {
            let err = phase_spans(w.signal(), 0, bad).unwrap_err().to_string();
            assert!(err.contains("phases(seconds)"), "{bad}: {err}");
        }
        let spans: Vec<&[f64]> = spans.chunks(3).collect();
        assert_eq!(spans[0][0], 0.0);
        assert!((spans.last().unwrap()[1] - 130.0).abs() < 1e-9);
        assert!(
            spans
                .windows(2)
                .all(|p| p[0][1] == p[1][0] && p[0][2] != p[1][2])
        );
        // C30: the ego enters at cycle second 30, 7 s into the red (red from 23 s to 64 s,
        // counting all-red), so green comes 34 s later.
        assert_eq!(spans[0][2], 2.0);
        assert!((spans[0][1] - 34.0).abs() < 1e-9, "{:?}", spans[0]);
        assert_eq!(spans[1][2], 0.0);
        assert!((spans[1][1] - spans[1][0] - 20.0).abs() < 1e-9);
    }

    #[test]
    fn run_colours_parse() {
        assert_eq!(hex_color("#ff0000"), [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(hex_color(HRL.1)[1], 0xcc as f32 / 255.0);
    }
}
