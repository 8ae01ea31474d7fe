//! End-to-end: `ecodrive eval --stress` through the built binary. Random entries and
//! demands for every policy, each row of runs.csv enough for `ecodrive simulate` to rerun
//! that run alone with the same result, and a summary that lists every unsafe or
//! incomplete run.

mod common;

use std::path::{Path, PathBuf};

fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("stress-{name}"));
    std::fs::remove_dir_all(&dir).ok();
    dir
}

/// `ecodrive simulate` with a runs.csv row's scenario, seed, policy and demand (and
/// `extra`) prints that same row.
fn reruns_alone(header: &str, row: &str, extra: &[&str], traj: &Path) {
    let f: Vec<&str> = row.split(',').collect();
    let mut args = vec![
        "--scenario",
        f[1],
        "--seed",
        f[4],
        "--policy",
        f[0],
        "--demand",
        f[14],
        "--metrics",
        "--out",
        traj.to_str().unwrap(),
    ];
    args.extend(extra);
    let again = common::ecodrive("simulate", &args);
    common::assert_ok(&again);
    let printed = String::from_utf8_lossy(&again.stdout);
    assert_eq!(printed.lines().collect::<Vec<_>>(), [header, row]);
}

#[test]
fn a_stress_sweep_lists_its_runs_so_that_each_reruns_alone() {
    let out = out_dir("sweep");
    let run = common::ecodrive(
        "eval",
        &[
            "--policies",
            "idm,graph",
            "--scenarios",
            "C30S20",
            "--seeds",
            "1",
            "--stress",
            "5",
            "--stress-seed",
            "11",
            "--stress-demand",
            "300..900",
            "--diagrams",
            "C30S20",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    common::assert_ok(&run);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("12 runs (2 grid, 10 stress)"), "{stdout}");

    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 12);
    let stress: Vec<&str> = rows
        .iter()
        .copied()
        .filter(|r| r.split(',').nth(13) == Some("stress"))
        .collect();
    assert_eq!(stress.len(), 10);
    for r in &stress {
        let f: Vec<&str> = r.split(',').collect();
        let (c, s): (f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        let demand: f64 = f[14].parse().unwrap();
        assert!(
            (0.0..64.0).contains(&c) && (10.0..=50.0).contains(&s),
            "{r}"
        );
        assert!((300.0..=900.0).contains(&demand), "{r}");
    }

    // Every stress run of one policy reruns alone to the same row.
    for r in stress.iter().filter(|r| r.starts_with("graph,")) {
        reruns_alone(header, r, &[], &out.join("rerun.csv"));
    }

    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for part in [
        "## Stress sweep",
        "5 random runs per policy (--stress-seed 11)",
        "## Unsafe or incomplete runs",
        "## Energy (kJ",
    ] {
        assert!(summary.contains(part), "summary lacks {part:?}:\n{summary}");
    }
    // Each listed run carries the command that reruns it.
    let listed = summary
        .lines()
        .filter(|l| l.starts_with("- "))
        .collect::<Vec<_>>();
    assert!(
        listed
            .iter()
            .all(|l| l.contains("`ecodrive simulate --scenario"))
    );
}

#[test]
fn a_stress_sweep_alone_needs_runs_and_a_valid_range() {
    let out = out_dir("bad");
    let out = out.to_str().unwrap();
    for (args, says) in [
        (vec!["--scenarios", "none"], "needs --stress N"),
        (
            vec!["--stress", "2", "--stress-demand", "900..100"],
            "is empty",
        ),
        (vec!["--stress", "2", "--stress-demand", "x"], "low..high"),
    ] {
        let mut all = vec!["--policies", "idm"];
        all.extend(args.iter().copied());
        all.extend(["--out", out]);
        let run = common::ecodrive("eval", &all);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}

/// The shipped policy's runs in lockstep (7 runs on 2 threads: groups of 4 and 3, ending
/// at different steps) write the runs.csv of the same runs made one at a time, grid and
/// stress runs alike, and a stress row reruns alone through `simulate`.
#[test]
fn hrl_runs_in_lockstep_are_bit_for_bit_the_runs_alone() {
    let policy = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www/policy");
    let policy = policy.to_str().unwrap();
    let csv = |lockstep: &str| {
        let out = out_dir(&format!("lockstep-{lockstep}"));
        let run = common::ecodrive(
            "eval",
            &[
                "--policies",
                "hrl",
                "--weights",
                policy,
                "--scenarios",
                "C30S20,C50S10",
                "--seeds",
                "1..2",
                "--stress",
                "3",
                "--stress-seed",
                "4",
                "--diagrams",
                "C30S20",
                "--lockstep",
                lockstep,
                "--out",
                out.to_str().unwrap(),
            ],
        );
        common::assert_ok(&run);
        // The report says which network drove, and under which stop-in-red rule.
        let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
        assert!(
            summary.contains("## The HRL network")
                && summary.contains("vector preset, 500000 decisions")
                && summary.contains("an ensemble of 8; stop-in-red rule: paper."),
            "{summary}"
        );
        std::fs::read_to_string(out.join("runs.csv")).unwrap()
    };
    let alone = csv("0");
    assert_eq!(alone.lines().count(), 1 + 4 + 3, "{alone}");
    assert_eq!(csv("32"), alone);

    let mut lines = alone.lines();
    let header = lines.next().unwrap();
    let row = lines.find(|r| r.contains(",stress,")).unwrap();
    let traj = out_dir("lockstep-rerun").with_extension("csv");
    reruns_alone(header, row, &["--weights", policy], &traj);
}
