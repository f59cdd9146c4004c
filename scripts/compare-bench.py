#!/usr/bin/env python3
"""compare-bench.py A B: exit 0 when two `tagalong bench` results.json are equal in everything
but the wall-clock figures (tick latencies, wall seconds, worker count); prints the first
difference otherwise. The bit-identity check of a speed-up at bench size (docs/benchmarks.md)."""
import json
import sys

CLOCK = {"tick_latency_us", "tick_latency_p50_us", "tick_latency_p99_us", "wall_seconds", "workers"}


def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in CLOCK}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o


def first_diff(a, b, path="$"):
    if type(a) is not type(b):
        return path
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k}"
            d = first_diff(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path} (length)"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_diff(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else path


a, b = (strip(json.load(open(p))) for p in sys.argv[1:3])
d = first_diff(a, b)
if d:
    print(f"DIFF  at {d}")
    sys.exit(1)
print(f"same  {sys.argv[1]} and {sys.argv[2]} (but the wall-clock figures)")
