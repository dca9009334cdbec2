#!/usr/bin/env bash
# The merge of a sharded collection: joins OUT/shard-0 ... OUT/shard-(N-1) into MERGED with
# `pih merge`. submit.sh submits it with --dependency=afterok on the collect array, so it runs once
# every shard has finished; by hand:
#
#   sbatch --dependency=afterok:<array job id> --kill-on-invalid-dep=yes \
#       merge.sbatch N OUT MERGED PIH
#
# The shard folders are named one by one rather than globbed, so a stale shard-* folder of another
# split of the same base (say shard-9 of an earlier 10-shard run) is never picked up.
#SBATCH --job-name=pih-merge
#SBATCH --cpus-per-task=1
set -euo pipefail

if [ "$#" -ne 4 ]; then
    echo "usage: sbatch $0 N OUT MERGED PIH" >&2
    exit 2
fi
shards=$1
out=$2
merged=$3
pih=$4

folders=()
for ((i = 0; i < shards; i++)); do
    folders+=("$out/shard-$i")
done

# pih merge reads and checks the traces in parallel on rayon's threads: as many as Slurm gave.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
echo "pih-merge: $shards shards of $out into $merged on $(hostname)"
exec "$pih" merge --out "$merged" "${folders[@]}"
