//! Policy names on the command line, and the seeded RNG every command uses.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result};
use candle_core::Device;
use ecodrive_core::baselines::{GraphPolicy, IdmPolicy, OraclePolicy};
use ecodrive_core::network::{BatchNetworkSource, Weights};
use ecodrive_core::{Policy, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::cmd::export::{MANIFEST, WEIGHTS};

/// Drivers of the ego that the command line knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PolicyName {
    Idm,
    /// GBTPA, the graph-based trajectory planner.
    Graph,
    /// The hybrid agent around the trained network (`--weights`).
    Hrl,
    /// The full-knowledge bound: GBTPA's search against the leaders of replays of the run
    /// (docs/baselines.md).
    Oracle,
}

/// `--policy NAME [--weights DIR]` of the commands that run one episode.
#[derive(Debug, clap::Args)]
pub struct DriverArgs {
    /// Who drives the ego.
    #[arg(long, value_enum, default_value_t = PolicyName::Idm)]
    pub policy: PolicyName,
    /// Trained network for `--policy hrl`: policy.safetensors (manifest.json beside it) or
    /// the folder holding both.
    #[arg(long)]
    pub weights: Option<PathBuf>,
}

impl DriverArgs {
    /// Loads the weights an `hrl` driver needs; then the name goes to [`make_policy`].
    pub fn load(&self) -> Result<PolicyName> {
        prepare_weights(self.policy == PolicyName::Hrl, self.weights.as_deref())?;
        Ok(self.policy)
    }
}

/// The trained network every `hrl` run clones (loaded once per process: the runs are
/// built deep inside the parallel evaluation, which knows policies by name only).
static HRL_WEIGHTS: OnceLock<Weights> = OnceLock::new();

/// The weights and manifest files of `--weights PATH`: a policy folder's two files, or a
/// safetensors file and the manifest beside it.
pub fn weight_files(path: &Path) -> (PathBuf, PathBuf) {
    if path.is_dir() {
        (path.join(WEIGHTS), path.join(MANIFEST))
    } else {
        (path.to_path_buf(), path.with_file_name(MANIFEST))
    }
}

/// Reads `policy.safetensors` with the `manifest.json` beside it, or a folder holding both.
pub fn read_weights(path: &Path) -> Result<Weights> {
    if !path.exists() {
        anyhow::bail!("weights {}: no such file or folder", path.display());
    }
    let (weights, manifest) = weight_files(path);
    let read = |p: &Path| std::fs::read(p).with_context(|| format!("reading {}", p.display()));
    let json = String::from_utf8(read(&manifest)?).context("manifest.json is not UTF-8")?;
    Weights::from_bytes(&json, &read(&weights)?, &Device::Cpu)
        .with_context(|| format!("loading {}", weights.display()))
}

/// Loads the network of the `hrl` policy ([`read_weights`]).
fn load_hrl_weights(path: &Path) -> Result<()> {
    let loaded = read_weights(path)?;
    // A command loads one network; a second load would leave the first in use, silently.
    HRL_WEIGHTS
        .set(loaded)
        .map_err(|_| anyhow::anyhow!("the hrl network is already loaded in this process"))
}

/// The loaded `hrl` network in one phrase for the reports: what it is and which
/// stop-in-red rule it drives with (a network trained under the arrival rule drives so).
pub fn hrl_description() -> Option<String> {
    let m = &HRL_WEIGHTS.get()?.manifest;
    let members = m
        .ensemble
        .as_ref()
        .map_or(String::new(), |e| format!(", an ensemble of {}", e.len()));
    Some(format!(
        "{} preset, {} decisions, training seed {}{members}; stop-in-red rule: {}",
        m.preset,
        m.steps,
        m.seed,
        m.stop_rule().name()
    ))
}

/// Loads `--weights` when the policies include `hrl`; refuses weights nobody would use and
/// an `hrl` without them.
pub fn prepare_weights(uses_hrl: bool, weights: Option<&Path>) -> Result<()> {
    match (uses_hrl, weights) {
        (true, Some(path)) => load_hrl_weights(path),
        (true, None) => anyhow::bail!("the hrl policy needs the trained network: --weights FILE"),
        (false, Some(_)) => anyhow::bail!("--weights is for the hrl policy"),
        (false, None) => Ok(()),
    }
}

/// A fresh policy for one run.
pub fn make_policy(name: PolicyName, cfg: &WorldConfig) -> Result<Box<dyn Policy>> {
    Ok(match name {
        PolicyName::Idm => Box::new(IdmPolicy::new()),
        PolicyName::Graph => Box::new(GraphPolicy::new(cfg)?),
        PolicyName::Oracle => Box::new(OraclePolicy::new(cfg)?),
        PolicyName::Hrl => {
            let w = HRL_WEIGHTS
                .get()
                .context("the hrl policy needs trained weights: pass --weights FILE")?;
            Box::new(w.agent(cfg)?)
        }
    })
}

/// The trained network as the batched source of `hrl` runs in lockstep, for worlds
/// configured as `cfg`.
pub fn hrl_batch_source(cfg: &WorldConfig) -> Result<BatchNetworkSource> {
    let w = HRL_WEIGHTS
        .get()
        .context("the hrl policy needs trained weights: pass --weights FILE")?;
    Ok(w.batch_source(cfg)?)
}

/// The traffic RNG for a seed (ChaCha8: the same stream on every platform).
pub fn seeded(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}
