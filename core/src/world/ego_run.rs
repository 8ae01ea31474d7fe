//! The ego's command interface and its run record (the per-run metrics).

use super::{DT, Idm, STOPPED, Side};
use crate::config::WorldConfig;
use crate::ego::energy::{EnergyParams, step_energy};

/// Within this of the speed limit, m/s, a speed counts as regained: the free-road law
/// only approaches the limit, and the energy of the last 0.01 m/s is negligible.
const REGAINED: f64 = 0.01;

/// What the ego's driver asks for in one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EgoCommand {
    /// Longitudinal acceleration, m/s^2 (clamped to the ego's limits).
    pub accel: f64,
    /// Start a lane change this step (ignored during one, or toward no lane).
    pub lane_change: Option<Side>,
    /// Emergency brake at the EB deceleration, overriding everything.
    pub emergency: bool,
}

/// Where the ego's episode stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EgoStatus {
    Running,
    /// Passed the exit (terminated).
    Exited,
    /// Hit another vehicle (terminated).
    Collided,
    /// Ran past the time limit (truncated).
    TimedOut,
}

/// The ego's run so far.
#[derive(Debug, Clone, PartialEq)]
pub struct EgoRun {
    pub entry_step: u64,
    pub entry_speed: f64,
    /// Physics steps since entry.
    pub steps: u64,
    pub energy_truncated_j: f64,
    pub energy_regen_j: f64,
    pub distance: f64,
    pub stops: u32,
    stopped: bool,
    /// Physics steps that ended with the ego standing (below [`STOPPED`]).
    pub stopped_steps: u64,
    pub lane_changes: u32,
    pub collisions: u32,
    pub red_light_entries: u32,
    /// Seconds from entry to the exit, interpolated within the crossing step.
    pub travel_time: Option<f64>,
    /// Speed at the exit (interpolated like the time), or when the run ended otherwise.
    pub end_speed: f64,
    /// What leaving at `end_speed` still costs, set when the run ends.
    pub exit_debt: ExitDebt,
    pub status: EgoStatus,
    energy: EnergyParams,
    /// The ego's IDM, whose free-road law regains the limit after the exit.
    idm: Idm,
    exit: f64,
    time_limit: f64,
}

/// The per-run metrics of the spec's Measurement section.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunMetrics {
    pub energy_kj: f64,
    pub energy_regen_kj: f64,
    /// Entry to exit, s; the time driven so far when the run did not complete.
    pub travel_time_s: f64,
    pub stops: u32,
    /// Seconds the ego stood still (below [`STOPPED`]): at a red, in a queue, waiting.
    pub stopped_s: f64,
    pub lane_changes: u32,
    pub collisions: u32,
    pub red_light_violations: u32,
    pub completed: bool,
    /// Speed at the exit, m/s (when the run ended, if it did not complete).
    pub exit_speed: f64,
    /// The energy and time still owed for leaving below the limit: add it to compare
    /// trips at a common end state (docs/results.md, "The exit-speed blind spot").
    pub exit_debt: ExitDebt,
}

impl RunMetrics {
    /// The trip's energy (the paper's accounting) plus its exit debt, kJ.
    pub fn energy_to_limit_kj(&self) -> f64 {
        self.energy_kj + self.exit_debt.energy_kj
    }

    /// The travel time plus the exit debt's, s.
    pub fn time_to_limit_s(&self) -> f64 {
        self.travel_time_s + self.exit_debt.seconds
    }
}

/// What a trip that ends below the speed limit still owes: the ego goes on, on a free road
/// under its own IDM free-road law, until it is back at the limit; the debt is that
/// stretch's truncated energy and time minus those of cruising the same distance at the
/// limit. Zero for an exit at the limit. (Accelerating draws no regen, so the debt is the
/// same in both accountings.)
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ExitDebt {
    pub energy_kj: f64,
    pub seconds: f64,
}

