#!/usr/bin/env bash
# Submits a sharded `pih collect` to Slurm: an array job of N tasks (collect.sbatch; task i writes
# BASE/shard-i) and a merge job (merge.sbatch) that waits for every task to succeed
# (--dependency=afterok on the array) and joins the shards into BASE/merged with `pih merge`.
#
# usage: submit.sh --controller NAME --episodes N --shards N --out BASE [options] [-- sbatch args]
#
#   --controller NAME   linear or nonlinear                              (env PIH_CONTROLLER)
#   --episodes N        episodes of the whole collection                 (env PIH_EPISODES)
#   --shards N          array tasks, 1 to the episodes                   (env PIH_SHARDS)
#   --out BASE          shared folder: BASE/shard-i, BASE/merged, BASE/logs   (env PIH_OUT)
#   --seed S            seed of the collection, default 1                (env PIH_SEED)
#   --config FILE       test-bed configuration (TOML) for pih collect    (env PIH_CONFIG)
#   --preset NAME       ideal, lab or harsh                              (env PIH_PRESET)
#   --full              run every attempt to its duration                (env PIH_FULL=1)
#   --range-mm X,Y      misalignment half-widths, mm                     (env PIH_RANGE_MM)
#   --pih PATH          the pih binary, as the compute nodes see it; default: pih on PATH
#                                                                        (env PIH_BIN)
#   --cpus C            CPUs per task (each task runs C threads), default 4 (env PIH_CPUS)
#   --max-parallel M    at most M tasks at once (the array's %M throttle)   (env PIH_MAX_PARALLEL)
#   --merged DIR        the merged collection, default BASE/merged       (env PIH_MERGED)
#   --parsable          print only "ARRAY_ID MERGE_ID"
#   -- ARGS...          more sbatch options for both jobs (--partition, --account, --time, ...);
#                       sbatch's own SBATCH_PARTITION, SBATCH_ACCOUNT, ... are honoured too.
#
# Every path must be on a file system that every node sees at the same place; relative ones are
# made absolute here. Submitting the same command again continues the same collection: each
# shard keeps its finished episodes (deploy/README.md).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

controller=${PIH_CONTROLLER:-}
episodes=${PIH_EPISODES:-}
shards=${PIH_SHARDS:-}
out=${PIH_OUT:-}
seed=${PIH_SEED:-1}
config=${PIH_CONFIG:-}
preset=${PIH_PRESET:-}
full=${PIH_FULL:-}
range_mm=${PIH_RANGE_MM:-}
pih=${PIH_BIN:-pih}
cpus=${PIH_CPUS:-4}
max_parallel=${PIH_MAX_PARALLEL:-}
merged=${PIH_MERGED:-}
parsable=""
sbatch_extra=()

die() {
    echo "submit.sh: $*" >&2
    exit 2
}

need_value() {
    [ "$#" -ge 2 ] || die "$1 needs a value"
}

while [ "$#" -gt 0 ]; do
    case $1 in
        --controller) need_value "$@"; controller=$2; shift 2 ;;
        --episodes) need_value "$@"; episodes=$2; shift 2 ;;
        --shards) need_value "$@"; shards=$2; shift 2 ;;
        --out) need_value "$@"; out=$2; shift 2 ;;
        --seed) need_value "$@"; seed=$2; shift 2 ;;
        --config) need_value "$@"; config=$2; shift 2 ;;
        --preset) need_value "$@"; preset=$2; shift 2 ;;
        --full) full=1; shift ;;
        --range-mm) need_value "$@"; range_mm=$2; shift 2 ;;
        --pih) need_value "$@"; pih=$2; shift 2 ;;
        --cpus) need_value "$@"; cpus=$2; shift 2 ;;
        --max-parallel) need_value "$@"; max_parallel=$2; shift 2 ;;
        --merged) need_value "$@"; merged=$2; shift 2 ;;
        --parsable) parsable=1; shift ;;
        --) shift; sbatch_extra=("$@"); break ;;
        -h | --help) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;;
        *) die "unknown argument '$1' (see --help)" ;;
    esac
done

is_count() {
    [[ $1 =~ ^[1-9][0-9]*$ ]]
}

[ -n "$controller" ] || die "--controller is required"
[ -n "$out" ] || die "--out is required"
is_count "$episodes" || die "--episodes must be a positive integer, got '$episodes'"
is_count "$shards" || die "--shards must be a positive integer, got '$shards'"
is_count "$cpus" || die "--cpus must be a positive integer, got '$cpus'"
# pih collect refuses more shards than episodes; say so before any task is queued.
[ "$shards" -le "$episodes" ] || die "--shards $shards is more than the $episodes episodes"
if [ -n "$max_parallel" ]; then
    is_count "$max_parallel" || die "--max-parallel must be a positive integer"
fi
command -v sbatch >/dev/null || die "sbatch not found: run this on a Slurm submit host"

# The jobs run elsewhere (another node, another working folder): give them absolute paths.
out=$(realpath -m -- "$out")
merged=$(realpath -m -- "${merged:-$out/merged}")
if [[ $pih == */* ]]; then
    pih=$(realpath -m -- "$pih")
    [ -x "$pih" ] || die "--pih $pih is not an executable file"
else
    command -v "$pih" >/dev/null || die "--pih $pih is not on PATH (give its path)"
fi

collect_args=(--controller "$controller" --episodes "$episodes" --seed "$seed")
if [ -n "$config" ]; then
    config=$(realpath -e -- "$config") || die "--config $config does not exist"
    collect_args+=(--config "$config")
fi
if [ -n "$preset" ]; then collect_args+=(--preset "$preset"); fi
# PIH_FULL=0 reads as off, as a person setting it would mean.
if [ -n "$full" ] && [ "$full" != 0 ]; then collect_args+=(--full); fi
if [ -n "$range_mm" ]; then collect_args+=(--range-mm "$range_mm"); fi

# Slurm opens the log files before the script runs: their folder must exist.
mkdir -p -- "$out/logs"

array="0-$((shards - 1))"
if [ -n "$max_parallel" ]; then array="$array%$max_parallel"; fi

# --parsable prints "id" or "id;cluster".
array_id=$(sbatch --parsable --array="$array" --cpus-per-task="$cpus" \
    --output="$out/logs/collect-%a.out" "${sbatch_extra[@]}" \
    "$here/collect.sbatch" "$shards" "$out" "$pih" "${collect_args[@]}")
array_id=${array_id%%;*}

# afterok on an array job waits for every task to end with exit code 0; if one fails the
# dependency can never be met, and --kill-on-invalid-dep cancels the merge instead of leaving it
# pending forever.
merge_id=$(sbatch --parsable --dependency="afterok:$array_id" --kill-on-invalid-dep=yes \
    --cpus-per-task="$cpus" --output="$out/logs/merge.out" "${sbatch_extra[@]}" \
    "$here/merge.sbatch" "$shards" "$out" "$merged" "$pih")
merge_id=${merge_id%%;*}

if [ -n "$parsable" ]; then
    echo "$array_id $merge_id"
else
    echo "collect: array job $array_id, $shards tasks writing $out/shard-0 .. shard-$((shards - 1))"
    echo "merge:   job $merge_id, after every task succeeds, into $merged"
    echo "logs:    $out/logs"
fi
