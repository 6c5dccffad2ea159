#!/bin/bash
# Merge of the shards of cluster/slurm/sweep.sbatch into $OUT/merged: runs.csv, success.csv,
# success.png and sweep.json are the same bytes as a single-machine `sim sweep` of the same
# definition; nodes.csv says where each run ran.
# Submitted by cluster/slurm/submit.sh with --dependency=afterok:<array job id>, so it starts
# only when every array task exited 0. By hand: OUT=... SIM=... sbatch cluster/slurm/merge.sbatch
#
#SBATCH --job-name=sim-sweep-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=sim-sweep-merge-%j.out
#
# Environment: SIM, OUT as in sweep.sbatch; SHARDS (N: check that shard-0..N-1 are all there);
# MERGE_ARGS (e.g. --allow-partial, to merge an incomplete study) [].
set -euo pipefail

SIM="${SIM:-${SLURM_SUBMIT_DIR:-$PWD}/target/release/sim}"
OUT="${OUT:-${SLURM_SUBMIT_DIR:-$PWD}/sweep-out}"
MERGE_ARGS="${MERGE_ARGS:-}"

die() { echo "merge.sbatch: $*" >&2; exit 2; }
# The shard directories in numeric order (shard-2 before shard-10; the order does not matter
# to the merge, it only makes the log easier to read).
mapfile -t shards < <(find "$OUT" -mindepth 1 -maxdepth 1 -type d -name 'shard-*' | sort -V)
[ "${#shards[@]}" -gt 0 ] || die "no $OUT/shard-* directories"
if [ -n "${SHARDS:-}" ] && [[ " $MERGE_ARGS " != *" --allow-partial "* ]]; then
  for ((k = 0; k < SHARDS; k++)); do
    [ -d "$OUT/shard-$k" ] || die "shard $k of $SHARDS missing ($OUT/shard-$k); re-run it or pass MERGE_ARGS=--allow-partial"
  done
fi
echo "merge.sbatch: merging ${#shards[@]} shards of $OUT into $OUT/merged"
# sim checks that the shards are one sweep, disjoint and (without --allow-partial) complete.
# shellcheck disable=SC2086 # MERGE_ARGS is split on purpose
exec "$SIM" sweep merge "${shards[@]}" --out "$OUT/merged" $MERGE_ARGS
