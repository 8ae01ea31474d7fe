//! The evaluation's PNG plots: heat maps of every policy pair's improvement over (C, S),
//! and the spatial-temporal diagrams of chosen scenarios.

use std::path::{Path, PathBuf};

use anyhow::Result;
use ecodrive_core::{Scenario, WorldConfig};

use super::summary::{Metric, Summary, axes, label};
use crate::plot::{self, Heatmap, PhaseSpan, Road, Trace};

/// `heatmap_{energy,time}_{policy}_vs_{base}.png` for every pair of policies.
pub fn heatmaps(s: &Summary, scenarios: &[Scenario], out: &Path) -> Result<Vec<PathBuf>> {
    let (cs, ss) = axes(scenarios);
    let mut written = Vec::new();
    for (p, b) in s.pairs() {
        for (metric, what, file) in [
            (Metric::Energy, "energy", "energy"),
            (Metric::TravelTime, "travel time", "time"),
        ] {
            let values = cs
                .iter()
                .map(|&c| {
                    ss.iter()
                        .map(|&v| {
                            let sc = Scenario::new(c, v);
                            scenarios
                                .contains(&sc)
                                .then(|| s.improvement((p, b), sc, metric))
                                .flatten()
                        })
                        .collect()
                })
                .collect();
            let map = Heatmap {
                title: format!(
                    "Improvement in {what}, {} vs {} (mean of {} seeds)",
                    label(p),
                    label(b),
                    s.seeds
                ),
                x_label: "entry speed S (km/h)".into(),
                y_label: "entry cycle second C (s)".into(),
                columns: ss.iter().map(|v| format!("S{v}")).collect(),
                rows: cs.iter().map(|c| format!("C{c}")).collect(),
                values,
            };
            let path = out.join(format!("heatmap_{file}_{p}_vs_{b}.png"));
            plot::heatmap(&path, &map)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// `diagram_{scenario}.png`.
pub fn diagram(
    cfg: &WorldConfig,
    (traces, phases): (&[Trace], &[PhaseSpan]),
    scenario: Scenario,
    seed: u64,
    out: &Path,
) -> Result<PathBuf> {
    let path = out.join(format!("diagram_{scenario}.png"));
    let title = format!(
        "{scenario} (enters at cycle second {}, {} km/h), traffic seed {seed}",
        scenario.cycle_second, scenario.speed_kph
    );
    let road = Road {
        stop_line: cfg.road.stop_line,
        exit: cfg.road.exit,
        speed_limit_kph: cfg.road.speed_limit * 3.6,
    };
    plot::diagram(&path, &title, traces, phases, road)?;
    Ok(path)
}
