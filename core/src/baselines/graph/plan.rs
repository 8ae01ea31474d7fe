//! What the planner consumes and produces: green windows at the stop line and speed plans.

use crate::world::Signal;

/// Arrival times at the stop line (s from now) that the plan may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub open: f64,
    pub close: f64,
}

/// The next `count` green windows at world step `step`, each shrunk by `buffer` seconds at
/// both ends and clipped to the future (a window already too short is left out).
pub fn green_windows(signal: &Signal, step: u64, buffer: f64, count: usize) -> Vec<Window> {
    let (green, cycle) = (signal.green(), signal.cycle());
    let c = signal.cycle_second(step);
    let start = if c < green { -c } else { cycle - c };
    (0..=count)
        .map(|i| {
            let s = start + i as f64 * cycle;
            Window {
                open: (s + buffer).max(0.0),
                close: s + green - buffer,
            }
        })
        .filter(|w| w.close >= w.open)
        .take(count)
        .collect()
}

/// One node of a plan: time from the plan's start (s), distance to the stop line (m), speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanNode {
    pub t: f64,
    pub d: f64,
    pub v: f64,
}

/// The planned state at one instant (`d` is negative past the line).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub d: f64,
    pub v: f64,
    pub a: f64,
}

/// A speed profile to the stop line: constant acceleration between consecutive nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub(super) nodes: Vec<PlanNode>,
    pub(super) cost: f64,
}

impl Plan {
    pub fn nodes(&self) -> &[PlanNode] {
        &self.nodes
    }

    /// The node at the stop line.
    pub fn arrival(&self) -> PlanNode {
        self.nodes[self.nodes.len() - 1]
    }

    /// Planned cost, J: truncated energy plus the time price, with regaining the speed
    /// limit after the line.
    pub fn cost(&self) -> f64 {
        self.cost
    }

    /// The planned state `t` seconds after the plan's start; past the arrival, the arrival
    /// speed held.
    pub fn sample(&self, t: f64) -> Sample {
        let last = self.arrival();
        if t >= last.t {
            return Sample {
                d: last.d - last.v * (t - last.t),
                v: last.v,
                a: 0.0,
            };
        }
        let i = self.nodes.partition_point(|n| n.t <= t).max(1) - 1;
        let (n0, n1) = (self.nodes[i], self.nodes[i + 1]);
        let tau = (t - n0.t).max(0.0);
        let a = (n1.v - n0.v) / (n1.t - n0.t);
        Sample {
            d: n0.d - (n0.v * tau + 0.5 * a * tau * tau),
            v: n0.v + a * tau,
            a,
        }
    }
}
