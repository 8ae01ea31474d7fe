//! The world's configuration from what Python passes: a TOML text (every key optional, as
//! `ecodrive simulate --config`) and a demand override.

use ecodrive_core::{Result, WorldConfig};

/// `toml` (None: the spec's defaults) with `demand` veh/h/lane: one value for every lane
/// (as `ecodrive eval --stress-demand` and `simulate --demand` set it) or one per lane.
/// Validated, with errors naming the field.
pub fn world(toml: Option<&str>, demand: Option<&[f64]>) -> Result<WorldConfig> {
    let mut cfg = WorldConfig::from_toml(toml.unwrap_or(""))?;
    if let Some(d) = demand {
        cfg.traffic.demand = match d {
            [one] => vec![*one; cfg.road.lanes],
            per_lane => per_lane.to_vec(),
        };
        cfg.validate()?;
    }
    Ok(cfg)
}
