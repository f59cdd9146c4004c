#!/usr/bin/env bash
# compare-runs.sh REF NEW (folders of scripts/perf-reference-runs.sh): events.json and trace.json byte for byte, metrics.json equal but tick_latency_us.
ref=$1; new=$2; rc=0
here=$(cd "$(dirname "$0")" && pwd)
for d in "$ref"/*/; do n=$(basename "$d")
  for f in events.json trace.json; do cmp -s "$d/$f" "$new/$n/$f" && echo "same  $n/$f" || { echo "DIFF  $n/$f"; rc=1; }; done
  python3 "$here/compare-metrics.py" "$d/metrics.json" "$new/$n/metrics.json" && echo "same  $n/metrics.json (but tick_latency_us)" || { echo "DIFF  $n/metrics.json"; rc=1; }
done; exit $rc
