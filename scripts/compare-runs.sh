#!/usr/bin/env bash
# compare-runs.sh REF NEW (folders of scripts/perf-reference-runs.sh): events.json and trace.json byte for byte, metrics.json equal but tick_latency_us.
ref=$1; new=$2; rc=0
for d in "$ref"/*/; do n=$(basename "$d")
  for f in events.json trace.json; do cmp -s "$d/$f" "$new/$n/$f" && echo "same  $n/$f" || { echo "DIFF  $n/$f"; rc=1; }; done
  python3 - "$d/metrics.json" "$new/$n/metrics.json" <<'PY' && echo "same  $n/metrics.json (but tick_latency_us)" || { echo "DIFF  $n/metrics.json"; rc=1; }
import json,sys
def strip(o):
    if isinstance(o,dict): return {k:strip(v) for k,v in o.items() if k!='tick_latency_us'}
    if isinstance(o,list): return [strip(v) for v in o]
    return o
a,b=(strip(json.load(open(p))) for p in sys.argv[1:3])
sys.exit(0 if a==b else 1)
PY
done; exit $rc
