//! The graph of GBTPA: speed levels, the constant-acceleration edges between consecutive
//! distance stages with their costs, and the terminal cost at the stop line.
//!
//! Stages sit at whole multiples of `dx` before the stop line, so the edge tables are built
//! once; only the first edge, from the ego's exact state to the first stage, is costed per
//! plan. Levels run from `dv` to the speed limit: a plan never stops (GBTPA is
//! non-stopping-oriented; a stop is the IDM fallback's job).

use super::GraphParams;
use super::bound::{CostToGo, Graph};
use super::search::Buffers;
use crate::config::WorldConfig;
use crate::ego::energy::EnergyParams;
use crate::error::{Error, Result};

/// Most cells (stages x speed levels x time buckets) a search may use; each holds two
/// labels and their parents (64 MiB of parents at most).
pub(super) const MAX_CELLS: usize = 1 << 23;
/// Green windows a plan may try, earliest reachable first: the second only when the grid
/// cannot hit the first (the time weight makes a later window all but never cheaper).
pub(super) const WINDOWS_TRIED: usize = 2;

/// The graph and its reusable search buffers.
#[derive(Debug, Clone)]
pub struct Planner {
    pub(super) params: GraphParams,
    energy: EnergyParams,
    pub(super) a_max: f64,
    pub(super) v_limit: f64,
    /// The stop line's position, m, and the ego IDM's standstill gap (m) and time headway
    /// (s): where known leaders ([`super::KnownLeaders`]) put the plan's nodes.
    pub(super) stop_line: f64,
    pub(super) follow_s0: f64,
    pub(super) follow_t: f64,
    pub(super) speeds: Vec<f64>,
    /// Per level: the inclusive range of levels one stage can reach within |a| <= a_max.
    pub(super) reach: Vec<(usize, usize)>,
    /// Per (from, to) level: duration and cost of a stage edge (valid within `reach`).
    pub(super) edge_t: Vec<f64>,
    pub(super) edge_c: Vec<f64>,
    /// Per arrival level: cost of regaining the speed limit after the line.
    pub(super) terminal: Vec<f64>,
    /// Lower bounds on the cost to go, per stage and level.
    pub(super) ctg: CostToGo,
    pub(super) buf: Buffers,
}

/// Least time to cover `d` from `v`, accelerating at `a` up to `v_max`.
pub(super) fn min_time(d: f64, v: f64, a: f64, v_max: f64) -> f64 {
    let d_acc = (v_max * v_max - v * v) / (2.0 * a);
    if d <= d_acc {
        ((v * v + 2.0 * a * d).sqrt() - v) / a
    } else {
        (v_max - v) / a + (d - d_acc) / v_max
    }
}

/// Most time to cover `d` from `v >= v_min`, braking at `a` down to `v_min`.
pub(super) fn max_time(d: f64, v: f64, a: f64, v_min: f64) -> f64 {
    let d_dec = (v * v - v_min * v_min) / (2.0 * a);
    if d <= d_dec {
        (v - (v * v - 2.0 * a * d).max(0.0).sqrt()) / a
    } else {
        (v - v_min) / a + (d - d_dec) / v_min
    }
}

