#!/usr/bin/env bash
# perf-reference-runs.sh BIN OUT: the 8 closed-loop runs of the bit-identity check (issue 17,
# fourth round; docs/benchmarks.md). Compare two such folders with scripts/compare-runs.sh.
bin=$1; out=$2; mkdir -p "$out"
run() { n=$1; shift; "$bin" sim "$@" --out "$out/$n" > /dev/null 2>&1 || echo "FAILED $n"; }
run p11s3 --scenario paper-11 --seed 3
run p11s4 --scenario paper-11 --seed 4
run p6s1 --scenario paper-6 --seed 1
run p4s2map --scenario paper-4 --seed 2 --predictor map
run p1s5cv --scenario paper-1 --seed 5 --predictor cv
run gen3none --scenario generated --seed 3 --predictor none
run wh6s2 --scenario warehouse-6 --seed 2 --duration 90
run p7s1cand --scenario paper-7 --seed 1 --duration 60 --trace-candidates
