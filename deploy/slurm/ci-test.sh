#!/usr/bin/env bash
# The Slurm scripts for real: a one-node Slurm on this machine (Debian's slurmctld, slurmd and
# munge, installed with apt-get if missing), a sharded collection (24 episodes, 8 shards)
# submitted with submit.sh, and its merge compared with the unsharded run. Then one shard loses
# an episode and the same command is resubmitted: that shard runs only the missing episode and
# the merge is the same again. Last, a shard that fails (another run's flags on its folder) makes
# Slurm cancel the merge rather than leave it pending.
#
# usage: deploy/slurm/ci-test.sh [PIH_BINARY]
#
# PIH_BINARY defaults to target/debug/pih as `cargo build --profile test -p pih` makes it: the
# binary `cargo test` already built (the test profile optimises), so after the tests it costs
# nothing, where a dev or release build would compile the workspace again.
#
# Needs root (Slurm's daemons, apt-get): it reruns itself under sudo, after the build, if need be.
# The daemons listen on 127.0.0.1 only and talk to each other there and through a munge socket
# in this test's own temporary folder, under its own slurm.conf (SLURM_CONF): the machine's
# /etc/slurm and /etc/munge are neither read nor changed, and a Slurm already running here is
# left alone (other ports). Every daemon it started is stopped on exit, by its process id.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
episodes=24
shards=8
# Bounds on each wait: a broken setup fails in minutes, not at the CI's own timeout.
start_timeout_s=60
run_timeout_s=240

# Seconds since the start on each line: where a slow CI run spends its time.
say() { echo "ci-test: [${SECONDS}s] $*"; }
fail() {
    echo "ci-test: FAILED: $*" >&2
    exit 1
}

pih=${1:-}
if [ -z "$pih" ]; then
    (cd "$repo" && cargo build -q --profile test -p pih)
    pih=$repo/target/debug/pih
fi
pih=$(realpath -e -- "$pih")

# The daemons and apt-get need root; the build above ran as the caller, so target/ stays theirs.
if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null || fail "must run as root (it starts slurmctld, slurmd, munged)"
    exec sudo -- "$0" "$pih"
fi

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null ||
    ! command -v sbatch >/dev/null || ! command -v munged >/dev/null ||
    ! command -v jq >/dev/null; then
    say "installing slurmctld, slurmd, slurm-client, munge, jq"
    # The three binary packages of Debian's slurm-wlm that a one-node cluster needs, not the
    # metapackage (its plugins add some forty packages).
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
        slurmctld slurmd slurm-client munge jq
fi


