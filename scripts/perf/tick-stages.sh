#!/usr/bin/env bash
# tick-stages.sh [SIM ARGS…]: where a tick's time goes, stage by stage (issue 17).
# Builds HEAD with scripts/perf/tick-stages.patch applied (wall-clock timers around the
# stages of Stack::tick, printed to stderr — a diagnostic the core itself must never carry:
# it reads the clock) in a scratch worktree and target dir, runs one `tagalong sim`, and
# summarises the per-stage latencies (p50/p90/p99/max, and the mean of each stage over the
# slowest 1 % of ticks). Default run: --scenario paper-11 --seed 3.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); root=$(cd "$here/../.." && pwd)
work=${TICK_STAGES_DIR:-/tmp/tagalong-tick-stages}
mkdir -p "$work"
rm -rf "$work/tree"; git -C "$root" worktree prune
git -C "$root" worktree add -q --detach "$work/tree" HEAD
trap 'git -C "$root" worktree remove --force "$work/tree"' EXIT
git -C "$work/tree" apply "$here/tick-stages.patch"
CARGO_TARGET_DIR="$work/target" cargo build --release -q -p tagalong-cli --manifest-path "$work/tree/Cargo.toml"
args=("$@"); [ ${#args[@]} -eq 0 ] && args=(--scenario paper-11 --seed 3)
"$work/target/release/tagalong" sim "${args[@]}" --out "$work/run" 2> "$work/stages.txt" > /dev/null
python3 "$here/tick_stages.py" "$work/stages.txt"
