#!/usr/bin/env bash
# The DDS closed loop and interop test, in a network namespace of its own (only loopback, with
# multicast) so that DDS discovery never leaves the machine:
#   tagalong ros --use-sim-time --record  +  tagalong sim --ros --operator none  +  a Cyclone
#   DDS peer (Python) that clicks the target on /clicked_point and watches /cmd_vel,
#   /tagalong/target and /scan; the node's dashboard (--serve, loopback in the namespace) shows
#   the run and takes a stop; then the simulator's metrics are checked, the recording is
#   decoded with mcap-ros2-support, and `tagalong replay` must reproduce its /cmd_vel exactly.
#
# Usage: scripts/ros/interop.sh [--bin PATH] [--out DIR] [--duration S] [--rate X]
# The namespace is made here (unshare -n, needs root or user namespaces). If it cannot be made
# the script FAILS; TAGALONG_SKIP_DDS=1 skips it explicitly instead.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BIN="$ROOT/target/release/tagalong"
OUT="$ROOT/out/ros-interop"
DURATION=40
RATE=4
SCENARIO=paper-6
while [ $# -gt 0 ]; do
  case "$1" in
    --bin) BIN="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    --duration) DURATION="$2"; shift 2 ;;
    --rate) RATE="$2"; shift 2 ;;
    --scenario) SCENARIO="$2"; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done

if [ "${TAGALONG_IN_NETNS:-}" != 1 ]; then
  if [ "${TAGALONG_SKIP_DDS:-0}" = 1 ]; then
    echo "== DDS interop test SKIPPED (TAGALONG_SKIP_DDS=1) =="
    exit 0
  fi
  PY="$("$ROOT/scripts/ros/venv.sh")"
  if ! unshare -n true 2>/dev/null; then
    echo "interop.sh: cannot create a network namespace (unshare -n); refusing to run DDS" \
         "discovery on the host network. Run as root, or set TAGALONG_SKIP_DDS=1 to skip." >&2
    exit 1
  fi
  exec unshare -n env TAGALONG_IN_NETNS=1 PEER_PY="$PY" "$0" --bin "$BIN" --out "$OUT" \
    --duration "$DURATION" --rate "$RATE" --scenario "$SCENARIO"
fi

# Inside the namespace: loopback up with multicast, and nothing else (python, not iproute2,
# which a fresh machine may lack).
python3 "$ROOT/scripts/ros/lo_up.py"

rm -rf "$OUT"; mkdir -p "$OUT"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

echo "== the Cyclone DDS peer (Python) =="
"$PEER_PY" "$ROOT/scripts/ros/peer.py" --out "$OUT/peer.json" --ready "$OUT/peer.ready" \
  >"$OUT/peer.log" 2>&1 &
PEER=$!; pids+=("$PEER")
for _ in $(seq 600); do [ -f "$OUT/peer.ready" ] && break; sleep 0.1; done
[ -f "$OUT/peer.ready" ] || { cat "$OUT/peer.log"; echo "interop.sh: the peer did not start" >&2; exit 1; }
echo "== tagalong ros --use-sim-time (records $OUT/node.mcap) =="
"$BIN" ros --use-sim-time --world paper --record "$OUT/node.mcap" --serve 127.0.0.1:0 \
  >"$OUT/node.log" 2>&1 &
NODE=$!; pids+=("$NODE")
echo "== tagalong sim --ros --operator none ($SCENARIO, ${DURATION} s at rate $RATE) =="
"$BIN" sim --ros --operator none --scenario "$SCENARIO" --duration "$DURATION" --rate "$RATE" \
  --out "$OUT/sim" --ros-record "$OUT/sim.mcap" 2>&1 | tee "$OUT/sim.log"
echo "== the node's dashboard (tagalong ros --serve) shows the run and takes a stop =="
DASH="$(sed -n 's|^dashboard: \(http://[^/]*\)/.*|\1|p' "$OUT/node.log" | head -1)"
[ -n "$DASH" ] || { cat "$OUT/node.log"; echo "interop.sh: the node printed no dashboard address" >&2; exit 1; }
"$PEER_PY" - "$DASH" <<'PY'
import json, sys, urllib.request
base = sys.argv[1]
s = json.load(urllib.request.urlopen(base + "/api/state", timeout=10))
assert isinstance(s["people"], list) and s["target"]["state"] != "untagged", s["target"]
req = urllib.request.Request(base + "/api/stop", data=b"", method="POST")
assert json.load(urllib.request.urlopen(req, timeout=10))["ok"], "stop refused"
print(f"  /api/state at t = {s['t']:.1f} s: target {s['target']['state']}, "
      f"{len(s['people'])} people; /api/stop answered (recorded on /tagalong/operator)")
PY
kill -INT "$NODE"
node_rc=0; wait "$NODE" || node_rc=$?
peer_rc=0; wait "$PEER" || peer_rc=$?
pids=()
cat "$OUT/node.log"
cat "$OUT/peer.log"
[ "$node_rc" = 0 ] || { echo "interop.sh: tagalong ros exited $node_rc on SIGINT" >&2; exit 1; }
[ "$peer_rc" = 0 ] || { echo "interop.sh: the Cyclone DDS peer failed" >&2; exit 1; }

echo "== the simulator's metrics =="
"$PEER_PY" "$ROOT/scripts/ros/check_run.py" "$OUT/sim"
echo "== the recording decodes with mcap-ros2-support =="
"$PEER_PY" "$ROOT/scripts/ros/check_mcap.py" "$OUT/node.mcap" /scan /odom /cmd_vel /tagalong/target \
  /tagalong/operator
echo "== tagalong replay reproduces /cmd_vel =="
"$BIN" replay "$OUT/node.mcap" --out "$OUT/replay"
echo "== DDS interop test passed =="
