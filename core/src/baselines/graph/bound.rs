//! Lower bounds on the cost still to come, for the search's branch and bound. They never
//! overestimate, so pruning with them keeps the search's result; and since they price how
//! early or late a label is, they are also what a cell compares its labels by. Both are
//! tables over (stage, level) built once per planner.
//!
//! The dual bound. Drop the green window and the graph shrinks to (stage, level): its exact
//! cost-to-go at time price p, h_p(n, j), is a backward programme over a few thousand
//! nodes. The window comes back by Lagrangian relaxation: a path that arrives no earlier
//! than `open` from time t takes T >= open - t, so for any mu >= 0 its cost is at least
//! mu (open - t) + h_(lambda - mu)(n, j); one that arrives no later than `close` costs at
//! least h_(lambda + mu)(n, j) - mu (close - t). The bound is the largest over a few mu.
//!
//! The slowdown bound. The dual bound is weak when the ego must lose time (arriving later
//! costs energy then, which no time price captures). A path that must take T >= L over d
//! metres has mean, hence lowest, speed v_m <= d / L. It pays, at least: the kinetic energy
//! from v_m back to the speed limit over the drive efficiency (truncated accounting
//! recovers nothing while braking); the driving resistance at v_m on every metre not
//! covered by a braking edge, and braking edges go one level down each, so only j - j_m of
//! them come free; any further free edge needs a climb first, which costs more than the
//! resistance it saves except at the lowest levels, where such edges are so slow that the
//! time left caps the saving. Plus the time price of L and the least rest of any terminal
//! cost.

use crate::ego::energy::EnergyParams;

/// Multipliers (times the time weight) of the early and late dual bounds; 0 gives
/// h_lambda. Beyond 1 the early price turns negative and crawling forever pays, so the
/// bound is worthless there.
const EARLY: [f64; 9] = [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0];
const LATE: [f64; 2] = [1.0, 3.0];
const K: usize = EARLY.len() + LATE.len();

/// What the tables are built from.
pub(super) struct Graph<'a> {
    pub speeds: &'a [f64],
    pub dx: f64,
    pub reach: &'a [(usize, usize)],
    pub edge_t: &'a [f64],
    pub edge_c: &'a [f64],
    pub terminal: &'a [f64],
    pub time_weight: f64,
    pub energy: &'a EnergyParams,
}

/// The bound tables over every stage and level.
#[derive(Debug, Clone)]
pub(super) struct CostToGo {
    /// Multipliers in J/s, early ones first.
    mu: [f64; K],
    /// h[(n * levels + j) * K + k]: n stages from the line, level j, multiplier k.
    h: Vec<f64>,
    /// slow[(n * levels + j) * levels + jm]: the slowdown bound's energy part for a lowest
    /// level of at most jm (<= j), without the time price and the terminal rest.
    slow: Vec<f64>,
    levels: usize,
    dv: f64,
    dx: f64,
    time_weight: f64,
    /// The least part of any terminal cost that is not the kinetic energy to the limit.
    rest_min: f64,
    /// The most a path can save per second by climbing a level to brake for free, J/s.
    saw_rate: f64,
}

impl CostToGo {
    /// A table for no stages, until the planner has its edges.
    pub(super) fn empty() -> Self {
        Self {
            mu: [0.0; K],
            h: Vec::new(),
            slow: Vec::new(),
            levels: 1,
            dv: 1.0,
            dx: 1.0,
            time_weight: 0.0,
            rest_min: 0.0,
            saw_rate: 0.0,
        }
    }

