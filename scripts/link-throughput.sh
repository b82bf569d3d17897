#!/usr/bin/env bash
# Segments per second through the link at 115 200 baud: 2000 two-axis and
# 1000 six-axis moves of 2 ms each (more than the line can carry) streamed
# to the simulated MCU, whose line takes bytes at the baud rate. The upload
# time is the stream's time less its set-up; BENCHMARKS.md has the figures.
#   scripts/link-throughput.sh
set -euo pipefail
cd "$(dirname "$0")/.."
dir=$(mktemp -d)
gen() { # gen AXES MOVES FILE
  local n=$1 moves=$2 f=$3 names=(a b c d e f)
  {
    printf 'rate_hz = 100\n\n[controller]\nprotocol = "link"\n\n'
    for ((i = 0; i < n; i++)); do
      printf '[[axis]]\nname = "%s"\nchannel = %d\nmin = -90.0\nmax = 90.0\nout_min = 1000\nout_max = 2000\n\n' "${names[i]}" "$i"
    done
    for ((k = 0; k < moves; k++)); do
      x=$(( k % 2 == 0 ? 10 : -10 ))
      to=""
      for ((i = 0; i < n; i++)); do to+="${to:+, }${names[i]} = $x.0"; done
      printf '[[move]]\nto = { %s }\nduration = 0.002\nease = "linear"\n\n' "$to"
    done
  } > "$f"
}
cargo build --release -q -p servoease-cli
for spec in 2:2000 6:1000; do
  n=${spec%%:*} m=${spec##*:}
  gen "$n" "$m" "$dir/t$n.toml"
  start=$(date +%s.%N)
  out=$(./target/release/servoease stream "$dir/t$n.toml" --sim --quiet 2>&1 || true)
  end=$(date +%s.%N)
  echo "$out" | grep -E '^(uploaded|streamed)'
  echo "$n axes: $m segments in $(echo "$end - $start" | bc) s wall, set-up included"
done
rm -rf "$dir"
