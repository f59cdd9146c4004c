#!/usr/bin/env bash
# Usage: compare-baseline.sh TAGALONG_BINARY REF_DIR MAKE_SH — regenerates the reference runs
# with MAKE_SH (same scenarios, seeds, predictors) and compares with REF_DIR:
# events.json byte-identical, metrics.json identical but tick_latency_us, trace.json by value
# (scripts/compare-trace.py: every field of the old flat trace equals its place in the new one).
set -u
bin=$1; ref=$2; make=$3; new=$(mktemp -d)
here=$(cd "$(dirname "$0")" && pwd)
bash "$make" "$bin" "$new"
rc=0
for d in "$ref"/*/; do
  n=$(basename "$d")
  cmp -s "$d/events.json" "$new/$n/events.json" && echo "same  $n/events.json (bytes)" || { echo "DIFF  $n/events.json"; rc=1; }
  python3 "$here/compare-metrics.py" "$d/metrics.json" "$new/$n/metrics.json" && echo "same  $n/metrics.json (but tick_latency_us)" || { echo "DIFF  $n/metrics.json"; rc=1; }
  python3 "$here/compare-trace.py" "$d/trace.json" "$new/$n/trace.json" | sed "s|^|      $n/trace.json: |" ; [ "${PIPESTATUS[0]}" = 0 ] || rc=1
done
echo "outputs in $new"; exit $rc
