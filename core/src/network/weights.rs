//! Trained weights as they travel: safetensors bytes plus a small JSON manifest that says
//! which network they fit and which observation scaling they were trained with.

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

use super::batch::BatchNet;
use super::config::NetConfig;
use super::model::QNetwork;
use crate::agent::RewardWeights;
use crate::agent::action::ACTION_COUNT;
use crate::agent::manager::StopRule;
use crate::ego::sensors::{OBS_LEN, ObsScaling};
use crate::error::{Error, Result};

/// Version of the manifest's layout.
pub const MANIFEST_FORMAT: u32 = 1;

/// What a weights file is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: u32,
    /// The preset's name the network was built from.
    pub preset: String,
    pub net: NetConfig,
    /// Observation scaling the network was trained with ([`ObsScaling`]: the training
    /// world's figures); the agent refuses a world whose scaling differs.
    pub obs_scales: Vec<f32>,
    pub obs_offsets: Vec<f32>,
    pub actions: usize,
    /// Environment steps (decisions) trained.
    pub steps: u64,
    pub seed: u64,
    /// The source commit the trainer was built from.
    pub commit: String,
    /// The reward weights it was trained for (absent in early manifests: the paper's).
    #[serde(default)]
    pub reward: RewardWeights,
    /// Physics steps per decision it was trained at (absent in early manifests: the
    /// paper's 4); the agent decides at this period in any world.
    #[serde(default = "paper_decision_every")]
    pub decision_every: u64,
    /// The learning settings that shape what it does (absent in early manifests).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning: Option<Learning>,
    /// The training steps of the snapshots whose parameters this network is the mean of
    /// (`ecodrive average`); absent for a network as trained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub averaged: Option<Vec<u64>>,
    /// The networks of an ensemble (`ecodrive ensemble`), which acts on the mean of their
    /// Q-values; member i's tensors are its network's names under `member{i}.`. Absent:
    /// one network.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ensemble: Option<Vec<EnsembleMember>>,
    /// The ensemble recipe it was built from, as `ecodrive ensemble --recipe` was given it
    /// (`recipes/shipped.json`); absent when not built from one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recipe: Option<String>,
}

/// Where one network of an ensemble came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleMember {
    pub seed: u64,
    pub steps: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub averaged: Option<Vec<u64>>,
    /// Whether its training trips ran queue start (members may differ; None: not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub queue_start: Option<bool>,
}

/// The most networks an ensemble holds (each one is a forward pass per decision).
pub const MAX_ENSEMBLE: usize = 16;

/// How a network was trained, beyond its reward: its horizon and what it learned from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learning {
    /// The discount per decision.
    pub gamma: f64,
    /// Decisions per stored return (1: one-step targets).
    pub n_step: usize,
    /// Share of its training episodes a baseline drove as demonstrations (0: none).
    pub demo: f64,
    /// That baseline (`graph`, `idm`, `oracle`).
    pub demo_driver: String,
    /// A planning teacher's time price, J/s (absent: GBTPA's default, 4 kJ/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demo_price: Option<f64>,
    /// Weight of DQfD's large-margin loss on the demonstrations (0: none).
    pub imitation: f64,
    /// Whether its training trips ran the decision manager's queue start (absent before
    /// the seventeenth session: runs of the fourteenth to sixteenth sessions ran it,
    /// earlier ones had no such rule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub queue_start: Option<bool>,
    /// The stop-in-red variant of its training trips, which it drives with (absent before
    /// the twenty-seventh session: the paper's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_rule: Option<StopRule>,
    /// The weight of the crossing-time shaping its stored rewards carried (absent: none;
    /// the trainer's `shaping`). A potential shifts every action's value in a state alike,
    /// so the network drives the same way; ensembles still keep one value to a policy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaping: Option<f64>,
    /// The share of its own training episodes the teacher watched and labelled (DAgger;
    /// absent: none, the trainer's `dagger`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dagger: Option<f64>,
}

