#!/bin/bash
# One shard of a sharded `sim sweep`, as a Slurm job array: task K of N runs
#   sim sweep <definition> --shard auto --shard-count N --out $OUT/shard-K
# (`--shard auto` reads K from SLURM_ARRAY_TASK_ID; N is SHARDS, else SLURM_ARRAY_TASK_COUNT).
# The shard writes sweep.json, runs.csv and nodes.csv; every finished run is on disk at once
# (runs.partial.csv), so a task killed by its time limit or a preemption loses no finished run,
# and a re-run with RESUME=1 continues it.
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
#   EXTRA_ARGS   more sweep flags, e.g. "--config study.toml --set feedback.x.k2=-0.06,-0.08" []
#   SHARDS       N; needed when only some tasks of the array are submitted (then
#                SLURM_ARRAY_TASK_COUNT is not N) [SLURM_ARRAY_TASK_COUNT]
#   RESUME       1: pass --resume (skip the runs already in the shard's directory) [0]
set -euo pipefail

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
[ -x "$SIM" ] || die "sim binary $SIM not found or not executable"
JOBS="${SLURM_CPUS_PER_TASK:-1}"
dir="$OUT/shard-$K"
echo "sweep.sbatch: job ${SLURM_ARRAY_JOB_ID:-?}_$K on $(hostname -s), shard $K/$N, out $dir"

# shellcheck disable=SC2206 # EXTRA_ARGS is split on purpose
extra=($EXTRA_ARGS)
[ "$RESUME" = 1 ] && extra+=(--resume)

# sim checks K < N and names the variables if they are wrong (exit 2).
exec "$SIM" sweep --amplitudes "$AMPLITUDES" --seeds "$SEEDS" --variants "$VARIANTS" \
  --steps "$STEPS" "${extra[@]}" --jobs "$JOBS" --shard auto --shard-count "$N" --out "$dir"
