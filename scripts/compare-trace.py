#!/usr/bin/env python3
"""Compare a trace.json written before issue 11 (flat TraceSample) with one written after
(truth beside the stack's TickRecord): every old field must equal its new home exactly.

Usage: compare-trace.py OLD_TRACE NEW_TRACE   (exit 0: identical values)
"""
import json
import sys


def new_as_old(s):
    tick = s["tick"]
    est = tick["target"]["estimate"]
    pred = tick["prediction"]
    return {
        "t": s["t"],
        "robot": s["robot"],
        "robot_estimate": tick["map_from_base"],
        "target": s["target"],
        "target_estimate": est["position"] if est is not None else None,
        "target_state": tick["target"]["state"],
        "observable": s["observable"],
        "people": s["people"],
        "hypotheses": [[p["position"] for p in h["points"]] for h in pred["hypotheses"]]
        if pred is not None
        else [],
        "command": tick["command"],
        "safety": tick["safety"],
        "plan_outcome": tick["plan"]["outcome"],
        "rejections": tick["plan"]["rejections"],
    }


def main():
    old = json.load(open(sys.argv[1]))
    new = json.load(open(sys.argv[2]))
    if len(old) != len(new):
        print(f"length differs: {len(old)} vs {len(new)}")
        return 1
    for i, (o, n) in enumerate(zip(old, new)):
        m = new_as_old(n)
        if set(o) != set(m):
            print(f"sample {i}: old fields {sorted(set(o) ^ set(m))} not mapped")
            return 1
        for k in o:
            if o[k] != m[k]:
                print(f"sample {i} (t={o['t']}): {k} differs: {o[k]!r} vs {m[k]!r}")
                return 1
    print(f"{len(old)} samples, every old field equal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
