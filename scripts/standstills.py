#!/usr/bin/env python3
"""Where the robot stood still in closed loop: two censuses over the runs `tagalong bench
--keep-runs` wrote (OUT/runs/*/trace.json), from the simulator's truth and the stack's records.

- face-offs: the robot's true speed below 0.05 m/s while someone other than the target stands
  (below 0.1 m/s) within 1.3 m of it and within 70 degrees of its heading, for at least
  --faceoff-min seconds (default 2);
- stuck: the robot's true speed below 0.02 m/s while the true target is more than 3 m away, for
  at least --stuck-min seconds (default 5), with what the planner rejected most and the goals it
  had meanwhile.

Usage: scripts/standstills.py BENCH_OUT [--faceoff-min S] [--stuck-min S] [--list]
Prints one line per episode with --list, and the totals (episodes, seconds) of each census.
Session 17 (docs/benchmarks.md) read its face-offs and corner traps with it.
"""

import argparse
import collections
import glob
import json
import math
import os
import sys


def speed(a, b):
    dt = b["t"] - a["t"]
    if dt <= 0:
        return None
    ra, rb = a["robot"], b["robot"]
    return math.hypot(rb["x"] - ra["x"], rb["y"] - ra["y"]) / dt


def someone_stands_in_front(a, b, dt):
    rb = b["robot"]
    if len(a["people"]) != len(b["people"]):
        return False
    for pa, pb in zip(a["people"], b["people"]):
        if math.hypot(pb["x"] - b["target"]["x"], pb["y"] - b["target"]["y"]) < 1e-6:
            continue  # the target itself
        dx, dy = pb["x"] - rb["x"], pb["y"] - rb["y"]
        if math.hypot(dx, dy) > 1.3:
            continue
        bearing = math.atan2(dy, dx) - rb["theta"]
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        if abs(bearing) > math.radians(70):
            continue
        if math.hypot(pb["x"] - pa["x"], pb["y"] - pa["y"]) / dt < 0.1:
            return True
    return False


def episodes(trace, holds, min_s, note=None):
    """Runs of consecutive samples where holds(a, b) is true, lasting >= min_s."""
    out, start, last, notes = [], None, None, collections.Counter()
    for a, b in zip(trace, trace[1:]):
        if b["t"] - a["t"] <= 0:
            continue
        if holds(a, b):
            if start is None:
                start, notes = b["t"], collections.Counter()
            last = b["t"]
            if note:
                note(b, notes)
        else:
            if start is not None and last - start >= min_s:
                out.append((start, last - start, notes.most_common(3)))
            start = None
    if start is not None and last - start >= min_s:
        out.append((start, last - start, notes.most_common(3)))
    return out


def planner_notes(sample, notes):
    tick = sample["tick"]
    for critic, count in tick["plan"]["rejections"]:
        notes[critic] += count
    goal = tick["goal"]
    notes["goal " + (goal if isinstance(goal, str) else next(iter(goal)))] += 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bench_out")
    ap.add_argument("--faceoff-min", type=float, default=2.0)
    ap.add_argument("--stuck-min", type=float, default=5.0)
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args()
    runs = sorted(glob.glob(os.path.join(args.bench_out, "runs", "*", "trace.json")))
    if not runs:
        sys.exit(f"{args.bench_out}: no runs/*/trace.json (run the bench with --keep-runs)")
    totals = {"face-offs": [0, 0.0], "stuck": [0, 0.0]}
    first_note = collections.Counter()
    for path in runs:
        with open(path) as f:
            trace = json.load(f)
        name = os.path.basename(os.path.dirname(path))

        def faceoff(a, b):
            v = speed(a, b)
            return v is not None and v < 0.05 and someone_stands_in_front(a, b, b["t"] - a["t"])

        def stuck(a, b):
            v = speed(a, b)
            rb, tg = b["robot"], b["target"]
            return v is not None and v < 0.02 and math.hypot(tg["x"] - rb["x"], tg["y"] - rb["y"]) > 3.0

        for census, found in (
            ("face-offs", episodes(trace, faceoff, args.faceoff_min)),
            ("stuck", episodes(trace, stuck, args.stuck_min, planner_notes)),
        ):
            for start, length, notes in found:
                totals[census][0] += 1
                totals[census][1] += length
                if census == "stuck" and notes:
                    first_note[notes[0][0]] += length
                if args.list:
                    print(f"{census:9} {name} at {start:.1f} s for {length:.1f} s {notes or ''}")
    print(f"{len(runs)} runs")
    for census, (n, secs) in totals.items():
        print(f"{census}: {n} episodes, {secs:.1f} s")
    if first_note:
        print("stuck seconds by what the planner rejected most (or its goal):",
              ", ".join(f"{k} {v:.0f} s" for k, v in first_note.most_common()))


if __name__ == "__main__":
    main()
