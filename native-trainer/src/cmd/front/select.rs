//! `--snapshots` and `--select`: every policy snapshot of a training run as an HRL point,
//! and the pick among the HRL points at a time price (model selection on the front's runs:
//! the last checkpoint of a run is not always its best policy, docs/training.md).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::args::{HrlFolder, MAX_PRICE};
use super::table::{Family, Point};
use crate::cmd::export::{MANIFEST, WEIGHTS};
use crate::cmd::policies::weight_files;
use crate::cmd::train::SNAPSHOTS;
use crate::io::write_atomic;

/// The snapshots of each run folder (`RUN/snapshots/STEP/`) in step order, labelled by
/// step (`400k`), with the run's folder name in front when there are several runs.
pub fn snapshot_folders(runs: &[PathBuf]) -> Result<Vec<HrlFolder>> {
    let mut out = Vec::new();
    for run in runs {
        let dir = run.join(SNAPSHOTS);
        let entries = std::fs::read_dir(&dir).with_context(|| {
            format!(
                "--snapshots {}: no {} folder (runs trained since the fifteenth session keep \
                 one snapshot per checkpoint)",
                run.display(),
                dir.display()
            )
        })?;
        let mut steps = Vec::new();
        for entry in entries {
            let path = entry
                .with_context(|| format!("reading {}", dir.display()))?
                .path();
            // Anything else in the folder (an interrupted write's temp files) is not a
            // snapshot.
            let step = path
                .file_name()
                .and_then(|n| n.to_str()?.parse::<u64>().ok());
            if let Some(step) = step.filter(|_| path.join(WEIGHTS).is_file()) {
                steps.push((step, path));
            }
        }
        if steps.is_empty() {
            bail!(
                "--snapshots {}: {} holds no snapshot",
                run.display(),
                dir.display()
            );
        }
        steps.sort();
        let prefix = match (runs.len(), run.file_name()) {
            (1, _) | (_, None) => String::new(),
            (_, Some(name)) => format!("{} ", name.to_string_lossy()),
        };
        out.extend(steps.into_iter().map(|(step, path)| HrlFolder {
            label: format!("{prefix}{}", step_label(step)),
            path,
        }));
    }
    Ok(out)
}

/// `400k` for 400,000 decisions, the number itself otherwise.
fn step_label(step: u64) -> String {
    if step >= 1000 && step.is_multiple_of(1000) {
        format!("{}k", step / 1000)
    } else {
        step.to_string()
    }
}

/// Checks `--select`'s time price (J/s) and that there are networks to pick among, before
/// any run.
pub fn check(price: f64, networks: usize) -> Result<()> {
    if networks == 0 {
        bail!("--select picks among trained networks: give --hrl or --snapshots");
    }
    if !(price.is_finite() && (0.0..=MAX_PRICE).contains(&price)) {
        bail!(
            "--select {price}: the time price must be a finite number of J/s in [0, {MAX_PRICE}]"
        );
    }
    Ok(())
}

/// A point's score at `price` J/s: its energy plus its travel time priced, kJ.
fn score(p: &Point, price: f64) -> f64 {
    p.energy_kj + price / 1000.0 * p.travel_time_s
}

/// Every run completed without a collision or a red-light entry.
fn safe(p: &Point) -> bool {
    p.completed == p.runs && p.collisions == 0 && p.red_light_entries == 0
}

/// Index among the HRL points (in order) of the safe one with the least score.
fn pick(hrl: &[&Point], price: f64) -> Option<usize> {
    hrl.iter()
        .enumerate()
        .filter(|(_, p)| safe(p))
        .min_by(|a, b| score(a.1, price).total_cmp(&score(b.1, price)))
        .map(|(i, _)| i)
}

/// Picks among the HRL points, copies the pick's weights and manifest to `out/selected/`
/// and writes `out/selected.md` (every HRL point's score, the pick marked). Returns the
/// report.
pub fn select(points: &[Point], folders: &[HrlFolder], price: f64, out: &Path) -> Result<String> {
    let hrl: Vec<&Point> = points.iter().filter(|p| p.family == Family::Hrl).collect();
    let Some(best) = pick(&hrl, price) else {
        bail!("--select: no network completed every run without a collision or a red-light entry");
    };
    let mut md = format!(
        "Selection at {price} J/s: the least energy + {} kJ/s x travel time among the networks \
         with every run completed and safe.\n\n\
         | network | folder | energy (kJ) | travel time (s) | score (kJ) | safe and completed |\n\
         | --- | --- | ---: | ---: | ---: | --- |\n",
        price / 1000.0
    );
    for (i, (p, f)) in hrl.iter().zip(folders).enumerate() {
        let _ = writeln!(
            md,
            "| {}{} | {} | {:.1} | {:.2} | {:.1} | {} |",
            p.name(),
            if i == best { " (selected)" } else { "" },
            f.path.display(),
            p.energy_kj,
            p.travel_time_s,
            score(p, price),
            if safe(p) { "yes" } else { "no" },
        );
    }
    let chosen = &folders[best];
    let (weights, manifest) = weight_files(&chosen.path);
    let dest = out.join("selected");
    for (from, name) in [(&weights, WEIGHTS), (&manifest, MANIFEST)] {
        let bytes = std::fs::read(from).with_context(|| format!("reading {}", from.display()))?;
        write_atomic(&dest.join(name), &bytes)?;
    }
    let _ = writeln!(
        md,
        "\nSelected: {} ({}), copied to {}.",
        hrl[best].name(),
        chosen.path.display(),
        dest.display()
    );
    write_atomic(&out.join("selected.md"), md.as_bytes())?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(label: &str, energy: f64, time: f64, collisions: u32) -> Point {
        Point {
            family: Family::Hrl,
            label: label.into(),
            price: None,
            runs: 10,
            completed: 10,
            collisions,
            red_light_entries: 0,
            energy_kj: energy,
            travel_time_s: time,
            stops: 0.0,
            stopped_s: 0.0,
            exit_speed_kph: 0.0,
        }
    }

    #[test]
    fn the_pick_is_the_least_priced_total_among_the_safe() {
        let (a, b, c) = (
            point("a", 300.0, 74.0, 0),
            point("b", 280.0, 80.0, 0),
            point("c", 250.0, 70.0, 1),
        );
        let hrl = [&a, &b, &c];
        // At 6 kJ/s: a 744, b 760 (c collided); at 2 kJ/s: a 448, b 440.
        assert_eq!(pick(&hrl, 6000.0), Some(0));
        assert_eq!(pick(&hrl, 2000.0), Some(1));
        assert_eq!(pick(&[&c], 2000.0), None);
    }

    #[test]
    fn labels_and_prices() {
        assert_eq!(step_label(400_000), "400k");
        assert_eq!(step_label(300), "300");
        assert!(check(6000.0, 1).is_ok());
        assert!(check(6000.0, 0).is_err());
        for bad in [f64::NAN, -1.0, 1e9] {
            assert!(check(bad, 1).is_err(), "{bad}");
        }
    }
}
