//! `ecodrive front` end to end: its rows are `ecodrive eval`'s runs, bad arguments are
//! explained, and the picture is a whole PNG.

mod common;

use std::path::Path;

use common::{assert_ok, ecodrive};

fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("ecodrive-front-{name}-{}", std::process::id()))
}

/// (energy_kj, travel_time_s) of the rows of a CSV whose first column is `key`, as text.
fn columns(text: &str, key: usize, energy: usize, time: usize) -> Vec<(String, String, String)> {
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[key].to_string(),
                f[energy].to_string(),
                f[time].to_string(),
            )
        })
        .collect()
}

fn tiny_front(out: &Path, measure: &[&str]) {
    let mut args = vec![
        "--scenarios",
        "C30S20",
        "--seeds",
        "1",
        "--graph-prices",
        "4000",
        "--oracle-prices",
        "4000",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(measure);
    assert_ok(&ecodrive("front", &args));
}

#[test]
fn a_tiny_front_matches_evals_runs_and_writes_a_whole_png() {
    let (front_dir, eval_dir, limit_dir) = (temp("tiny"), temp("tiny-eval"), temp("tiny-limit"));
    tiny_front(&front_dir, &["--trip"]);
    tiny_front(&limit_dir, &[]);
    let run = ecodrive(
        "eval",
        &[
            "--policies",
            "idm,graph,oracle",
            "--scenarios",
            "C30S20",
            "--seeds",
            "1",
            "--diagrams",
            "C30S20",
            "--out",
            eval_dir.to_str().unwrap(),
        ],
    );
    assert_ok(&run);
    let front = std::fs::read_to_string(front_dir.join("front.csv")).unwrap();
    let eval = std::fs::read_to_string(eval_dir.join("runs.csv")).unwrap();
    // front.csv: family, ..., energy_kj (7), travel_time_s (8); runs.csv: policy, ...,
    // energy_kj (5), travel_time_s (7). One run per point: the means are the runs.
    let f = columns(&front, 0, 7, 8);
    let e = columns(&eval, 0, 5, 7);
    let names = [("IDM", "idm"), ("Graph", "graph"), ("Oracle", "oracle")];
    assert_eq!(f.len(), 3, "{front}");
    for ((family, policy), (row_f, row_e)) in names.iter().zip(f.iter().zip(&e)) {
        assert_eq!((row_f.0.as_str(), row_e.0.as_str()), (*family, *policy));
        assert_eq!(row_f.1, row_e.1, "{family} energy");
        // runs.csv has three decimals of time, front.csv three too.
        assert_eq!(row_f.2, row_e.2, "{family} time");
    }
    // To the limit (the default), each point is its run plus the run's exit debt
    // (runs.csv: exit_debt_kj 17, exit_debt_s 18).
    let limit = std::fs::read_to_string(limit_dir.join("front.csv")).unwrap();
    let debt = columns(&eval, 0, 17, 18);
    let num = |s: &str| s.parse::<f64>().unwrap();
    for ((row_l, row_e), row_d) in columns(&limit, 0, 7, 8).iter().zip(&e).zip(&debt) {
        assert!(
            (num(&row_l.1) - num(&row_e.1) - num(&row_d.1)).abs() < 2e-4,
            "{limit}"
        );
        assert!(
            (num(&row_l.2) - num(&row_e.2) - num(&row_d.2)).abs() < 2e-3,
            "{limit}"
        );
    }
    // The oracle's own point reaches all of its saving.
    assert!(
        front.lines().nth(3).unwrap().ends_with(",1.0000"),
        "{front}"
    );
    let png = std::fs::read(front_dir.join("front.png")).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(png))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    reader.next_frame(&mut buf).unwrap();
    // Written through a temporary file and a rename: nothing of it is left behind.
    let left: Vec<_> = std::fs::read_dir(&front_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    for d in [&front_dir, &eval_dir, &limit_dir] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn bad_front_arguments_are_explained() {
    let out = temp("bad");
    let out = out.to_str().unwrap();
    let tiny = ["--scenarios", "C30S20", "--seeds", "1"];
    let shipped = format!("a:{}/../www/policy", env!("CARGO_MANIFEST_DIR"));
    let shipped = shipped.as_str();
    for (args, why) in [
        (vec!["--graph-prices", ""], "is empty"),
        (vec!["--oracle-prices", "inf"], "finite"),
        (vec!["--graph-prices", "0,NaN"], "finite"),
        (vec!["--hrl", "a:/no/such/folder"], "no such"),
        (vec!["--hrl", shipped, "--hrl", shipped], "twice"),
        (vec!["--hrl", "www/policy"], "LABEL:FOLDER"),
    ] {
        let mut all: Vec<&str> = tiny.to_vec();
        all.extend(&args);
        all.extend(["--out", out]);
        let run = ecodrive("front", &all);
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?} succeeded");
        assert!(err.contains(why), "{args:?}: {err}");
    }
    assert!(!Path::new(out).join("front.png").exists());
}

/// A run keeps one policy per checkpoint, `--snapshots` puts each on the front, and
/// `--select` copies the one with the least priced total among the safe ones.
#[test]
fn snapshots_of_a_run_go_on_the_front_and_select_copies_the_cheapest() {
    let (run, out) = (temp("snap-run"), temp("snap-front"));
    std::fs::remove_dir_all(&run).ok();
    let train = [
        "--preset",
        "smoke",
        "--steps",
        "300",
        "--set",
        "checkpoint_every=100",
        "--out",
        run.to_str().unwrap(),
    ];
    assert_ok(&ecodrive("train", &train));
    let snap = |step: &str| run.join("snapshots").join(step);
    for step in ["100", "200", "300"] {
        assert!(
            snap(step).join("manifest.json").is_file(),
            "snapshot {step}"
        );
    }
    let read = |p: &Path| std::fs::read(p).unwrap();
    // The last snapshot is the run's exported policy.
    assert_eq!(
        read(&snap("300").join("policy.safetensors")),
        read(&run.join("policy.safetensors"))
    );
    let price = 4000.0;
    let args = [
        "--scenarios",
        "C30S20",
        "--seeds",
        "1",
        "--graph-prices",
        "none",
        "--oracle-prices",
        "none",
        "--snapshots",
        run.to_str().unwrap(),
        "--select",
        "4000",
        "--out",
        out.to_str().unwrap(),
    ];
    assert_ok(&ecodrive("front", &args));
    let csv = std::fs::read_to_string(out.join("front.csv")).unwrap();
    let hrl: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .filter(|f: &Vec<&str>| f[0] == "HRL")
        .collect();
    let labels: Vec<&str> = hrl.iter().map(|f| f[1]).collect();
    assert_eq!(labels, ["100", "200", "300"]);
    let safe = |f: &[&str]| f[3] == f[4] && f[5] == "0" && f[6] == "0";
    let score =
        |f: &[&str]| f[7].parse::<f64>().unwrap() + price / 1000.0 * f[8].parse::<f64>().unwrap();
    let best = hrl
        .iter()
        .filter(|f| safe(f))
        .min_by(|a, b| score(a).total_cmp(&score(b)))
        .expect("no safe snapshot");
    assert_eq!(
        read(&out.join("selected").join("policy.safetensors")),
        read(&snap(best[1]).join("policy.safetensors"))
    );
    let md = std::fs::read_to_string(out.join("selected.md")).unwrap();
    assert!(md.contains(&format!("HRL {} (selected)", best[1])), "{md}");

    // A run without snapshots, and a price out of range, are refused with the reason.
    let empty = temp("snap-empty");
    std::fs::create_dir_all(&empty).unwrap();
    for (flag, value, why) in [
        ("--snapshots", empty.to_str().unwrap(), "no "),
        ("--select", "1e9", "time price"),
        ("--select", "NaN", "time price"),
    ] {
        let mut bad: Vec<&str> = args.to_vec();
        let i = bad.iter().position(|a| *a == flag).unwrap();
        bad[i + 1] = value;
        let run = ecodrive("front", &bad);
        assert!(!run.status.success());
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(why), "{flag} {value}: {err}");
    }
    // The run's checkpoint alone is 6 MB: leave nothing behind in the temp dir.
    for dir in [run, out, empty] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}