impl Planner {
    /// Builds the graph for a world configuration. Fails on invalid parameters, or when the
    /// grid would need more than 2^23 cells for an approach from the upstream entry.
    pub fn new(cfg: &WorldConfig, params: &GraphParams) -> Result<Self> {
        params.validate()?;
        let v_limit = cfg.road.speed_limit;
        let a_max = cfg.ego.max_accel;
        let mut speeds: Vec<f64> = (1..)
            .map(|i| i as f64 * params.dv)
            .take_while(|&v| v < v_limit - 1e-6)
            .collect();
        speeds.push(v_limit);
        let ns = speeds.len();
        let s = &cfg.signal;
        let horizon = min_time(cfg.road.stop_line, 0.0, a_max, v_limit)
            + WINDOWS_TRIED as f64 * (s.green + s.yellow + s.red + s.all_red)
            + s.green;
        let cells = (cfg.road.stop_line / params.dx) as usize
            * ns
            * ((horizon / params.bucket) as usize + 1);
        if cells > MAX_CELLS {
            return Err(Error::range(
                "graph grid (stages x speed levels x time buckets)",
                cells,
                &format!("at most {MAX_CELLS} cells: coarsen graph.dx, graph.dv or graph.bucket"),
            ));
        }
        let mut planner = Self {
            params: *params,
            energy: cfg.energy,
            a_max,
            v_limit,
            stop_line: cfg.road.stop_line,
            follow_s0: cfg.ego.idm_s0,
            follow_t: cfg.ego.idm_t,
            reach: Vec::with_capacity(ns),
            edge_t: vec![f64::INFINITY; ns * ns],
            edge_c: vec![f64::INFINITY; ns * ns],
            terminal: Vec::with_capacity(ns),
            ctg: CostToGo::empty(),
            buf: Buffers::new(ns),
            speeds,
        };
        let dv2 = 2.0 * a_max * params.dx * (1.0 + 1e-9);
        for j in 0..ns {
            let v = planner.speeds[j];
            let ok = |&w: &f64| (w * w - v * v).abs() <= dv2;
            let lo = planner.speeds.iter().position(ok).unwrap_or(j);
            let hi = planner.speeds.iter().rposition(ok).unwrap_or(j);
            planner.reach.push((lo, hi));
            for k in lo..=hi {
                let (t, c) = planner.edge(v, planner.speeds[k], params.dx);
                planner.edge_t[j * ns + k] = t;
                planner.edge_c[j * ns + k] = c;
            }
        }
        let a_run = cfg.ego.idm_a.min(a_max);
        let v_min = planner.speeds[0];
        let reach = (cfg.road.exit - cfg.road.stop_line)
            .max((v_limit * v_limit - v_min * v_min) / (2.0 * a_run));
        planner.terminal = (0..ns)
            .map(|j| planner.regain_cost(planner.speeds[j], a_run, reach))
            .collect();
        let graph = Graph {
            speeds: &planner.speeds,
            dx: params.dx,
            reach: &planner.reach,
            edge_t: &planner.edge_t,
            edge_c: &planner.edge_c,
            terminal: &planner.terminal,
            time_weight: params.time_weight,
            energy: &planner.energy,
        };
        let stages = (cfg.road.stop_line / params.dx) as usize + 1;
        planner.ctg = CostToGo::new(&graph, stages, params.dv);
        Ok(planner)
    }

    /// The speed levels of the grid, m/s.
    pub fn speeds(&self) -> &[f64] {
        &self.speeds
    }

    /// The first edges of a plan, from speed `v0` over `len` metres to every level within
    /// the acceleration limit: (level, duration, cost).
    pub(super) fn first_edges(
        &self,
        v0: f64,
        len: f64,
    ) -> impl Iterator<Item = (usize, f64, f64)> + '_ {
        let reach = 2.0 * self.a_max * len;
        (0..self.speeds.len())
            .filter(move |&j| (self.speeds[j] * self.speeds[j] - v0 * v0).abs() <= reach)
            .map(move |j| {
                let (t, c) = self.edge(v0, self.speeds[j], len);
                (j, t, c)
            })
    }

    /// Duration and cost of a constant-acceleration move of length `len` from `v0` to `v1`:
    /// truncated energy (nothing while braking) plus the time price. Battery power is cubic
    /// in time along such a move, so Simpson's rule is exact.
    pub(super) fn edge(&self, v0: f64, v1: f64, len: f64) -> (f64, f64) {
        let t = 2.0 * len / (v0 + v1);
        let a = (v1 - v0) / t;
        let energy = if a >= 0.0 {
            let p = |v: f64| self.energy.battery_power(v, a).max(0.0);
            t / 6.0 * (p(v0) + 4.0 * p(0.5 * (v0 + v1)) + p(v1))
        } else {
            0.0
        };
        (t, energy + self.params.time_weight * t)
    }

    /// Cost of regaining the speed limit after the line from `v`: accelerating at `a_run`
    /// (the kinetic energy is paid in full even where the world's exit would cut the
    /// run-up short, so arriving slow is never a saving), then cruising, over the same
    /// distance `reach` for every arrival speed so that the costs compare.
    fn regain_cost(&self, v: f64, a_run: f64, reach: f64) -> f64 {
        let len = (self.v_limit * self.v_limit - v * v).max(0.0) / (2.0 * a_run);
        let run = if len > 0.0 {
            self.edge(v, self.v_limit, len).1
        } else {
            0.0
        };
        let per_metre = self.edge(self.v_limit, self.v_limit, 1.0).1;
        run + (reach - len) * per_metre
    }
}
