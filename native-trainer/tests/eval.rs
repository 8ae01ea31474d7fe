//! End-to-end: `ecodrive eval` on a small grid through the built binary.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

const POLICIES: &str = "idm,graph";
const HEADER: &str = "policy,scenario,entry_s,speed_kph,seed,energy_kj,energy_regen_kj,\
                      travel_time_s,stops,lane_changes,collisions,red_light_violations,completed,\
                      sweep,demand_veh_h,entry_delay_s,exit_speed_kph,exit_debt_kj,exit_debt_s,stopped_s";

fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("eval-{name}"));
    std::fs::remove_dir_all(&dir).ok();
    dir
}

fn eval(args: &[&str]) -> Output {
    common::ecodrive("eval", args)
}

fn small_eval(out: &Path) -> Output {
    eval(&[
        "--policies",
        POLICIES,
        "--scenarios",
        "C0S10,C40S30",
        "--seeds",
        "1..2",
        "--diagrams",
        "C40S30",
        "--regen-report",
        "--out",
        out.to_str().unwrap(),
    ])
}

#[test]
fn small_grid_writes_runs_summary_and_plots() {
    let out = out_dir("small");
    let run = small_eval(&out);
    common::assert_ok(&run);

    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(HEADER));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let policies: Vec<&str> = POLICIES.split(',').collect();
    assert_eq!(rows.len(), 2 * 2 * policies.len());
    for policy in &policies {
        for scenario in ["C0S10", "C40S30"] {
            for seed in ["1", "2"] {
                let n = rows
                    .iter()
                    .filter(|r| r[0] == *policy && r[1] == scenario && r[4] == seed)
                    .count();
                assert_eq!(n, 1, "{policy} {scenario} seed {seed}");
            }
        }
    }
    for r in &rows {
        assert_eq!(r.len(), 20, "{r:?}");
        assert_eq!((r[13], r[14]), ("grid", ""), "{r:?}");
        for value in &r[2..12] {
            let x: f64 = value.parse().unwrap_or_else(|_| panic!("{value} in {r:?}"));
            assert!(x.is_finite() && x >= 0.0, "{r:?}");
        }
        assert!(r[12] == "true" || r[12] == "false", "{r:?}");
        let travel: f64 = r[7].parse().unwrap();
        // 550 m at no more than 50 km/h takes at least 39.6 s.
        assert!(travel > 39.0, "{r:?}");
        // Exit speed within the limit; a debt exactly when leaving below it.
        let num = |i: usize| -> f64 { r[i].parse().unwrap() };
        let (exit_kph, debt_kj, debt_s) = (num(16), num(17), num(18));
        assert!((0.0..=50.0 + 1e-9).contains(&exit_kph), "{r:?}");
        if exit_kph < 49.9 {
            assert!(debt_kj > 0.0, "{r:?}");
        } else if r[16] == "50.000" {
            assert_eq!((debt_kj, debt_s), (0.0, 0.0), "{r:?}");
        }
        assert!(debt_kj >= 0.0 && debt_s >= 0.0, "{r:?}");
        // Standing still: never longer than the trip, and only on a trip that stopped.
        let stood = num(19);
        assert!((0.0..travel).contains(&stood), "{r:?}");
        assert!(stood == 0.0 || r[8] != "0", "{r:?}");
    }

    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for part in [
        "## Energy (kJ",
        "## Travel time (s)",
        "## Average improvement",
        "## Energy, regen accounting",
        "## Safety and driving",
        "### Energy to the limit (kJ)",
        "Energy to limit: Graph vs IDM",
        "| C40 | IDM |",
        "| C40S30 |",
    ] {
        assert!(summary.contains(part), "summary lacks {part:?}:\n{summary}");
    }
    assert!(out.join("diagram_C40S30.png").is_file());
    if policies.len() > 1 {
        assert!(summary.contains("| Imp. vs IDM |"), "{summary}");
        assert!(summary.contains("Energy: Graph vs IDM"), "{summary}");
        let pair = format!("{}_vs_{}", policies[1], policies[0]);
        assert!(out.join(format!("heatmap_energy_{pair}.png")).is_file());
        assert!(out.join(format!("heatmap_time_{pair}.png")).is_file());
    }

    // Same seeds, same bits: a second evaluation writes the same runs.csv.
    let again = out_dir("small-again");
    assert!(small_eval(&again).status.success());
    assert_eq!(
        std::fs::read_to_string(again.join("runs.csv")).unwrap(),
        csv
    );
}

