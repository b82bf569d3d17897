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
cross=target
windir=$cross/x86_64-pc-windows-gnu/debug
exe=$windir/servoease.exe

if [ "$what" = build ] || [ "$what" = all ]; then
  rustup target add x86_64-pc-windows-gnu x86_64-apple-darwin
  cargo clippy -q -p servoease-cli --target x86_64-apple-darwin --target x86_64-pc-windows-gnu \
    -- -D warnings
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

# same ARGS…: the Windows binary prints what the Linux one prints, byte for
# byte; returns 1 (skipped) where Linux prints nothing (the link has no
# frames to print). Outputs past 20 MB (the hour-long example at its own
# rate) are compared once a second instead.
same() {
  local args=("$@")
  "$linux" "${args[@]}" 2>/dev/null | head -c 20000001 >"$out/linux" || true
  [ -s "$out/linux" ] || return 1
  if [ "$(stat -c %s "$out/linux")" -gt 20000000 ]; then
    args+=(--rate 1)
    "$linux" "${args[@]}" >"$out/linux" 2>/dev/null
  fi
  wine "${args[@]}" >"$out/windows" 2>"$out/windows.err" \
    || fail "${args[*]} failed: $(cat "$out/windows.err")"
  cmp -s "$out/linux" "$out/windows" \
    || fail "${args[*]} differs from Linux's: $(cmp "$out/linux" "$out/windows")"
}

plans=0
dry=0
for f in examples/motions/*.toml; do
  for format in csv json; do
    same plan "$f" --format "$format" && plans=$((plans + 1))
  done
  # The frames each controller would get.
  same stream "$f" --dry-run && dry=$((dry + 1))
done
[ "$plans" -ge 10 ] && [ "$dry" -ge 5 ] || fail "only $plans plans and $dry dry runs compared"
echo "windows: the same bytes as on Linux for $plans example plans and $dry stream --dry-run"

frames=$(($("$linux" plan examples/motions/pan-tilt.toml | wc -l) - 1))
wine stream examples/motions/pan-tilt.toml --sim -q >"$out/stream" 2>&1 \
  || fail "stream --sim failed: $(cat "$out/stream")"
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
