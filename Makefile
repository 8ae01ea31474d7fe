# ecodrive: one target per job. `make test` is what CI runs (.ci/run).
SHELL := /bin/bash
.ONESHELL:
.SHELLFLAGS := -eu -o pipefail -c

CARGO ?= cargo
WASM_BINDGEN_VERSION := $(shell awk '/^name = "wasm-bindgen"$$/{getline; gsub(/[^0-9.]/,""); print; exit}' Cargo.lock)
EXPERIMENT_OUT ?= runs/experiment
# The shipped policy's reward: the paper's weights but energy 0.35 (docs/training.md says
# why); `make experiment EXPERIMENT_REWARD=` trains with the paper's weights.
EXPERIMENT_REWARD ?= energy=0.35

.PHONY: test deps check native wasm browser page pkg demo experiment bench

## Everything CI checks: installs what is missing, then lint, native tests, wasm build, browser tests.
test: deps check native wasm browser page

## Installs (idempotently) the wasm target, wasm-bindgen-cli at the Cargo.lock version,
## wasm-pack, and Debian's Chromium + ChromeDriver.
deps:
	rustup target list --installed | grep -qx wasm32-unknown-unknown || rustup target add wasm32-unknown-unknown
	if [[ "$$(wasm-bindgen --version 2>/dev/null)" != "wasm-bindgen $(WASM_BINDGEN_VERSION)" ]]; then
	  # No --locked: its lock file pins a crate version the registry does not serve.
	  $(CARGO) install wasm-bindgen-cli --version $(WASM_BINDGEN_VERSION) --force
	fi
	command -v wasm-pack >/dev/null || $(CARGO) install wasm-pack --locked
	if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver
	fi

check:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	$(CARGO) clippy -p ecodrive-core -p ecodrive-web --target wasm32-unknown-unknown -- -D warnings

native:
	$(CARGO) test --workspace

wasm:
	$(CARGO) build -p ecodrive-core --target wasm32-unknown-unknown --release

browser:
	cd web && wasm-pack test --headless --chrome --release

## The page's wasm package (release, simd128 from web/.cargo/config.toml) into www/pkg/.
pkg:
	wasm-pack build --target web --release --out-dir ../www/pkg web

## The page test: headless Chromium runs C30S20 on www/ (screenshots in target/page/).
page: pkg
	command -v npm >/dev/null || (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm)
	cd tests/page
	[[ -d node_modules/playwright-core ]] || npm ci --no-audit --no-fund
	node --test page.test.mjs

## The browser demo: builds the package and serves www/ (with the shipped policy) on
## http://127.0.0.1:$(DEMO_PORT)/.
DEMO_PORT ?= 8000
demo: pkg
	python3 -m http.server --bind 127.0.0.1 --directory www $(DEMO_PORT)

## The main job: the paper's experiment (see README).
experiment:
	$(CARGO) build --release -p ecodrive-trainer
	# Train the cpu preset (continues an interrupted run), then export its network.
	if [[ -f $(EXPERIMENT_OUT)/train/checkpoint.bin ]]; then
	  ./target/release/ecodrive train --preset cpu --out $(EXPERIMENT_OUT)/train --resume
	else
	  ./target/release/ecodrive train --preset cpu --out $(EXPERIMENT_OUT)/train --reward "$(EXPERIMENT_REWARD)"
	fi
	./target/release/ecodrive export --run $(EXPERIMENT_OUT)/train --out $(EXPERIMENT_OUT)/policy
	./target/release/ecodrive eval --policies idm,graph,hrl --weights $(EXPERIMENT_OUT)/policy --scenarios all --seeds 1..10 --out $(EXPERIMENT_OUT)

## Benchmarks (figures in docs/).
bench:
	$(CARGO) bench -p ecodrive-core
