#!/usr/bin/env bash
# The closed-loop bench of two pih binaries (OLD, NEW), alternated PAIRS times (default 5), the
# order swapped every pair so that a machine speeding up or slowing down favours neither. Prints
# each pair's medians (control steps/s) and NEW/OLD, then the median and range of the ratios: on
# a machine whose speed drifts, the only comparison worth quoting.
# Usage: tools/alternate.sh OLD NEW [PAIRS]
set -euo pipefail
OLD=$1; NEW=$2; PAIRS=${3:-5}
rate() { "$1" bench --json 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["control_steps_per_s"])'; }
ratios=()
for i in $(seq "$PAIRS"); do
  if (( i % 2 )); then o=$(rate "$OLD"); n=$(rate "$NEW"); else n=$(rate "$NEW"); o=$(rate "$OLD"); fi
  r=$(python3 -c "print($n / $o)")
  ratios+=("$r")
  printf 'pair %d: old %.0f, new %.0f steps/s, new/old %.3f\n' "$i" "$o" "$n" "$r"
done
python3 - "${ratios[@]}" <<'PY'
import statistics, sys
r = sorted(float(x) for x in sys.argv[1:])
print(f"new/old: median {statistics.median(r):.3f}, range {r[0]:.3f}-{r[-1]:.3f} over {len(r)} pairs")
PY