    /// Builds both tables for `stages` stages before the line; `dv` is the uniform level
    /// step (the top step, to the speed limit, may be smaller).
    pub(super) fn new(g: &Graph, stages: usize, dv: f64) -> Self {
        let ns = g.speeds.len();
        let lambda = g.time_weight;
        let mut mu = [0.0; K];
        for (k, f) in EARLY.iter().chain(&LATE).enumerate() {
            mu[k] = f * lambda;
        }
        // The price of a second under multiplier k, relative to the time weight.
        let shift = |k: usize| if k < EARLY.len() { -mu[k] } else { mu[k] };
        let mut h = vec![0.0; (stages + 1) * ns * K];
        for j in 0..ns {
            h[j * K..(j + 1) * K].fill(g.terminal[j]);
        }
        for n in 1..=stages {
            for j in 0..ns {
                let (lo, hi) = g.reach[j];
                for k in 0..K {
                    h[(n * ns + j) * K + k] = (lo..=hi)
                        .map(|j2| {
                            g.edge_c[j * ns + j2]
                                + shift(k) * g.edge_t[j * ns + j2]
                                + h[((n - 1) * ns + j2) * K + k]
                        })
                        .fold(f64::INFINITY, f64::min);
                }
            }
        }
        let e = g.energy;
        let ke = 0.5 * e.mass / (e.driveline_eff * e.motor_eff);
        let v_limit = g.speeds[ns - 1];
        let ke_to_limit = |v: f64| ke * (v_limit * v_limit - v * v).max(0.0);
        let rest_min = (0..ns)
            .map(|j| g.terminal[j] - ke_to_limit(g.speeds[j]))
            .fold(f64::INFINITY, f64::min);
        let eff = e.driveline_eff * e.motor_eff;
        // Driving resistance per metre at each level.
        let per_metre: Vec<f64> = g
            .speeds
            .iter()
            .map(|&v| e.wheel_power(v, 0.0) / v / eff)
            .collect();
        // A climb of one level followed by a free braking edge beats paying resistance on
        // that edge only at the lowest speeds; those edges are slow, so within the time
        // left their saving is at most `saw_rate` per second.
        let mut saw_rate: f64 = 0.0;
        for i in 0..ns - 1 {
            let (u, w) = (g.speeds[i], g.speeds[i + 1]);
            let climb = ke * (w * w - u * u);
            let drop_time = 2.0 * g.dx / (u + w);
            for &r in &per_metre[..=i] {
                saw_rate = saw_rate.max((r * g.dx - climb) / drop_time);
            }
        }
        let mut slow = vec![0.0; (stages + 1) * ns * ns];
        for n in 0..=stages {
            for j in 0..ns {
                let row = &mut slow[(n * ns + j) * ns..][..ns];
                let mut best = f64::INFINITY;
                for jm in 0..=j {
                    let paid = (n as f64 - (j - jm) as f64).max(0.0) * g.dx;
                    best = best.min(ke_to_limit(g.speeds[jm]) + per_metre[jm] * paid);
                    row[jm] = best;
                }
                row[j + 1..].fill(best);
            }
        }
        Self {
            mu,
            h,
            slow,
            levels: ns,
            dv,
            dx: g.dx,
            time_weight: lambda,
            rest_min,
            saw_rate,
        }
    }

    /// Stages the tables cover.
    pub(super) fn stages(&self) -> usize {
        (self.h.len() / (self.levels * K)).saturating_sub(1)
    }

    /// A lower bound on the cost from stage `n`, level `j` at time `t` to the exit, given
    /// arrival at the line within [open, close] and at least `fast` seconds to get there.
    pub(super) fn lower(
        &self,
        n: usize,
        j: usize,
        t: f64,
        fast: f64,
        open: f64,
        close: f64,
    ) -> f64 {
        let h = &self.h[(n * self.levels + j) * K..][..K];
        let (early, late) = (EARLY.len(), K);
        let dual_early = (0..early).map(|k| h[k] + self.mu[k] * (open - t));
        let dual_late = (early..late).map(|k| h[k] - self.mu[k] * (close - t));
        let best = dual_early
            .chain(dual_late)
            .fold(f64::NEG_INFINITY, f64::max);
        let left = open - t;
        let (time, jm) = if left > fast {
            // The highest level not above the mean speed the window allows.
            let v_mean = n as f64 * self.dx / left;
            match ((v_mean / self.dv) as usize).checked_sub(1) {
                Some(jm) => (left, jm.min(j)),
                None => return f64::INFINITY,
            }
        } else {
            (fast, j)
        };
        let slow = self.slow[(n * self.levels + j) * self.levels + jm]
            - self.saw_rate * (close - t).max(0.0);
        best.max(self.time_weight * time + slow + self.rest_min)
    }

    /// The time price (J/s) under multiplier `k`.
    pub(super) fn price(&self, k: usize, lambda: f64) -> f64 {
        if k < EARLY.len() {
            lambda - self.mu[k]
        } else {
            lambda + self.mu[k]
        }
    }

    /// h under multiplier `k` at stage `n`, level `j`.
    pub(super) fn h(&self, k: usize, n: usize, j: usize) -> f64 {
        self.h[(n * self.levels + j) * K + k]
    }

    /// Number of multipliers.
    pub(super) fn count(&self) -> usize {
        K
    }
}
