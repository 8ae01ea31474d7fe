//! The training log: one CSV row per journey and the paper-style training curves.

use std::fmt::Write;
use std::path::Path;

use anyhow::Result;

use crate::plot::{Curve, curves};
use crate::train::{Journey, RULES};

const HEADER: &str = "episode,step,scenario,epsilon,avg_speed_kph,energy_kj,gp_sum,lane_changes,return,travel_time_s,completed,collisions,red_light,demo,demand_vph";

/// Rewrites the whole log (a run's journeys are few; a resumed run's log then matches its
/// checkpoint exactly).
pub fn write_csv(path: &Path, journeys: &[Journey]) -> Result<()> {
    let mut s = String::from(HEADER);
    for m in RULES {
        write!(s, ",{}_s", m.name())?;
    }
    s.push('\n');
    for j in journeys {
        writeln!(
            s,
            "{},{},{},{:.5},{:.3},{:.3},{:.3},{},{:.3},{:.2},{},{},{},{},{},{}",
            j.episode,
            j.step,
            j.scenario,
            j.epsilon,
            j.avg_speed_kph,
            j.energy_kj,
            j.gp_sum,
            j.lane_changes,
            j.ret,
            j.travel_time_s,
            j.completed,
            j.collisions,
            j.red_light,
            j.demo,
            j.demand_vph.map_or(String::new(), |d| d.to_string()),
            j.rule_s.map(|t| format!("{t:.2}")).join(",")
        )?;
    }
    crate::io::write_atomic(path, s.as_bytes())
}

/// Speed, energy, R_GP sum and lane changes per journey (with a moving average), as the
/// paper's training figure; plus the return. The learner's journeys only: a baseline's
/// demonstrations would hide what it learns.
pub fn write_curves(path: &Path, journeys: &[Journey]) -> Result<()> {
    let series = |f: fn(&Journey) -> f64| {
        journeys
            .iter()
            .filter(|j| !j.demo)
            .map(f)
            .collect::<Vec<f64>>()
    };
    let panels = [
        Curve::new("average speed (km/h)", series(|j| j.avg_speed_kph)),
        Curve::new("energy (kJ)", series(|j| j.energy_kj)),
        Curve::new("R_GP sum", series(|j| j.gp_sum)),
        Curve::new("lane changes", series(|j| f64::from(j.lane_changes))),
        Curve::new("return", series(|j| j.ret)),
        Curve::new("travel time (s)", series(|j| j.travel_time_s)),
    ];
    let title = if journeys.iter().any(|j| j.demo) {
        "training journeys (the learner's; demonstrations left out)"
    } else {
        "training journeys"
    };
    curves(path, title, &panels)
}
