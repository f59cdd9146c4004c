"""Summarise the TICKPROF lines of a tick-stages build (scripts/perf/tick-stages.sh)."""
import sys

NAMES = ["localise", "camera frames", "scan", "goal", "plan"]


def pct(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, int(q / 100 * len(v)))]


def main(path):
    rows = [[int(x) for x in line.split()[1:6]] for line in open(path) if line.startswith("TICKPROF")]
    if not rows:
        sys.exit(f"{path}: no TICKPROF lines")
    total = [sum(r) for r in rows]
    slow = sorted(range(len(rows)), key=lambda i: total[i])[-max(1, len(rows) // 100):]
    print(f"{len(rows)} ticks; sum of stages p50 {pct(total, 50)} µs, p99 {pct(total, 99)} µs")
    print("| stage | p50 µs | p90 µs | p99 µs | max µs | mean over the slowest 1 % of ticks, µs |")
    print("|---|---|---|---|---|---|")
    for k, name in enumerate(NAMES):
        col = [r[k] for r in rows]
        mean_slow = sum(rows[i][k] for i in slow) / len(slow)
        print(f"| {name} | {pct(col, 50)} | {pct(col, 90)} | {pct(col, 99)} | {max(col)} | {mean_slow:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1])
