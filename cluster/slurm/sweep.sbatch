#!/bin/bash
# One shard of a sharded `sim sweep`, as a Slurm job array: task K of N runs
#   sim sweep <definition> --shard auto --out $OUT/shard-K
# (`--shard auto` reads K from SLURM_ARRAY_TASK_ID and N from SLURM_ARRAY_TASK_COUNT).
#
# Normally submitted by cluster/slurm/submit.sh, which sets everything below from environment
# variables (its --array overrides the line below). To submit by hand instead:
#   CHANGE N and M in the --array line: 0-(N-1)%M = N shards, at most M running at once;
#   then: OUT=/shared/study-001 AMPLITUDES=... SEEDS=... sbatch cluster/slurm/sweep.sbatch
#
#SBATCH --job-name=sim-sweep
#SBATCH --array=0-3%2
#SBATCH --cpus-per-task=1
#SBATCH --output=sim-sweep-%A_%a.out
#
# Environment (all exported by sbatch from the submitting shell; defaults in brackets):
#   SIM          path of the sim binary, on a filesystem every node sees [$SLURM_SUBMIT_DIR/target/release/sim]
#   OUT          study directory, on a shared filesystem [$SLURM_SUBMIT_DIR/sweep-out]
#   AMPLITUDES   --amplitudes [0,0.01,0.02,0.03]
#   SEEDS        --seeds A..B [0..100]
#   VARIANTS     --variants [tau,no-tau,open-loop]
#   STEPS        --steps [10]
#   EXTRA_ARGS   more sweep flags, e.g. "--config study.toml --set k2=-0.06,-0.08" []
#   SHARDS       N; only needed when re-running some tasks (see RESUME) [SLURM_ARRAY_TASK_COUNT]
#   RESUME       1: pass --resume (skip runs already in the shard's runs.csv) [0]
#   SHARD_MODE   real: the `--shard` interface of sim (issue 13);
#                standin: for a sim without --shard, run plain `sim sweep` on this task's slice
#                of the seeds (contiguous, task K gets seeds A+K*L/N .. A+(K+1)*L/N) [real]
set -euo pipefail

SHARD_MODE="${SHARD_MODE:-real}"
SIM="${SIM:-${SLURM_SUBMIT_DIR:-$PWD}/target/release/sim}"
OUT="${OUT:-${SLURM_SUBMIT_DIR:-$PWD}/sweep-out}"
AMPLITUDES="${AMPLITUDES:-0,0.01,0.02,0.03}"
SEEDS="${SEEDS:-0..100}"
VARIANTS="${VARIANTS:-tau,no-tau,open-loop}"
STEPS="${STEPS:-10}"
EXTRA_ARGS="${EXTRA_ARGS:-}"
RESUME="${RESUME:-0}"

die() { echo "sweep.sbatch: $*" >&2; exit 2; }
[ -n "${SLURM_ARRAY_TASK_ID:-}" ] || die "not a job array task (submit with sbatch --array=...)"
K="$SLURM_ARRAY_TASK_ID"
N="${SHARDS:-${SLURM_ARRAY_TASK_COUNT:?}}"
[ "$K" -lt "$N" ] || die "task id $K is not below the number of shards $N"
[ -x "$SIM" ] || die "sim binary $SIM not found or not executable"
JOBS="${SLURM_CPUS_PER_TASK:-1}"
dir="$OUT/shard-$K"
mkdir -p "$dir"
echo "sweep.sbatch: job ${SLURM_ARRAY_JOB_ID:-?}_$K on $(hostname -s), shard $K/$N, mode $SHARD_MODE, out $dir"

# shellcheck disable=SC2206 # EXTRA_ARGS is split on purpose
extra=($EXTRA_ARGS)
[ "$RESUME" = 1 ] && [ "$SHARD_MODE" = real ] && extra+=(--resume)

if [ "$SHARD_MODE" = real ]; then
  # ---- The real interface (issue 13). --shard auto while the array is the whole 0-(N-1);
  # ---- an explicit K/N when only some tasks are re-run (their SLURM_ARRAY_TASK_COUNT is not N).
  if [ "${SLURM_ARRAY_TASK_COUNT:-}" = "$N" ]; then shard=auto; else shard="$K/$N"; fi
  exec "$SIM" sweep --amplitudes "$AMPLITUDES" --seeds "$SEEDS" --variants "$VARIANTS" \
    --steps "$STEPS" "${extra[@]}" --jobs "$JOBS" --shard "$shard" --out "$dir"
elif [ "$SHARD_MODE" = standin ]; then
  # ---- Stand-in for a sim without --shard: this task's contiguous slice of the seeds.
  a="${SEEDS%%..*}"; b="${SEEDS##*..}"
  [[ "$a" =~ ^[0-9]+$ && "$b" =~ ^[0-9]+$ && "$b" -gt "$a" ]] || die "SEEDS=$SEEDS is not A..B"
  lo=$(( a + K * (b - a) / N )); hi=$(( a + (K + 1) * (b - a) / N ))
  done_mark="$OUT/.standin-done-$K"
  if [ "$RESUME" = 1 ] && [ -e "$done_mark" ]; then echo "sweep.sbatch: shard $K already done"; exit 0; fi
  if [ "$hi" -gt "$lo" ]; then
    echo "sweep.sbatch: stand-in: seeds $lo..$hi"
    "$SIM" sweep --amplitudes "$AMPLITUDES" --seeds "$lo..$hi" --variants "$VARIANTS" \
      --steps "$STEPS" "${extra[@]}" --jobs "$JOBS" --out "$dir"
  else
    echo "sweep.sbatch: stand-in: no seeds for shard $K of $N"
  fi
  touch "$done_mark"
else
  die "SHARD_MODE=$SHARD_MODE is neither real nor standin"
fi
