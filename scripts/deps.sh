#!/usr/bin/env bash
# Installs, idempotently, the tools a Make target needs, and nothing else: each target names
# its own (`scripts/deps.sh wasm32 wasm-bindgen wasm-pack` for `make pkg`), so `make demo`
# never pulls Chromium. What is present is skipped; what is missing is installed with a line
# saying what and how long it takes the first time. Only bash builtins are used besides the
# tools themselves, so tests/tests/install.rs can run this with a PATH of fakes.
#
#   wasm32        the Rust target wasm32-unknown-unknown (rustup)
#   wasm-bindgen  wasm-bindgen-cli at the wasm-bindgen version in Cargo.lock (cargo install)
#   wasm-pack     wasm-pack (cargo install)
#   chromium      Debian's Chromium (apt-get)
#   chromedriver  Debian's ChromeDriver (apt-get)
#   playwright    Node and npm (apt-get), then tests/page's playwright-core (npm ci)
#   python3       Python 3 (apt-get), the demo's static server
#   python-venv   the Python package's virtual environment ($ECODRIVE_VENV, default
#                 python/.venv) with maturin, Gymnasium, numpy and pytest (pip); Debian's
#                 python3-venv first where Python lacks the venv module
set -euo pipefail

root=$(cd "${BASH_SOURCE[0]%/*}/.." && pwd)
cargo=${CARGO:-cargo}
venv=${ECODRIVE_VENV:-$root/python/.venv}
# What `make python` builds with and `make python-test` runs (pyproject.toml's ranges).
venv_packages=("maturin>=1.9,<2" "gymnasium>=1.1,<2" "numpy>=1.24" "pytest")

say() { printf 'deps: %s\n' "$*"; }
die() { printf 'deps: %s\n' "$*" >&2; exit 1; }

