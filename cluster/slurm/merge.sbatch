#!/bin/bash
# Merge of the shards of cluster/slurm/sweep.sbatch into $OUT/merged (runs.csv, success.csv,
# success.png: the same bytes as a single-machine `sim sweep` of the same definition).
# Submitted by cluster/slurm/submit.sh with --dependency=afterok:<array job id>, so it starts
# only when every array task exited 0. By hand: OUT=... SIM=... sbatch cluster/slurm/merge.sbatch
#
#SBATCH --job-name=sim-sweep-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=sim-sweep-merge-%j.out
#
# Environment: SIM, OUT, SHARD_MODE as in sweep.sbatch; SHARDS (N: check that shard-0..N-1 are
# all there); MERGE_ARGS (e.g. --allow-partial, to merge an incomplete study) [].
set -euo pipefail

SHARD_MODE="${SHARD_MODE:-real}"
SIM="${SIM:-${SLURM_SUBMIT_DIR:-$PWD}/target/release/sim}"
OUT="${OUT:-${SLURM_SUBMIT_DIR:-$PWD}/sweep-out}"
MERGE_ARGS="${MERGE_ARGS:-}"

die() { echo "merge.sbatch: $*" >&2; exit 2; }
# The shard directories in numeric order (shard-2 before shard-10).
mapfile -t shards < <(find "$OUT" -mindepth 1 -maxdepth 1 -type d -name 'shard-*' | sort -V)
[ "${#shards[@]}" -gt 0 ] || die "no $OUT/shard-* directories"
if [ -n "${SHARDS:-}" ] && [[ " $MERGE_ARGS " != *" --allow-partial "* ]]; then
  for ((k = 0; k < SHARDS; k++)); do
    [ -d "$OUT/shard-$k" ] || die "shard $k of $SHARDS missing ($OUT/shard-$k); re-run it or pass MERGE_ARGS=--allow-partial"
  done
fi
echo "merge.sbatch: merging ${#shards[@]} shards of $OUT into $OUT/merged (mode $SHARD_MODE)"

if [ "$SHARD_MODE" = real ]; then
  # ---- The real interface (issue 13).
  # shellcheck disable=SC2086 # MERGE_ARGS is split on purpose
  exec "$SIM" sweep merge "${shards[@]}" --out "$OUT/merged" $MERGE_ARGS
elif [ "$SHARD_MODE" = standin ]; then
  # ---- Stand-in: runs.csv only. The single sweep orders rows by amplitude (in its order), then
  # ---- seed, then variant; the shards hold contiguous seed slices in index order, so for each
  # ---- amplitude the shards' rows are concatenated in shard order. success.csv/png: not made.
  mkdir -p "$OUT/merged"
  files=()
  for d in "${shards[@]}"; do [ -f "$d/runs.csv" ] && files+=("$d/runs.csv"); done
  [ "${#files[@]}" -gt 0 ] || die "no runs.csv in any shard"
  awk -F, 'FNR == 1 { if (!header) { header = $0; print } else if ($0 != header) { print "header differs in " FILENAME > "/dev/stderr"; exit 3 } next }
           !($1 in rows) { order[++n] = $1 }
           { rows[$1] = rows[$1] $0 "\n" }
           END { for (i = 1; i <= n; i++) printf "%s", rows[order[i]] }' \
    "${files[@]}" > "$OUT/merged/runs.csv.tmp"
  mv "$OUT/merged/runs.csv.tmp" "$OUT/merged/runs.csv"
  echo "merge.sbatch: stand-in wrote $OUT/merged/runs.csv ($(($(wc -l < "$OUT/merged/runs.csv") - 1)) rows)"
else
  die "SHARD_MODE=$SHARD_MODE is neither real nor standin"
fi
