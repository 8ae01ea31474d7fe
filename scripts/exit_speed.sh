#!/bin/bash
# Mean speed at the exit (550 m) and the kinetic energy an ego would need to regain the
# speed limit from it (1/2 m (v_limit^2 - v_exit^2), m = 1521 kg, no losses), over the 30
# scenarios with one traffic seed: the trip's energy counts nothing after the exit, so a
# policy that leaves slowly looks cheaper than it is. Usage:
#   scripts/exit_speed.sh SEED POLICY[:WEIGHTS] ...   (e.g. idm graph hrl:www/policy)
set -euo pipefail
bin=${BIN:-./target/release/ecodrive}
seed=$1; shift
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scenarios=$(for c in 0 10 20 30 40 50; do for s in 10 20 30 40 50; do echo "C${c}S${s}"; done; done)
for p in "$@"; do
  policy=${p%%:*}; weights=${p#*:}
  extra=(); [ "$weights" != "$p" ] && extra=(--weights "$weights")
  for sc in $scenarios; do
    "$bin" simulate --scenario "$sc" --seed "$seed" --policy "$policy" "${extra[@]}" --out "$tmp/t.csv" >/dev/null 2>&1
    awk -F, '$3=="ego"{v=$7} END{print v}' "$tmp/t.csv"
  done | awk -v p="$p" '{s+=$1; n++; d+=0.5*1521*(13.889^2-$1^2)/1000} END{printf "| %s | %.2f m/s (%.1f km/h) | %.1f kJ |\n", p, s/n, s/n*3.6, d/n}'
done
