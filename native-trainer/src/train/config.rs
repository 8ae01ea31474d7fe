//! Training hyperparameters by preset. `paper` is the paper's table (SPEC.md); the others
//! change sizes and counts, never the pipeline.

use ecodrive_core::agent::{EnvConfig, RewardWeights};
use ecodrive_core::network::{NetConfig, Preset};
use serde::{Deserialize, Serialize};

use super::learner::LearnConfig;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub preset: Preset,
    pub net: NetConfig,
    pub learn: LearnConfig,
    /// Environment steps (decisions) of the whole run.
    pub steps: u64,
    pub batch: usize,
    /// Random-action steps before learning starts.
    pub observe: u64,
    pub replay: usize,
    /// An update every this many steps.
    pub train_every: u64,
    pub target_every: u64,
    pub eps_start: f64,
    pub eps_end: f64,
    /// Steps over which epsilon falls linearly from `eps_start` to `eps_end`.
    pub eps_steps: u64,
    /// Replay prioritisation exponent and the importance-sampling exponent's start (it is
    /// annealed linearly to 1 at the end of the run).
    pub alpha: f64,
    pub beta_start: f64,
    pub checkpoint_every: u64,
    /// The LSTR reward's weights (the paper's table unless `--reward` changes them).
    #[serde(default)]
    pub reward: RewardWeights,
}

impl TrainConfig {
    /// The training environment: the default world, this run's reward, the camera when
    /// the network reads it.
    pub fn env(&self) -> EnvConfig {
        EnvConfig {
            weights: self.reward,
            camera: self.net.conv.is_some(),
            ..EnvConfig::default()
        }
    }

    pub fn preset(preset: Preset) -> Self {
        let net = preset.net();
        let learn = |lr| LearnConfig {
            lr,
            gamma: 0.99,
            double: true,
        };
        let base = TrainConfig {
            preset,
            net,
            learn: learn(2.5e-4),
            steps: 2_000_000,
            batch: 64,
            observe: 10_000,
            replay: 50_000,
            train_every: 1,
            target_every: 10_000,
            eps_start: 1.0,
            eps_end: 0.00001,
            eps_steps: 2_000_000,
            alpha: 0.6,
            beta_start: 0.4,
            checkpoint_every: 50_000,
            reward: RewardWeights::default(),
        };
        match preset {
            Preset::Paper => base,
            Preset::Cpu | Preset::Vector => TrainConfig {
                learn: learn(5e-4),
                steps: 45_000,
                batch: 32,
                observe: 2_000,
                replay: 50_000,
                train_every: 8,
                target_every: 1_000,
                eps_end: 0.02,
                eps_steps: 30_000,
                checkpoint_every: 5_000,
                ..base
            },
            Preset::Smoke => TrainConfig {
                learn: learn(1e-3),
                steps: 3_000,
                batch: 16,
                observe: 300,
                replay: 2_000,
                train_every: 4,
                target_every: 300,
                eps_end: 0.05,
                eps_steps: 2_000,
                checkpoint_every: 1_000,
                ..base
            },
        }
    }

    /// Sets the run length, keeping the exploration schedule's share of it.
    pub fn with_steps(mut self, steps: u64) -> Self {
        let share = self.eps_steps as f64 / self.steps.max(1) as f64;
        self.eps_steps = ((steps as f64 * share) as u64).max(1);
        self.observe = self.observe.min(steps / 4);
        self.steps = steps;
        self
    }

    /// Epsilon at `step`: linear from start to end over `eps_steps`, then flat; 1 while
    /// observing.
    pub fn epsilon(&self, step: u64) -> f64 {
        if step < self.observe {
            return 1.0;
        }
        let f = (step as f64 / self.eps_steps.max(1) as f64).min(1.0);
        self.eps_start + (self.eps_end - self.eps_start) * f
    }

    /// The importance-sampling exponent at `step`: linear from `beta_start` to 1.
    pub fn beta(&self, step: u64) -> f64 {
        let f = (step as f64 / self.steps.max(1) as f64).min(1.0);
        self.beta_start + (1.0 - self.beta_start) * f
    }

    pub fn learns_at(&self, step: u64) -> bool {
        step >= self.observe && step.is_multiple_of(self.train_every)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_falls_linearly_then_stays_and_beta_anneals_to_one() {
        let c = TrainConfig::preset(Preset::Cpu);
        assert_eq!(c.epsilon(0), 1.0);
        assert_eq!(c.epsilon(c.observe - 1), 1.0, "random while observing");
        let mid = c.epsilon(c.eps_steps / 2);
        assert!((mid - (1.0 + c.eps_end) / 2.0).abs() < 1e-9, "{mid}");
        assert!((c.epsilon(c.eps_steps) - c.eps_end).abs() < 1e-12);
        assert_eq!(c.epsilon(c.steps * 2), c.epsilon(c.eps_steps));
        assert_eq!(c.beta(0), 0.4);
        assert!((c.beta(c.steps / 2) - 0.7).abs() < 1e-9);
        assert_eq!(c.beta(c.steps), 1.0);
        assert_eq!(c.beta(c.steps + 5), 1.0);
    }

    #[test]
    fn the_paper_preset_is_the_papers_table() {
        let c = TrainConfig::preset(Preset::Paper);
        assert_eq!((c.learn.lr, c.learn.gamma, c.batch), (2.5e-4, 0.99, 64));
        assert_eq!(
            (c.observe, c.replay, c.target_every),
            (10_000, 50_000, 10_000)
        );
        assert_eq!((c.steps, c.eps_start, c.eps_end), (2_000_000, 1.0, 0.00001));
        let short = TrainConfig::preset(Preset::Cpu).with_steps(1_000);
        assert_eq!(short.steps, 1_000);
        assert!(short.observe <= 250 && short.eps_steps < 1_000);
    }
}
