//! `ecodrive average` and `ecodrive ensemble`: policy folders from several, which the
//! evaluation loads like any trained network; bad inputs are refused with the reason.

mod common;

use std::path::{Path, PathBuf};

use common::{assert_ok, ecodrive};

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("ecodrive-combine-{name}-{}", std::process::id()))
}

/// A 300-decision smoke run with training seed `seed` and a snapshot every 100.
fn train(seed: &str) -> PathBuf {
    let run = temp(&format!("run{seed}"));
    std::fs::remove_dir_all(&run).ok();
    let args = [
        "--preset",
        "smoke",
        "--steps",
        "300",
        "--seed",
        seed,
        "--set",
        "checkpoint_every=100",
        "--out",
        run.to_str().unwrap(),
    ];
    assert_ok(&ecodrive("train", &args));
    run
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

fn refused(command: &str, args: &[&str], why: &str) {
    let run = ecodrive(command, args);
    assert!(!run.status.success(), "{command} {args:?} succeeded");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains(why), "{command} {args:?}: {err}");
}

#[test]
fn averages_and_ensembles_are_policies_the_evaluation_runs() {
    let (a, b) = (train("1"), train("2"));
    let snap = |run: &Path, step: &str| run.join("snapshots").join(step);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (avg, ens) = (temp("avg"), temp("ens"));
    let average = [
        s(&snap(&a, "200")),
        s(&snap(&a, "300")),
        "--out".into(),
        s(&avg),
    ];
    assert_ok(&ecodrive(
        "average",
        &average.each_ref().map(String::as_str),
    ));
    assert_eq!(manifest(&avg)["averaged"], serde_json::json!([200, 300]));
    assert_eq!(manifest(&avg)["steps"], 300);
    // The run's last two snapshots, found by `--snapshots`, are the same two.
    let last = temp("last");
    let by_run = ["--snapshots", &s(&a), "--last", "2", "--out", &s(&last)];
    assert_ok(&ecodrive("average", &by_run));
    let weights = |dir: &Path| std::fs::read(dir.join("policy.safetensors")).unwrap();
    assert_eq!(weights(&last), weights(&avg));
    let too_many = ["--snapshots", &s(&a), "--last", "4", "--out", &s(&last)];
    refused("average", &too_many, "has 3 snapshots");
    let ensemble = [s(&avg), s(&b), "--out".into(), s(&ens)];
    assert_ok(&ecodrive(
        "ensemble",
        &ensemble.each_ref().map(String::as_str),
    ));
    let members = &manifest(&ens)["ensemble"];
    assert_eq!(members[0]["averaged"], serde_json::json!([200, 300]));
    assert_eq!(
        (members[0]["seed"].as_u64(), members[1]["seed"].as_u64()),
        (Some(1), Some(2))
    );

    // Both drive the paper's runs beside networks as trained.
    let out = temp("front");
    let hrl = |label: &str, dir: &Path| format!("{label}:{}", dir.display());
    let args = [
        "--scenarios".to_string(),
        "C30S20".into(),
        "--seeds".into(),
        "1".into(),
        "--graph-prices".into(),
        "none".into(),
        "--oracle-prices".into(),
        "none".into(),
        "--hrl".into(),
        hrl("one", &b),
        "--hrl".into(),
        hrl("avg", &avg),
        "--hrl".into(),
        hrl("ens", &ens),
        "--snapshots".into(),
        s(&a),
        "--select".into(),
        "4000".into(),
        "--out".into(),
        s(&out),
    ];
    assert_ok(&ecodrive("front", &args.each_ref().map(String::as_str)));
    let csv = std::fs::read_to_string(out.join("front.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .map(|l| l.split(',').collect())
        .filter(|f: &Vec<&str>| f[0] == "HRL")
        .collect();
    // The averages and ensembles go on beside a run's snapshots, as `make experiment`
    // puts them, and are among the candidates `--select` picks from.
    let labels: Vec<&str> = rows.iter().map(|f| f[1]).collect();
    assert_eq!(labels, ["one", "avg", "ens", "100", "200", "300"]);
    let selected = std::fs::read_to_string(out.join("selected.md")).unwrap();
    for label in labels {
        assert!(selected.contains(&format!("| HRL {label}")), "{selected}");
    }
    // The rules keep every network safe, trained for 300 decisions or combined (a network
    // this young may still crawl out of time, so completion is not asserted).
    for f in &rows {
        assert!(f[3] == "1" && f[5] == "0" && f[6] == "0", "{f:?}");
    }

    // Snapshots of two runs do not average; an ensemble does not nest; a folder that is
    // not a policy, or a truncated weights file, is named. Nothing is written for them.
    let bad = temp("bad");
    let to = ["--out", bad.to_str().unwrap()];
    let (a300, b300) = (s(&snap(&a, "300")), s(&snap(&b, "300")));
    refused(
        "average",
        &[&a300, &b300, to[0], to[1]],
        "is not from the run of",
    );
    refused(
        "ensemble",
        &[&s(&ens), &b300, to[0], to[1]],
        "an ensemble already",
    );
    let missing = s(&temp("missing"));
    refused("ensemble", &[&a300, &missing, to[0], to[1]], &missing);
    let cut = temp("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(
        snap(&b, "300").join("manifest.json"),
        cut.join("manifest.json"),
    )
    .unwrap();
    let weights = std::fs::read(snap(&b, "300").join("policy.safetensors")).unwrap();
    std::fs::write(
        cut.join("policy.safetensors"),
        &weights[..weights.len() / 2],
    )
    .unwrap();
    refused(
        "ensemble",
        &[&a300, &s(&cut), to[0], to[1]],
        "policy.safetensors",
    );
    assert!(!bad.exists());
    for dir in [a, b, avg, last, ens, out, cut] {
        std::fs::remove_dir_all(dir).ok();
    }
}
