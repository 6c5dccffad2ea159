#!/usr/bin/env bash
# End-to-end test of the Slurm scripts on this one machine:
#
#   cluster/slurm/local-test.sh PATH/TO/sim
#
# 1. Brings up a private single-node Slurm, all state in a temp dir: munged (own key and
#    socket), slurmctld and slurmd (own slurm.conf, free ports on 127.0.0.1), started by hand in
#    the foreground as children of this script; their PIDs are recorded and exactly those are
#    killed at exit (trap), after the test's jobs have been cancelled through Slurm.
# 2. Runs a single-machine `sim sweep` of the study (the reference) and, through submit.sh, the
#    same study as a 4-task job array throttled to 1 running task (while the node has 2 CPUs, so
#    the throttle is what holds the others back) plus the chained merge job.
# 3. Checks: every array task and the merge COMPLETED; never more than THROTTLE tasks running,
#    and tasks seen pending on JobArrayTaskLimit; the merge started after the last task ended;
#    the merged files equal the reference byte for byte.
#
# Needs (Debian 12): cluster/slurm/install-deps.sh (slurmctld slurmd slurm-client munge). Root.
# Exit 0 with one PASS line, else non-zero with one "FAIL: reason" line (state kept for a look).
# Environment: TEST_TIMEOUT seconds for the jobs [600], KEEP_TMP=1 keeps the temp dir after a
# pass.
set -euo pipefail

# ---------------------------------------------------------------------------------------------
# The study: 2 amplitudes x 8 seeds x 2 variants = 32 short walks, in 4 shards.
AMPLITUDES=0.02,0.04
SEEDS=0..8
VARIANTS=tau,no-tau
STEPS=4
SHARDS=4
THROTTLE=1
TEST_TIMEOUT="${TEST_TIMEOUT:-600}"

here="$(cd "$(dirname "$0")" && pwd)"
start_s=$SECONDS
T=""
pids=()          # munged, slurmctld, slurmd: the only processes this script kills
ref_pid=""
passed=0

fail() {
  trap - ERR
  echo "local-test.sh: FAIL: $*${T:+ (logs: $T)}" >&2
  exit 1
}
trap 'fail "line $LINENO: $BASH_COMMAND exited $?"' ERR

