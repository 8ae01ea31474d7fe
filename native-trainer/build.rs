//! The commit the binary is built from, for the manifests it writes (`ECODRIVE_COMMIT`):
//! HEAD's short hash, `+dirty` when the trainer's or core's sources differ from it,
//! `unknown` outside a git checkout. Asking git at export time would name whatever HEAD
//! is then, wherever the command runs.

use std::path::Path;
use std::process::Command;

/// What the binary's behaviour is built from, relative to this package.
const SOURCES: [&str; 5] = [
    "src",
    "../core/src",
    "Cargo.toml",
    "../core/Cargo.toml",
    "../Cargo.lock",
];

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).map_or_else(
        || "unknown".to_string(),
        |head| {
            let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
            status.extend(SOURCES);
            let dirty = git(&status).is_some_and(|s| !s.is_empty());
            if dirty { format!("{head}+dirty") } else { head }
        },
    );
    println!("cargo:rustc-env=ECODRIVE_COMMIT={commit}");
    // Rerun when HEAD moves, the index changes (commit, add) or a source is edited (the
    // dirty flag); only paths that exist, as cargo reruns for a missing one every build.
    let mut watched: Vec<String> = SOURCES.iter().map(|s| s.to_string()).collect();
    let branch = git(&["symbolic-ref", "-q", "HEAD"]);
    let mut args = vec!["rev-parse", "--path-format=absolute"];
    for name in ["HEAD", "index", "packed-refs"]
        .into_iter()
        .chain(branch.as_deref())
    {
        args.extend(["--git-path", name]);
    }
    watched.extend(git(&args));
    for path in watched.iter().flat_map(|p| p.lines()) {
        if Path::new(path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
