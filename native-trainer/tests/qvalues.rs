//! `ecodrive qvalues`: the shipped network's greedy run with its Q-values is the run
//! `simulate --policy hrl` drives, each row's action is its Q-values' argmax; a baseline
//! driving instead runs the trip `simulate` gives it; and bad arguments are clear errors.

mod common;

use std::path::Path;

fn policy() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www/policy");
    p.to_str().unwrap().to_string()
}

#[test]
fn the_greedy_run_with_q_values_is_the_run_simulate_drives() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("qvalues");
    std::fs::create_dir_all(&dir).unwrap();
    let (q_csv, t_csv) = (dir.join("q.csv"), dir.join("t.csv"));
    let (q_csv, t_csv) = (q_csv.to_str().unwrap(), t_csv.to_str().unwrap());
    let base = [
        "--weights",
        &policy(),
        "--scenario",
        "C40S20",
        "--seed",
        "3",
    ];
    let run = common::ecodrive("qvalues", &[&base[..], &["--out", q_csv]].concat());
    common::assert_ok(&run);
    let said = String::from_utf8_lossy(&run.stderr).to_string();
    let (energy, time) = simulated(&[&base[..], &["--policy", "hrl"]].concat(), t_csv);
    assert!(
        said.contains(&format!("completed ({energy:.1} kJ, {time:.2} s,")),
        "qvalues said {said:?}, simulate {energy} kJ / {time} s"
    );

    let csv = std::fs::read_to_string(q_csv).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (action, q_action, q0) = (col("action"), col("q_action"), col("q0"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // One row per decision: evenly spaced at the policy's interval over the whole trip.
    let t = col("t_s");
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
    for r in &rows {
        let q = &r[q0..q0 + 13];
        let best = (0..13).fold(0, |b, a| if q[a] > q[b] { a } else { b });
        assert_eq!(r[action] as usize, best, "{r:?}");
        assert_eq!(r[q_action], q[best]);
        assert!(q.iter().all(|v| v.is_finite()));
    }
}

/// The metrics `simulate --metrics` prints for `args`: energy (kJ) and travel time (s).
fn simulated(args: &[&str], out: &str) -> (f64, f64) {
    let sim = common::ecodrive("simulate", &[args, &["--metrics", "--out", out]].concat());
    common::assert_ok(&sim);
    // The metrics row: ...,energy_kj (5),energy_regen_kj,travel_time_s (7),...
    let text = String::from_utf8_lossy(&sim.stdout).to_string();
    let row: Vec<&str> = text.lines().last().unwrap().split(',').collect();
    (row[5].parse().unwrap(), row[7].parse().unwrap())
}

#[test]
fn a_baseline_driving_runs_the_trip_simulate_gives_it() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("qvalues-driver");
    std::fs::create_dir_all(&dir).unwrap();
    let (q_csv, t_csv) = (dir.join("q.csv"), dir.join("t.csv"));
    let (q_csv, t_csv) = (q_csv.to_str().unwrap(), t_csv.to_str().unwrap());
    let (scenario, seed) = (["--scenario", "C40S20"], ["--seed", "3"]);
    let run = common::ecodrive(
        "qvalues",
        &[
            &["--weights", &policy(), "--driver", "graph", "--out", q_csv][..],
            &scenario,
            &seed,
        ]
        .concat(),
    );
    common::assert_ok(&run);
    let said = String::from_utf8_lossy(&run.stderr).to_string();
    let (energy, time) = simulated(
        &[&["--policy", "graph"][..], &scenario, &seed].concat(),
        t_csv,
    );
    assert!(
        said.contains(&format!("completed ({energy:.1} kJ, {time:.2} s,")),
        "qvalues said {said:?}, simulate {energy} kJ / {time} s"
    );
    // Graph's trip is not the network's: the rows' actions are not all the Q-values' argmax.
    let csv = std::fs::read_to_string(q_csv).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (action, q0) = (col("action"), col("q0"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let greedy = rows
        .iter()
        .filter(|r| {
            let q = &r[q0..q0 + 13];
            let best = (0..13).fold(0, |b, a| if q[a] > q[b] { a } else { b });
            r[action] as usize == best
        })
        .count();
    assert!(
        greedy < rows.len(),
        "{greedy} of {} rows greedy",
        rows.len()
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