cleanup() {
  local rc=$? p i
  trap - ERR
  set +e
  if [ -n "$T" ] && [ -n "${SLURM_CONF:-}" ] && [ -f "$SLURM_CONF" ] && [ "${#pids[@]}" -ge 2 ]; then
    # Only this test's controller answers to this SLURM_CONF: cancel its jobs, let them end.
    scancel --quiet --full --user="$(id -un)" >/dev/null 2>&1
    for i in $(seq 1 20); do
      [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
      sleep 0.5
    done
    # ... and the slurmstepd of the last job, before slurmd goes.
    for i in $(seq 1 20); do
      [ "$(scontrol listpids 2>/dev/null | tail -n +2 | grep -c . || true)" = 0 ] &&
        ! compgen -G "$T/spool/*_*.*" >/dev/null && break
      sleep 0.5
    done
  fi
  [ -n "$ref_pid" ] && kill "$ref_pid" 2>/dev/null && wait "$ref_pid" 2>/dev/null
  # Stop the daemons in reverse order of start: slurmd, slurmctld, munged.
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    p="${pids[$i]}"
    kill -TERM "$p" 2>/dev/null || continue
    for _ in $(seq 1 20); do kill -0 "$p" 2>/dev/null || break; sleep 0.5; done
    kill -KILL "$p" 2>/dev/null
    wait "$p" 2>/dev/null
  done
  if [ -n "$T" ] && [ "$passed" = 1 ] && [ "${KEEP_TMP:-0}" != 1 ]; then rm -rf "$T"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'trap - ERR; echo "local-test.sh: FAIL: interrupted${T:+ (logs: $T)}" >&2; exit 130' INT TERM

# ---- Arguments and tools.
[ "$#" -eq 1 ] || fail "usage: $0 PATH/TO/sim"
SIM="$(realpath -e "$1" 2>/dev/null)" || fail "sim binary $1 not found"
[ -x "$SIM" ] || fail "sim binary $SIM not executable"
[ "$(id -u)" -eq 0 ] || fail "must run as root (slurmd runs the jobs as the submitting user)"
for tool in munged mungekey munge unmunge slurmctld slurmd sbatch squeue scontrol scancel sinfo; do
  command -v "$tool" >/dev/null || fail "$tool not found: run cluster/slurm/install-deps.sh"
done

# ---- Temp dir (munged wants the socket's directories searchable by all: 0755).
T="$(mktemp -d /tmp/sim-slurm-test.XXXXXX)"
chmod 755 "$T"
mkdir -p "$T/munge" "$T/state" "$T/spool" "$T/log" "$T/out"
chmod 755 "$T/munge"
cd "$T"

alive() { kill -0 "$1" 2>/dev/null || fail "$2 exited early (see $T/log/$2.out)"; }

# ---- munged with its own key and socket.
mungekey --create --keyfile="$T/munge/munge.key" >/dev/null 2>&1 || fail "mungekey --create failed"
chmod 400 "$T/munge/munge.key"
munged --foreground --socket="$T/munge/munge.sock" --key-file="$T/munge/munge.key" \
  --pid-file="$T/munge/munged.pid" --seed-file="$T/munge/munged.seed" \
  --log-file="$T/log/munged.log" >"$T/log/munged.out" 2>&1 &
pids+=($!)
for i in $(seq 1 40); do
  munge -n -S "$T/munge/munge.sock" 2>/dev/null | unmunge -S "$T/munge/munge.sock" >/dev/null 2>&1 && break
  alive "${pids[0]}" munged
  [ "$i" = 40 ] && fail "munged did not answer on $T/munge/munge.sock within 10 s"
  sleep 0.25
done

# ---- slurm.conf: one node, this host, 2 CPUs, ports free on 127.0.0.1.
port_free() { ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
port=$((20000 + ($$ % 10000) * 2))
for i in $(seq 1 50); do
  port_free "$port" && port_free "$((port + 1))" && break
  port=$((port + 2))
  [ "$i" = 50 ] && fail "no two free TCP ports found for slurmctld/slurmd"
done
H="$(hostname -s 2>/dev/null || uname -n)"
H="${H%%.*}"
export SLURM_CONF="$T/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=simtest
SlurmctldHost=$H(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$T/munge/munge.sock
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
MailProg=/bin/true
JobCompType=jobcomp/filetxt
JobCompLoc=$T/jobcomp.txt
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
NodeName=$H NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=local Nodes=$H Default=YES MaxTime=INFINITE State=UP
EOF

slurmctld -D -f "$SLURM_CONF" >"$T/log/slurmctld.out" 2>&1 &
pids+=($!)
for i in $(seq 1 60); do
  scontrol ping 2>/dev/null | grep -q 'is UP' && break
  alive "${pids[1]}" slurmctld
  [ "$i" = 60 ] && fail "slurmctld not UP within 30 s"
  sleep 0.5
done
slurmd -D -N "$H" -f "$SLURM_CONF" >"$T/log/slurmd.out" 2>&1 &
pids+=($!)
for i in $(seq 1 60); do
  state="$(sinfo -h -n "$H" -o %T 2>/dev/null || true)"
  [ "$state" = idle ] && break
  alive "${pids[2]}" slurmd
  [ "$i" = 60 ] && fail "node $H not idle within 30 s (state: ${state:-none})"
  sleep 0.5
done
echo "local-test.sh: Slurm up on $H (ports $port/$((port + 1)), pids ${pids[*]})" >&2

# ---- The sharded study through submit.sh (the array and the chained merge).
ids="$(SIM="$SIM" OUT="$T/out" AMPLITUDES="$AMPLITUDES" SEEDS="$SEEDS" \
  VARIANTS="$VARIANTS" STEPS="$STEPS" SHARDS="$SHARDS" THROTTLE="$THROTTLE" CPUS=1 \
  "$here/submit.sh" 2>"$T/log/submit.err")" || fail "submit.sh failed: $(tail -n 1 "$T/log/submit.err")"
read -r array_id merge_id <<<"$ids"
[[ "$array_id" =~ ^[0-9]+$ && "$merge_id" =~ ^[0-9]+$ ]] || fail "submit.sh printed '$ids', not two job ids"

# ---- Meanwhile, the single-machine reference on the node's other CPU.
"$SIM" sweep --amplitudes "$AMPLITUDES" --seeds "$SEEDS" --variants "$VARIANTS" --steps "$STEPS" \
  --jobs 1 --out "$T/ref" >"$T/log/reference.out" 2>&1 &
ref_pid=$!

# ---- Wait for both jobs, watching the throttle and the dependency.
max_running=0 seen_throttle=0 seen_dep=0
deadline=$((SECONDS + TEST_TIMEOUT))
while :; do
  q="$(squeue -h -j "$array_id,$merge_id" -o '%i %T %r' 2>/dev/null || true)"
  [ -z "$q" ] && break
  running=$(grep -c "^${array_id}_[0-9]* RUNNING" <<<"$q" || true)
  [ "$running" -gt "$max_running" ] && max_running=$running
  grep -q "^${array_id}_.* PENDING JobArrayTaskLimit" <<<"$q" && seen_throttle=1
  grep -q "^$merge_id PENDING Dependency" <<<"$q" && seen_dep=1
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || fail "a Slurm daemon (pid $p) died during the jobs"; done
  [ "$SECONDS" -lt "$deadline" ] || fail "jobs not finished within $TEST_TIMEOUT s: $(tr '\n' ';' <<<"$q")"
  sleep 0.5
done
wait "$ref_pid" || { ref_pid=""; fail "reference sim sweep failed: $(tail -n 1 "$T/log/reference.out")"; }
ref_pid=""

# ---- What Slurm says about the jobs (jobcomp/filetxt: one line per finished job).
for i in $(seq 1 20); do
  n=$(grep -c -E "ArrayJobId=$array_id |^JobId=$merge_id " "$T/jobcomp.txt" 2>/dev/null || true)
  [ "$n" -ge $((SHARDS + 1)) ] && break
  sleep 0.5
done
tasks="$(grep "ArrayJobId=$array_id " "$T/jobcomp.txt" || true)"
merge="$(grep "^JobId=$merge_id " "$T/jobcomp.txt" || true)"
[ "$(grep -c . <<<"$tasks")" -eq "$SHARDS" ] || fail "jobcomp lists $(grep -c . <<<"$tasks") array tasks, not $SHARDS"
bad="$(grep -v 'JobState=COMPLETED' <<<"$tasks" | sed -E 's/.*JobState=([A-Z_]+).*ArrayTaskId=([0-9]+).*/\2:\1/' | sort -n | tr '\n' ' ' || true)"
if [ -n "$bad" ]; then
  k="${bad%%:*}"
  why="$(grep -v '^sweep.sbatch:' "$T/out/logs/sweep-${array_id}_$k.out" 2>/dev/null | grep . | tail -n 1 || true)"
  fail "array tasks not COMPLETED: ${bad% }; task $k said: ${why:-nothing}"
fi
[ -n "$merge" ] || fail "merge job $merge_id never ran (cancelled by its dependency?)"
grep -q 'JobState=COMPLETED' <<<"$merge" || fail "merge job $(grep -o 'JobState=[A-Z_]*' <<<"$merge") (see $T/out/logs/merge-$merge_id.out)"

epoch() { date -d "$1" +%s; }
field() { grep -o "$1=[^ ]*" | cut -d= -f2; }
# Largest number of tasks running at once, from their [start, end) intervals (1 s resolution).
overlap=$(while read -r line; do
  echo "$(epoch "$(field StartTime <<<"$line")") 1"
  echo "$(epoch "$(field EndTime <<<"$line")") -1"
done <<<"$tasks" | sort -k1,1n -k2,2n | awk '{ c += $2; if (c > m) m = c } END { print m + 0 }')
last_end=$(while read -r line; do epoch "$(field EndTime <<<"$line")"; done <<<"$tasks" | sort -n | tail -n 1)
merge_start=$(epoch "$(field StartTime <<<"$merge")")

[ "$max_running" -le "$THROTTLE" ] || fail "squeue showed $max_running array tasks running at once, throttle is $THROTTLE"
[ "$overlap" -le "$THROTTLE" ] || fail "jobcomp shows $overlap array tasks running at once, throttle is $THROTTLE"
[ "$seen_throttle" = 1 ] || fail "no array task was ever seen pending on JobArrayTaskLimit"
[ "$seen_dep" = 1 ] || fail "the merge job was never seen pending on its Dependency"
[ "$merge_start" -ge "$last_end" ] || fail "merge started at $merge_start, before the last array task ended ($last_end)"

# ---- The merged study against the reference.
m="$T/out/merged" r="$T/ref"
[ -f "$r/runs.csv" ] || fail "reference wrote no runs.csv"
[ -f "$m/runs.csv" ] || fail "merge wrote no $m/runs.csv"
rows=$(($(wc -l <"$r/runs.csv") - 1))
[ "$rows" -eq 32 ] || fail "the reference has $rows runs, not 2 amplitudes x 8 seeds x 2 variants = 32"
for f in runs.csv success.csv success.png sweep.json; do
  cmp -s "$r/$f" "$m/$f" || fail "merged $f differs from the single-machine sim sweep: $(diff "$r/$f" "$m/$f" 2>&1 | sed -n 2p)"
done
# Every shard holds its interleaved slice: task K has runs K, K+N, ... of the list.
for ((k = 0; k < SHARDS; k++)); do
  want="$(tail -n +2 "$r/runs.csv" | awk -v k="$k" -v n="$SHARDS" '(NR - 1) % n == k')"
  [ "$want" = "$(tail -n +2 "$T/out/shard-$k/runs.csv")" ] || fail "shard $k does not hold runs $k, $k+$SHARDS, ... of the list"
done
compared="runs.csv, success.csv, success.png, sweep.json"

passed=1
echo "local-test.sh: PASS: $SHARDS array tasks COMPLETED (at most $max_running running, throttle $THROTTLE)," \
  "merge after the array (afterok), merged $compared ($rows runs) identical to a single-machine" \
  "sim sweep; $((SECONDS - start_s)) s"
