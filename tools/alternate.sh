#!/usr/bin/env bash
# The closed-loop bench of two pih binaries (OLD, NEW), alternated PAIRS times (default 5), the
# order swapped every pair so that a machine speeding up or slowing down favours neither. Prints
# each pair's medians (control steps/s) and NEW/OLD, then the median and range of the ratios: on
# a machine whose speed drifts, the only comparison worth quoting.
# With STEPS set, each run is `pih bench --steps STEPS` (five runs of STEPS cycles): shorter runs,
# more pairs, so that the machine drifts less within a pair (STEPS=40000 is about a second a run).
# Usage: [STEPS=N] tools/alternate.sh OLD NEW [PAIRS]
set -euo pipefail
if (( $# < 2 )); then echo "usage: [STEPS=N] tools/alternate.sh OLD NEW [PAIRS]" >&2; exit 2; fi
OLD=$1; NEW=$2; PAIRS=${3:-5}
steps=()
if [[ -n "${STEPS:-}" ]]; then steps=(--steps "$STEPS"); fi
rate() { "$1" bench --json "${steps[@]}" 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["control_steps_per_s"])'; }
best_old=0; best_new=0
ratios=()
for i in $(seq "$PAIRS"); do
  if (( i % 2 )); then o=$(rate "$OLD"); n=$(rate "$NEW"); else n=$(rate "$NEW"); o=$(rate "$OLD"); fi
  r=$(python3 -c "print($n / $o)")
  best_old=$(python3 -c "print(max($best_old, $o))"); best_new=$(python3 -c "print(max($best_new, $n))")
  ratios+=("$r")
  printf 'pair %d: old %.0f, new %.0f steps/s, new/old %.3f\n' "$i" "$o" "$n" "$r"
done
python3 - "$best_old" "$best_new" "${ratios[@]}" <<'PY'
import statistics, sys
best_old, best_new = float(sys.argv[1]), float(sys.argv[2])
r = sorted(float(x) for x in sys.argv[3:])
n = len(r)
print(f"new/old: median {statistics.median(r):.3f}, quartiles {r[n // 4]:.3f}-{r[(3 * n) // 4]:.3f}, "
      f"range {r[0]:.3f}-{r[-1]:.3f} over {n} pairs; best runs {best_old:.0f} (old), {best_new:.0f} (new) steps/s")
PY
