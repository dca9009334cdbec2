#!/usr/bin/env bash
# The frame time of two pih binaries (OLD, NEW), alternated PAIRS times (default 6), the order
# swapped every pair so that a machine speeding up or slowing down favours neither: each run is
# `RAYON_NUM_THREADS=1 pih vision generate --images IMAGES` (default 50) into a scratch folder,
# timed by the wall clock over its frames. Prints each pair's ms a frame and NEW/OLD, then the
# median and range of the ratios.
# Usage: tools/alternate_frames.sh OLD NEW [PAIRS] [IMAGES]
set -euo pipefail
if (( $# < 2 )); then echo "usage: tools/alternate_frames.sh OLD NEW [PAIRS] [IMAGES]" >&2; exit 2; fi
OLD=$1; NEW=$2; PAIRS=${3:-6}; IMAGES=${4:-50}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
frame_ms() {
  rm -rf "$work/out"
  local s e
  s=$(date +%s.%N)
  RAYON_NUM_THREADS=1 "$1" vision generate --images "$IMAGES" --out "$work/out" > /dev/null 2>&1
  e=$(date +%s.%N)
  python3 -c "print(($e - $s) * 1000 / $IMAGES)"
}
ratios=()
for i in $(seq "$PAIRS"); do
  if (( i % 2 )); then o=$(frame_ms "$OLD"); n=$(frame_ms "$NEW"); else n=$(frame_ms "$NEW"); o=$(frame_ms "$OLD"); fi
  r=$(python3 -c "print($n / $o)")
  ratios+=("$r")
  printf 'pair %d: old %.1f ms, new %.1f ms a frame, new/old %.3f\n' "$i" "$o" "$n" "$r"
done
python3 - "${ratios[@]}" <<'PY'
import statistics, sys
r = sorted(float(x) for x in sys.argv[1:])
print(f"new/old: median {statistics.median(r):.3f}, range {r[0]:.3f}-{r[-1]:.3f} over {len(r)} pairs")
PY
