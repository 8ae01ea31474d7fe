//! The stress sweep: random entries and demands beside the paper's grid, and the list of
//! every unsafe or incomplete run with the command that reruns it alone.

use std::fmt::Write as _;
use std::str::FromStr;

use anyhow::{Result, bail};
use ecodrive_core::Scenario;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::runs::{Job, RunRecord, Sweep};
use crate::cmd::policies::PolicyName;

/// Entry speeds of the stress runs, km/h (the spec's training range).
const SPEED_KPH: (f64, f64) = (10.0, 50.0);
/// Entry cycle seconds are drawn in [0, this).
const CYCLE: f64 = 64.0;

/// `--stress N --stress-seed S --stress-demand LO..HI`.
#[derive(Debug, Clone, clap::Args)]
pub struct StressArgs {
    /// Random runs per policy besides the grid: entry cycle second uniform in [0, 64),
    /// entry speed uniform in [10, 50] km/h, demand uniform in --stress-demand (every lane
    /// alike), each with its own traffic seed. Every policy meets the same draws.
    #[arg(long, default_value_t = 0, value_parser = stress_count)]
    pub stress: usize,
    /// Seed of the stress draws.
    #[arg(long, default_value_t = 1)]
    pub stress_seed: u64,
    /// Demand range of the stress runs, veh/h/lane, `low..high`.
    #[arg(long, default_value = "120..900")]
    pub stress_demand: DemandRange,
}

/// The most stress runs per policy: a typo such as `--stress 10000000000` should be an
/// error, not an allocation that aborts the process or days of work.
const MAX_STRESS: usize = 1_000_000;

fn stress_count(text: &str) -> Result<usize> {
    match text.trim().parse::<usize>() {
        Ok(n) if n <= MAX_STRESS => Ok(n),
        Ok(_) => bail!("{text} stress runs: at most {MAX_STRESS} per policy"),
        Err(_) => bail!("{text:?} is not a whole number of runs >= 0"),
    }
}

/// An inclusive demand range, veh/h/lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemandRange(pub f64, pub f64);

impl FromStr for DemandRange {
    type Err = anyhow::Error;

    fn from_str(text: &str) -> Result<Self> {
        let Some((lo, hi)) = text.split_once("..") else {
            bail!("demand range {text:?}: write it low..high in veh/h/lane, e.g. 120..900");
        };
        let number = |s: &str| -> Result<f64> {
            match s.trim().parse::<f64>() {
                Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
                _ => bail!("demand {s:?} in {text:?} is not a number >= 0"),
            }
        };
        let (lo, hi) = (number(lo)?, number(hi)?);
        if hi < lo {
            bail!("demand range {text:?} is empty: write it low..high");
        }
        // Demands are drawn to 1 veh/h.
        if lo.ceil() > hi.floor() {
            bail!("demand range {text:?} holds no whole number of veh/h");
        }
        Ok(DemandRange(lo, hi))
    }
}

/// `k / 100` for a whole k: the double a two-decimal name such as `C12.34` parses to, so a
/// drawn entry prints and reruns exactly.
fn hundredths(k: u64) -> f64 {
    k as f64 / 100.0
}

/// The stress runs, run by run and within a run policy by policy (the same draw for every
/// policy). Entries are drawn to 0.01 s and 0.01 km/h, demands to 1 veh/h, so that a run's
/// row names its conditions exactly.
pub fn jobs(args: &StressArgs, policies: &[PolicyName]) -> Vec<Job> {
    let mut rng = ChaCha8Rng::seed_from_u64(args.stress_seed);
    let DemandRange(lo, hi) = args.stress_demand;
    let mut out = Vec::with_capacity(args.stress * policies.len());
    for _ in 0..args.stress {
        let c = hundredths(rng.random_range(0..(CYCLE * 100.0) as u64));
        let speed = (SPEED_KPH.0 * 100.0) as u64..=(SPEED_KPH.1 * 100.0) as u64;
        let s = hundredths(rng.random_range(speed));
        let demand = rng.random_range(lo.ceil() as u64..=(hi.floor() as u64).max(lo.ceil() as u64));
        let seed = u64::from(rng.next_u32());
        for &policy in policies {
            out.push(Job {
                scenario: Scenario::new(c, s),
                policy,
                seed,
                demand: Some(demand as f64),
                sweep: Sweep::Stress,
            });
        }
    }
    out
}

/// What went wrong in a run, if anything: collisions, red-light entries, not completed.
fn trouble(r: &RunRecord) -> Option<String> {
    let m = &r.metrics;
    let mut what = Vec::new();
    if m.collisions > 0 {
        what.push(format!("{} collision(s)", m.collisions));
    }
    if m.red_light_violations > 0 {
        what.push(format!("{} red-light entry(ies)", m.red_light_violations));
    }
    if !m.completed {
        what.push("not completed".to_string());
    }
    (!what.is_empty()).then(|| what.join(", "))
}

/// The `ecodrive simulate` command that reruns one run alone, bit for bit.
pub fn rerun_command(r: &RunRecord, config: Option<&str>) -> String {
    let mut cmd = format!(
        "ecodrive simulate --scenario {} --seed {} --policy {}",
        r.job.scenario, r.job.seed, r.policy
    );
    if let Some(d) = r.job.demand {
        let _ = write!(cmd, " --demand {d}");
    }
    if let Some(path) = config {
        let _ = write!(cmd, " --config {path}");
    }
    cmd + " --out run.csv"
}

