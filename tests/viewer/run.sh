#!/usr/bin/env bash
# Opens a run log in Foxglove Studio 1.48 (headless Chromium) with a layout, seeks to the middle
# of the log, and fails unless the Problems list is empty and every panel of the layout is known.
# Saves a screenshot of the 3D panel to OUT_PNG (and the whole window to OUT.full.png).
# With a ws:// URL instead of MCAP_PATH, connects to that live view (`sim --live`) instead.
# Usage: tests/viewer/run.sh MCAP_PATH|WS_URL LAYOUT_PATH OUT_PNG   (run tests/viewer/setup.sh first)
# Prints one line "PASS ..." or "FAIL: reason"; exit 0 on pass, non-zero on failure.
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [ $# -ne 3 ]; then
  echo "FAIL: usage: $0 MCAP_PATH|WS_URL LAYOUT_PATH OUT_PNG"; exit 2
fi
files=("$2")
case "$1" in ws://*|wss://*) ;; *) files+=("$1") ;; esac
for f in "${files[@]}"; do
  [ -f "$f" ] || { echo "FAIL: no such file: $f"; exit 2; }
done
[ -x "${CHROMIUM:-/usr/bin/chromium}" ] || { echo "FAIL: no Chromium at ${CHROMIUM:-/usr/bin/chromium} (run $here/setup.sh)"; exit 2; }
[ -d "$here/node_modules/@foxglove/studio-base/assets" ] || { echo "FAIL: npm packages missing (run $here/setup.sh)"; exit 2; }
timeout 300 node "$here/driver.js" "$1" "$2" "$3"
rc=$?
if [ "$rc" = 124 ]; then echo "FAIL: viewer test timed out after 300 s"; fi
exit "$rc"
