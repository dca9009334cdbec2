#!/usr/bin/env bash
# One shard of a sharded `pih collect`, as a Slurm array task: array task i runs shard i of N
# into OUT/shard-i. submit.sh submits it; by hand:
#
#   sbatch --array=0-$((N - 1)) --cpus-per-task=4 collect.sbatch N OUT PIH [pih collect flags]
#
# N is the number of shards (given, not read from SLURM_ARRAY_TASK_COUNT, so that resubmitting
# only some indices, --array=3,7, still cuts the episodes the same way), OUT an absolute folder
# on a file system every node sees, PIH the pih binary (an absolute path, or a name on the
# nodes' PATH). The flags are those of the whole collection (--controller, --episodes, --seed,
# --config, --preset, ...), the same for every task; --shard, --out and --threads are set here.
#
# A task that is requeued, preempted or resubmitted continues its shard: `pih collect` keeps
# every episode whose trace is finished and runs only the others (deploy/README.md).
#SBATCH --job-name=pih-collect
#SBATCH --cpus-per-task=1
#SBATCH --requeue
set -euo pipefail

if [ "$#" -lt 3 ]; then
    echo "usage: sbatch --array=0-<N-1> $0 N OUT PIH [pih collect flags...]" >&2
    exit 2
fi
shards=$1
out=$2
pih=$3
shift 3

if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
    echo "error: SLURM_ARRAY_TASK_ID is not set: submit this script with sbatch --array" >&2
    exit 2
fi
index=$SLURM_ARRAY_TASK_ID

# The CPUs Slurm gave this task: SLURM_CPUS_PER_TASK is set only when --cpus-per-task was asked
# for, and without it Slurm allocates one CPU, so one thread is what the task owns.
threads=${SLURM_CPUS_PER_TASK:-1}

echo "pih-collect: shard $index/$shards on $(hostname) with $threads threads"
# exec: Slurm's signals (scancel, preemption, time limit) reach pih itself.
exec "$pih" collect "$@" --shard "$index/$shards" --out "$out/shard-$index" --threads "$threads"
