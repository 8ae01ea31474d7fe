//! Training hyperparameters by preset. `paper` is the paper's table (SPEC.md); the others
//! change sizes and counts, never the pipeline.

use anyhow::{Context, Result, bail};
use ecodrive_core::agent::manager::StopRule;
use ecodrive_core::agent::{EnvConfig, RewardWeights};
use ecodrive_core::config::{EgoConfig, WorldConfig};
use ecodrive_core::network::{NetConfig, Preset};
use serde::{Deserialize, Serialize};

use super::learner::LearnConfig;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// Returns over this many decisions (1: one-step TD targets).
    #[serde(default = "one")]
    pub n_step: usize,
    /// Physics steps (of 0.02 s) per decision: the paper's 4 (0.08 s), or longer to hold
    /// each action longer. The exported policy decides at the same period.
    #[serde(default = "paper_decision_every")]
    pub decision_every: usize,
    /// Share of the training episodes a baseline drives instead of the learner
    /// (demonstrations: its decisions, as the nearest actions, go into the replay like the
    /// learner's own). 0: none, the paper's training.
    #[serde(default)]
    pub demo: f64,
    /// The baseline that drives the demonstrations.
    #[serde(default)]
    pub demo_driver: Teacher,
    /// The time price of a planning teacher (`graph`, `oracle`), J/s: the weight its search
    /// puts on a second of travel. None: GBTPA's default, 4 kJ/s.
    #[serde(default)]
    pub demo_price: Option<f64>,
    /// DAgger (Ross, Gordon and Bagnell 2011): share of the learner's own episodes the
    /// demonstrations' teacher watches, labelling each decision with its action at the
    /// learner's state, which the margin loss (`learn.imitation`) then teaches: the
    /// teacher's answer where the learner's mistakes lead, off the teacher's own path.
    /// 0 (the default): none.
    #[serde(default)]
    pub dagger: f64,
    /// Range of the training trips' demand, veh/h in every lane, drawn per trip (`--set
    /// demand=[120,900]`, the stress sweep's range); None: the world's 360 veh/h.
    #[serde(default)]
    pub demand: Option<[f64; 2]>,
    /// The hybrid agent's queue start in the training trips (`--set queue_start=false`:
    /// off, as the shipped policy was trained, before the rule existed). Evaluation and
    /// the page always run it.
    #[serde(default = "on")]
    pub queue_start: bool,
    /// The stop-in-red variant of the training trips (`--set stop_rule=arrival`: let
    /// through in red an ego that reaches the line after green); the exported policy
    /// drives with it.
    #[serde(default)]
    pub stop_rule: StopRule,
    /// Potential-based shaping, reward per second of the earliest crossing (an addition;
    /// 0, the default, is none): each stored decision's reward gains `shaping * (eta -
    /// gamma * eta')`, eta the earliest the ego could cross the stop line with the road to
    /// itself before the decision and eta' after it (core's `earliest_crossing`, 0 at the
    /// end). Missing a green is then charged on the decision that misses it, not 40 s
    /// later; the charges of a potential telescope along every trip (Ng, Harada and
    /// Russell 1999), so the best policy is the unshaped reward's.
    #[serde(default)]
    pub shaping: f64,
}

/// A baseline that demonstrates.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Teacher {
    /// GBTPA at its default time price: the driver that times the light.
    #[default]
    Graph,
    Idm,
    /// The full-knowledge planner (GBTPA against the replayed future traffic): a
    /// privileged teacher; the learner still sees only its own observations.
    Oracle,
}

impl Teacher {
    /// Its name in configs and manifests.
    pub fn name(self) -> &'static str {
        match self {
            Teacher::Graph => "graph",
            Teacher::Idm => "idm",
            Teacher::Oracle => "oracle",
        }
    }
}

fn on() -> bool {
    true
}

fn one() -> usize {
    1
}

fn paper_decision_every() -> usize {
    EgoConfig::default().decision_every
}

/// `a=1,b=[2,3]` as `a=1` and `b=[2,3]`: commas inside brackets belong to the value.
fn split_pairs(text: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0i32, 0);
    for (i, c) in text.char_indices() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&text[start..]);
    out
}

impl TrainConfig {
    /// The training environment: the default world, this run's reward, the camera when
    /// the network reads it.
    pub fn env(&self) -> EnvConfig {
        let mut world = WorldConfig::default();
        world.ego.decision_every = self.decision_every;
        EnvConfig {
            world,
            weights: self.reward,
            camera: self.net.conv.is_some(),
            demand_vph: self.demand,
            queue_start: self.queue_start,
            stop_rule: self.stop_rule,
            ..EnvConfig::default()
        }
    }

