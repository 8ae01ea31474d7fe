//! Shared by the end-to-end tests: the built `ecodrive` binary.

use std::path::Path;
use std::process::{Command, Output};

/// `ecodrive COMMAND ARGS...`, its output captured.
pub fn ecodrive(command: &str, args: &[&str]) -> Output {
    ecodrive_in(Path::new("."), command, args)
}

/// The same, run from the folder `dir`.
pub fn ecodrive_in(dir: &Path, command: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ecodrive"))
        .current_dir(dir)
        .arg(command)
        .args(args)
        .output()
        .expect("the ecodrive binary runs")
}

/// Asserts that a run succeeded, with its stderr in the failure message.
pub fn assert_ok(run: &Output) {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}
