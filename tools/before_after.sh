#!/usr/bin/env bash
# Before/after on an otherwise idle machine: two pih binaries (OLD, NEW), the same commands one
# after the other, seed 1, into WORK (default /tmp/before-after). Prints the README performance
# table's figures, whether the rendered images are identical, and every figure of results.json
# that differs between the two reproductions. Usage: tools/before_after.sh OLD NEW [WORK]
set -uo pipefail
OLD=$1; NEW=$2; W=${3:-/tmp/before-after}
rm -rf $W; mkdir -p $W
t() { local s=$(date +%s.%N); "$@" > /dev/null 2>&1; local e=$(date +%s.%N); awk -v a="$s" -v b="$e" 'BEGIN { printf "%.2f", b - a }'; }
for round in 1 2; do
  for v in OLD NEW; do b=${!v}
    echo "bench $v $($b bench --json 2>/dev/null | python3 -c 'import json,sys; d=json.load(sys.stdin); print(round(d["control_steps_per_s"]), [round(x) for x in d["runs"]])')"
  done
done
for v in OLD NEW; do b=${!v}
  echo "collect1200 $v $(t $b collect --controller linear --episodes 1200 --out $W/col-$v) s"
done
for v in OLD NEW; do b=${!v}
  echo "generate25-1thread $v $(RAYON_NUM_THREADS=1 t $b vision generate --images 25 --out $W/gen-$v) s"
done
for v in OLD NEW; do b=${!v}
  echo "reproduce-quick $v $(t $b reproduce --quick --out $W/quick-$v) s"
done
for v in NEW OLD; do b=${!v}
  echo "reproduce $v $(t $b reproduce --out $W/rep-$v) s"
done
for v in OLD NEW; do b=${!v}
  echo "vision-train300 $v $(t $b vision train --data $W/rep-OLD/vision/train --out $W/seg-$v.bin) s"
done
for v in OLD NEW; do b=${!v}
  echo "vision-bench $v"; $b vision bench --model $W/seg-$v.bin 2>&1 | tail -6
done
echo "generated images identical (old vs new):"; diff -rq $W/gen-OLD $W/gen-NEW | grep -v dataset.json | head -5; echo "(end of diff)"
python3 - "$W" <<'PY'
import json,sys
w=sys.argv[1]
a=json.load(open(f"{w}/rep-OLD/results.json")); b=json.load(open(f"{w}/rep-NEW/results.json"))
def walk(x,y,p=""):
    if isinstance(x,dict):
        for k in x:
            walk(x[k],y.get(k) if isinstance(y,dict) else None,p+"."+k)
    elif isinstance(x,list):
        for i,(u,v) in enumerate(zip(x,y or [])): walk(u,v,p+f"[{i}]")
    elif x!=y: print(f"{p}: {x} -> {y}")
walk(a,b)
print("timings OLD", json.load(open(f"{w}/rep-OLD/timings.json")))
print("timings NEW", json.load(open(f"{w}/rep-NEW/timings.json")))
PY
