"""Check the closed loop over DDS: the simulator's metrics (target followed, no collision)
and the wire statistics. Usage: check_run.py SIM_OUT_DIR"""

import json
import sys


def main() -> int:
    out = sys.argv[1]
    m = json.load(open(f"{out}/metrics.json"))
    w = json.load(open(f"{out}/wire.json"))
    following = m["following"]
    coll = m["collisions"]
    print(f"  following: {following}")
    print(f"  collisions: {coll}")
    print(f"  wire: {w}")
    problems = []
    if coll["people"] != 0 or coll["walls"] != 0:
        problems.append(f"collisions {coll}")
    in_range = following.get("time_in_range")
    if in_range is None or in_range < 0.5:
        problems.append(f"target followed only {in_range} of the time")
    if w["ticks"] == 0 or w["missed_ticks"] > 0.05 * w["ticks"]:
        problems.append(f"{w['missed_ticks']} of {w['ticks']} ticks missed")
    if problems:
        print("check_run: " + "; ".join(problems), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
