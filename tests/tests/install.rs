//! The Makefile's install steps, checked without a fresh machine or the network:
//! `make -n TARGET` shows which tools each target asks `scripts/deps.sh` for (and that it asks
//! before it uses them), and the script, run with a PATH of fakes standing in for a machine
//! with only the Rust toolchain, installs exactly what is missing and nothing twice.

use std::collections::BTreeSet;
use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The recipe lines `make -n target` would run.
fn recipe(target: &str) -> Vec<String> {
    let out = Command::new("make")
        .args(["-n", "--no-print-directory", target])
        .current_dir(root())
        // Not the flags of a `make test` this test may run under.
        .env_remove("MAKEFLAGS")
        .env_remove("MFLAGS")
        .env_remove("MAKELEVEL")
        .output()
        .expect("make is on PATH");
    assert!(out.status.success(), "make -n {target}: {out:?}");
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.trim().to_owned())
        .collect()
}

/// The tools a recipe installs: the arguments of its `scripts/deps.sh` lines.
fn tools(lines: &[String]) -> BTreeSet<String> {
    lines
        .iter()
        .filter_map(|l| l.strip_prefix("scripts/deps.sh "))
        .flat_map(|args| args.split_whitespace().map(str::to_owned))
        .collect()
}

fn set(names: &[&str]) -> BTreeSet<String> {
    names.iter().map(|&n| n.to_owned()).collect()
}

/// The index of the first line containing `needle`.
fn line_of(lines: &[String], needle: &str, target: &str) -> usize {
    lines
        .iter()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("make -n {target} has no `{needle}`: {lines:#?}"))
}

const WASM: &[&str] = &["wasm32", "wasm-bindgen", "wasm-pack"];

#[test]
fn each_target_installs_its_own_tools_before_using_them() {
    let pkg = set(WASM);
    let with =
        |extra: &[&str]| -> BTreeSet<String> { pkg.iter().cloned().chain(set(extra)).collect() };
    // (target, the tools it installs, a command that must come after the install step)
    let python = set(&["python3", "python-venv"]);
    let cases: [(&str, BTreeSet<String>, Option<&str>); 11] = [
        ("pkg", pkg.clone(), Some("wasm-pack build")),
        // The demo serves the page for your own browser: no Chromium, no Node.
        ("demo", with(&["python3"]), Some("serve.py")),
        (
            "page",
            with(&["chromium", "playwright"]),
            Some("node --test"),
        ),
        (
            "browser",
            with(&["chromium", "chromedriver"]),
            Some("wasm-pack test"),
        ),
        (
            "check",
            set(&["wasm32"]),
            Some("--target wasm32-unknown-unknown"),
        ),
        (
            "wasm",
            set(&["wasm32"]),
            Some("--target wasm32-unknown-unknown"),
        ),
        ("native", set(&[]), None),
        // The Python package: Python, its venv and pip's packages, nothing for the browser.
        ("python", python.clone(), Some("maturin develop")),
        ("python-test", python.clone(), Some("pytest")),
        // Training, evaluation and benchmarks need nothing but cargo.
        ("experiment", set(&[]), None),
        ("bench", set(&[]), None),
    ];
    let mut all = BTreeSet::new();
    for (target, want, after) in &cases {
        let lines = recipe(target);
        assert_eq!(&tools(&lines), want, "the tools `make {target}` installs");
        if let Some(cmd) = after {
            let install = line_of(&lines, "scripts/deps.sh", target);
            assert!(
                install < line_of(&lines, cmd, target),
                "make {target} runs `{cmd}` before installing: {lines:#?}"
            );
        }
        if ["check", "native", "wasm", "browser", "page", "python-test"].contains(target) {
            all.extend(want.iter().cloned());
        }
    }
    assert!(!tools(&recipe("demo")).contains("chromium"));
    // `make test` is the union of its steps, and `make deps` installs every tool there is.
    assert_eq!(tools(&recipe("test")), all);
    assert_eq!(
        tools(&recipe("deps")),
        with(&[
            "chromium",
            "chromedriver",
            "playwright",
            "python3",
            "python-venv"
        ])
    );
}

/// A machine with only the Rust toolchain, as fakes: `rustc`, `rustup`, `cargo`, `apt-get`,
/// `sudo`. Each fake appends its command line to `log`; "installing" copies a fake of the
/// installed tool from `store/` into `bin/`, as the real installers put them on PATH.
struct FakeMachine {
    dir: PathBuf,
}