fn paper_decision_every() -> u64 {
    crate::config::EgoConfig::default().decision_every as u64
}

impl Manifest {
    /// A manifest for weights trained now, fed with `scaling`.
    pub fn new(
        preset: &str,
        net: NetConfig,
        scaling: &ObsScaling,
        steps: u64,
        seed: u64,
        commit: &str,
    ) -> Self {
        Self {
            format: MANIFEST_FORMAT,
            preset: preset.to_string(),
            net,
            obs_scales: scaling.scales.to_vec(),
            obs_offsets: scaling.offsets.to_vec(),
            actions: ACTION_COUNT,
            steps,
            seed,
            commit: commit.to_string(),
            reward: RewardWeights::default(),
            decision_every: paper_decision_every(),
            learning: None,
            averaged: None,
            ensemble: None,
            recipe: None,
        }
    }

    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| Error::Weights(e.to_string()))
    }

    /// The stop-in-red variant the network was trained under and drives with.
    pub fn stop_rule(&self) -> StopRule {
        self.learning
            .as_ref()
            .and_then(|l| l.stop_rule)
            .unwrap_or_default()
    }

    /// The observation scaling the network was trained with.
    pub fn scaling(&self) -> Result<ObsScaling> {
        let fit = |v: &[f32], what: &str| {
            <[f32; OBS_LEN]>::try_from(v).map_err(|_| {
                Error::Weights(format!(
                    "manifest: {what} has {} entries, not {OBS_LEN}",
                    v.len()
                ))
            })
        };
        let scaling = ObsScaling {
            offsets: fit(&self.obs_offsets, "obs_offsets")?,
            scales: fit(&self.obs_scales, "obs_scales")?,
        };
        if scaling.offsets.iter().any(|o| !o.is_finite())
            || scaling.scales.iter().any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err(Error::Weights(
                "manifest: observation scaling must be finite, with scales > 0".into(),
            ));
        }
        Ok(scaling)
    }

    /// Parses a manifest and checks it fits this build: same format and action count, and
    /// a usable observation scaling (whether it fits a world is [`Weights::agent`]'s check).
    pub fn from_json(text: &str) -> Result<Self> {
        let m: Manifest =
            serde_json::from_str(text).map_err(|e| Error::Weights(format!("manifest: {e}")))?;
        if m.format != MANIFEST_FORMAT {
            return Err(Error::Weights(format!(
                "manifest format {} (this build reads {MANIFEST_FORMAT})",
                m.format
            )));
        }
        if m.actions != ACTION_COUNT {
            return Err(Error::Weights(format!(
                "{} actions (this build has {ACTION_COUNT})",
                m.actions
            )));
        }
        m.scaling()?;
        m.net.validate()?;
        if let Some(members) = &m.ensemble
            && !(2..=MAX_ENSEMBLE).contains(&members.len())
        {
            return Err(Error::Weights(format!(
                "manifest: an ensemble of {} networks (2..={MAX_ENSEMBLE})",
                members.len()
            )));
        }
        if !(1..=1000).contains(&m.decision_every) {
            return Err(Error::Weights(format!(
                "manifest: decision_every = {} (1..=1000 physics steps)",
                m.decision_every
            )));
        }
        Ok(m)
    }
}

/// A loaded network with its manifest.
#[derive(Debug, Clone)]
pub struct Weights {
    pub manifest: Manifest,
    /// The network in candle's composition (an ensemble's first member; inference goes
    /// through `batch`).
    pub net: QNetwork,
    /// The same parameters for many observations at once (the evaluation's lockstep runs).
    pub batch: BatchNet,
}

