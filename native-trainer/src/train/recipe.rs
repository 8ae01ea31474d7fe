//! Ensemble recipes: several training runs, each a run recipe with its seed and settings,
//! whose averaged last snapshots act as one policy on the mean of their Q-values
//! (`ecodrive ensemble --recipe`, `make experiment`'s shipped recipe, docs/training.md).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use ecodrive_core::network::weights::MAX_ENSEMBLE;
use serde::{Deserialize, Serialize};

use super::TrainConfig;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleRecipe {
    /// The member runs, in the ensemble's order.
    pub members: Vec<MemberRecipe>,
    /// How many of each run's last snapshots its average takes.
    pub average_last: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemberRecipe {
    /// A run recipe, relative to the ensemble recipe's folder.
    pub recipe: PathBuf,
    pub seed: u64,
    /// `--set` pairs over that recipe.
    #[serde(default)]
    pub set: Vec<String>,
}

/// A member run as it trains: its whole config and training seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub cfg: TrainConfig,
    pub seed: u64,
}

impl Member {
    /// The steps of the snapshots its average takes: the run's last `k` checkpoints.
    pub fn averaged_steps(&self, k: usize) -> Vec<u64> {
        let every = self.cfg.checkpoint_every;
        let last = self.cfg.steps / every;
        (last + 1 - k as u64..=last).map(|c| c * every).collect()
    }
}

/// Whether a recipe file is an ensemble's (it lists `members`) rather than one run's.
pub fn is_ensemble(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v.get("members").is_some())
}

impl EnsembleRecipe {
    /// The recipe and its members' configs, checked: 2 to `MAX_ENSEMBLE` runs trained for
    /// one task (the fields `ecodrive ensemble` requires alike), each with enough
    /// snapshots to average.
    pub fn read(path: &Path) -> Result<(Self, Vec<Member>)> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the ensemble recipe {}", path.display()))?;
        let recipe: EnsembleRecipe = serde_json::from_str(&text)
            .with_context(|| format!("the ensemble recipe {}", path.display()))?;
        let members = recipe
            .members(path.parent().unwrap_or(Path::new(".")))
            .with_context(|| format!("the ensemble recipe {}", path.display()))?;
        Ok((recipe, members))
    }

    fn members(&self, dir: &Path) -> Result<Vec<Member>> {
        if !(2..=MAX_ENSEMBLE).contains(&self.members.len()) {
            bail!(
                "{} members: an ensemble holds 2 to {MAX_ENSEMBLE}",
                self.members.len()
            );
        }
        let mut out: Vec<Member> = Vec::with_capacity(self.members.len());
        for (i, m) in self.members.iter().enumerate() {
            let name = format!("member {} ({}, seed {})", i + 1, m.recipe.display(), m.seed);
            let cfg = TrainConfig::read(&dir.join(&m.recipe))
                .and_then(|c| c.with_sets(&m.set))
                .with_context(|| name.clone())?;
            let snapshots = cfg.steps / cfg.checkpoint_every;
            if self.average_last < 2 || self.average_last as u64 > snapshots {
                bail!(
                    "{name}: average_last {} of a run with {snapshots} snapshots; average 2 to \
                     all of them",
                    self.average_last
                );
            }
            if let Some(first) = out.first()
                && !same_task(&first.cfg, &cfg)
            {
                bail!(
                    "{name} is not trained for member 1's task: preset, net, reward, decision \
                     period, discount, returns, demonstrations, stop rule and shaping must all match"
                );
            }
            out.push(Member { cfg, seed: m.seed });
        }
        Ok(out)
    }
}

