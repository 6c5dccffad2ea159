#!/usr/bin/env bash
# Submit a sharded `sim sweep` to Slurm: a job array of SHARDS tasks (at most THROTTLE running at
# once) and a merge job that starts only if every task succeeded (--dependency=afterok).
#
#   OUT=/shared/studies/amp-2026-01 AMPLITUDES=0,0.01,0.02,0.03 SEEDS=0..200 \
#   SHARDS=20 THROTTLE=8 cluster/slurm/submit.sh
#
# Prints "ARRAY_JOB_ID MERGE_JOB_ID" on stdout (the rest goes to stderr). Environment [default]:
#   SIM         sim binary, on a filesystem the nodes see [./target/release/sim]
#   OUT         study directory, on a shared filesystem [./sweep-out/<date-time>]
#   AMPLITUDES [0,0.01,0.02,0.03]  SEEDS [0..100]  VARIANTS [tau,no-tau,open-loop]  STEPS [10]
#   EXTRA_ARGS  more sweep flags, e.g. "--config study.toml --set feedback.x.k2=-0.06,-0.08" []
#   SHARDS      N, number of array tasks (shards) [4]
#   THROTTLE    M, array tasks running at once (the %M of --array) [2]
#   ARRAY       which task ids to submit [0-(N-1)]; e.g. ARRAY=3,7 RESUME=1 re-runs two failed
#               shards into the same OUT and merges again
#   RESUME      1: sim sweep --resume (skip runs already written) [0]
#   CPUS        CPUs per task, passed to sim as --jobs [1]
#   MERGE_ARGS  extra flags of `sim sweep merge`, e.g. --allow-partial []
#   SBATCH_ARGS extra sbatch flags for both jobs, e.g. "--partition=long --time=12:00:00" []
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"

SIM="${SIM:-$PWD/target/release/sim}"
OUT="${OUT:-$PWD/sweep-out/$(date +%Y%m%d-%H%M%S)}"
SHARDS="${SHARDS:-4}"
THROTTLE="${THROTTLE:-2}"
ARRAY="${ARRAY:-0-$((SHARDS - 1))}"
CPUS="${CPUS:-1}"
SBATCH_ARGS="${SBATCH_ARGS:-}"

die() { echo "submit.sh: $*" >&2; exit 2; }
[[ "$SHARDS" =~ ^[1-9][0-9]*$ ]] || die "SHARDS=$SHARDS is not a positive integer"
[[ "$THROTTLE" =~ ^[1-9][0-9]*$ ]] || die "THROTTLE=$THROTTLE is not a positive integer"
command -v sbatch >/dev/null || die "sbatch not found (Slurm client not installed?)"
SIM="$(realpath "$SIM")" || die "sim binary not found"
[ -x "$SIM" ] || die "sim binary $SIM not executable"
mkdir -p "$OUT/logs"
OUT="$(realpath "$OUT")"

export SIM OUT SHARDS RESUME="${RESUME:-0}" \
  AMPLITUDES="${AMPLITUDES:-0,0.01,0.02,0.03}" SEEDS="${SEEDS:-0..100}" \
  VARIANTS="${VARIANTS:-tau,no-tau,open-loop}" STEPS="${STEPS:-10}" \
  EXTRA_ARGS="${EXTRA_ARGS:-}" MERGE_ARGS="${MERGE_ARGS:-}"

# The definition of the study, for the record (and for a later RESUME).
{
  echo "# $(date -Is) submit.sh on $(hostname -s)"
  for v in SIM OUT SHARDS THROTTLE ARRAY CPUS RESUME AMPLITUDES SEEDS VARIANTS STEPS EXTRA_ARGS MERGE_ARGS SBATCH_ARGS; do
    printf '%s=%q\n' "$v" "${!v}"
  done
} >> "$OUT/submit.env"

# shellcheck disable=SC2086 # SBATCH_ARGS is split on purpose
array_id=$(sbatch --parsable $SBATCH_ARGS --export=ALL \
  --array="$ARRAY%$THROTTLE" --cpus-per-task="$CPUS" \
  --output="$OUT/logs/sweep-%A_%a.out" \
  "$here/sweep.sbatch") || die "sbatch of the array failed"
array_id="${array_id%%;*}"
# shellcheck disable=SC2086
merge_id=$(sbatch --parsable $SBATCH_ARGS --export=ALL \
  --dependency="afterok:$array_id" --kill-on-invalid-dep=yes \
  --output="$OUT/logs/merge-%j.out" \
  "$here/merge.sbatch") || die "sbatch of the merge failed (array $array_id is queued: scancel $array_id)"
merge_id="${merge_id%%;*}"

echo "submit.sh: array job $array_id (tasks $ARRAY, at most $THROTTLE at once), merge job $merge_id after it; out $OUT" >&2
echo "submit.sh: watch: squeue -j $array_id,$merge_id   logs: $OUT/logs/   result: $OUT/merged/" >&2
echo "$array_id $merge_id"