impl Weights {
    /// Loads from the manifest's JSON text and the safetensors bytes (as the page gets
    /// them from `fetch`).
    pub fn from_bytes(manifest_json: &str, safetensors: &[u8], device: &Device) -> Result<Self> {
        let manifest = Manifest::from_json(manifest_json)?;
        let tensors = candle_core::safetensors::load_buffer(safetensors, device)
            .map_err(|e| Error::Weights(format!("safetensors: {e}")))?;
        for (name, t) in &tensors {
            let finite = t
                .flatten_all()
                .and_then(|t| t.to_vec1::<f32>())
                .map_err(|e| Error::Weights(format!("{name}: {e}")))?
                .iter()
                .all(|x| x.is_finite());
            if !finite {
                return Err(Error::Weights(format!("{name} holds a non-finite value")));
            }
        }
        let vb = VarBuilder::from_tensors(tensors, DType::F32, device);
        let members: Vec<VarBuilder> = match &manifest.ensemble {
            None => vec![vb],
            Some(m) => (0..m.len()).map(|i| vb.pp(format!("member{i}"))).collect(),
        };
        let mut net = None;
        for (i, vb) in members.iter().enumerate() {
            let member = QNetwork::new(&manifest.net, vb.clone()).map_err(|e| {
                let which = if members.len() > 1 {
                    format!(" (member {i})")
                } else {
                    String::new()
                };
                Error::Weights(format!("weights do not fit the manifest{which}: {e}"))
            })?;
            net.get_or_insert(member);
        }
        let net = net.expect("one member at least");
        let batch = BatchNet::ensemble(&manifest.net, &members)?;
        Ok(Self {
            manifest,
            net,
            batch,
        })
    }
}

/// The parameters as safetensors bytes (names sorted, so the same weights give the same
/// bytes).
pub fn to_safetensors(map: &VarMap) -> Result<Vec<u8>> {
    tensors_to_safetensors(&named_tensors(map)?)
}

/// The parameters by name.
pub fn named_tensors(map: &VarMap) -> Result<HashMap<String, Tensor>> {
    let data = map
        .data()
        .lock()
        .map_err(|_| Error::Weights("parameter map lock poisoned".into()))?;
    Ok(data
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
        .collect())
}

