//! `ecodrive qvalues`: the shipped network's greedy run with its Q-values is the run
//! `simulate --policy hrl` drives, each row's action is its Q-values' argmax; a baseline
//! driving instead runs the trip `simulate` gives it; and bad arguments are clear errors.

mod common;

use std::path::Path;

fn policy() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www/policy");
    p.to_str().unwrap().to_string()
}

/// The CSV's header and its rows as numbers.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn col(&self, name: &str) -> usize {
        self.header.iter().position(|h| h == name).unwrap()
    }

    /// Whether row `r`'s action is the argmax (the first on ties) of its 13 Q-values.
    fn greedy(&self, r: &[f64]) -> bool {
        let q = &r[self.col("q0")..][..13];
        let best = (0..13).fold(0, |b, a| if q[a] > q[b] { a } else { b });
        r[self.col("action")] as usize == best
    }
}

/// Runs `qvalues` with `qvalues_args` and `simulate --metrics` with `simulate_args` on the
/// same `run` (scenario and seed), checks they drive the same trip (the energy and travel
/// time `qvalues` reports are `simulate`'s), and returns the rows and the travel time.
fn same_trip_as_simulate(
    name: &str,
    run: &[&str],
    qvalues_args: &[&str],
    simulate_args: &[&str],
) -> (Csv, f64) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let (q_csv, t_csv) = (dir.join("q.csv"), dir.join("t.csv"));
    let (q_csv, t_csv) = (q_csv.to_str().unwrap(), t_csv.to_str().unwrap());
    let q = common::ecodrive("qvalues", &[run, qvalues_args, &["--out", q_csv]].concat());
    common::assert_ok(&q);
    let said = String::from_utf8_lossy(&q.stderr).to_string();
    let sim = common::ecodrive(
        "simulate",
        &[run, simulate_args, &["--metrics", "--out", t_csv]].concat(),
    );
    common::assert_ok(&sim);
    // The metrics row: ...,energy_kj (5),energy_regen_kj,travel_time_s (7),...
    let text = String::from_utf8_lossy(&sim.stdout).to_string();
    let row: Vec<&str> = text.lines().last().unwrap().split(',').collect();
    let (energy, time): (f64, f64) = (row[5].parse().unwrap(), row[7].parse().unwrap());
    assert!(
        said.contains(&format!("completed ({energy:.1} kJ, {time:.2} s,")),
        "qvalues said {said:?}, simulate {energy} kJ / {time} s"
    );
    let text = std::fs::read_to_string(q_csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (Csv { header, rows }, time)
}

#[test]
fn the_greedy_run_with_q_values_is_the_run_simulate_drives() {
    let weights = policy();
    let (csv, time) = same_trip_as_simulate(
        "qvalues",
        &["--weights", &weights, "--scenario", "C40S20", "--seed", "3"],
        &[],
        &["--policy", "hrl"],
    );
    let rows = &csv.rows;
    // One row per decision: evenly spaced at the policy's interval over the whole trip.
    let t = csv.col("t_s");
    let every = rows[1][t] - rows[0][t];
    assert!(every > 0.0);
    for pair in rows.windows(2) {
        assert!((pair[1][t] - pair[0][t] - every).abs() < 1e-9, "{pair:?}");
    }
    assert!(
        (rows.len() as f64 - time / every).abs() < 2.0,
        "{} rows of {every} s for {time} s",
        rows.len()
    );
    let (action, q_action, q0) = (csv.col("action"), csv.col("q_action"), csv.col("q0"));
    for r in rows {
        assert!(csv.greedy(r), "{r:?}");
        assert_eq!(r[q_action], r[q0 + r[action] as usize]);
        assert!(r[q0..q0 + 13].iter().all(|v| v.is_finite()));
    }
    // The earliest crossing: at least the time still to drive, then 0 past the line.
    let eta = csv.col("eta_s");
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    assert!(first[eta] > 0.0 && first[eta] <= time, "{first:?}");
    assert_eq!(last[eta], 0.0, "{last:?}");
}

#[test]
fn a_baseline_driving_runs_the_trip_simulate_gives_it() {
    let (csv, _) = same_trip_as_simulate(
        "qvalues-driver",
        &["--scenario", "C40S20", "--seed", "3"],
        &["--weights", &policy(), "--driver", "graph"],
        &["--policy", "graph"],
    );
    // Graph's trip is not the network's: the rows' actions are not all the Q-values' argmax.
    let greedy = csv.rows.iter().filter(|r| csv.greedy(r)).count();
    assert!(
        greedy < csv.rows.len(),
        "{greedy} of {} rows greedy",
        csv.rows.len()
    );
}

#[test]
fn bad_arguments_are_clear_errors() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("qvalues-bad.csv");
    let out = out.to_str().unwrap();
    for (args, says) in [
        (
            vec![
                "--weights",
                &policy(),
                "--scenario",
                "C30S20",
                "--gamma",
                "0",
            ],
            "--gamma",
        ),
        (
            vec!["--weights", "/nonexistent", "--scenario", "C30S20"],
            "/nonexistent",
        ),
        (
            vec!["--weights", &policy(), "--scenario", "C99S20"],
            "C99S20",
        ),
        (
            vec![
                "--weights",
                &policy(),
                "--scenario",
                "C30S20",
                "--driver",
                "hrl",
            ],
            "--driver",
        ),
    ] {
        let run = common::ecodrive("qvalues", &[&args[..], &["--out", out]].concat());
        assert!(!run.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!Path::new(out).exists(), "no CSV written by a failed run");
}
