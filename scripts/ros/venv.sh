#!/usr/bin/env bash
# The Python peer's environment for the DDS interop tests: a venv in the cache
# ($TAGALONG_CACHE or ~/.cache/tagalong) with Cyclone DDS's Python binding (a second, unrelated
# DDS implementation) and Foxglove's MCAP readers. Idempotent: prints the venv's python.
set -euo pipefail
CACHE="${TAGALONG_CACHE:-$HOME/.cache/tagalong}"
VENV="$CACHE/ros-peer-venv"
STAMP="$VENV/.tagalong-ros-peer-1"
if [ ! -f "$STAMP" ]; then
  rm -rf "$VENV"
  python3 -m venv "$VENV" >&2
  "$VENV/bin/pip" install -q --disable-pip-version-check \
    cyclonedds==11.0.1 mcap==1.6.0 mcap-ros2-support==0.6.0 >&2
  touch "$STAMP"
fi
echo "$VENV/bin/python"