/// Named tensors as safetensors bytes.
pub fn tensors_to_safetensors(tensors: &HashMap<String, Tensor>) -> Result<Vec<u8>> {
    let mut named: Vec<(&String, &Tensor)> = tensors.iter().collect();
    named.sort_by(|a, b| a.0.cmp(b.0));
    safetensors::serialize(named, None).map_err(|e| Error::Weights(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::WorldConfig;
    use crate::network::config::Preset;

    fn scaling() -> ObsScaling {
        ObsScaling::for_world(&WorldConfig::default())
    }

    /// A seeded network of `preset` as it travels: its parameters, safetensors bytes and
    /// manifest JSON (for the default world).
    fn travelling(preset: Preset, seed: u64) -> (VarMap, Vec<u8>, String) {
        let cfg = preset.net();
        let (_, map) = QNetwork::init(&cfg, seed, &Device::Cpu).unwrap();
        let bytes = to_safetensors(&map).unwrap();
        let json = Manifest::new(preset.name(), cfg, &scaling(), 0, seed, "x")
            .to_json()
            .unwrap();
        (map, bytes, json)
    }

    #[test]
    fn weights_round_trip_through_bytes_and_give_the_same_q_values() {
        let dev = Device::Cpu;
        let cfg = Preset::Vector.net();
        let (net, map) = QNetwork::init(&cfg, 11, &dev).unwrap();
        let bytes = to_safetensors(&map).unwrap();
        let manifest = Manifest {
            reward: "energy=0.4".parse().unwrap(),
            learning: Some(Learning {
                gamma: 0.997,
                n_step: 5,
                demo: 0.25,
                demo_driver: "oracle".into(),
                demo_price: Some(6000.0),
                imitation: 1.0,
                queue_start: Some(false),
                stop_rule: Some(StopRule::Arrival),
                shaping: Some(1.2),
                dagger: Some(0.5),
            }),
            ..Manifest::new("vector", cfg, &scaling(), 1234, 11, "abc")
        };
        let json = manifest.to_json().unwrap();
        assert!(json.contains(r#""stop_rule": "arrival""#), "{json}");
        assert_eq!(manifest.stop_rule(), StopRule::Arrival);
        let loaded = Weights::from_bytes(&json, &bytes, &dev).unwrap();
        assert_eq!(loaded.manifest, manifest);
        assert_eq!(loaded.manifest.reward.energy, 0.4);
        // A manifest from before the reward was recorded: trained with the paper's weights.
        let mut early: serde_json::Value = serde_json::from_str(&json).unwrap();
        early.as_object_mut().unwrap().remove("reward");
        early.as_object_mut().unwrap().remove("learning");
        let early = Weights::from_bytes(&early.to_string(), &bytes, &dev).unwrap();
        assert_eq!(early.manifest.reward, RewardWeights::default());
        assert_eq!(early.manifest.learning, None);
        assert_eq!(early.manifest.stop_rule(), StopRule::Paper);
        // One written before the training switch for queue start: not known.
        let mut unswitched: serde_json::Value = serde_json::from_str(&json).unwrap();
        unswitched["learning"]
            .as_object_mut()
            .unwrap()
            .remove("queue_start");
        unswitched["learning"]
            .as_object_mut()
            .unwrap()
            .remove("stop_rule");
        let unswitched = Weights::from_bytes(&unswitched.to_string(), &bytes, &dev).unwrap();
        assert_eq!(unswitched.manifest.stop_rule(), StopRule::Paper);
        assert_eq!(unswitched.manifest.learning.unwrap().queue_start, None);
        // A rule the project does not know is refused by name.
        let mut unknown: serde_json::Value = serde_json::from_str(&json).unwrap();
        unknown["learning"]["stop_rule"] = "never".into();
        let err = Weights::from_bytes(&unknown.to_string(), &bytes, &dev).unwrap_err();
        assert!(err.to_string().contains("never"), "{err}");
        let x = Tensor::arange(0f32, 2.0 * 4.0 * OBS_LEN as f32, &dev)
            .unwrap()
            .reshape((2, 4, OBS_LEN))
            .unwrap()
            .affine(0.01, 0.0)
            .unwrap();
        let a: Vec<Vec<f32>> = net.forward(None, &x).unwrap().to_vec2().unwrap();
        let b: Vec<Vec<f32>> = loaded.net.forward(None, &x).unwrap().to_vec2().unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn mismatched_manifests_and_weights_are_clear_errors() {
        let dev = Device::Cpu;
        let (_, map) = QNetwork::init(&Preset::Vector.net(), 1, &dev).unwrap();
        let bytes = to_safetensors(&map).unwrap();
        let mut m = Manifest::new("smoke", Preset::Smoke.net(), &scaling(), 0, 1, "x");
        let err = Weights::from_bytes(&m.to_json().unwrap(), &bytes, &dev).unwrap_err();
        assert!(err.to_string().contains("do not fit"), "{err}");
        m.obs_scales[0] = 0.0;
        let err = Manifest::from_json(&m.to_json().unwrap()).unwrap_err();
        assert!(err.to_string().contains("scaling"), "{err}");
        m.obs_scales.pop();
        let err = Manifest::from_json(&m.to_json().unwrap()).unwrap_err();
        assert!(err.to_string().contains("obs_scales has 12"), "{err}");
        assert!(Weights::from_bytes("{}", &bytes, &dev).is_err());
    }

    /// An ensemble's manifest names at least two members, and every member's tensors must
    /// be in the file under its prefix.
    #[test]
    fn an_ensemble_loads_from_prefixed_tensors_and_a_missing_member_is_named() {
        let dev = Device::Cpu;
        let (_, map) = QNetwork::init(&Preset::Smoke.net(), 1, &dev).unwrap();
        let one = named_tensors(&map).unwrap();
        let prefixed = |members: usize| -> Vec<u8> {
            let all: HashMap<String, Tensor> = (0..members)
                .flat_map(|i| {
                    one.iter()
                        .map(move |(k, t)| (format!("member{i}.{k}"), t.clone()))
                })
                .collect();
            tensors_to_safetensors(&all).unwrap()
        };
        let member = |steps| EnsembleMember {
            seed: 1,
            steps,
            averaged: None,
            queue_start: (steps == 200).then_some(false),
        };
        let m = Manifest {
            ensemble: Some(vec![member(100), member(200), member(300)]),
            ..Manifest::new("smoke", Preset::Smoke.net(), &scaling(), 300, 1, "x")
        };
        let json = m.to_json().unwrap();
        let loaded = Weights::from_bytes(&json, &prefixed(3), &dev).unwrap();
        assert_eq!(loaded.manifest, m);
        let err = Weights::from_bytes(&json, &prefixed(2), &dev).unwrap_err();
        assert!(err.to_string().contains("(member 2)"), "{err}");
        let lone = Manifest {
            ensemble: Some(vec![member(100)]),
            ..m
        };
        let err = Manifest::from_json(&lone.to_json().unwrap()).unwrap_err();
        assert!(
            err.to_string().contains("an ensemble of 1 networks"),
            "{err}"
        );
    }

    #[test]
    fn a_network_trained_for_another_world_is_refused_when_the_agent_is_built() {
        let (_, bytes, json) = travelling(Preset::Vector, 1);
        let weights = Weights::from_bytes(&json, &bytes, &Device::Cpu).unwrap();
        let mut world = WorldConfig::default();
        assert!(weights.agent(&world).is_ok());
        world.road.stop_line = 400.0;
        let err = weights.agent(&world).unwrap_err().to_string();
        assert!(
            err.contains("another world") && err.contains("d_r"),
            "{err}"
        );
    }

    /// A policy trained at another decision period decides at that period in any world,
    /// one at a time and in lockstep; early manifests mean the paper's 4.
    #[test]
    fn a_network_decides_at_the_period_it_was_trained_at() {
        use crate::agent::lockstep::run_lockstep;
        use crate::world::World;
        let (_, bytes, json) = travelling(Preset::Vector, 2);
        let mut m = Manifest::from_json(&json).unwrap();
        assert_eq!(m.decision_every, 4, "the paper's by default");
        m.decision_every = 12;
        let weights = Weights::from_bytes(&m.to_json().unwrap(), &bytes, &Device::Cpu).unwrap();
        let world_cfg = WorldConfig::default();
        let world = || {
            let scenario: crate::Scenario = "C30S30".parse().unwrap();
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
            World::new(&world_cfg, Some(scenario.entry()), &mut rng).unwrap()
        };
        let mut agent = weights.agent(&world_cfg).unwrap();
        let (mut w, mut driven) = (world(), 0u64);
        while w.ego_run().is_none_or(|r| !r.done()) {
            driven += u64::from(crate::policy::ego_drives(&w));
            crate::policy::step_with(&mut w, &mut agent).unwrap();
        }
        assert!(driven > 1000, "{driven}");
        assert_eq!(agent.decisions(), driven.div_ceil(12));
        let mut source = weights.batch_source(&world_cfg).unwrap();
        let ends = run_lockstep(&mut source, vec![world()], |_| {}).unwrap();
        let metrics = |w: &World| w.ego_run().unwrap().metrics();
        assert_eq!(metrics(&ends[0]), metrics(&w), "lockstep decides alike");
        m.decision_every = 0;
        let err = Manifest::from_json(&m.to_json().unwrap()).unwrap_err();
        assert!(err.to_string().contains("decision_every"), "{err}");
    }

    #[test]
    fn a_network_drives_under_the_stop_rule_it_was_trained_under() {
        use crate::agent::BatchSource;
        use crate::agent::lockstep::run_lockstep;
        use crate::world::World;
        let (_, bytes, json) = travelling(Preset::Vector, 3);
        let world_cfg = WorldConfig::default();
        let paper = Weights::from_bytes(&json, &bytes, &Device::Cpu).unwrap();
        assert_eq!(
            paper.agent(&world_cfg).unwrap().stop_rule(),
            StopRule::Paper
        );
        // As `ecodrive export` writes it.
        let mut m: serde_json::Value = serde_json::from_str(&json).unwrap();
        m["learning"] = serde_json::json!({
            "gamma": 0.997, "n_step": 5, "demo": 0.25, "demo_driver": "graph",
            "imitation": 1.0, "queue_start": true, "stop_rule": "arrival"
        });
        let weights = Weights::from_bytes(&m.to_string(), &bytes, &Device::Cpu).unwrap();
        let mut agent = weights.agent(&world_cfg).unwrap();
        assert_eq!(agent.stop_rule(), StopRule::Arrival);
        let mut source = weights.batch_source(&world_cfg).unwrap();
        assert_eq!(source.trained_stop_rule(), StopRule::Arrival);
        // One agent and the lockstep runs drive alike under it, entry by entry.
        let worlds: Vec<World> = (0..8u32)
            .map(|k| {
                let scenario = crate::Scenario::new(f64::from(8 * k), 40.0);
                let mut rng =
                    <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(k.into());
                World::new(&world_cfg, Some(scenario.entry()), &mut rng).unwrap()
            })
            .collect();
        let ends = run_lockstep(&mut source, worlds.clone(), |_| {}).unwrap();
        for (mut w, end) in worlds.into_iter().zip(&ends) {
            agent.reset();
            while w.ego_run().is_none_or(|r| !r.done()) {
                crate::policy::step_with(&mut w, &mut agent).unwrap();
            }
            let metrics = |w: &World| w.ego_run().unwrap().metrics();
            assert_eq!(metrics(end), metrics(&w));
            assert_eq!(metrics(&w).red_light_violations, 0);
        }
    }

    /// Truncated or bit-flipped weights and manifests are errors (or, where a flip only
    /// changes a value, finite weights), never a panic.
    #[test]
    fn corrupt_weights_and_manifests_are_errors_not_panics() {
        use rand::{RngExt, SeedableRng};
        let dev = Device::Cpu;
        let (map, bytes, json) = travelling(Preset::Smoke, 5);
        Weights::from_bytes(&json, &bytes, &dev).unwrap();
        for cut in (0..bytes.len()).step_by(97) {
            assert!(
                Weights::from_bytes(&json, &bytes[..cut], &dev).is_err(),
                "{cut}"
            );
        }
        for cut in 0..json.len() {
            assert!(
                Weights::from_bytes(&json[..cut], &bytes, &dev).is_err(),
                "{cut}"
            );
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..300 {
            let mut flipped = bytes.clone();
            let at = rng.random_range(0..flipped.len());
            flipped[at] ^= 1 << rng.random_range(0..8);
            if let Ok(w) = Weights::from_bytes(&json, &flipped, &dev) {
                assert_eq!(w.manifest.net, Preset::Smoke.net());
            }
            let mut text = json.clone().into_bytes();
            let at = rng.random_range(0..text.len());
            text[at] ^= 1 << rng.random_range(0..7);
            if let Ok(text) = String::from_utf8(text) {
                let _ = Weights::from_bytes(&text, &bytes, &dev);
            }
        }
        // A weight made infinite is refused with its name.
        let mut t = named_tensors(&map).unwrap();
        let name = "value.head.bias".to_string();
        t.insert(name.clone(), Tensor::new(&[f32::INFINITY], &dev).unwrap());
        let err = Weights::from_bytes(&json, &tensors_to_safetensors(&t).unwrap(), &dev)
            .unwrap_err()
            .to_string();
        assert!(err.contains(&name) && err.contains("non-finite"), "{err}");
    }
}