# The wasm-bindgen version Cargo.lock pins: wasm-pack uses the CLI on PATH only when its
# version is exactly this one (otherwise it tries a download, which fails offline).
lock_version() {
  local line found=0
  while IFS= read -r line; do
    if [[ $line == 'name = "wasm-bindgen"' ]]; then
      found=1
    elif ((found)) && [[ $line =~ ^version\ =\ \"([^\"]+)\" ]]; then
      printf '%s\n' "${BASH_REMATCH[1]}"
      return
    fi
  done <"$root/Cargo.lock"
  die "no wasm-bindgen in $root/Cargo.lock"
}

has_wasm32() {
  local sysroot
  sysroot=$(rustc --print sysroot) || die "rustc not found: install the Rust toolchain (rustup)"
  [[ -d $sysroot/lib/rustlib/wasm32-unknown-unknown ]]
}

has_wasm_bindgen() { [[ "$(wasm-bindgen --version 2>/dev/null || true)" == "wasm-bindgen $1" ]]; }

has_venv_module() { python3 -c 'import venv, ensurepip' >/dev/null 2>&1; }

has_venv_packages() {
  [[ -x $venv/bin/python ]] && "$venv/bin/python" -c 'import maturin, gymnasium, numpy, pytest' >/dev/null 2>&1
}

has_playwright() {
  command -v node >/dev/null && (cd "$root/tests/page" && node -e "require.resolve('playwright-core')") >/dev/null 2>&1
}

# Runs apt-get as root (through sudo when not root), never asking questions.
as_root() {
  if ((EUID == 0)); then
    DEBIAN_FRONTEND=noninteractive "$@"
  elif command -v sudo >/dev/null; then
    sudo DEBIAN_FRONTEND=noninteractive "$@"
  else
    die "not root and no sudo: run '$*' as root"
  fi
}

# After an install the tool must be on PATH, or every later step fails obscurely.
need_on_path() {
  command -v "$1" >/dev/null || die "$1 was installed but is not on PATH ($PATH); cargo installs into ~/.cargo/bin"
}

known=" wasm32 wasm-bindgen wasm-pack chromium chromedriver playwright python3 python-venv "
(($#)) || die "usage: scripts/deps.sh TOOL... (TOOL:${known% })"
# Every name is checked before anything is installed: a typo installs nothing.
for want in "$@"; do
  [[ $known == *" $want "* ]] || die "unknown tool '$want' (see the list at the top of scripts/deps.sh)"
done

apt=()      # Debian packages to install, in one apt-get run
present=()  # what was already there, for one summary line
playwright=0
python_venv=0
for want in "$@"; do
  case $want in
    wasm32)
      if has_wasm32; then
        present+=("wasm32 target")
      else
        say "adding the Rust target wasm32-unknown-unknown (first use only: about 30 s)"
        rustup target add wasm32-unknown-unknown
        has_wasm32 || die "rustup added wasm32-unknown-unknown but rustc does not see it"
      fi
      ;;
    wasm-bindgen)
      v=$(lock_version)
      if has_wasm_bindgen "$v"; then
        present+=("wasm-bindgen $v")
      else
        say "installing wasm-bindgen-cli $v, Cargo.lock's version (first use only: cargo builds it: 3 minutes on 2 idle cores, 8 when other builds share them)"
        # No --locked: its lock file pins a crate version the registry does not serve.
        # --force: replaces a wasm-bindgen of another version.
        "$cargo" install wasm-bindgen-cli --version "$v" --force
        need_on_path wasm-bindgen
        has_wasm_bindgen "$v" || die "wasm-bindgen on PATH is not $v: $(command -v wasm-bindgen)"
      fi
      ;;
    wasm-pack)
      if command -v wasm-pack >/dev/null; then
        present+=(wasm-pack)
      else
        say "installing wasm-pack (first use only: cargo builds it: 2 to 5 minutes)"
        "$cargo" install wasm-pack --locked
        need_on_path wasm-pack
      fi
      ;;
    chromium) command -v chromium >/dev/null && present+=(chromium) || apt+=(chromium) ;;
    chromedriver) command -v chromedriver >/dev/null && present+=(chromedriver) || apt+=(chromium-driver) ;;
    playwright)
      if has_playwright; then
        present+=(playwright-core)
      else
        command -v node >/dev/null && command -v npm >/dev/null || apt+=(nodejs npm)
        playwright=1
      fi
      ;;
    python3) command -v python3 >/dev/null && present+=(python3) || apt+=(python3) ;;
    python-venv)
      if has_venv_packages; then
        present+=("python venv ($venv)")
      else
        if ! command -v python3 >/dev/null && [[ " ${apt[*]} " != *" python3 "* ]]; then
          apt+=(python3)
        fi
        # Debian splits the venv module (ensurepip) out of python3.
        has_venv_module || apt+=(python3-venv)
        python_venv=1
      fi
      ;;
  esac
done

if ((${#apt[@]})); then
  say "installing Debian's ${apt[*]} (first use only: about 30 s)"
  as_root apt-get update -qq
  as_root apt-get install -y -qq "${apt[@]}"
  for p in "${apt[@]}"; do
    case $p in
      chromium-driver) need_on_path chromedriver ;;
      nodejs) need_on_path node ;;
      python3-venv) has_venv_module || die "apt-get installed python3-venv but python3 has no venv module" ;;
      *) need_on_path "$p" ;;
    esac
  done
fi

if ((playwright)); then
  say "installing tests/page's playwright-core with npm ci (first use only: a few seconds)"
  (cd "$root/tests/page" && npm ci --no-audit --no-fund)
  has_playwright || die "npm ci ran but playwright-core does not resolve in tests/page"
fi

if ((python_venv)); then
  if [[ ! -x $venv/bin/python ]]; then
    say "creating the Python virtual environment $venv"
    python3 -m venv "$venv"
  fi
  say "installing ${venv_packages[*]} into $venv with pip (first use only: about 15 s)"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "${venv_packages[@]}"
  has_venv_packages || die "pip ran but $venv/bin/python cannot import maturin, gymnasium, numpy and pytest"
fi

if ((${#present[@]})); then
  list=$(printf '%s, ' "${present[@]}")
  say "present: ${list%, }"
fi
