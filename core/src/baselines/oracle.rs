//! The full-knowledge bound: a driver of the ego that knows the background traffic's
//! future. The world is deterministic, so at the ego's entry the oracle replays the run on
//! clones of the world: GBTPA and IDM as they are, then GBTPA planning behind the leaders
//! those replays met ([`KnownLeaders`]: a space-time obstacle in the same graph search),
//! round after round with every leader met so far, until a round meets no leader it did
//! not know. It then drives the replayed trajectory of least priced cost (energy plus the
//! time price times the travel time) among those that completed without a collision or a
//! red-light entry. The real run is that replay bit for bit: same world, same driver state.
//!
//! What it knows: every vehicle's future as the replays showed it. What it does not: how
//! the traffic would react to a trajectory no replay drove, and any trajectory outside the
//! graph (its grid, its non-stopping plans, the rules it shares with GBTPA). It is a bound
//! on GBTPA and IDM at the same time price by construction (it can always drive either),
//! and an estimate, not a proof, of the least energy a trip can take at each travel time:
//! `docs/baselines.md` says where it is not one.

use std::sync::Arc;

use super::graph::{GraphParams, GraphPolicy, KnownLeaders};
use super::idm::IdmPolicy;
use crate::config::WorldConfig;
use crate::error::{Error, Result};
use crate::policy::{Policy, run_episode};
use crate::world::{EgoCommand, RunMetrics, World};

/// Rounds of planning behind the known leaders, at most: each round adds the leaders its
/// replay met; three rounds were enough on the grid (most runs stop after one or two,
/// meeting nothing new).
pub const ROUNDS: usize = 3;

/// One of the trajectories the oracle replays before it drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Probe {
    /// The IDM ego.
    Idm,
    /// GBTPA at the oracle's time price, ignoring the traffic ahead.
    Graph,
    /// GBTPA behind every leader met by the replays before it (round 1, 2, ...).
    Behind(usize),
}

/// A replayed trajectory and how it went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Replay {
    pub probe: Probe,
    pub metrics: RunMetrics,
    /// Truncated energy plus the time price times the travel time, J.
    pub cost: f64,
}

impl Replay {
    /// Completed, without a collision or a red-light entry: a trajectory the oracle may
    /// drive.
    pub fn safe(&self) -> bool {
        let m = &self.metrics;
        m.completed && m.collisions == 0 && m.red_light_violations == 0
    }
}

/// A driver the oracle can replay and then drive.
#[derive(Debug, Clone)]
enum Driver {
    Idm(IdmPolicy),
    Graph(Box<GraphPolicy>),
}

impl Driver {
    fn policy(&mut self) -> &mut dyn Policy {
        match self {
            Driver::Idm(p) => p,
            Driver::Graph(p) => p.as_mut(),
        }
    }
}

/// The full-knowledge bound (module docs). One policy per run.
#[derive(Debug, Clone)]
pub struct OraclePolicy {
    /// GBTPA at the oracle's time price, in its state before any run.
    graph: GraphPolicy,
    rounds: usize,
    replays: Vec<Replay>,
    /// The replay being driven (index into `replays`) and its driver.
    driving: Option<(usize, Driver)>,
}

impl OraclePolicy {
    /// The oracle at GBTPA's default grid and time price.
    pub fn new(cfg: &WorldConfig) -> Result<Self> {
        Self::with_params(cfg, &GraphParams::default())
    }

    /// The oracle at the grid and time price of `params`.
    pub fn with_params(cfg: &WorldConfig, params: &GraphParams) -> Result<Self> {
        Ok(Self::around(GraphPolicy::with_params(cfg, params)?))
    }

    /// The oracle around a GBTPA driver in its state before any run (so that its planner
    /// tables, built once, can be shared by cloning).
    pub fn around(graph: GraphPolicy) -> Self {
        Self {
            graph,
            rounds: ROUNDS,
            replays: Vec::new(),
            driving: None,
        }
    }

    /// The oracle with at most `rounds` rounds of planning behind the leaders (0: the
    /// better of GBTPA and IDM in hindsight).
    pub fn with_rounds(mut self, rounds: usize) -> Self {
        self.rounds = rounds;
        self
    }

    /// Every trajectory replayed at the entry, in order (empty before the ego's entry).
    pub fn replays(&self) -> &[Replay] {
        &self.replays
    }

    /// The replay being driven.
    pub fn chosen(&self) -> Option<&Replay> {
        self.driving
            .as_ref()
            .and_then(|(i, _)| self.replays.get(*i))
    }

    /// Runs `driver` on a clone of `world` to the end of the ego's run, recording the
    /// leaders it meets.
    fn replay(&mut self, world: &World, probe: Probe, mut driver: Driver) -> Result<KnownLeaders> {
        let mut w = world.clone();
        let mut met = KnownLeaders::starting_at(w.step_count());
        run_episode(&mut w, driver.policy(), |w| met.record(w))?;
        met.seal();
        let metrics = w
            .ego_run()
            .map(|r| r.metrics())
            .ok_or_else(|| Error::Env("the oracle's replay has no ego run".into()))?;
        let cost = metrics.energy_kj * 1000.0 + self.graph.time_weight() * metrics.travel_time_s;
        self.replays.push(Replay {
            probe,
            metrics,
            cost,
        });
        Ok(met)
    }

    /// Replays the candidates from the entry state `world` and picks the one to drive.
    fn choose(&mut self, world: &World) -> Result<(usize, Driver)> {
        let mut drivers = vec![
            Driver::Idm(IdmPolicy::new()),
            Driver::Graph(Box::new(self.graph.clone())),
        ];
        self.replay(world, Probe::Idm, drivers[0].clone())?;
        let mut known = self.replay(world, Probe::Graph, drivers[1].clone())?;
        for round in 1..=self.rounds {
            let behind = self.graph.clone().behind(Arc::new(known.clone()));
            let driver = Driver::Graph(Box::new(behind));
            drivers.push(driver.clone());
            let met = self.replay(world, Probe::Behind(round), driver)?;
            if known.covers(&met) {
                // Nothing new ahead: another round would plan and drive the same.
                break;
            }
            known = known.merge(&met);
        }
        // The least priced cost among the safe replays; GBTPA's own when none is safe (it
        // was driven exactly so, and the evaluation reports what happened).
        let best = self
            .replays
            .iter()
            .enumerate()
            .filter(|(_, r)| r.safe())
            .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost))
            .map_or(1, |(i, _)| i);
        let driver = drivers
            .get(best)
            .cloned()
            .ok_or_else(|| Error::Env("the oracle lost a replay's driver".into()))?;
        Ok((best, driver))
    }
}

impl Policy for OraclePolicy {
    fn name(&self) -> &'static str {
        "oracle"
    }

    fn act(&mut self, world: &World) -> Result<EgoCommand> {
        if self.driving.is_none() {
            self.driving = Some(self.choose(world)?);
        }
        match &mut self.driving {
            Some((_, driver)) => driver.policy().act(world),
            None => Ok(EgoCommand::default()),
        }
    }
}

#[cfg(test)]
mod tests;