    /// A whole config from a JSON file (a run's config.json or a recipe), validated.
    pub fn read(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the training config {}", path.display()))?;
        if super::recipe::is_ensemble(path) {
            bail!(
                "{} is an ensemble recipe (several runs): build it with `ecodrive ensemble \
                 --recipe`",
                path.display()
            );
        }
        let cfg: TrainConfig = serde_json::from_str(&text)
            .with_context(|| format!("the training config {}", path.display()))?;
        cfg.validate()
            .with_context(|| format!("the training config {}", path.display()))?;
        Ok(cfg)
    }

    /// Checks every field, naming the one out of range.
    pub fn validate(&self) -> Result<()> {
        let range = |name: &str, ok: bool, want: &str, v: String| {
            if ok {
                Ok(())
            } else {
                bail!("training config: {name} = {v} ({want})")
            }
        };
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        let l = &self.learn;
        range("steps", self.steps >= 1, ">= 1", self.steps.to_string())?;
        range(
            "batch",
            (1..=4096).contains(&self.batch),
            "1..=4096",
            self.batch.to_string(),
        )?;
        range(
            "replay",
            self.replay >= self.batch,
            ">= batch",
            self.replay.to_string(),
        )?;
        for (name, v) in [
            ("train_every", self.train_every),
            ("target_every", self.target_every),
            ("eps_steps", self.eps_steps),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            range(name, v >= 1, ">= 1", v.to_string())?;
        }
        for (name, v) in [
            ("learn.gamma", l.gamma),
            ("eps_start", self.eps_start),
            ("eps_end", self.eps_end),
            ("alpha", self.alpha),
            ("beta_start", self.beta_start),
            ("demo", self.demo),
            ("dagger", self.dagger),
        ] {
            range(name, unit(v), "0..=1", v.to_string())?;
        }
        for (name, v) in [("learn.lr", Some(l.lr)), ("learn.lr_end", l.lr_end)] {
            if let Some(v) = v {
                range(
                    name,
                    v.is_finite() && v > 0.0 && v <= 1.0,
                    "0 < lr <= 1",
                    v.to_string(),
                )?;
            }
        }
        for (name, v) in [
            ("learn.imitation", l.imitation),
            ("learn.margin", l.margin),
            ("shaping", self.shaping),
        ] {
            range(
                name,
                v.is_finite() && v >= 0.0,
                "finite, >= 0",
                v.to_string(),
            )?;
        }
        range(
            "dagger",
            self.dagger == 0.0 || l.imitation > 0.0,
            "its labels teach through the margin loss: set learn.imitation > 0",
            self.dagger.to_string(),
        )?;
        if let Some(p) = self.demo_price {
            range(
                "demo_price",
                p.is_finite() && p >= 0.0,
                "finite, >= 0 J/s",
                p.to_string(),
            )?;
            range(
                "demo_price",
                self.demo_driver != Teacher::Idm,
                "IDM plans nothing to price; set it for demo_driver graph or oracle",
                p.to_string(),
            )?;
        }
        range(
            "n_step",
            (1..=64).contains(&self.n_step),
            "1..=64",
            self.n_step.to_string(),
        )?;
        self.net.validate()?;
        self.env().validate()?;
        Ok(())
    }

