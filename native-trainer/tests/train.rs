//! `ecodrive train --recipe`: a whole training config from a file, with `--steps` and
//! `--set` still applied over it (how `make experiment` trains the shipped recipe).

mod common;

use std::process::Command;

use common::{assert_ok, ecodrive, ecodrive_in};

#[test]
fn a_recipe_trains_as_written_with_the_command_lines_changes_over_it() {
    let dir = std::env::temp_dir().join(format!("ecodrive-train-recipe-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    // A run's own config.json is a recipe: take the smoke preset's, then change it.
    let first = dir.join("first");
    let out = first.to_str().unwrap();
    let args = [
        "--preset",
        "smoke",
        "--steps",
        "300",
        "--reward",
        "exit_debt=1",
        "--out",
        out,
    ];
    assert_ok(&ecodrive("train", &args));
    let recipe = first.join("config.json");
    let second = dir.join("second");
    let run = ecodrive(
        "train",
        &[
            "--recipe",
            recipe.to_str().unwrap(),
            "--steps",
            "200",
            "--set",
            "n_step=2,demo=0.5,learn.imitation=0.5",
            "--out",
            second.to_str().unwrap(),
        ],
    );
    assert_ok(&run);
    let read = |p: &std::path::Path, file: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p.join(file)).unwrap()).unwrap()
    };
    let (a, b) = (read(&first, "config.json"), read(&second, "config.json"));
    assert_eq!(b["preset"], "smoke");
    assert_eq!(b["reward"]["exit_debt"], 1.0, "the recipe's reward is kept");
    assert_eq!(
        (b["steps"].as_u64(), b["n_step"].as_u64()),
        (Some(200), Some(2))
    );
    assert_eq!(b["learn"]["imitation"], 0.5);
    for key in ["lr", "gamma", "double", "margin"] {
        assert_eq!(a["learn"][key], b["learn"][key], "learn.{key}");
    }
    assert_eq!(a["net"], b["net"]);
    assert!(second.join("policy.safetensors").is_file());
    // The exported manifest says how it learned: discount, returns, demonstrations.
    let manifest = read(&second, "manifest.json");
    let learning = &manifest["learning"];
    assert_eq!(learning["n_step"], 2);
    assert_eq!(
        (learning["demo"].as_f64(), learning["imitation"].as_f64()),
        (Some(0.5), Some(0.5))
    );
    assert_eq!(learning["demo_driver"], "graph");
    assert_eq!(learning["gamma"], b["learn"]["gamma"]);

    // It names the commit the binary was built from, wherever `export` runs (here from a
    // folder outside the checkout, where git knows no HEAD).
    let exported = dir.join("exported");
    let (run, to) = (second.to_str().unwrap(), exported.to_str().unwrap());
    assert_ok(&ecodrive_in(&dir, "export", &["--run", run, "--out", to]));
    let written = read(&exported, "manifest.json");
    let commit = written["commit"].as_str().unwrap();
    assert_eq!(written["commit"], manifest["commit"]);
    let head = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success());
    if let Some(head) = head {
        let head = String::from_utf8_lossy(&head.stdout).trim().to_string();
        assert!(commit.starts_with(&head), "{commit} vs HEAD {head}");
    }

    // A recipe and a preset at once, and a broken recipe, are refused with the reason.
    let both = ecodrive(
        "train",
        &[
            "--recipe",
            recipe.to_str().unwrap(),
            "--preset",
            "cpu",
            "--out",
            out,
        ],
    );
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("--preset"));
    let broken = dir.join("broken.json");
    std::fs::write(&broken, "{\"preset\": \"smoke\"").unwrap();
    let third = dir.join("third");
    let bad = ecodrive(
        "train",
        &[
            "--recipe",
            broken.to_str().unwrap(),
            "--out",
            third.to_str().unwrap(),
        ],
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("broken.json"));
    assert!(!third.exists(), "nothing written for a refused recipe");
    std::fs::remove_dir_all(&dir).ok();
}