/// A fake tool: logs its arguments, then runs `body` (with the real /usr/bin and /bin on
/// PATH for mkdir and cp, which the fakes themselves need).
fn fake(dir: &Path, name: &str, body: &str) {
    let path = dir.join(name);
    fs::write(
        &path,
        format!(
            "#!/bin/bash\nset -eu\nF={root}\necho \"{name} $*\" >>\"$F/log\"\nPATH=/usr/bin:/bin\n{body}\n",
            root = dir.parent().unwrap().display()
        ),
    )
    .unwrap();
    fs::set_permissions(&path, fs::Permissions::from_mode(0o755)).unwrap();
}

impl FakeMachine {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("ecodrive-install-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        for d in ["bin", "store", "sysroot/lib/rustlib"] {
            fs::create_dir_all(dir.join(d)).unwrap();
        }
        fs::write(dir.join("log"), "").unwrap();
        let (bin, store) = (dir.join("bin"), dir.join("store"));
        let add = r#"cp "$F/store/$1" "$F/bin/$1""#;
        fake(
            &bin,
            "rustc",
            r#"[[ $1 == --print && $2 == sysroot ]] && echo "$F/sysroot""#,
        );
        fake(
            &bin,
            "rustup",
            r#"[[ "$*" == "target add wasm32-unknown-unknown" ]] && mkdir "$F/sysroot/lib/rustlib/wasm32-unknown-unknown""#,
        );
        fake(
            &bin,
            "cargo",
            &format!(
                r#"[[ $1 == install ]] || exit 1
case $2 in
  wasm-bindgen-cli) echo "echo wasm-bindgen $4" >>"$F/store/wasm-bindgen"; set -- wasm-bindgen ;;
  wasm-pack) set -- wasm-pack ;;
  *) exit 1 ;;
esac
{add}"#
            ),
        );
        fake(
            &bin,
            "apt-get",
            &format!(
                r#"[[ $1 == update ]] && exit 0
[[ $1 == install && ${{DEBIAN_FRONTEND:-}} == noninteractive ]] || exit 1
shift 3
for p in "$@"; do
  case $p in
    chromium-driver) p=chromedriver ;;
    nodejs) p=node ;;
    python3-venv) : >"$F/ensurepip"; continue ;;
  esac
  set -- "$p"; {add}
done"#
            ),
        );
        fake(
            &bin,
            "sudo",
            r#"while [[ $1 == *=* ]]; do export "$1"; shift; done; exec "$@""#,
        );
        // What the installers install. node resolves playwright-core once npm ci ran.
        for tool in ["wasm-pack", "chromium", "chromedriver"] {
            fake(&store, tool, "");
        }
        // Debian's python3 without python3-venv has no ensurepip; `-m venv DIR` gives DIR a
        // python that imports the packages once its pip installed them.
        fake(
            &store,
            "python3",
            r#"case $1 in
  -c) [[ -e "$F/ensurepip" ]] ;;
  -m) [[ $2 == venv && -e "$F/ensurepip" ]] && mkdir -p "$3/bin" && cp "$F/store/venv-python" "$3/bin/python" && cp "$F/store/pip" "$3/bin/pip" ;;
  *) exit 1 ;;
esac"#,
        );
        fake(
            &store,
            "venv-python",
            r#"[[ $1 == -c && -e "$F/pip-done" ]]"#,
        );
        fake(&store, "pip", r#"[[ $1 == install ]] && : >"$F/pip-done""#);
        fake(&store, "wasm-bindgen", "");
        fake(
            &store,
            "node",
            r#"[[ "$*" == "-e require.resolve('playwright-core')" && -e "$F/playwright" ]]"#,
        );
        fake(&store, "npm", r#"[[ $1 == ci ]] && : >"$F/playwright""#);
        Self { dir }
    }

    /// Runs `scripts/deps.sh tools...` with only the fakes on PATH; returns its output and
    /// the commands the fakes were given (the tools' own `--version` checks left out).
    fn deps(&self, tools: &[&str]) -> (Output, Vec<String>) {
        fs::write(self.dir.join("log"), "").unwrap();
        let out = Command::new("/bin/bash")
            .arg(root().join("scripts/deps.sh"))
            .args(tools)
            .env_clear()
            .env("PATH", self.dir.join("bin"))
            .env("ECODRIVE_VENV", self.dir.join("venv"))
            .output()
            .unwrap();
        let log = fs::read_to_string(self.dir.join("log")).unwrap();
        let calls = log
            .lines()
            .filter(|l| !l.starts_with("rustc ") && !l.ends_with(" --version"))
            .filter(|l| !l.starts_with("node -e"))
            // The venv's import check, and python3's venv-module check.
            .filter(|l| !l.starts_with("venv-python -c") && !l.starts_with("python3 -c"))
            .map(str::to_owned)
            .collect();
        (out, calls)
    }
}

