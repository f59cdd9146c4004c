#!/usr/bin/env python3
"""compare-short-circuit.py REF NEW: two trace.json files equal but for what the planner's short
circuit (`planner.short_circuit`) changes by design: each plan's `rejections` and
`outscored`, and the verdict and scores of sampled candidates NEW marks `Outscored` (whose
REF verdict must be inadmissible or a total above the chosen one). Exit 1 on a difference."""
import json
import sys


def plans(trace):
    for entry in trace:
        tick = entry.get("tick")
        if tick and "plan" in tick:
            yield entry, tick["plan"]


def main(ref_path, new_path):
    ref, new = (json.load(open(p)) for p in (ref_path, new_path))
    if len(ref) != len(new):
        print(f"{new_path}: {len(new)} entries, {ref_path}: {len(ref)}")
        return 1
    outscored = 0
    for (r_entry, r), (n_entry, n) in zip(plans(ref), plans(new)):
        outscored += n.pop("outscored", 0)
        r.pop("outscored", None)
        r.pop("rejections", None)
        n.pop("rejections", None)
        chosen = r.get("chosen") or {}
        best = chosen.get("verdict", {}).get("Admissible", {}).get("total")
        for rc, nc in zip(r.get("sampled", []), n.get("sampled", [])):
            if "Outscored" in nc["verdict"]:
                bound = nc["verdict"]["Outscored"]["bound"]
                total = rc["verdict"].get("Admissible", {}).get("total")
                if best is None or bound <= best or (total is not None and total <= best):
                    print(f"t={r_entry.get('t')}: outscored candidate bound {bound}, total {total}, best {best}")
                    return 1
                for c in (rc, nc):
                    c.pop("verdict")
                    c.pop("scores")
    if ref != new:
        for i, (a, b) in enumerate(zip(ref, new)):
            if a != b:
                print(f"first difference at entry {i} (t={a.get('t')})")
                break
        return 1
    print(f"same but the short circuit's records ({outscored} candidates outscored)")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
