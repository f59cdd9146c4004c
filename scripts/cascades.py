#!/usr/bin/env python3
"""How cascades begin: a census over the runs `tagalong bench --keep-runs` wrote
(OUT/runs/*/{events.json,trace.json}).

A target the stack has lost fails every later occlusion event of its run until the operator
re-tags it (docs/evaluation.md). For each run with a failed scored event this takes the first
one and says how the target was lost before it:

- lost in the occlusion: the event began with the target held (the evaluator's test);
- otherwise, at the last trace sample before the event's start where the stack's estimate lay
  within the re-acquisition radius (0.5 m, `EvalConfig::reacquire_radius_m`) of the true
  target, and the sample after it:
  - camera had let go: the estimate was still on the target when the event began, but the stack
    only coasted it (the evaluator's held test asks for a tracked target);
  - lost in an earlier occlusion event: that sample lies inside an earlier event (re-acquired
    late, or re-acquired and lost again within it);
  - switched while visible: the target was in view and the estimate moved onto someone or
    something else;
  - dropped while visible: the target was in view and the stack let go of it;
  - lost while hidden < 1 s: hidden too briefly to be an event;
  - never held: the stack never held the target before that event.

Usage: scripts/cascades.py BENCH_OUT [--list]
Prints, per predictor and in all, how many runs' first failures came each way (with --list,
every run and the time the target was lost). Session 17 (docs/benchmarks.md, §4) read it.
"""

import argparse
import collections
import glob
import json
import math
import os
import sys

REACQUIRE_RADIUS_M = 0.5


def held(sample):
    est = sample["tick"]["target"]["estimate"]
    if not est:
        return False
    p, g = est["position"], sample["target"]
    return math.hypot(p["x"] - g["x"], p["y"] - g["y"]) <= REACQUIRE_RADIUS_M


def inside(t, event):
    end = event["end"] if event["end"] is not None else math.inf
    return event["start"] <= t <= end


def how_lost(events, trace, first):
    if first["held_at_start"]:
        return "lost in the occlusion", first["start"]
    before = [s for s in trace if s["t"] < first["start"]]
    if before and held(before[-1]):
        return "camera had let go", before[-1]["t"]
    last = None
    for i, s in enumerate(before):
        if held(s):
            last = i
    if last is None:
        return "never held", None
    nxt = trace[min(last + 1, len(trace) - 1)]
    if any(inside(nxt["t"], e) for e in events if e is not first):
        return "lost in an earlier occlusion event", nxt["t"]
    if not nxt["observable"]:
        return "lost while hidden < 1 s", nxt["t"]
    if nxt["tick"]["target"]["estimate"] is None:
        return "dropped while visible", nxt["t"]
    return "switched while visible", nxt["t"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench_out")
    ap.add_argument("--list", action="store_true", help="print every run's cascade start")
    args = ap.parse_args()
    runs = sorted(glob.glob(os.path.join(args.bench_out, "runs", "*")))
    if not runs:
        sys.exit(f"{args.bench_out}: no runs/ folder (run `tagalong bench --keep-runs`)")
    counts = collections.defaultdict(collections.Counter)
    for run in runs:
        try:
            with open(os.path.join(run, "events.json")) as f:
                events = json.load(f)["events"]
            with open(os.path.join(run, "metrics.json")) as f:
                predictor = json.load(f)["predictor"]
        except (OSError, KeyError, ValueError) as e:
            sys.exit(f"{run}: cannot read events.json / metrics.json: {e}")
        first = next((e for e in events if e.get("failure") is not None), None)
        if first is None:
            continue
        with open(os.path.join(run, "trace.json")) as f:
            trace = json.load(f)
        cause, t = how_lost(events, trace, first)
        counts[predictor][cause] += 1
        counts["all"][cause] += 1
        if args.list:
            when = f"{t:.1f} s" if t is not None else "-"
            print(f"{os.path.basename(run)}\t{cause}\tlost at {when}\tfirst failed event at {first['start']:.1f} s")
    for predictor, c in sorted(counts.items(), key=lambda kv: kv[0] == "all"):
        total = sum(c.values())
        parts = ", ".join(f"{n} {cause}" for cause, n in c.most_common())
        print(f"{predictor}: {total} runs with a failed event — {parts}")


if __name__ == "__main__":
    main()
