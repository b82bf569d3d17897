#!/usr/bin/env bash
# CPU and lateness of each --pacing (BENCHMARKS.md, "Stream pacing: CPU
# and lateness of each --pacing"): 60 s at 500 Hz to the in-process
# simulated SSC-32, one run at a time, under /usr/bin/time; lateness by
# nearest rank from each run's --log (sent_s - scheduled_s).
#   scripts/pacing-bench.sh        (run on an otherwise idle machine)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build -q --release -p servoease-cli
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for P in auto sleep spin; do
  /usr/bin/time -f "$P: cpu %P, user %U s, sys %S s, wall %e s" \
    target/release/servoease stream examples/motions/pacing-500hz.toml --sim -q \
    --pacing "$P" --log "$out/$P.csv" 2>"$out/$P.err"
  tail -n 1 "$out/$P.err"
  grep -E '^(lateness|pacing)' "$out/$P.err"
  python3 - "$out/$P.csv" <<'PY'
import csv, math, sys
rows = csv.reader(open(sys.argv[1]))
next(rows)
late = sorted(max(0.0, float(r[1]) - float(r[0])) for r in rows if "setpoint" in r)
n = len(late)
rank = lambda q: late[max(1, math.ceil(n * q)) - 1]
print(f"  from the log: {n} frames, p50 {rank(0.5)*1e3:.3f} ms, p99 {rank(0.99)*1e3:.3f} ms, "
      f"max {late[-1]*1e3:.2f} ms, {sum(x > 1e-3 for x in late)} over 1 ms")
PY
done
