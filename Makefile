# ecodrive: one target per job. `make test` is what CI runs (.ci/run).
SHELL := /bin/bash
.ONESHELL:
.SHELLFLAGS := -eu -o pipefail -c

CARGO ?= cargo
# `cargo install` puts tools in ~/.cargo/bin: find them even where that is not on PATH yet.
export PATH := $(PATH):$(or $(CARGO_HOME),$(HOME)/.cargo)/bin
# Each target installs (idempotently) only the tools it needs: see scripts/deps.sh.
DEPS := scripts/deps.sh
EXPERIMENT_OUT ?= runs/experiment
# The shipped policy's recipe: an ensemble of eight runs of the `vector` recipe
# (recipes/vector-demo.json: 500,000 decisions of 0.24 s, time priced at 6 kJ/s, gamma
# 0.997, 5-step returns, a quarter of the trips GBTPA's demonstrations), training seeds
# 4-6 with and without queue start in training and 4-5 with epsilon falling over the whole
# run, each the mean of its last five snapshots; `ecodrive ensemble --recipe` trains them
# (two at a time on two cores, about 45 minutes), averages and ensembles them
# (docs/training.md says why). A run recipe trains one run and selects its snapshot:
# `make experiment EXPERIMENT_RECIPE=recipes/camera-demo.json` the camera policy shipped
# until the nineteenth session (seed 1; on an AVX2 CPU its last snapshot is that network
# bit for bit), recipes/camera-hold-500k.json, camera-hold-200k.json and camera-45k.json
# the ones before, or any run's own config.json.
EXPERIMENT_RECIPE ?= recipes/shipped.json
# For a run recipe: its training seed, and the snapshot (or the mean of its last five)
# chosen with the least energy + EXPERIMENT_PRICE (J/s: the recipe's own time price) x
# travel time on validation seeds of its own, never the evaluation's: a run's last
# snapshot is not always its best (docs/training.md).
EXPERIMENT_SEED ?= 1
EXPERIMENT_PRICE ?= 8000
EXPERIMENT_VALIDATION ?= 1000..1019

.PHONY: test deps check native wasm browser page pkg demo experiment bench python python-test

## Everything CI checks: lint, native tests, wasm build, browser tests, the Python package's
## tests; each step installs what it is missing.
test: check native wasm browser page python-test

## Every tool any target uses (the union of the steps below); `make test` needs no more.
deps:
	$(DEPS) wasm32 wasm-bindgen wasm-pack chromium chromedriver playwright python3 python-venv

check:
	$(DEPS) wasm32
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	$(CARGO) clippy -p ecodrive-core -p ecodrive-web --target wasm32-unknown-unknown -- -D warnings

## Includes tests/tests/install.rs, which checks each target's install step below.
native:
	$(CARGO) test --workspace

wasm:
	$(DEPS) wasm32
	$(CARGO) build -p ecodrive-core --target wasm32-unknown-unknown --release

browser:
	$(DEPS) wasm32 wasm-bindgen wasm-pack chromium chromedriver
	cd web && wasm-pack test --headless --chrome --release

## The page's wasm package (release, simd128 from web/.cargo/config.toml) into www/pkg/.
pkg:
	@$(DEPS) wasm32 wasm-bindgen wasm-pack
	echo "pkg: building the wasm package into www/pkg/ (release with LTO: about 7 minutes on 2 cores the first time, seconds after)"
	wasm-pack build --target web --release --out-dir ../www/pkg web
	echo "pkg: www/pkg/ built"

## The page test: headless Chromium runs C30S20 on www/ (screenshots in target/page/).
page: pkg
	@$(DEPS) chromium playwright
	cd tests/page
	node --test page.test.mjs

## The browser demo: builds the package and serves www/ (with the shipped policy) on
## http://127.0.0.1:$(DEMO_PORT)/; no browser is installed (you bring your own).
DEMO_PORT ?= 8000
demo: pkg
	@$(DEPS) python3
	exec python3 scripts/serve.py www $(DEMO_PORT)

## The paper's experiment (see README). It needs nothing but cargo: no install step.
experiment:
	$(CARGO) build --release -p ecodrive-trainer
	if grep -q '"members"' $(EXPERIMENT_RECIPE); then
	  # An ensemble recipe: train its runs (each continues where it stopped), average each
	  # run's last snapshots, ensemble the averages into policy/.
	  ./target/release/ecodrive ensemble --recipe $(EXPERIMENT_RECIPE) --out $(EXPERIMENT_OUT)
	else
	  # A run recipe: train it (continuing an interrupted run), keeping a snapshot per
	  # checkpoint; the mean of the last five snapshots' parameters is one more candidate
	  # (no swing of the run's own). Select among them on the validation seeds: the pick
	  # goes to select/selected/, then policy/.
	  if [[ -f $(EXPERIMENT_OUT)/train/checkpoint.bin ]]; then
	    ./target/release/ecodrive train --out $(EXPERIMENT_OUT)/train --resume
	  else
	    ./target/release/ecodrive train --recipe $(EXPERIMENT_RECIPE) --seed $(EXPERIMENT_SEED) --out $(EXPERIMENT_OUT)/train
	  fi
	  ./target/release/ecodrive average --snapshots $(EXPERIMENT_OUT)/train --last 5 --out $(EXPERIMENT_OUT)/average
	  ./target/release/ecodrive front --snapshots $(EXPERIMENT_OUT)/train --hrl mean:$(EXPERIMENT_OUT)/average --select $(EXPERIMENT_PRICE) --seeds $(EXPERIMENT_VALIDATION) --graph-prices none --oracle-prices none --out $(EXPERIMENT_OUT)/select
	  rm -rf $(EXPERIMENT_OUT)/policy
	  cp -r $(EXPERIMENT_OUT)/select/selected $(EXPERIMENT_OUT)/policy
	fi
	./target/release/ecodrive eval --policies idm,graph,hrl --weights $(EXPERIMENT_OUT)/policy --scenarios all --seeds 1..10 --out $(EXPERIMENT_OUT)

## Benchmarks (figures in docs/).
bench:
	$(CARGO) bench -p ecodrive-core

## The Python package (python/, docs/python.md): a release build installed, editable, into
## the virtual environment $(VENV), created with maturin, Gymnasium, numpy and pytest when
## missing (about 2 minutes the first time on 2 cores, seconds after).
VENV ?= python/.venv
export ECODRIVE_VENV := $(abspath $(VENV))
python:
	$(DEPS) python3 python-venv
	cd python
	VIRTUAL_ENV=$(ECODRIVE_VENV) $(ECODRIVE_VENV)/bin/maturin develop --release
	echo "python: ecodrive installed into $(VENV); activate it with 'source $(VENV)/bin/activate'"

## The Python package's tests: Gymnasium's checker, determinism, the vector env, and parity
## with `ecodrive eval`, whose binary `make native`'s build holds: the same cargo command
## (with --no-run) is a no-op after it, where a narrower `cargo build` would rebuild the
## trainer with other features.
python-test: python
	$(CARGO) test --workspace --no-run
	ECODRIVE_BIN=$(CURDIR)/target/debug/ecodrive $(ECODRIVE_VENV)/bin/python -m pytest -q python/tests
