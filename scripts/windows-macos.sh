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
set -euo pipefail
cd "$(dirname "$0")/.."

rustup target add x86_64-pc-windows-gnu x86_64-apple-darwin
cargo clippy -q -p servoease-cli --target x86_64-apple-darwin -- -D warnings
cargo clippy -q -p servoease-cli --target x86_64-pc-windows-gnu -- -D warnings
cargo build -q -p servoease-cli --bin servoease
cargo build -q -p servoease-cli --bin servoease --target x86_64-pc-windows-gnu
linux=target/debug/servoease
windir=target/x86_64-pc-windows-gnu/debug
exe=$windir/servoease.exe

# Wine 8.0 (Debian 12) has no bcryptprimitives.dll, whose ProcessPrng the
# Rust standard library imports; a stand-in beside the .exe, for wine only.
x86_64-w64-mingw32-gcc -shared -O2 -o "$windir/bcryptprimitives.dll" \
  tests/windows/bcryptprimitives.c tests/windows/bcryptprimitives.def -lbcrypt

export WINEPREFIX="$PWD/target/wine" WINEDEBUG=-all
wine() { /usr/lib/wine/wine64 "$exe" "$@"; }
fail() { echo "windows: $*" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

n=0
for f in examples/motions/*.toml; do
  for format in csv json; do
    args=(plan "$f" --format "$format")
    "$linux" "${args[@]}" 2>"$out/linux.err" | head -c 20000001 >"$out/linux"
    [ -s "$out/linux" ] || continue
    # The hour-long example is 300 MB at its own rate: once a second.
    if [ "$(stat -c %s "$out/linux")" -gt 20000000 ]; then
      args+=(--rate 1)
      "$linux" "${args[@]}" >"$out/linux"
    fi
    wine "${args[@]}" >"$out/windows" 2>"$out/windows.err" \
      || fail "${args[*]} failed: $(cat "$out/windows.err")"
    cmp -s "$out/linux" "$out/windows" \
      || fail "${args[*]} differs from Linux's: $(cmp "$out/linux" "$out/windows")"
    n=$((n + 1))
  done
done
[ "$n" -ge 10 ] || fail "only $n plans compared"
echo "windows: plan gave the same bytes as on Linux for $n example plans"

# The frames each controller would get: stream --dry-run, byte for byte.
n=0
for f in examples/motions/*.toml; do
  args=(stream "$f" --dry-run)
  "$linux" "${args[@]}" 2>/dev/null | head -c 20000001 >"$out/linux" || true
  [ -s "$out/linux" ] || continue # the link has no frames to print
  if [ "$(stat -c %s "$out/linux")" -gt 20000000 ]; then
    args+=(--rate 1)
    "$linux" "${args[@]}" >"$out/linux" 2>/dev/null
  fi
  wine "${args[@]}" >"$out/windows" 2>"$out/windows.err" \
    || fail "${args[*]} failed: $(cat "$out/windows.err")"
  cmp -s "$out/linux" "$out/windows" \
    || fail "${args[*]} differs from Linux's: $(cmp "$out/linux" "$out/windows")"
  n=$((n + 1))
done
[ "$n" -ge 5 ] || fail "only $n dry runs compared"
echo "windows: stream --dry-run gave the same frames as on Linux for $n examples"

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
