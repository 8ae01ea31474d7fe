//! The agent in the world: the controller's timing and the rules in traffic ([`rules`]),
//! the environment's API and determinism ([`env`]), and whole episodes under scripted action
//! sources ([`episodes`]).

mod env;
mod episodes;
mod rules;

use super::*;
use crate::Scenario;

/// No background traffic and no warm-up: the ego alone (fast to run).
pub(super) fn quiet() -> EnvConfig {
    let mut cfg = EnvConfig::default();
    cfg.world.traffic.demand = vec![0.0; 5];
    cfg.world.traffic.warmup = 0.0;
    cfg
}

pub(super) fn scenario(name: &str) -> Scenario {
    name.parse().unwrap()
}

/// A world with the ego entering as `name` says, after the ego's entry step.
pub(super) fn entered(cfg: &crate::WorldConfig, name: &str) -> crate::World {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut world = crate::World::new(cfg, Some(scenario(name).entry()), &mut rng).unwrap();
    world.step(&Default::default());
    world
}

/// [`episode`] with traffic seed 1 and the scenario `name`.
pub(super) fn run(env: &mut Env, name: &str, source: impl ActionSource) -> Vec<Step> {
    episode(env, 1, Some(scenario(name)), source)
}

/// Runs an episode to its end with `source`, returning every step.
pub(super) fn episode(
    env: &mut Env,
    seed: u64,
    s: Option<Scenario>,
    mut source: impl ActionSource,
) -> Vec<Step> {
    let mut obs = env.reset(seed, s).unwrap();
    let mut steps = Vec::new();
    loop {
        let a = source.pick(&obs).unwrap();
        let step = env.step(a.index()).unwrap();
        obs = step.obs.clone();
        let done = step.terminated || step.truncated;
        steps.push(step);
        if done {
            return steps;
        }
    }
}

/// Full throttle until the light turns yellow, then full braking.
pub(super) fn brake_in_yellow(obs: &Obs) -> Action {
    if obs.latest()[1] > 0.0 {
        Action::FULL_BRAKE
    } else {
        Action::FULL_ACCEL
    }
}

pub(super) fn events(steps: &[Step]) -> impl Iterator<Item = &Event> {
    steps.iter().flat_map(|s| &s.info.events)
}