/// Every unsafe or incomplete run as a Markdown list, with its rerun command.
pub fn troubles(records: &[RunRecord], config: Option<&str>) -> String {
    let mut out = String::new();
    for r in records {
        if let Some(what) = trouble(r) {
            let _ = writeln!(
                out,
                "- {} {:?} {} seed {}: {what}, after {:.2} s: `{}`",
                r.policy,
                r.job.sweep,
                r.job.scenario,
                r.job.seed,
                r.metrics.travel_time_s,
                rerun_command(r, config)
            );
        }
    }
    if out.is_empty() {
        out = "None: every run completed without a collision or a red-light entry.\n".into();
    }
    out
}

/// How many runs [`troubles`] lists.
pub fn trouble_count(records: &[RunRecord]) -> usize {
    records.iter().filter(|r| trouble(r).is_some()).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demand_ranges() {
        assert_eq!(
            "120..900".parse::<DemandRange>().unwrap(),
            DemandRange(120.0, 900.0)
        );
        assert_eq!(
            "0.5..1".parse::<DemandRange>().unwrap(),
            DemandRange(0.5, 1.0)
        );
        for (bad, why) in [
            ("900..120", "is empty"),
            ("a..5", "not a number"),
            ("5", "low..high"),
            ("-1..4", "not a number"),
            ("1..inf", "not a number"),
            ("nan..5", "not a number"),
            ("1..1e400", "not a number"),
            // Drawn to 1 veh/h, a range without a whole number would be left.
            ("0.5..0.7", "no whole number"),
        ] {
            let err = bad.parse::<DemandRange>().unwrap_err().to_string();
            assert!(err.contains(why), "{bad}: {err}");
        }
    }

    #[test]
    fn stress_counts_are_whole_and_bounded() {
        assert_eq!(stress_count("0").unwrap(), 0);
        assert_eq!(stress_count("10000").unwrap(), 10_000);
        for (bad, why) in [
            ("-1", "not a whole number"),
            ("1e4", "not a whole number"),
            ("99999999999", "at most"),
            ("99999999999999999999999", "not a whole number"),
        ] {
            let err = stress_count(bad).unwrap_err().to_string();
            assert!(err.contains(why), "{bad}: {err}");
        }
    }

    #[test]
    fn every_unsafe_or_incomplete_run_is_listed_with_its_rerun_command() {
        use ecodrive_core::world::RunMetrics;
        let metrics = RunMetrics {
            energy_kj: 1.0,
            energy_regen_kj: 1.0,
            travel_time_s: 14.48,
            stops: 0,
            stopped_s: 0.0,
            lane_changes: 0,
            collisions: 0,
            red_light_violations: 0,
            completed: true,
            ..RunMetrics::default()
        };
        let record = |collisions, completed, demand| RunRecord {
            job: Job {
                scenario: Scenario::new(12.34, 40.5),
                policy: PolicyName::Graph,
                seed: 20127,
                demand,
                sweep: Sweep::Stress,
            },
            policy: "graph",
            metrics: RunMetrics {
                collisions,
                completed,
                ..metrics
            },
            entry_delay_s: 0.0,
        };
        let records = [
            record(0, true, Some(480.0)),
            record(1, false, Some(480.0)),
            record(0, false, None),
        ];
        assert_eq!(trouble_count(&records), 2);
        let listed = troubles(&records, Some("my.toml"));
        let lines: Vec<&str> = listed.lines().collect();
        assert_eq!(lines.len(), 2, "{listed}");
        assert!(
            lines[0].contains("1 collision(s), not completed"),
            "{listed}"
        );
        assert!(
            lines[0].contains(
                "`ecodrive simulate --scenario C12.34S40.5 --seed 20127 --policy graph \
                 --demand 480 --config my.toml --out run.csv`"
            ),
            "{listed}"
        );
        assert!(!lines[1].contains("--demand"), "{listed}");
        assert!(troubles(&records[..1], None).starts_with("None"));
    }

    #[test]
    fn draws_are_in_range_shared_by_policies_and_name_themselves_exactly() {
        let args = StressArgs {
            stress: 200,
            stress_seed: 5,
            stress_demand: DemandRange(120.0, 900.0),
        };
        let policies = [PolicyName::Idm, PolicyName::Graph];
        let jobs = jobs(&args, &policies);
        assert_eq!(jobs.len(), 400);
        for pair in jobs.chunks(2) {
            assert_eq!(
                (pair[0].scenario, pair[0].seed),
                (pair[1].scenario, pair[1].seed)
            );
            assert_eq!(pair[0].demand, pair[1].demand);
            let s = pair[0].scenario;
            assert!((0.0..64.0).contains(&s.cycle_second), "{s}");
            assert!((10.0..=50.0).contains(&s.speed_kph), "{s}");
            assert!((120.0..=900.0).contains(&pair[0].demand.unwrap()));
            // The name parses back to the same bits: the row reruns exactly.
            assert_eq!(s.to_string().parse::<Scenario>().unwrap(), s);
        }
        let distinct = jobs
            .iter()
            .map(|j| j.seed)
            .collect::<std::collections::HashSet<_>>();
        assert!(distinct.len() > 190);
        assert_eq!(super::jobs(&args, &policies), jobs, "same seed, same draws");
    }
}
