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
    // Split again, its members are the folders it was made of.
    let split = temp("split");
    assert_ok(&ecodrive(
        "ensemble",
        &["--split", &s(&ens), "--out", &s(&split)],
    ));
    for (i, part) in [&avg, &b].into_iter().enumerate() {
        let member = split.join(format!("member{}", i + 1));
        assert_eq!(weights(&member), weights(part), "member {i}");
        for key in ["seed", "steps", "averaged"] {
            assert_eq!(
                manifest(&member)[key],
                manifest(part)[key],
                "member {i}: {key}"
            );
        }
    }
    refused(
        "ensemble",
        &["--split", &s(&b), "--out", &s(&split)],
        "not an ensemble",
    );
    std::fs::remove_dir_all(&split).ok();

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

/// `ensemble --recipe` trains the recipe's runs, averages each and ensembles the averages;
/// its bits do not depend on how many runs train at once, and a second call reuses the
/// finished runs.
#[test]
fn an_ensemble_recipe_trains_its_runs_and_ensembles_their_averages() {
    // The member runs' recipe: a 300-decision smoke run's own config.json.
    let base = train("3");
    let dir = temp("recipe");
    std::fs::create_dir_all(&dir).unwrap();
    let recipe = dir.join("ens.json");
    let write = |seed: u64| {
        let config = base.join("config.json");
        let text = serde_json::json!({
            "members": [
                {"recipe": config, "seed": seed},
                {"recipe": config, "seed": 2, "set": ["queue_start=false"]},
            ],
            "average_last": 2,
        });
        std::fs::write(&recipe, text.to_string()).unwrap();
    };
    write(1);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (two, one) = (temp("jobs2"), temp("jobs1"));
    let build = |out: &Path, jobs: &str| {
        let args = ["--recipe", &s(&recipe), "--jobs", jobs, "--out", &s(out)];
        ecodrive("ensemble", &args)
    };
    assert_ok(&build(&two, "2"));
    let m = manifest(&two.join("policy"));
    assert_eq!(m["recipe"], s(&recipe));
    assert_eq!(
        m["ensemble"],
        serde_json::json!([
            {"seed": 1, "steps": 300, "averaged": [200, 300], "queue_start": true},
            {"seed": 2, "steps": 300, "averaged": [200, 300], "queue_start": false},
        ])
    );
    let weights = |dir: &Path| std::fs::read(dir.join("policy.safetensors")).unwrap();
    // Each member is the mean of its own run's last two snapshots.
    let member = two.join("member2");
    let again = temp("again");
    let snaps = member.join("train").join("snapshots");
    let pair = [s(&snaps.join("200")), s(&snaps.join("300"))];
    assert_ok(&ecodrive(
        "average",
        &[&pair[0], &pair[1], "--out", &s(&again)],
    ));
    assert_eq!(weights(&again), weights(&member.join("average")));
    // One run at a time gives the same bits; a second call trains nothing again.
    assert_ok(&build(&one, "1"));
    assert_eq!(weights(&one.join("policy")), weights(&two.join("policy")));
    let rerun = build(&two, "2");
    assert_ok(&rerun);
    assert!(String::from_utf8_lossy(&rerun.stderr).contains("trained already"));

    // A folder holding another recipe's run is not continued; a run command does not
    // take an ensemble recipe.
    write(7);
    let member1 = two.join("member1").join("train").join("checkpoint.bin");
    refused(
        "ensemble",
        &["--recipe", &s(&recipe), "--out", &s(&two)],
        &format!("{} is another run", member1.display()),
    );
    refused(
        "train",
        &["--recipe", &s(&recipe), "--out", &s(&temp("none"))],
        "is an ensemble recipe",
    );
    for d in [base, dir, two, one, again] {
        std::fs::remove_dir_all(d).ok();
    }
}