/// The [`ExitDebt`] of leaving at `v` (m/s), integrated at the world's step; `idm.v_tar`
/// is the limit.
pub fn exit_debt(energy: &EnergyParams, idm: &Idm, v: f64) -> ExitDebt {
    let limit = idm.v_tar;
    let (mut v, mut x, mut t, mut e) = (v.clamp(0.0, limit), 0.0, 0.0, 0.0);
    while v < limit - REGAINED {
        let a = idm.free(v);
        e += step_energy(energy, v, a, DT).truncated;
        x += v * DT + 0.5 * a * DT * DT;
        v = (v + a * DT).min(limit);
        t += DT;
    }
    if t == 0.0 {
        return ExitDebt::default();
    }
    let cruise_s = x / limit;
    ExitDebt {
        energy_kj: (e - step_energy(energy, limit, 0.0, cruise_s).truncated) / 1000.0,
        seconds: t - cruise_s,
    }
}

impl EgoRun {
    pub(super) fn new(entry_step: u64, entry_speed: f64, cfg: &WorldConfig) -> Self {
        Self {
            entry_step,
            entry_speed,
            steps: 0,
            energy_truncated_j: 0.0,
            energy_regen_j: 0.0,
            distance: 0.0,
            stops: 0,
            stopped: entry_speed < STOPPED,
            stopped_steps: 0,
            lane_changes: 0,
            collisions: 0,
            red_light_entries: 0,
            travel_time: None,
            end_speed: entry_speed,
            exit_debt: ExitDebt::default(),
            status: EgoStatus::Running,
            energy: cfg.energy,
            idm: super::ego_idm(cfg),
            exit: cfg.road.exit,
            time_limit: cfg.ego.time_limit,
        }
    }

    /// Books one physics step: (x0, v0) before, (x, v) after, `a` applied.
    pub(super) fn record_step(&mut self, x0: f64, v0: f64, x: f64, v: f64, a: f64, red: bool) {
        if self.status != EgoStatus::Running {
            return;
        }
        let e = step_energy(&self.energy, v0, a, DT);
        self.energy_truncated_j += e.truncated;
        self.energy_regen_j += e.regen;
        self.distance += x - x0;
        self.red_light_entries += u32::from(red);
        let now_stopped = v < STOPPED;
        if now_stopped && !self.stopped {
            self.stops += 1;
        }
        self.stopped = now_stopped;
        self.stopped_steps += u64::from(now_stopped);
        self.end_speed = v;
        if x0 < self.exit && x >= self.exit {
            let frac = (self.exit - x0) / (x - x0);
            self.travel_time = Some((self.steps as f64 + frac) * DT);
            self.end_speed = v0 + frac * (v - v0);
            self.end(EgoStatus::Exited);
        }
        self.steps += 1;
        if self.status == EgoStatus::Running && self.steps as f64 * DT >= self.time_limit - 1e-9 {
            self.end(EgoStatus::TimedOut);
        }
    }

    fn end(&mut self, status: EgoStatus) {
        self.status = status;
        self.exit_debt = exit_debt(&self.energy, &self.idm, self.end_speed);
    }

    /// The ego's entry was refused (no safe gap for as long as its time limit): the run
    /// ends truncated without having driven.
    pub(super) fn refuse(&mut self) {
        self.end(EgoStatus::TimedOut);
    }

    pub(super) fn collide(&mut self) {
        self.collisions += 1;
        if self.status == EgoStatus::Running {
            self.end(EgoStatus::Collided);
        }
    }

    /// The exit debt of leaving at the current speed (the run's debt once it has ended).
    pub fn debt_now(&self) -> ExitDebt {
        if self.done() {
            return self.exit_debt;
        }
        exit_debt(&self.energy, &self.idm, self.end_speed)
    }

    pub fn terminated(&self) -> bool {
        matches!(self.status, EgoStatus::Exited | EgoStatus::Collided)
    }

    pub fn truncated(&self) -> bool {
        self.status == EgoStatus::TimedOut
    }

    pub fn done(&self) -> bool {
        self.status != EgoStatus::Running
    }

    pub fn metrics(&self) -> RunMetrics {
        RunMetrics {
            energy_kj: self.energy_truncated_j / 1000.0,
            energy_regen_kj: self.energy_regen_j / 1000.0,
            travel_time_s: self.travel_time.unwrap_or(self.steps as f64 * DT),
            stops: self.stops,
            stopped_s: self.stopped_steps as f64 * DT,
            lane_changes: self.lane_changes,
            collisions: self.collisions,
            red_light_violations: self.red_light_entries,
            completed: self.status == EgoStatus::Exited,
            exit_speed: self.end_speed,
            exit_debt: self.exit_debt,
        }
    }
}
