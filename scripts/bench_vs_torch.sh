#!/bin/bash
# Issue 11's side-by-side: `ecodrive bench` and shared/bench/torch_reference.py alternated
# ROUNDS times (default 3), both on 2 threads, on an otherwise idle machine. Usage:
# scripts/bench_vs_torch.sh [PYTHON] [ROUNDS]; PYTHON is a Python with torch installed
# (python3 -m venv /tmp/torch && /tmp/torch/bin/pip install torch numpy).
set -euo pipefail
py=${1:-/tmp/torch/bin/python}
rounds=${2:-3}
here=$(cd "$(dirname "$0")/.." && pwd)
ref=$here/../shared/bench/torch_reference.py
cargo build --quiet --release -p ecodrive-trainer --manifest-path "$here/Cargo.toml"
for r in $(seq "$rounds"); do
  echo "== round $r, $(date -u +%H:%M:%S) UTC"
  RAYON_NUM_THREADS=2 "$here/target/release/ecodrive" bench --presets cpu,paper,vector \
    --train-steps 2000 | grep -E "^learner|^training"
  "$py" "$ref" --threads 2 --repeats 20
done
