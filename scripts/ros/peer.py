"""A Cyclone DDS peer (a DDS implementation unrelated to the node's RustDDS) acting as the
operator in rviz: it watches /scan, /cmd_vel, /tagalong/target and /tagalong/state, and once
the simulation has run `--click-after` seconds it clicks the target on /clicked_point (where
the simulator's /sim/target_truth says the person stands), again every second until the node
reports a target. It writes what it saw as JSON and exits non-zero if it saw nothing of a
kind.

Usage: peer.py --out peer.json [--click-after 3] [--timeout 600]
"""

import argparse
import json
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from rosmsg import (
    DEFAULT_QOS,
    SENSOR_QOS,
    Header,
    LaserScan,
    Point,
    PointStamped,
    PoseStamped,
    String,
    Time,
    Twist,
    stamp_s,
)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--click-after", type=float, default=3.0, help="sim s before clicking")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall s in all")
    ap.add_argument("--quiet-end", type=float, default=8.0,
                    help="wall s without /scan (after some) that end the watch")
    ap.add_argument("--ready", help="file to create once the peer's endpoints exist")
    args = ap.parse_args()

    dp = DomainParticipant(0)
    r_scan = DataReader(dp, Topic(dp, "rt/scan", LaserScan), qos=SENSOR_QOS)
    r_cmd = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=DEFAULT_QOS)
    r_target = DataReader(dp, Topic(dp, "rt/tagalong/target", PoseStamped), qos=DEFAULT_QOS)
    r_state = DataReader(dp, Topic(dp, "rt/tagalong/state", String), qos=DEFAULT_QOS)
    r_truth = DataReader(dp, Topic(dp, "rt/sim/target_truth", PointStamped), qos=DEFAULT_QOS)
    w_click = DataWriter(dp, Topic(dp, "rt/clicked_point", PointStamped), qos=DEFAULT_QOS)

    seen = {
        "scans": 0, "scan_beams": 0, "cmd_vel": 0, "cmd_vel_moving": 0, "targets": 0,
        "states": 0, "clicks": 0, "first_target_sim_s": None, "click_sim_s": [],
        "max_speed_mps": 0.0, "last_state": None, "tag_errors": [],
        "target_truth_error_m": [],
    }
    truth = None
    last_click_wall = 0.0
    last_scan_wall = None
    if args.ready:
        # The readers exist; give discovery a moment, then tell the test to start the rest.
        time.sleep(1.0)
        open(args.ready, "w").write("ready\n")
    t0 = time.monotonic()
    last_report = t0
    while time.monotonic() - t0 < args.timeout:
        busy = False
        for s in r_scan.take(N=100):
            if not isinstance(s, LaserScan):
                continue
            seen["scans"] += 1
            seen["scan_beams"] = len(s.ranges)
            last_scan_wall = time.monotonic()
            busy = True
        for c in r_cmd.take(N=100):
            if not isinstance(c, Twist):
                continue
            seen["cmd_vel"] += 1
            speed = abs(c.linear.x)
            seen["max_speed_mps"] = max(seen["max_speed_mps"], speed)
            if speed > 1e-3 or abs(c.angular.z) > 1e-3:
                seen["cmd_vel_moving"] += 1
            busy = True
        for p in r_truth.take(N=100):
            if not isinstance(p, PointStamped):
                continue
            truth = p
            busy = True
        for tgt in r_target.take(N=100):
            if not isinstance(tgt, PoseStamped):
                continue
            seen["targets"] += 1
            if seen["first_target_sim_s"] is None:
                seen["first_target_sim_s"] = stamp_s(tgt.header)
            if truth is not None:
                dx = tgt.pose.position.x - truth.point.x
                dy = tgt.pose.position.y - truth.point.y
                seen["target_truth_error_m"].append((dx * dx + dy * dy) ** 0.5)
            busy = True
        for st in r_state.take(N=100):
            if not isinstance(st, String):
                continue
            seen["states"] += 1
            seen["last_state"] = st.data
            if "tag" in st.data and "fail" in st.data:
                seen["tag_errors"].append(st.data)
            busy = True
        now = time.monotonic()
        untagged = seen["targets"] == 0
        if (truth is not None and untagged and stamp_s(truth.header) >= args.click_after
                and now - last_click_wall > 1.0):
            click = PointStamped(
                header=Header(stamp=Time(truth.header.stamp.sec, truth.header.stamp.nanosec),
                              frame_id="map"),
                point=Point(truth.point.x, truth.point.y, 0.0),
            )
            w_click.write(click)
            seen["clicks"] += 1
            seen["click_sim_s"].append(stamp_s(truth.header))
            last_click_wall = now
        if now - last_report > 5.0:
            last_report = now
            print(f"peer: {now - t0:.0f} s: scans {seen['scans']} cmd_vel {seen['cmd_vel']} "
                  f"targets {seen['targets']} clicks {seen['clicks']} truth {truth is not None}",
                  flush=True)
        if last_scan_wall is not None and now - last_scan_wall > args.quiet_end:
            break
        if not busy:
            time.sleep(0.002)

    errs = seen.pop("target_truth_error_m")
    errs.sort()
    seen["target_truth_error_p50_m"] = errs[len(errs) // 2] if errs else None
    with open(args.out, "w") as f:
        json.dump(seen, f, indent=2)
    print("peer:", json.dumps(seen))
    missing = [k for k in ("scans", "cmd_vel", "cmd_vel_moving", "targets", "clicks")
               if not seen[k]]
    if missing:
        print(f"peer: saw no {', '.join(missing)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
