#!/usr/bin/env python3
"""compare-metrics.py A B: exit 0 when two runs' metrics.json are equal in everything but
tick_latency_us (the one wall-clock figure in them); used by compare-runs.sh and
compare-baseline.sh."""
import json
import sys


def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k != "tick_latency_us"}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o


a, b = (strip(json.load(open(p))) for p in sys.argv[1:3])
sys.exit(0 if a == b else 1)