work=$(mktemp -d /tmp/pih-slurm-ci.XXXXXX)
chmod 700 "$work"
pids=()
cleanup() {
    local rc=$?
    # Only the daemons this script started, by their process ids, newest first.
    for ((k = ${#pids[@]} - 1; k >= 0; k--)); do
        kill "${pids[k]}" 2>/dev/null || true
    done
    for pid in "${pids[@]}"; do
        for _ in $(seq 50); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        kill -9 "$pid" 2>/dev/null || true
    done
    if [ "$rc" != 0 ]; then
        for log in "$work"/log/*.log "$work"/run/logs/*.out; do
            [ -f "$log" ] || continue
            echo "----- $log" >&2
            tail -n 30 "$log" >&2
        done
    fi
    if [ "$rc" = 0 ] && [ -z "${KEEP:-}" ]; then rm -rf "$work"; else say "files kept in $work"; fi
}
trap cleanup EXIT

mkdir -p "$work"/{munge,state,spool,log}

# --- munge: Slurm's authentication, with a key and a socket of this test's own.
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
socket=$work/munge/munge.sock
# --force: munged refuses to run as root without it; here root owns everything anyway.
munged --force --socket="$socket" --key-file="$work/munge/munge.key" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/log/munged.log" \
    --seed-file="$work/munge/munged.seed"
# munged forks into the background and writes its pid file before returning.
pids+=("$(cat "$work/munge/munged.pid")")
munge --socket="$socket" -n | unmunge --socket="$socket" >/dev/null || fail "munge does not work"

# --- Slurm: one node, localhost, 2 CPUs; no cgroups, no accounting database.
host=$(hostname -s)
export SLURM_CONF=$work/slurm.conf
cat >"$SLURM_CONF" <<CONF
ClusterName=pihci
# slurmctld checks that it runs on the host named here; the address keeps it on loopback.
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
# Bind to the addresses given here (loopback), not to every interface.
CommunicationParameters=NoCtldInAddrAny,NoInAddrAny
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool/%n
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
# Containers seldom let a test manage cgroups: track job processes by their parent ids.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
# Finished jobs stay visible to scontrol for the whole test (there is no sacct without a database).
MinJobAge=600
# The node is what this file says, whatever the machine has: CI machines differ.
SlurmdParameters=config_overrides
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=ci Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF

slurmctld -i
slurmd -N localhost
for _ in $(seq 50); do
    [ -s "$work/slurmctld.pid" ] && [ -s "$work/slurmd.pid" ] && break
    sleep 0.1
done
[ -s "$work/slurmctld.pid" ] || fail "slurmctld did not start"
pids+=("$(cat "$work/slurmctld.pid")")
[ -s "$work/slurmd.pid" ] || fail "slurmd did not start"
pids+=("$(cat "$work/slurmd.pid")")

deadline=$((SECONDS + start_timeout_s))
until [[ $(sinfo -h -n localhost -o %t 2>/dev/null) =~ ^(idle|mix|alloc) ]]; do
    [ "$SECONDS" -lt "$deadline" ] || fail "the node did not come up: $(sinfo -h -o '%t %E' 2>&1)"
    sleep 1
done
say "slurm is up: $(sinfo -h -o '%P %D %c %t')"

# --- The collection: short attempts (12 s of simulated motion) keep it fast.
printf '[trajectory]\nduration = 12.0\n' >"$work/short.toml"
out=$work/run
submit=(
    "$repo/deploy/slurm/submit.sh" --controller linear --episodes "$episodes" --seed 7
    --shards "$shards" --out "$out" --config "$work/short.toml" --pih "$pih" --cpus 1 --parsable
)

# Waits for job $1 to end in state $2 (default COMPLETED); fails on any other end.
wait_for() {
    local job=$1 want=${2:-COMPLETED} state deadline=$((SECONDS + run_timeout_s))
    while :; do
        state=$(scontrol show job -o "$job" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2)
        case $state in
            "$want") return 0 ;;
            PENDING | RUNNING | CONFIGURING | COMPLETING) ;;
            *) fail "job $job ended $state, not $want: $(scontrol show job -o "$job")" ;;
        esac
        [ "$SECONDS" -lt "$deadline" ] || fail "merge job $job not done after ${run_timeout_s}s"
        sleep 1
    done
}

# Files that must match the unsharded run byte for byte: run.json, signatures.csv, every trace;
# and meta.json but for what describes the run rather than the data (wall time, threads, and how
# many episodes the last runs found finished).
compare() {
    local a=$1 b=$2
    cmp "$a/run.json" "$b/run.json"
    cmp "$a/signatures.csv" "$b/signatures.csv"
    diff -r "$a/episodes" "$b/episodes"
    local strip='del(.wall_time_s, .threads, .counts.resumed)'
    diff <(jq -S "$strip" "$a/meta.json") <(jq -S "$strip" "$b/meta.json")
    [ "$(find "$a/episodes" -name '*.trace' | wc -l)" = "$episodes" ] || fail "trace count"
}

read -r array_id merge_id < <("${submit[@]}")
say "submitted array $array_id, merge $merge_id"
"$pih" collect --controller linear --episodes "$episodes" --seed 7 --config "$work/short.toml" \
    --threads 1 --out "$work/whole" >/dev/null
wait_for "$merge_id"
compare "$out/merged" "$work/whole"
say "the merge of $shards shards equals the unsharded run"

# --- Resumption: a shard that lost an episode (and its summary, as a killed task leaves it) is
# resubmitted with the same command; it runs that episode only.
rm "$out/shard-3/episodes/000010.trace" "$out/shard-3/meta.json"
rm -rf "$out/merged"
read -r array_id merge_id < <("${submit[@]}")
wait_for "$merge_id"
grep -q '2 resumed, 1 run' "$out/logs/collect-3.out" || fail "shard 3 did not resume"
grep -q '3 resumed, 0 run' "$out/logs/collect-2.out" || fail "shard 2 did not resume"
compare "$out/merged" "$work/whole"
say "resubmitted: shard 3 ran its missing episode only; the merge is the same"

# --- A failing shard: another seed on the same folders is refused (exit 2), the array fails,
# and the merge waiting on it is cancelled, not left pending, and writes nothing.
rm -rf "$out/merged"
# (A later --seed overrides the earlier one.)
read -r array_id merge_id < <("${submit[@]}" --seed 8)
wait_for "$merge_id" CANCELLED
grep -q 'holds another collection' "$out/logs/collect-0.out" || fail "shard 0 did not refuse"
[ ! -e "$out/merged" ] || fail "a merge ran after a failed shard"
say "a failed shard cancels the merge"
say "PASSED"
