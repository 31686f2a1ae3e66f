#!/usr/bin/env bash
# A real Slurm test on this machine: starts munged, slurmctld and slurmd with a generated
# one-node configuration (2 CPUs, loopback only, everything in a temporary folder), submits a
# 6-pair batch as a 3-task array plus the merge (tools/slurm/submit.sh), kills one task in the
# middle (scancel) and resubmits it, then checks the merged summary and every map against the
# same batch run here in one process (tools/check_shards.py), and stops the daemons it started.
#   bash tools/slurm/test_local.sh [TOPOMATCH [PAIRS.tsv [batch options...]]]
# Without PAIRS it makes a list over data/'s shapes, with small fields (quick). Installs Debian's
# slurm-wlm and munge when they are missing (as root). Time limit: TEST_SLURM_LIMIT seconds
# (default 1200). Exits 0 with a line saying SKIPPED and why when Slurm cannot be started here
# (no root to install it, no packages, a daemon that does not come up); under CI=true (or
# TEST_SLURM_REQUIRED=1) each of those is a failure instead (exit 1, the daemons' logs printed).
# Any other problem fails it (exit 1).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
tm=$(realpath "${1:-$root/build/topomatch}")
limit=${TEST_SLURM_LIMIT:-1200}
start=$SECONDS
say() { echo "test_local: $*"; }
work=
# What the daemons said: their logs and the jobs' outputs (nothing before the work folder exists).
diagnose() {
  [ -n "$work" ] || return 0
  echo "--- squeue / sinfo" >&2
  squeue 2>&1 | head -20 >&2 || true
  sinfo 2>&1 | head -5 >&2 || true
  for f in "$work"/log/*.log "$work"/log/*.out "$work"/out/slurm-*.out; do
    [ -f "$f" ] && { echo "--- $f (last lines)" >&2; tail -15 "$f" >&2; }
  done
  return 0
}
required=${TEST_SLURM_REQUIRED:-0}
[ "${CI:-}" = true ] && required=1
skip() {
  [ "$required" = 1 ] && fail "not tested, and under CI=true a Slurm test that did not run is a failure: $*"
  echo "test_local: SKIPPED: $*" >&2
  exit 0
}
fail() { echo "test_local: FAILED: $*" >&2; diagnose; exit 1; }

if ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null; then
  [ "$(id -u)" -eq 0 ] || skip "slurm-wlm and munge are not installed and installing them needs root"
  say "installing slurm-wlm and munge"
  env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge > /dev/null ||
    skip "apt-get could not install slurm-wlm and munge"
fi
[ "$(id -u)" -eq 0 ] || skip "slurmd must run as root to start jobs, and this is not root"

work=$(mktemp -d /tmp/topomatch-slurm-XXXXXX)
chmod 755 "$work"
pids=()
stop() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2> /dev/null || true; done
  rm -rf "$work"
}
trap stop EXIT
deadline() { [ $((SECONDS - start)) -lt "$limit" ] || fail "over the time limit of $limit s"; }

# munge: our own daemon, key and socket.
mkdir -p "$work/munge" "$work/log" "$work/state" "$work/spool"
chmod 711 "$work/munge" # munged wants the socket folder searchable by all
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
socket=$work/munge/munge.socket
munged --force --key-file="$work/munge/munge.key" --socket="$socket" --pid-file="$work/munge/munged.pid" \
  --log-file="$work/log/munged.log" --seed-file="$work/munge/munged.seed" --foreground \
  > "$work/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.2; done
[ -S "$socket" ] || skip "munged did not start ($(tail -1 "$work/log/munged.out" 2> /dev/null))"

# Free ports for the two daemons.
read -r ctld_port slurmd_port < <(/usr/bin/python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])')
node=$(hostname -s)
export SLURM_CONF=$work/slurm.conf
cat > "$SLURM_CONF" <<CONF
ClusterName=topomatch-test
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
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
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
SlurmdParameters=config_overrides
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
KillWait=10
MinJobAge=3600
NodeName=$node NodeAddr=127.0.0.1 CPUs=2 RealMemory=4000 State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -D -i > "$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D > "$work/log/slurmd.out" 2>&1 &
pids+=($!)
up=0
for _ in $(seq 120); do
  state=$(sinfo -h -N -o %T 2> /dev/null | head -1 || true)
  case $state in idle*|mix*|alloc*) up=1; break ;; esac
  sleep 0.5
done
[ "$up" = 1 ] || { [ "$required" = 1 ] || diagnose; skip "slurmctld/slurmd did not bring the node up within 60 s (node state '$state'; logs above)"; }
say "Slurm $(sinfo -V | cut -d' ' -f2) up on $node: 1 node, 2 CPUs (after $((SECONDS - start)) s)"

# The batch.
if [ $# -ge 2 ]; then
  pairs=$(realpath "$2")
  shift 2
  opts=("$@")
else
  shift $(( $# > 0 ? 1 : 0 ))
  d=$root/data
  pairs=$work/pairs.tsv
  cat > "$pairs" <<LIST
$d/figure_glued.off $d/figure_free.off glued-free
$d/figure_free.off $d/figure_glued.off free-glued
$d/figure_glued.off $d/figure_glued.off glued-glued identity
$d/figure_free.off $d/figure_free.off free-free identity
$d/torus.off $d/torus.off torus-torus identity
$d/sphere.off $d/sphere.off sphere-sphere identity
LIST
  opts=(--voxels 100000 --outer-voxels 200000 --samples 80)
fi
export TOPOMATCH=$tm
out=$work/out
shards=3

# Wait until the given jobs have left the queue.
wait_jobs() {
  while [ -n "$(squeue -h -j "$1" -o %i 2> /dev/null)" ]; do deadline; sleep 1; done
}
job_state() { scontrol show job "$1" 2> /dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | sed -n 1p; }

# The shard to kill: the one with the most pairs (it has a pair left when its first is done).
victim=0 most=0
for i in $(seq 0 $((shards - 1))); do
  n=$("$tm" batch "$pairs" --out-dir "$out" --shard "$i/$shards" --list "${opts[@]}" | wc -l)
  if [ "$n" -gt "$most" ]; then victim=$i most=$n; fi
done
mapfile -t victim_pairs < <("$tm" batch "$pairs" --out-dir "$out" --shard "$victim/$shards" --list "${opts[@]}")

# All of submit.sh's output is read (with `| head -1` its second line could meet a closed pipe:
# SIGPIPE, exit 141, which pipefail made this test's; seen once in CI, 2026-12-25), then its first line kept.
submitted=$(bash "$here/submit.sh" "$pairs" "$out" -n "$shards" -c 1 -- "${opts[@]}")
line=${submitted%%$'\n'*}
say "$line"
array=$(echo "$line" | sed -n 's/.*array job \([0-9]*\).*/\1/p')
merge=$(echo "$line" | sed -n 's/.*merge job \([0-9]*\).*/\1/p')
[ -n "$array" ] && [ -n "$merge" ] || fail "submit.sh did not report the job ids"

# Kill shard $victim once its first pair is recorded, while it works on the next.
while [ ! -f "$out/${victim_pairs[0]}.json" ]; do
  deadline
  [ -n "$(squeue -h -j "${array}_$victim" -o %i 2> /dev/null)" ] || fail "task $victim ended before its first pair was recorded"
  sleep 0.2
done
recorded=()
for p in "${victim_pairs[@]}"; do [ -f "$out/$p.json" ] && recorded+=("$p"); done
scancel "${array}_$victim"
say "scancel ${array}_$victim after ${#recorded[@]} of its ${#victim_pairs[@]} pairs (${recorded[*]})"
[ "${#recorded[@]}" -lt "${#victim_pairs[@]}" ] || say "note: task $victim had recorded every pair before the kill"
wait_jobs "$array,$merge"
[ "$(job_state "$merge")" = FAILED ] || fail "the merge after the killed task should fail (a pair missing); it is $(job_state "$merge")"
grep -q "missing" "$out"/slurm-"$merge"-merge.out || fail "the merge's output does not list the missing pair"
say "first merge: $(grep -c ': missing:' "$out"/slurm-"$merge"-merge.out) pair(s) missing, as expected"

# Resubmit the killed task alone, then merge again.
again=$(sbatch --parsable --array="$victim" --cpus-per-task=1 --output="$out/slurm-%A_%a.out" \
  "$here/batch.sbatch" "$pairs" "$out" "$shards" "${opts[@]}")
again=${again%%;*}
merge2=$(sbatch --parsable --dependency=afterany:"$again" --output="$out/slurm-%j-merge.out" \
  "$here/merge.sbatch" "$pairs" "$out" "${opts[@]}")
merge2=${merge2%%;*}
wait_jobs "$again,$merge2"
state=$(job_state "$merge2")
[ "$state" = COMPLETED ] || [ "$state" = FAILED ] || fail "the second merge ended $state"
say "resubmitted task $victim as job $again; merge job $merge2 $state"

# No pair computed twice: what the killed task had recorded, the resubmitted one resumed.
/usr/bin/python3 - "$out/summary.shard-$victim-of-$shards.json" "${recorded[@]}" <<'PY' || fail "a recorded pair was computed again"
import json, sys
s = json.load(open(sys.argv[1]))
resumed = {r["name"] for r in s["results"] if r["resumed"]}
again = [n for n in sys.argv[2:] if n not in resumed]
print(f"test_local: resubmitted task: {len(resumed)} pair(s) resumed, {len(s['results']) - len(resumed)} computed")
sys.exit(1 if again else 0)
PY

# The same batch in one process here, and the comparison.
set +e
"$tm" batch "$pairs" --out-dir "$work/one" -q "${opts[@]}"
code=$?
set -e
[ "$code" -le 1 ] || fail "the one-process batch failed (exit $code)"
[ "$state" = COMPLETED ] || [ "$code" = 1 ] || fail "the merge failed where the one-process batch did not"
/usr/bin/python3 "$root/tools/check_shards.py" "$out" "$work/one" --shards "$shards" || fail "sharded and one-process runs differ"
for f in "$out"/cache/*.vdb; do
  "$tm" levels "$f" --step 0.5 -q --out-dir "$work/check" > /dev/null || fail "$f: not a readable field"
done

# A consistent batch (--consistent) over shards: the collection's graph as one array, its pairs
# with the hub as another, the asked pairs as a third, the merge (with the cycle errors) = the
# same run in one process.
d=$root/data
cpairs=$work/collection.tsv
for a in figure_free figure_glued figure_arms_fused; do
  for b in figure_free figure_glued figure_arms_fused; do
    [ "$a" = "$b" ] || echo "$d/$a.off $d/$b.off"
  done
done > "$cpairs"
copts=(--consistent --neighbours 1 --voxels 100000 --outer-voxels 200000 --samples 80)
submitted=$(bash "$here/submit.sh" "$cpairs" "$work/cons" -n 2 -c 1 -C -- --neighbours 1 --voxels 100000 \
  --outer-voxels 200000 --samples 80)
line=${submitted%%$'\n'*}
say "$line"
array=$(echo "$line" | sed -n 's/.*array job \([0-9]*\).*/\1/p')
merge=$(echo "$line" | sed -n 's/.*merge job \([0-9]*\).*/\1/p')
graph=$(echo "$submitted" | sed -n 's/.*graph: array jobs \([0-9]*\), then \([0-9]*\).*/\1,\2/p')
[ -n "$array" ] && [ -n "$merge" ] && [ -n "$graph" ] || fail "submit.sh -C did not report the four job ids"
wait_jobs "$graph,$array,$merge"
[ "$(job_state "$merge")" = COMPLETED ] || fail "the consistent batch's merge ended $(job_state "$merge")"
"$tm" batch "$cpairs" --out-dir "$work/cons-one" -q "${copts[@]}" || fail "the one-process consistent batch failed"
/usr/bin/python3 "$root/tools/check_shards.py" "$work/cons" "$work/cons-one" ||
  fail "the consistent batch in shards and in one process differ"
grep -q "through figure_" "$work/cons/summary.tsv" || fail "no pair of the consistent batch was composed"
say "consistent batch: graph arrays $graph, pairs array $array, merge $merge = one process"

say "passed in $((SECONDS - start)) s: 3-task array with a task killed and resubmitted, merged = one process; a consistent batch in three arrays = one process"
