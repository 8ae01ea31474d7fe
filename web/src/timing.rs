//! How long the policy takes to decide, measured where it runs (the browser's
//! `performance.now()`, or the native clock in tests).

use std::cell::Cell;
use std::rc::Rc;

use ecodrive_core::agent::{ActionSource, HybridAgent};
use ecodrive_core::world::{EgoCommand, World};
use ecodrive_core::{Policy, Result};

/// Milliseconds on a monotonic clock.
#[cfg(target_arch = "wasm32")]
fn now_ms() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map_or(0.0, |p| p.now())
}

#[cfg(not(target_arch = "wasm32"))]
fn now_ms() -> f64 {
    use std::sync::OnceLock;
    use std::time::Instant;
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64() * 1000.0
}

/// Decision times so far.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DecisionStats {
    pub count: u64,
    pub total_ms: f64,
    pub max_ms: f64,
}

impl DecisionStats {
    pub fn mean_ms(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.total_ms / self.count as f64
        }
    }
}

/// The hybrid agent with its decisions timed: the physics steps where it renders its
/// camera frame and runs the network (its own decision count says which); the steps
/// between only hold the last decision.
pub struct Timed<S> {
    agent: HybridAgent<S>,
    stats: Rc<Cell<DecisionStats>>,
}

impl<S: ActionSource> Timed<S> {
    pub fn new(agent: HybridAgent<S>) -> Self {
        Self {
            agent,
            stats: Rc::default(),
        }
    }

    /// The decision times so far, shared with whoever reads them while the agent drives.
    pub fn stats(&self) -> Rc<Cell<DecisionStats>> {
        self.stats.clone()
    }
}

impl<S: ActionSource> Policy for Timed<S> {
    fn name(&self) -> &'static str {
        self.agent.name()
    }

    fn act(&mut self, world: &World) -> Result<EgoCommand> {
        let before = self.agent.decisions();
        let t0 = now_ms();
        let cmd = self.agent.act(world)?;
        if self.agent.decisions() > before {
            let ms = now_ms() - t0;
            let mut s = self.stats.get();
            s.count += 1;
            s.total_ms += ms;
            s.max_ms = s.max_ms.max(ms);
            self.stats.set(s);
        }
        Ok(cmd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecodrive_core::agent::RandomActions;
    use ecodrive_core::policy::run_episode;
    use ecodrive_core::{Scenario, WorldConfig};
    use rand::SeedableRng;

    #[test]
    fn one_timing_per_decision_and_the_same_driving() {
        let cfg = WorldConfig::default();
        let s: Scenario = "C10S30".parse().unwrap();
        let world = |seed| {
            ecodrive_core::World::new(
                &cfg,
                Some(s.entry()),
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            )
            .unwrap()
        };
        let mut timed = Timed::new(HybridAgent::new(RandomActions::new(3)));
        let stats = timed.stats();
        let mut a = world(2);
        run_episode(&mut a, &mut timed, |_| {}).unwrap();
        let mut b = world(2);
        run_episode(&mut b, &mut HybridAgent::new(RandomActions::new(3)), |_| {}).unwrap();
        assert_eq!(
            a.ego_run().unwrap().metrics(),
            b.ego_run().unwrap().metrics()
        );
        // The agent decides at its first step on the road and every 4th after it.
        let acts = a.ego_run().unwrap().steps - 1;
        let st = stats.get();
        assert_eq!(st.count, acts.div_ceil(4));
        assert!(st.max_ms >= st.mean_ms() && st.mean_ms() >= 0.0);
    }
}
