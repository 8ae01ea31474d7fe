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
    common::assert_ok(&run);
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

/// Hostile values and files: each a clear error naming the problem, no trajectory written
/// over the one already there.
#[test]
fn bad_values_and_files_are_clear_errors_and_keep_the_old_trajectory() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("simulate-hostile");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("kept.csv");
    std::fs::write(&out, "t,id\nkept\n").unwrap();
    let file = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p.to_str().unwrap().to_string()
    };
    let truncated = file("truncated.toml", b"[traffic]\ndemand = [0, 0,");
    let overflowing = file(
        "overflow.toml",
        b"[[initial]]\nkind = \"C\"\nlane = 2\nx = 1e400\n",
    );
    let unknown = file("unknown.toml", b"[traffic]\ndemnad = [0, 0, 0, 0, 0]\n");
    let binary = file("binary.toml", &[0xff, 0xfe, 0x00, 0x9f, 0x92, 0x96]);
    let lane = file(
        "lane.toml",
        b"[[initial]]\nkind = \"C\"\nlane = 9\nx = 10.0\nv = 0.0\n",
    );
    let dir_str = dir.to_str().unwrap().to_string();
    for (args, says) in [
        (vec!["--duration", "1e30"], "(0, 86400]"),
        (vec!["--duration", "nan"], "--duration NaN"),
        (vec!["--duration", "0"], "--duration 0"),
        (vec!["--demand", "nan"], "traffic.demand"),
        (vec!["--demand", "1e9"], "traffic.demand"),
        (vec!["--seed", "1e3"], "--seed"),
        (vec!["--seed", "18446744073709551616"], "--seed"),
        (vec!["--scenario", "C64S20"], "cycle second"),
        (vec!["--scenario", "CnanS20"], "invalid scenario"),
        (vec!["--config", &truncated], "truncated.toml"),
        (vec!["--config", &overflowing], "overflow.toml"),
        (vec!["--config", &unknown], "demnad"),
        (vec!["--config", &binary], "UTF-8"),
        (vec!["--config", &lane], "lane"),
        (vec!["--config", &dir_str], "simulate-hostile"),
        (
            vec!["--config", "/nonexistent/c.toml"],
            "/nonexistent/c.toml",
        ),
    ] {
        let mut all = args.clone();
        all.extend(["--out", out.to_str().unwrap()]);
        let run = simulate(&all);
        let stderr = String::from_utf8_lossy(&run.stderr);
        // 1: refused by the command, 2: by the argument parser; never a panic or an abort.
        assert!(
            matches!(run.status.code(), Some(1 | 2)),
            "{args:?}: {stderr}"
        );
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "t,id\nkept\n");
}
