#!/bin/bash
# Issue 12's ablation: every row a `vector` policy trained (from seed 1 unless the row
# names its own) with one change to the base recipe, then evaluated on one fixed
# evaluation (30 scenarios x traffic seeds 1..5, IDM and Graph on the same runs).
# Usage: scripts/ablation.sh [BIN] [OUT] [JOBS] [ROWS] (JOBS trainings at once, each on
# one thread; ROWS a file of `name|train arguments` lines instead of the fifth session's
# rows below, e.g. scripts/ablation-velocity-offset.rows).
# Rows already trained are skipped.
set -euo pipefail
bin=${1:-./target/release/ecodrive}
out=${2:-runs/ablation}
jobs=${3:-2}
steps=500000
base="--preset vector --steps $steps --reward energy=0.35"
rows=(
  "base|$base"
  "energy-kj-0.1|--preset vector --steps $steps --reward energy=0.1"
  "energy-kw-0.1|--preset vector --steps $steps --reward energy=1.25"
  "n-step-5|$base --set n_step=5"
  "gamma-0.995|$base --set learn.gamma=0.995"
  "hold-0.24s|$base --set decision_every=12"
  "uniform-replay|$base --set alpha=0"
  "hold-0.24s-n-step-5|$base --set decision_every=12,n_step=5"
)
if [ -n "${4:-}" ]; then
  mapfile -t rows < <(grep -v '^#' "$4" | grep .)
fi
mkdir -p "$out"
train() {
  local name=$1 args=$2
  [ -f "$out/$name/policy.safetensors" ] && return 0
  rm -rf "$out/$name"
  # Training seed 1 unless the row names its own.
  case " $args " in *" --seed "*) ;; *) args="$args --seed 1" ;; esac
  # shellcheck disable=SC2086
  RAYON_NUM_THREADS=1 "$bin" train $args --out "$out/$name" > "$out/$name.log" 2>&1
}
for row in "${rows[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do sleep 5; done
  train "${row%%|*}" "${row#*|}" &
done
wait
for row in "${rows[@]}"; do
  name=${row%%|*}
  [ -f "$out/$name/eval/runs.csv" ] && continue
  "$bin" eval --policies idm,graph,hrl --weights "$out/$name" --scenarios all --seeds 1..5 \
    --out "$out/$name/eval" > "$out/$name/eval.log" 2>&1
done
