#!/usr/bin/env bash
# Fuzz every parser of outside data (docs/fuzzing.md) with cargo-fuzz / libFuzzer.
#
#   scripts/fuzz.sh                 short run: 10 s per target (the test command's check)
#   scripts/fuzz.sh --seconds 60    longer time per target
#   scripts/fuzz.sh --runs 1000000  a campaign: N inputs per target (the figures in docs/)
#   scripts/fuzz.sh --runs 1000000 topo_map     one target
#
# New inputs go to fuzz/corpus/<target>/ (git ignores all but the committed seed-* files);
# a crash leaves its input in fuzz/artifacts/<target>/ and fails the script. libFuzzer's
# last line per target (`Done N runs …`, with `cov:` and `ft:` from the line before it) is
# copied to fuzz/last-run.txt.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"

limit=(-max_total_time=10)
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) limit=(-max_total_time="$2"); shift 2 ;;
    --runs) limit=(-runs="$2"); shift 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
[ ${#targets[@]} -gt 0 ] || targets=(map_yaml map_image topo_map scenario_toml mot_detections mot_embeddings stack_inputs)

# cargo-fuzz needs nightly-only compiler flags: use a nightly toolchain when rustup has one,
# otherwise let the stable compiler accept them.
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  fuzz=(cargo +nightly fuzz)
else
  export RUSTC_BOOTSTRAP=1
  fuzz=(cargo fuzz)
fi

# The fuzz workspace builds into its own folder: fuzz/target, or a `fuzz` folder beside the
# main build when CARGO_TARGET_DIR is set (CI keeps that one between runs).
if [ -n "${CARGO_TARGET_DIR:-}" ]; then
  export CARGO_TARGET_DIR="$CARGO_TARGET_DIR/fuzz"
fi
bin=${CARGO_TARGET_DIR:-target}/$(rustc -vV | sed -n 's/^host: //p')/release

# No sanitizer: the code under test is safe Rust (unsafe_code = "deny"); debug assertions and
# overflow checks stay on, so an arithmetic overflow is a crash too.
# Build every target once, then run the binaries directly (no per-target cargo overhead).
for t in "${targets[@]}"; do
  "${fuzz[@]}" build -s none "$t"
done
: > last-run.txt
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t" "artifacts/$t"
  log=$(mktemp)
  echo "== fuzz $t (${limit[*]}) =="
  # -rss_limit_mb: an input that makes a parser use 1 GiB is a failure, like a crash.
  if ! "$bin/$t" "corpus/$t" "${limit[@]}" -rss_limit_mb=1024 -timeout=10 -max_len=4096 \
      -artifact_prefix="artifacts/$t/" -print_final_stats=1 >"$log" 2>&1; then
    tail -40 "$log"
    echo "fuzz target $t failed (input in fuzz/artifacts/$t/)" >&2
    exit 1
  fi
  cov=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  done_line=$(grep -E '^Done [0-9]+ runs' "$log" | tail -1 || true)
  echo "$t: $done_line | $cov" | tee -a last-run.txt
  rm -f "$log"
done
