//! `ecodrive simulate --policy hrl`: the shipped network drives the ego through the built
//! binary, and a missing `--weights` is a clear error.

mod common;

use std::path::Path;
use std::process::Output;

fn simulate(args: &[&str]) -> Output {
    common::ecodrive("simulate", args)
}

#[test]
fn the_shipped_policy_drives_simulate_and_hrl_needs_weights() {
    let policy = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www/policy");
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("simulate-hrl.csv");
    let (policy, csv) = (policy.to_str().unwrap(), out.to_str().unwrap());
    let base = ["--scenario", "C30S20", "--duration", "130", "--out", csv];

    let run = simulate(&[&base[..], &["--policy", "hrl", "--weights", policy]].concat());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    // The ego enters after the 120 s warm-up and is driven forward from its entry speed.
    let ego: Vec<f64> = text
        .lines()
        .filter(|l| l.split(',').nth(2) == Some("ego"))
        .map(|l| l.split(',').nth(4).unwrap().parse().unwrap())
        .collect();
    assert!(ego.len() > 100, "{} ego rows", ego.len());
    assert!(
        ego.last().unwrap() - ego[0] > 30.0,
        "the ego moved {:?}",
        ego.last()
    );

    let run = simulate(&[&base[..], &["--policy", "hrl"]].concat());
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("--weights"));
    let run = simulate(&[&base[..], &["--weights", policy]].concat());
    assert!(String::from_utf8_lossy(&run.stderr).contains("for the hrl policy"));
}
