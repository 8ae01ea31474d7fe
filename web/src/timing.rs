//! How long the policy takes to decide, measured where it runs (the browser's
//! `performance.now()`, or the native clock in tests).

use std::cell::Cell;
use std::rc::Rc;

use ecodrive_core::Policy;
use ecodrive_core::world::{EgoCommand, World};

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

/// A policy whose decision steps are timed: every `every`-th physics step with the ego on
/// the road (where the hybrid agent renders its camera frame and runs the network); the
/// steps between only hold the last decision.
pub struct Timed<P> {
    inner: P,
    every: u64,
    steps: u64,
    stats: Rc<Cell<DecisionStats>>,
}

impl<P: Policy> Timed<P> {
    pub fn new(inner: P, every: usize) -> (Self, Rc<Cell<DecisionStats>>) {
        let stats = Rc::new(Cell::new(DecisionStats::default()));
        let timed = Self {
            inner,
            every: every.max(1) as u64,
            steps: 0,
            stats: stats.clone(),
        };
        (timed, stats)
    }
}

impl<P: Policy> Policy for Timed<P> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn act(&mut self, world: &World) -> EgoCommand {
        let decides = self.steps.is_multiple_of(self.every);
        self.steps += 1;
        if !decides {
            return self.inner.act(world);
        }
        let t0 = now_ms();
        let cmd = self.inner.act(world);
        let ms = now_ms() - t0;
        let mut s = self.stats.get();
        s.count += 1;
        s.total_ms += ms;
        s.max_ms = s.max_ms.max(ms);
        self.stats.set(s);
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecodrive_core::baselines::IdmPolicy;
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
        let (mut timed, stats) = Timed::new(IdmPolicy::new(), 4);
        let mut a = world(2);
        run_episode(&mut a, &mut timed, |_| {});
        let mut b = world(2);
        run_episode(&mut b, &mut IdmPolicy::new(), |_| {});
        assert_eq!(
            a.ego_run().unwrap().metrics(),
            b.ego_run().unwrap().metrics()
        );
        let acts = a.ego_run().unwrap().steps - 1;
        let st = stats.get();
        assert_eq!(st.count, acts.div_ceil(4));
        assert!(st.max_ms >= st.mean_ms() && st.mean_ms() >= 0.0);
    }
}
