//! The traffic ahead of the ego as a replay of the run showed it: a space-time obstacle
//! for the planner of the full-knowledge bound ([`crate::baselines::OraclePolicy`]).
//!
//! For every physics step of a recorded run, the position of the rear of the nearest
//! vehicle ahead of the ego in its lane (at any distance, not only within radar range).
//! The planner needs the reverse question, "how early may the ego's front be at x?", and
//! asks it of the running minimum from the end: a node at (x, t) is allowed only when the
//! leader's rear stays at least the following gap ahead of x from t on, since the ego,
//! moving forward, is never behind x again. That is necessary for a trajectory that keeps
//! the gap at every step, so the obstacle never rules out a trajectory the guard would let
//! through; it is checked at the graph's nodes only (the guard covers the edges between).

use crate::world::{DT, Kind, World};

/// Leaders' rear positions over a run, merged over any number of recorded runs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KnownLeaders {
    /// World step of the first entry of `rear`.
    start: u64,
    /// Per step from `start`: the nearest leader's rear x in the ego's lane, m (infinite
    /// when none). Merged runs keep the nearest of theirs.
    rear: Vec<f64>,
    /// `rear`'s minimum from each step to the end (non-decreasing): filled by `seal`.
    ahead_from: Vec<f64>,
}

impl KnownLeaders {
    /// An empty record whose first step will be `start`.
    pub fn starting_at(start: u64) -> Self {
        Self {
            start,
            ..Self::default()
        }
    }

    /// Records the state after a step: the ego's leader's rear, or nothing to fear when
    /// the ego has no leader (or is off the road).
    pub fn record(&mut self, world: &World) {
        let step = world.step_count();
        if step < self.start {
            return;
        }
        let rear = world
            .vehicles()
            .iter()
            .position(|v| v.kind == Kind::Ego)
            .and_then(|i| {
                world
                    .leader_of(i)
                    .map(|(gap, _, _)| world.vehicles()[i].x + gap)
            })
            .unwrap_or(f64::INFINITY);
        let k = (step - self.start) as usize;
        if self.rear.len() <= k {
            self.rear.resize(k + 1, f64::INFINITY);
        }
        self.rear[k] = rear;
        self.ahead_from.clear();
    }

    /// Both records in one: per step the nearer of the two leaders (a vehicle either run
    /// met is an obstacle for the plan).
    pub fn merge(&self, other: &KnownLeaders) -> KnownLeaders {
        let start = self.start.min(other.start);
        let end = (self.start + self.rear.len() as u64).max(other.start + other.rear.len() as u64);
        let at = |r: &KnownLeaders, step: u64| {
            step.checked_sub(r.start)
                .and_then(|k| r.rear.get(k as usize).copied())
                .unwrap_or(f64::INFINITY)
        };
        let rear = (start..end)
            .map(|s| at(self, s).min(at(other, s)))
            .collect();
        let mut merged = KnownLeaders {
            start,
            rear,
            ahead_from: Vec::new(),
        };
        merged.seal();
        merged
    }

    /// Prepares the lookups (done by `merge`; call after the last `record`).
    pub fn seal(&mut self) {
        self.ahead_from = self.rear.clone();
        for k in (0..self.ahead_from.len().saturating_sub(1)).rev() {
            self.ahead_from[k] = self.ahead_from[k].min(self.ahead_from[k + 1]);
        }
    }

    /// Steps recorded.
    pub fn len(&self) -> usize {
        self.rear.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rear.is_empty()
    }

    /// The earliest world time (s) from which the leaders stay at least `x` ahead for the
    /// rest of the record: when the ego's front may be `gap` behind `x` (the caller adds
    /// the gap). Before the record starts nothing is known (no constraint); past its end,
    /// nothing is in the way.
    pub fn earliest(&self, x: f64) -> f64 {
        if self.ahead_from.len() != self.rear.len() {
            // Not sealed: known nothing, constrain nothing (the planner seals its copy).
            return f64::NEG_INFINITY;
        }
        let k = self.ahead_from.partition_point(|&r| r < x);
        (self.start + k as u64) as f64 * DT
    }

    /// Whether every step's leader of `other` is at least as far ahead as in `self`: a run
    /// that recorded `other` met nothing that `self` did not already hold.
    pub fn covers(&self, other: &KnownLeaders) -> bool {
        other.rear.iter().enumerate().all(|(k, &r)| {
            let step = other.start + k as u64;
            let mine = step
                .checked_sub(self.start)
                .and_then(|j| self.rear.get(j as usize).copied())
                .unwrap_or(f64::INFINITY);
            mine <= r
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn known(start: u64, rear: &[f64]) -> KnownLeaders {
        let mut k = KnownLeaders {
            start,
            rear: rear.to_vec(),
            ahead_from: Vec::new(),
        };
        k.seal();
        k
    }

    #[test]
    fn the_earliest_time_waits_until_the_leader_stays_ahead() {
        // A leader at 10 m, 20 m, then a cut-in at 15 m, then 30 m: 14 m is clear from
        // step 1 on (20, 15, 30 m ahead), but 16 m only from step 3: at step 1 the leader
        // is 20 m ahead, yet the cut-in at 15 m comes after it.
        let k = known(100, &[10.0, 20.0, 15.0, 30.0]);
        assert_eq!(k.earliest(14.0), 101.0 * DT);
        assert_eq!(k.earliest(16.0), 103.0 * DT);
        assert_eq!(k.earliest(5.0), 100.0 * DT);
        // Beyond every recorded leader: only after the record.
        assert_eq!(k.earliest(31.0), 104.0 * DT);
    }

    #[test]
    fn merging_keeps_the_nearer_leader_of_each_step() {
        let a = known(10, &[5.0, 8.0]);
        let b = known(11, &[6.0, 9.0]);
        let m = a.merge(&b);
        assert_eq!(m.rear, [5.0, 6.0, 9.0]);
        assert!(m.covers(&a) && m.covers(&b));
        assert!(!a.covers(&b), "b's third step had a leader a did not know");
    }
}
