#!/usr/bin/env bash
# The tool on Windows and macOS, checked from Linux (scripts/test.sh runs
# this):
#   - clippy, warnings denied, for x86_64-apple-darwin and
#     x86_64-pc-windows-gnu (no linker needed);
#   - the Windows binary cross-built with Debian's mingw-w64 and run under
#     Debian's wine: `plan` of every example motion prints the same bytes
#     as on Linux, in CSV and JSON; the README's first command (`stream
#     examples/motions/pan-tilt.toml --sim`) sends every frame to the
#     in-process simulator; `sim` says it is not available there; `ports`
#     runs.
# Needs gcc-mingw-w64-x86-64 and wine64 (scripts/test.sh installs them).
#   scripts/windows-macos.sh [build|run]   (both, one after the other, by default)
# `run` compares with the Linux binary in target/debug.
set -euo pipefail
cd "$(dirname "$0")/.."
what=${1:-all}
windir=target/x86_64-pc-windows-gnu/debug
exe=$windir/servoease.exe

if [ "$what" = build ] || [ "$what" = all ]; then
  rustup target add x86_64-pc-windows-gnu x86_64-apple-darwin
  cargo clippy -q -p servoease-cli --target x86_64-apple-darwin --target x86_64-pc-windows-gnu \
    -- -D warnings
  cargo clippy -q -p servoease-cli --no-default-features \
    --target x86_64-apple-darwin --target x86_64-pc-windows-gnu -- -D warnings
  cargo build -q -p servoease-cli --bin servoease --target x86_64-pc-windows-gnu
  # Wine 8.0 (Debian 12) has no bcryptprimitives.dll, whose ProcessPrng the
  # Rust standard library imports; a stand-in beside the .exe, for wine only.
  x86_64-w64-mingw32-gcc -shared -O2 -o "$windir/bcryptprimitives.dll" \
    tests/windows/bcryptprimitives.c tests/windows/bcryptprimitives.def -lbcrypt
  echo "windows and macos: clippy clean, servoease.exe built"
fi
[ "$what" = run ] || [ "$what" = all ] || exit 0

cargo build -q -p servoease-cli --bin servoease
linux=target/debug/servoease

export WINEPREFIX="$PWD/target/wine" WINEDEBUG=-all
wine() { /usr/lib/wine/wine64 "$exe" "$@"; }
fail() { echo "windows: $*" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

# same TAG ARGS…: the Windows binary prints what the Linux one prints, byte
# for byte (TAG names the comparison's scratch files); returns 1 (skipped)
# where Linux prints nothing (the link has no frames to print). Outputs past
# 20 MB (the hour-long example at its own rate) are compared once a second
# instead.
same() {
  local tag=$1
  shift
  local args=("$@") o="$out/$tag"
  "$linux" "${args[@]}" 2>/dev/null | head -c 20000001 >"$o.linux" || true
  [ -s "$o.linux" ] || return 1
  if [ "$(stat -c %s "$o.linux")" -gt 20000000 ]; then
    args+=(--rate 1)
    "$linux" "${args[@]}" >"$o.linux" 2>/dev/null
  fi
  wine "${args[@]}" >"$o.windows" 2>"$o.windows.err" \
    || fail "${args[*]} failed: $(cat "$o.windows.err")"
  cmp -s "$o.linux" "$o.windows" \
    || fail "${args[*]} differs from Linux's: $(cmp "$o.linux" "$o.windows")"
  rm -f "$o.linux" "$o.windows" "$o.windows.err"
}

# Every example in CSV, JSON and as the frames each controller would get;
# two examples at a time (wine's start-up is most of the time, on one core
# each). Each comparison that ran leaves a line in $out/compared.
example() {
  local f=$1 n
  n=$(basename "$f" .toml)
  for format in csv json; do
    if same "$n.$format" plan "$f" --format "$format"; then echo plan >>"$out/compared"; fi
  done
  if same "$n.dry" stream "$f" --dry-run; then echo dry >>"$out/compared"; fi
}
# The README's first command, beside the comparisons: it streams in real
# time (12.5 s) and mostly waits.
wine stream examples/motions/pan-tilt.toml --sim -q >"$out/stream" 2>&1 &
streaming=$!
: >"$out/compared"
pids=()
for f in examples/motions/*.toml; do
  example "$f" &
  pids+=($!)
  [ ${#pids[@]} -lt 2 ] || { wait "${pids[0]}" || exit 1; pids=("${pids[@]:1}"); }
done
for p in "${pids[@]}"; do wait "$p" || exit 1; done
plans=$(grep -c '^plan$' "$out/compared" || true)
dry=$(grep -c '^dry$' "$out/compared" || true)
[ "$plans" -ge 10 ] && [ "$dry" -ge 5 ] || fail "only $plans plans and $dry dry runs compared"
echo "windows: the same bytes as on Linux for $plans example plans and $dry stream --dry-run"

frames=$(($("$linux" plan examples/motions/pan-tilt.toml | wc -l) - 1))
wait "$streaming" || fail "stream --sim failed: $(cat "$out/stream")"

grep -q "sent $frames of $frames frames" "$out/stream" \
  || fail "stream --sim did not send all $frames frames: $(cat "$out/stream")"
grep -q "simulated maestro in this process" "$out/stream" \
  || fail "stream --sim: $(cat "$out/stream")"
grep -q "frames rejected" "$out/stream" || fail "no simulator line: $(cat "$out/stream")"
echo "windows: $(head -1 "$out/stream")"

set +e
wine sim --protocol maestro >"$out/sim" 2>&1
code=$?
set -e
[ "$code" = 2 ] || fail "sim exited $code: $(cat "$out/sim")"
grep -q "does not have" "$out/sim" || fail "sim: $(cat "$out/sim")"
wine ports >"$out/ports" 2>&1 || fail "ports: $(cat "$out/ports")"
echo "windows: sim refused as it should, ports listed $(wc -l <"$out/ports") port(s)"
