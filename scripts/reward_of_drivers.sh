#!/bin/bash
# Is it the learning or the reward? The training reward (the network's manifest) of the
# network's own greedy trip against the trips IDM and Graph drive on the same runs
# (`ecodrive qvalues --driver`), over the 30 scenarios x traffic seeds FROM..TO. Per driver:
# decisions per trip; the reward per trip (undiscounted) and per decision; the discounted
# return from the first decision (gamma $GAMMA, 0.99 by default: the training's) and the
# network's estimate of it
# (the Q-value of the first action); then each term's sum over a trip before its weight
# (velocity, energy, time, lane change, danger, R_GP), from which the reward of other
# weights follows without a run. If a baseline's trip earns more than the network's, the
# network has not found the best policy its reward allows. Usage:
#   scripts/reward_of_drivers.sh WEIGHTS FROM TO   (e.g. www/policy 1 3)
set -euo pipefail
bin=${BIN:-./target/release/ecodrive}
weights=$1; from=$2; to=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scenarios=$(for c in 0 10 20 30 40 50; do for s in 10 20 30 40 50; do echo "C${c}S${s}"; done; done)
echo "| driver | trips | decisions | reward per trip | per decision | return from the first decision | Q there | velocity | energy | time | lane change | danger | R_GP |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
for driver in network idm graph; do
  extra=(); [ "$driver" != network ] && extra=(--driver "$driver")
  for seed in $(seq "$from" "$to"); do
    for sc in $scenarios; do
      "$bin" qvalues --weights "$weights" --scenario "$sc" --seed "$seed" "${extra[@]}" \
        --gamma "${GAMMA:-0.99}" --out "$tmp/q.csv" 2>/dev/null
      # Columns: q_action 7, return 8, reward 9, then the six terms 10-15.
      awk -F, 'NR==2{g=$8; q=$7} NR>1{k++; for (i=9; i<=15; i++) s[i]+=$i}
        END{printf "%d %f %f", k, g, q; for (i=9; i<=15; i++) printf " %f", s[i]; print ""}' "$tmp/q.csv"
    done
  done | awk -v d="$driver" '{n++; for (i=1; i<=10; i++) s[i]+=$i}
    END{printf "| %s | %d | %.1f | %.2f | %.3f | %.2f | %.2f", d, n, s[1]/n, s[4]/n, s[4]/s[1], s[2]/n, s[3]/n;
        for (i=5; i<=10; i++) printf " | %.2f", s[i]/n; print " |"}'
done
