//! GBTPA (Hao et al. 2018), the paper's model-based eco-driving baseline.
//!
//! [`Planner`] finds the minimum-cost speed profile to the stop line by dynamic programming
//! over a graph whose nodes are (distance, time, speed) states and whose edges are
//! constant-acceleration moves within the ego's limits; arrival at the line is allowed only
//! inside a green window shrunk by a safety buffer. [`GraphPolicy`] follows the plan under a
//! car-following guard, replans when the plan is violated or stale, and shares the IDM
//! ego's lane-change rule, emergency brake and signal obedience. `docs/baselines.md`
//! explains the choices and the measured planning time.

mod bound;
mod grid;
mod leaders;
mod plan;
mod policy;
mod search;
mod upper;

pub use grid::Planner;
pub use leaders::KnownLeaders;
pub use plan::{Plan, PlanNode, Sample, Window, green_windows};
pub use policy::GraphPolicy;
pub use search::MIN_PLAN_DISTANCE;

use crate::error::{Error, Result};

/// The planner's grid, cost and replanning settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphParams {
    /// Distance between graph stages, m. Stages sit at whole multiples of it before the stop
    /// line, so the edge tables are computed once.
    pub dx: f64,
    /// Speed step of the grid, m/s (levels dv, 2 dv, ..., and the speed limit itself).
    pub dv: f64,
    /// Width of a time bucket, s: each (distance, speed, bucket) cell keeps two labels with
    /// their exact times, the best by cost plus lower bound and the earliest.
    pub bucket: f64,
    /// Price of one second of travel, J/s, added to the truncated energy of every edge so
    /// that the plan does not dawdle when the light allows going. The default, 4 kJ/s, is
    /// about what the car draws cruising at the limit (3.97 kW): on an open road the limit
    /// is then the cheapest speed, and the plan slows only where the signal makes it pay.
    pub time_weight: f64,
    /// Arrival is allowed from this many seconds after the start of green until this many
    /// seconds before its end.
    pub green_buffer: f64,
    /// A plan older than this is replaced, s.
    pub replan_every: f64,
    /// Least time between replans when the plan is violated or none exists, s.
    pub min_replan: f64,
    /// The plan counts as violated when the ego is this far from its planned position, m...
    pub tol_x: f64,
    /// ...or this far from its planned speed, m/s.
    pub tol_v: f64,
}

impl Default for GraphParams {
    fn default() -> Self {
        Self {
            dx: 5.0,
            dv: 0.5,
            bucket: 1.0,
            time_weight: 4000.0,
            green_buffer: 1.0,
            replan_every: 3.0,
            min_replan: 1.0,
            tol_x: 3.0,
            tol_v: 1.5,
        }
    }
}

impl GraphParams {
    /// Rejects values outside their ranges, naming the field.
    pub fn validate(&self) -> Result<()> {
        let check = |field: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(Error::range(field, v, &format!("[{lo}, {hi}]")))
            }
        };
        check("graph.dx", self.dx, 1.0, 50.0)?;
        check("graph.dv", self.dv, 0.1, 5.0)?;
        check("graph.bucket", self.bucket, 0.05, 5.0)?;
        check("graph.time_weight", self.time_weight, 0.0, 1e5)?;
        check("graph.green_buffer", self.green_buffer, 0.0, 10.0)?;
        check("graph.replan_every", self.replan_every, 0.1, 60.0)?;
        check(
            "graph.min_replan",
            self.min_replan,
            crate::world::DT,
            self.replan_every,
        )?;
        check("graph.tol_x", self.tol_x, 0.1, 100.0)?;
        check("graph.tol_v", self.tol_v, 0.1, 20.0)
    }
}

#[cfg(test)]
mod tests;