#[test]
fn bad_arguments_are_clear_errors() {
    let out = out_dir("bad");
    let out = out.to_str().unwrap();
    for (args, says) in [
        (vec!["--policies", "idm,magic"], "magic"),
        (
            vec!["--policies", "idm", "--scenarios", "C0S10,C70S10"],
            "C70S10",
        ),
        (vec!["--policies", "idm", "--seeds", "5..1"], "is empty"),
        (
            vec!["--policies", "idm", "--diagrams", "X"],
            "invalid scenario",
        ),
        (vec!["--policies", "idm,hrl"], "--weights FILE"),
        (
            vec!["--policies", "hrl", "--weights", "/nonexistent/w"],
            "/nonexistent",
        ),
        (
            vec!["--policies", "idm", "--weights", "w.safetensors"],
            "for the hrl policy",
        ),
        (
            vec!["--policies", "idm", "--seeds", "1..x"],
            "not a whole number",
        ),
        (
            vec!["--policies", "idm", "--seeds", "0..99999999"],
            "more than",
        ),
        (
            vec!["--policies", "idm", "--seeds", "1..18446744073709551616"],
            "not a whole number",
        ),
        (
            vec!["--policies", "idm", "--scenarios", "C30S20,"],
            "invalid scenario",
        ),
        (
            vec!["--policies", "idm", "--scenarios", "CinfS20"],
            "cycle second",
        ),
        (
            vec!["--policies", "idm", "--scenarios", ""],
            "invalid scenario",
        ),
        (
            vec!["--policies", "idm", "--scenarios", "none", "--stress", "0"],
            "nothing to run",
        ),
        (
            vec!["--policies", "idm", "--stress", "99999999999"],
            "at most",
        ),
        (
            vec!["--policies", "idm", "--stress", "-3"],
            "unexpected argument '-3'",
        ),
        (
            vec![
                "--policies",
                "idm",
                "--stress",
                "2",
                "--stress-demand",
                "nan..5",
            ],
            "not a number",
        ),
        (
            vec![
                "--policies",
                "idm",
                "--stress",
                "2",
                "--stress-demand",
                "0.2..0.7",
            ],
            "no whole number",
        ),
        // Refused before any run: the world takes at most 5000 veh/h per lane.
        (
            vec![
                "--policies",
                "idm",
                "--stress",
                "2",
                "--stress-demand",
                "100..9000",
            ],
            "--stress-demand 100..9000",
        ),
        (vec!["--policies", "idm", "--lockstep", "x"], "--lockstep"),
    ] {
        let mut all = args.clone();
        all.extend(["--out", out]);
        let run = eval(&all);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// A refused evaluation leaves the results already in its folder as they were.
#[test]
fn a_refused_evaluation_keeps_the_results_already_saved() {
    let out = out_dir("kept");
    std::fs::create_dir_all(&out).unwrap();
    for f in ["runs.csv", "summary.md"] {
        std::fs::write(out.join(f), "saved\n").unwrap();
    }
    let run = eval(&[
        "--policies",
        "idm",
        "--stress",
        "3",
        "--stress-demand",
        "100..9000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    for f in ["runs.csv", "summary.md"] {
        assert_eq!(std::fs::read_to_string(out.join(f)).unwrap(), "saved\n");
    }
}