/// What `ecodrive ensemble` asks alike of its networks, read from the training configs
/// (queue start in training, exploration and the run's length may differ).
fn same_task(a: &TrainConfig, b: &TrainConfig) -> bool {
    a.preset == b.preset
        && a.net == b.net
        && a.reward == b.reward
        && a.decision_every == b.decision_every
        && (a.learn.gamma, a.learn.imitation, a.learn.margin)
            == (b.learn.gamma, b.learn.imitation, b.learn.margin)
        && a.n_step == b.n_step
        && (a.demo, a.demo_driver, a.demo_price, a.dagger)
            == (b.demo, b.demo_driver, b.demo_price, b.dagger)
        && a.stop_rule == b.stop_rule
        && a.shaping == b.shaping
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn members_are_run_recipes_with_their_seeds_and_settings_and_bad_ones_are_named() {
        let dir =
            std::env::temp_dir().join(format!("ecodrive-ensemble-recipe-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let run = TrainConfig::preset(ecodrive_core::network::Preset::Smoke).with_steps(1000);
        let run = TrainConfig {
            checkpoint_every: 200,
            ..run
        };
        write(&dir, "run.json", &serde_json::to_string(&run).unwrap());
        let ensemble = |members: &str, k: usize| {
            let text = format!(r#"{{"members": [{members}], "average_last": {k}}}"#);
            write(&dir, "ens.json", &text)
        };
        let path = ensemble(
            r#"{"recipe": "run.json", "seed": 4},
               {"recipe": "run.json", "seed": 5, "set": ["queue_start=false", "eps_steps=900"]}"#,
            3,
        );
        assert!(is_ensemble(&path) && !is_ensemble(&dir.join("run.json")));
        let as_run = format!("{:#}", TrainConfig::read(&path).unwrap_err());
        assert!(
            as_run.contains("ens.json is an ensemble recipe"),
            "{as_run}"
        );
        let (recipe, members) = EnsembleRecipe::read(&path).unwrap();
        assert_eq!(recipe.average_last, 3);
        assert_eq!((members[0].seed, members[1].seed), (4, 5));
        assert_eq!(members[0].cfg, run);
        assert!(!members[1].cfg.queue_start && members[1].cfg.eps_steps == 900);
        assert_eq!(members[1].averaged_steps(3), [600, 800, 1000]);

        let err = |path: &Path| format!("{:#}", EnsembleRecipe::read(path).unwrap_err());
        let one = ensemble(r#"{"recipe": "run.json", "seed": 4}"#, 2);
        assert!(err(&one).contains("1 members"), "{}", err(&one));
        let deep = ensemble(
            r#"{"recipe": "run.json", "seed": 4}, {"recipe": "run.json", "seed": 5}"#,
            6,
        );
        assert!(err(&deep).contains("average_last 6 of a run with 5 snapshots"));
        let other = ensemble(
            r#"{"recipe": "run.json", "seed": 4},
               {"recipe": "run.json", "seed": 5, "set": ["reward.energy=0.5"]}"#,
            2,
        );
        assert!(err(&other).contains("member 2 (run.json, seed 5) is not trained for"));
        // Refused before any training, as `ecodrive ensemble` would refuse the networks.
        let other_rule = ensemble(
            r#"{"recipe": "run.json", "seed": 4},
               {"recipe": "run.json", "seed": 5, "set": ["stop_rule=arrival"]}"#,
            2,
        );
        assert!(err(&other_rule).contains("member 2 (run.json, seed 5) is not trained for"));
        let other_shaping = ensemble(
            r#"{"recipe": "run.json", "seed": 4},
               {"recipe": "run.json", "seed": 5, "set": ["shaping=1.2"]}"#,
            2,
        );
        assert!(err(&other_shaping).contains("stop rule and shaping must all match"));
        let missing = ensemble(
            r#"{"recipe": "run.json", "seed": 4}, {"recipe": "gone.json", "seed": 5}"#,
            2,
        );
        assert!(err(&missing).contains("gone.json"), "{}", err(&missing));
        let bad_set = ensemble(
            r#"{"recipe": "run.json", "seed": 4}, {"recipe": "run.json", "seed": 5, "set": ["nope=1"]}"#,
            2,
        );
        assert!(err(&bad_set).contains("no training setting `nope`"));
        let typo = write(&dir, "typo.json", r#"{"members": [], "average": 2}"#);
        assert!(err(&typo).contains("typo.json"), "{}", err(&typo));
        std::fs::remove_dir_all(&dir).ok();
    }
}