    /// The config with `key=value` pairs applied over its JSON fields (dotted for nested
    /// ones: `learn.gamma=0.995`, `n_step=3`), then validated. Only existing fields can be
    /// set, to values of their type.
    pub fn with_sets(self, pairs: &[String]) -> Result<Self> {
        let mut json = serde_json::to_value(&self)?;
        for pair in pairs.iter().flat_map(|p| split_pairs(p)).map(str::trim) {
            if pair.is_empty() {
                continue;
            }
            let (key, value) = pair
                .split_once('=')
                .with_context(|| format!("--set `{pair}` is not KEY=VALUE"))?;
            let (key, value) = (key.trim(), value.trim());
            let mut slot = &mut json;
            for part in key.split('.') {
                slot = slot
                    .get_mut(part)
                    .with_context(|| format!("--set: no training setting `{key}`"))?;
            }
            if slot.is_object() {
                bail!("--set: `{key}` is a group; set one of its fields");
            }
            *slot = serde_json::from_str(value)
                .or_else(|_| serde_json::to_value(value))
                .with_context(|| format!("--set {key}: `{value}`"))?;
        }
        let cfg: TrainConfig =
            serde_json::from_value(json).with_context(|| format!("--set {}", pairs.join(",")))?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn preset(preset: Preset) -> Self {
        let net = preset.net();
        let learn = |lr| LearnConfig {
            lr,
            lr_end: None,
            gamma: 0.99,
            double: true,
            imitation: 0.0,
            margin: 0.8,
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
            n_step: 1,
            decision_every: paper_decision_every(),
            demo: 0.0,
            demo_driver: Teacher::Graph,
            demo_price: None,
            dagger: 0.0,
            demand: None,
            queue_start: true,
            stop_rule: StopRule::Paper,
            shaping: 0.0,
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

    /// Adam's learning rate at `step`: linear from `learn.lr` to `learn.lr_end` over the
    /// run, or `learn.lr` throughout.
    pub fn lr(&self, step: u64) -> f64 {
        let l = &self.learn;
        let f = (step as f64 / self.steps.max(1) as f64).min(1.0);
        l.lr_end.map_or(l.lr, |end| l.lr + (end - l.lr) * f)
    }

    pub fn learns_at(&self, step: u64) -> bool {
        step >= self.observe && step.is_multiple_of(self.train_every)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::recipe::{EnsembleRecipe, is_ensemble};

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
    fn the_learning_rate_is_constant_or_falls_linearly_to_lr_end() {
        let c = TrainConfig::preset(Preset::Cpu);
        assert_eq!((c.lr(0), c.lr(c.steps)), (c.learn.lr, c.learn.lr));
        let c = c.with_sets(&["learn.lr_end=0.00005".into()]).unwrap();
        assert_eq!(c.lr(0), 5e-4);
        assert!((c.lr(c.steps / 2) - 2.75e-4).abs() < 1e-12);
        assert!((c.lr(c.steps) - 5e-5).abs() < 1e-12);
        assert_eq!(c.lr(c.steps * 2), c.lr(c.steps));
        for bad in ["learn.lr_end=0", "learn.lr_end=-1e-4", "learn.lr_end=2"] {
            let err = format!("{:#}", c.clone().with_sets(&[bad.into()]).unwrap_err());
            assert!(err.contains("learn.lr_end"), "{bad}: {err}");
        }
    }

    #[test]
    fn queue_start_is_on_unless_set_off_and_the_switch_reaches_the_env() {
        let c = TrainConfig::preset(Preset::Vector);
        assert!(c.queue_start && c.env().queue_start);
        // A config written before the switch existed trains with the rule, as it did.
        let mut json = serde_json::to_value(&c).unwrap();
        json.as_object_mut().unwrap().remove("queue_start");
        assert!(
            serde_json::from_value::<TrainConfig>(json)
                .unwrap()
                .queue_start
        );
        let off = c.clone().with_sets(&["queue_start=false".into()]).unwrap();
        assert!(!off.queue_start && !off.env().queue_start);
        let err = format!("{:#}", c.with_sets(&["queue_start=no".into()]).unwrap_err());
        assert!(err.contains("queue_start"), "{err}");
    }

    #[test]
    fn the_stop_rule_is_the_papers_unless_set_and_reaches_the_env() {
        let c = TrainConfig::preset(Preset::Vector);
        assert_eq!(
            (c.stop_rule, c.env().stop_rule),
            (StopRule::Paper, StopRule::Paper)
        );
        let mut json = serde_json::to_value(&c).unwrap();
        json.as_object_mut().unwrap().remove("stop_rule");
        let old: TrainConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.stop_rule, StopRule::Paper);
        let arrival = c.clone().with_sets(&["stop_rule=arrival".into()]).unwrap();
        assert_eq!(arrival.env().stop_rule, StopRule::Arrival);
        let err = format!("{:#}", c.with_sets(&["stop_rule=late".into()]).unwrap_err());
        assert!(err.contains("late") && err.contains("arrival"), "{err}");
    }

    #[test]
    fn set_takes_a_bracketed_value_whole_and_the_demand_range_reaches_the_env() {
        assert_eq!(split_pairs("a=1,b=[2,3],c=x"), ["a=1", "b=[2,3]", "c=x"]);
        let c = TrainConfig::preset(Preset::Vector)
            .with_sets(&["n_step=3,demand=[120,900]".into()])
            .unwrap();
        assert_eq!((c.n_step, c.demand), (3, Some([120.0, 900.0])));
        assert_eq!(c.env().demand_vph, Some([120.0, 900.0]));
        let err = format!(
            "{:#}",
            TrainConfig::preset(Preset::Vector)
                .with_sets(&["demand=[900,120]".into()])
                .unwrap_err()
        );
        assert!(err.contains("demand"), "{err}");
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

    #[test]
    fn a_recipe_file_reads_back_whole_and_bad_ones_name_the_problem() {
        let dir = std::env::temp_dir().join(format!("ecodrive-recipe-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.json");
        let mut cfg = TrainConfig::preset(Preset::Vector).with_steps(12_345);
        cfg.n_step = 3;
        cfg.reward.exit_debt = 1.0;
        std::fs::write(&path, serde_json::to_string_pretty(&cfg).unwrap()).unwrap();
        assert_eq!(TrainConfig::read(&path).unwrap(), cfg);
        let text = serde_json::to_string(&cfg).unwrap();
        for (bad, says) in [
            (text.replace("\"n_step\":3", "\"n_steps\":3"), "n_steps"),
            (text.replace("\"n_step\":3", "\"n_step\":0"), "n_step"),
            (
                text.replace("\"exit_debt\":1.0", "\"exit_debt\":2.0"),
                "exit_debt",
            ),
            (text[..text.len() / 2].to_string(), "EOF"),
        ] {
            std::fs::write(&path, bad).unwrap();
            let err = format!("{:#}", TrainConfig::read(&path).unwrap_err());
            assert!(
                err.contains(says) && err.contains("r.json"),
                "{says}: {err}"
            );
        }
        let missing = format!(
            "{:#}",
            TrainConfig::read(&dir.join("none.json")).unwrap_err()
        );
        assert!(missing.contains("none.json"), "{missing}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// What a manifest says a network was trained with is the recipe's config.
    fn assert_trained_with(cfg: &TrainConfig, m: &ecodrive_core::network::Manifest) {
        assert_eq!(cfg.preset.name(), m.preset);
        assert_eq!(cfg.net, m.net);
        assert_eq!(cfg.reward, m.reward);
        assert_eq!(cfg.decision_every as u64, m.decision_every);
        let l = m
            .learning
            .as_ref()
            .expect("the manifest says how it learned");
        assert_eq!(
            (cfg.learn.gamma, cfg.n_step, cfg.learn.imitation),
            (l.gamma, l.n_step, l.imitation)
        );
        assert_eq!(
            (cfg.demo, cfg.demo_driver.name(), cfg.demo_price),
            (l.demo, &*l.demo_driver, l.demo_price)
        );
        assert_eq!(cfg.stop_rule, m.stop_rule());
        assert_eq!(cfg.shaping, l.shaping.unwrap_or(0.0));
        assert_eq!(cfg.dagger, l.dagger.unwrap_or(0.0));
    }

    /// The ensemble recipe at `path` built the policy whose manifest is at `kept` (relative
    /// to the recipes): every member, in order, is the run the manifest lists, averaged
    /// over the snapshots it lists.
    fn assert_ensemble_of(path: &std::path::Path, kept: &str) {
        let (recipe, members) = EnsembleRecipe::read(path).unwrap();
        let policy = manifest(&path.parent().unwrap().join(kept));
        let listed = policy.ensemble.as_ref().expect("the policy is an ensemble");
        assert_eq!(listed.len(), members.len());
        for (m, l) in members.iter().zip(listed) {
            assert_trained_with(&m.cfg, &policy);
            assert_eq!((l.seed, l.steps), (m.seed, m.cfg.steps));
            let averaged = m.averaged_steps(recipe.average_last);
            assert_eq!(l.averaged.as_deref(), Some(&averaged[..]));
            assert_eq!(l.queue_start, Some(m.cfg.queue_start));
        }
    }

    fn manifest(path: &std::path::Path) -> ecodrive_core::network::Manifest {
        let text = std::fs::read_to_string(path).unwrap();
        ecodrive_core::network::Manifest::from_json(&text).unwrap()
    }

    /// The recipes stay readable as the config grows, and the shipped policy and the one
    /// it replaced are what their recipes train.
    #[test]
    fn the_recipes_in_the_repository_are_valid_and_made_the_policies_kept() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../recipes");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "json") {
                if is_ensemble(&path) {
                    EnsembleRecipe::read(&path).unwrap();
                } else {
                    TrainConfig::read(&path).unwrap();
                }
                n += 1;
            }
        }
        assert!(n > 0, "no recipe in {}", dir.display());

        // `make experiment`'s recipe is the shipped ensemble's: every member, in order, is
        // the run the manifest lists, averaged over the snapshots it lists.
        let makefile = std::fs::read_to_string(dir.join("../Makefile")).unwrap();
        assert!(makefile.contains("EXPERIMENT_RECIPE ?= recipes/shipped.json\n"));
        assert_ensemble_of(&dir.join("shipped.json"), "../www/policy/manifest.json");
        // The ensemble at IDM's pace, kept with its evaluation (docs/training.md, "The
        // front's fast end").
        assert_ensemble_of(
            &dir.join("fast.json"),
            "../docs/training/fast-ensemble/manifest.json",
        );

        // The camera policy shipped until the nineteenth session, kept with its run's
        // files: its recipe's run with training seed 1, its last snapshot.
        let camera = TrainConfig::read(&dir.join("camera-demo.json")).unwrap();
        let kept = manifest(&dir.join("../docs/training/camera-demo-500k/manifest.json"));
        assert_trained_with(&camera, &kept);
        assert_eq!((kept.seed, kept.steps), (1, camera.steps));
        let l = kept.learning.unwrap();
        assert_eq!(l.queue_start, Some(camera.queue_start));
    }
}