impl Drop for FakeMachine {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.dir);
    }
}

fn lock_version() -> String {
    let lock = fs::read_to_string(root().join("Cargo.lock")).unwrap();
    let at = lock.find("name = \"wasm-bindgen\"\n").unwrap();
    let line = lock[at..].lines().nth(1).unwrap();
    line.trim_start_matches("version = ")
        .trim_matches('"')
        .to_owned()
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn a_fresh_machine_gets_what_each_target_asks_for_once() {
    let v = lock_version();
    let cargo_installs = [
        "rustup target add wasm32-unknown-unknown".to_owned(),
        format!("cargo install wasm-bindgen-cli --version {v} --force"),
        "cargo install wasm-pack --locked".to_owned(),
    ];
    let apt = |pkgs: &str| {
        [
            "apt-get update -qq".to_owned(),
            format!("apt-get install -y -qq {pkgs}"),
        ]
    };
    let machine_venv = |name: &str| {
        std::env::temp_dir()
            .join(format!("ecodrive-install-{}-{name}", std::process::id()))
            .join("venv")
    };
    let venv = machine_venv("python");
    let pip = |pkgs: &str| {
        [
            format!("python3 -m venv {}", venv.display()),
            format!("pip install --quiet --disable-pip-version-check {pkgs}"),
        ]
    };
    let cases: [(&str, Vec<String>); 4] = [
        ("pkg", cargo_installs.to_vec()),
        (
            "python",
            [
                &apt("python3 python3-venv")[..],
                &pip("maturin>=1.9,<2 gymnasium>=1.1,<2 numpy>=1.24 pytest"),
            ]
            .concat(),
        ),
        ("demo", [&cargo_installs[..], &apt("python3")].concat()),
        (
            "page",
            [
                &cargo_installs[..],
                &apt("chromium nodejs npm"),
                &["npm ci --no-audit --no-fund".to_owned()],
            ]
            .concat(),
        ),
    ];
    for (target, want) in cases {
        let machine = FakeMachine::new(target);
        let lines = recipe(target);
        let args: Vec<&str> = lines
            .iter()
            .filter_map(|l| l.strip_prefix("scripts/deps.sh "))
            .flat_map(str::split_whitespace)
            .collect();
        let mut calls = Vec::new();
        for step in lines
            .iter()
            .filter_map(|l| l.strip_prefix("scripts/deps.sh "))
        {
            let step: Vec<&str> = step.split_whitespace().collect();
            let (out, c) = machine.deps(&step);
            assert!(out.status.success(), "make {target}: {}", text(&out));
            calls.extend(c);
        }
        assert_eq!(
            calls, want,
            "what make {target} installs on a fresh machine"
        );
        // Everything is there now: a second run installs nothing, and says so.
        let (out, again) = machine.deps(&args);
        assert!(out.status.success(), "{}", text(&out));
        assert_eq!(again, Vec::<String>::new(), "make {target} installs again");
        assert!(text(&out).contains("deps: present: "), "{}", text(&out));
    }
}

#[test]
fn a_wasm_bindgen_of_another_version_is_replaced() {
    let machine = FakeMachine::new("version");
    fake(
        &machine.dir.join("bin"),
        "wasm-bindgen",
        "echo wasm-bindgen 0.0.1",
    );
    let v = lock_version();
    let (out, calls) = machine.deps(&["wasm-bindgen"]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(
        calls,
        [format!(
            "cargo install wasm-bindgen-cli --version {v} --force"
        )]
    );
    assert!(text(&out).contains(&format!("installing wasm-bindgen-cli {v}")));
    let (out, calls) = machine.deps(&["wasm-bindgen"]);
    assert!(calls.is_empty() && text(&out).contains(&format!("present: wasm-bindgen {v}")));
}

#[test]
fn an_install_that_leaves_the_tool_off_path_or_an_unknown_tool_is_an_error() {
    let machine = FakeMachine::new("errors");
    // A cargo whose install puts nothing on PATH.
    fake(&machine.dir.join("bin"), "cargo", "");
    let (out, _) = machine.deps(&["wasm-pack"]);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("wasm-pack was installed but is not on PATH"),
        "{}",
        text(&out)
    );
    // A typo installs nothing, not even the tools named before it.
    let (out, calls) = machine.deps(&["wasm32", "chrome"]);
    assert!(!out.status.success() && calls.is_empty());
    assert!(
        text(&out).contains("unknown tool 'chrome'"),
        "{}",
        text(&out)
    );
}
