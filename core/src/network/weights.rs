//! Trained weights as they travel: safetensors bytes plus a small JSON manifest that says
//! which network they fit and which observation scaling they were trained with.

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

use super::config::NetConfig;
use super::model::QNetwork;
use crate::agent::RewardWeights;
use crate::agent::action::ACTION_COUNT;
use crate::ego::sensors::{OBS_LEN, OBS_OFFSETS, OBS_SCALES};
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
    /// Observation scaling the network was trained with ([`OBS_SCALES`], [`OBS_OFFSETS`]).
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
}

impl Manifest {
    /// A manifest for weights trained now, with this build's observation scaling.
    pub fn new(preset: &str, net: NetConfig, steps: u64, seed: u64, commit: &str) -> Self {
        Self {
            format: MANIFEST_FORMAT,
            preset: preset.to_string(),
            net,
            obs_scales: OBS_SCALES.to_vec(),
            obs_offsets: OBS_OFFSETS.to_vec(),
            actions: ACTION_COUNT,
            steps,
            seed,
            commit: commit.to_string(),
            reward: RewardWeights::default(),
        }
    }

    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| Error::Weights(e.to_string()))
    }

    /// Parses a manifest and checks it fits this build: same format, action count and
    /// observation scaling (a network fed differently scaled inputs would silently drive
    /// badly).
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
        if m.obs_scales.len() != OBS_LEN
            || m.obs_scales != OBS_SCALES
            || m.obs_offsets != OBS_OFFSETS
        {
            return Err(Error::Weights(
                "observation scaling differs from this build's OBS_SCALES/OBS_OFFSETS".into(),
            ));
        }
        m.net.validate()?;
        Ok(m)
    }
}

/// A loaded network with its manifest.
#[derive(Debug, Clone)]
pub struct Weights {
    pub manifest: Manifest,
    pub net: QNetwork,
}

impl Weights {
    /// Loads from the manifest's JSON text and the safetensors bytes (as the page gets
    /// them from `fetch`).
    pub fn from_bytes(manifest_json: &str, safetensors: &[u8], device: &Device) -> Result<Self> {
        let manifest = Manifest::from_json(manifest_json)?;
        let tensors = candle_core::safetensors::load_buffer(safetensors, device)
            .map_err(|e| Error::Weights(format!("safetensors: {e}")))?;
        let vb = VarBuilder::from_tensors(tensors, DType::F32, device);
        let net = QNetwork::new(&manifest.net, vb)
            .map_err(|e| Error::Weights(format!("weights do not fit the manifest: {e}")))?;
        Ok(Self { manifest, net })
    }
}

/// The parameters as safetensors bytes (names sorted, so the same weights give the same
/// bytes).
pub fn to_safetensors(map: &VarMap) -> Result<Vec<u8>> {
    let data = map
        .data()
        .lock()
        .map_err(|_| Error::Weights("parameter map lock poisoned".into()))?;
    let tensors: HashMap<String, Tensor> = data
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
        .collect();
    drop(data);
    tensors_to_safetensors(&tensors)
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
    use crate::network::config::Preset;

    #[test]
    fn weights_round_trip_through_bytes_and_give_the_same_q_values() {
        let dev = Device::Cpu;
        let cfg = Preset::Vector.net();
        let (net, map) = QNetwork::init(&cfg, 11, &dev).unwrap();
        let bytes = to_safetensors(&map).unwrap();
        let manifest = Manifest {
            reward: "energy=0.4".parse().unwrap(),
            ..Manifest::new("vector", cfg, 1234, 11, "abc")
        };
        let json = manifest.to_json().unwrap();
        let loaded = Weights::from_bytes(&json, &bytes, &dev).unwrap();
        assert_eq!(loaded.manifest, manifest);
        assert_eq!(loaded.manifest.reward.energy, 0.4);
        // A manifest from before the reward was recorded: trained with the paper's weights.
        let mut early: serde_json::Value = serde_json::from_str(&json).unwrap();
        early.as_object_mut().unwrap().remove("reward");
        let early = Weights::from_bytes(&early.to_string(), &bytes, &dev).unwrap();
        assert_eq!(early.manifest.reward, RewardWeights::default());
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
        let mut m = Manifest::new("smoke", Preset::Smoke.net(), 0, 1, "x");
        let err = Weights::from_bytes(&m.to_json().unwrap(), &bytes, &dev).unwrap_err();
        assert!(err.to_string().contains("do not fit"), "{err}");
        m.obs_scales[0] = 99.0;
        let err = Manifest::from_json(&m.to_json().unwrap()).unwrap_err();
        assert!(err.to_string().contains("scaling"), "{err}");
        assert!(Weights::from_bytes("{}", &bytes, &dev).is_err());
    }
}
