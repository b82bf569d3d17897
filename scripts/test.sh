#!/usr/bin/env bash
# Every test, on a fresh machine: sets up what it needs, then runs the lot,
# and fails if any test was skipped for want of a tool.
#   scripts/test.sh
# PROPTEST_RNG_SEED=N for other property-test inputs.
#
# Plain `cargo test --workspace` needs only Rust: the tests that need QEMU,
# the thumb targets, tmux, a font or the vendors' Python SDKs say they are
# skipped. This script installs all of those first, so here nothing may be
# skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
# The property tests draw from one fixed seed here, so that a run on a clean
# clone is the run that was checked; set PROPTEST_RNG_SEED to another number
# (or run `cargo test` directly) to explore new inputs.
export PROPTEST_RNG_SEED="${PROPTEST_RNG_SEED:-20261217}"
# Debug builds with line tables only (file and line in a backtrace, no
# variables for a debugger): the test binaries and the Windows binary
# build and link in less time. Every cargo here sees the same setting, so
# none rebuilds another's output.
export CARGO_PROFILE_DEV_DEBUG="${CARGO_PROFILE_DEV_DEBUG:-line-tables-only}"
# The firmware's release builds without debug info: nothing here reads it
# (the symbols nm and QEMU need stay), and LTO with it takes longer.
export CARGO_PROFILE_RELEASE_DEBUG="${CARGO_PROFILE_RELEASE_DEBUG:-false}"
# A first build (a fresh clone) has nothing for incremental compilation to
# reuse, and writing its caches costs time; later runs keep it on.
if [ ! -d target/debug ] && [ -z "${CARGO_INCREMENTAL:-}" ]; then
  export CARGO_INCREMENTAL=0
fi

start=$SECONDS
step() { printf '\n==> [%3d s] %s\n' $((SECONDS - start)) "$*"; }

step "toolchain: thumb, Windows and macOS targets, rustfmt, clippy"
rustup target add thumbv6m-none-eabi thumbv7em-none-eabihf x86_64-pc-windows-gnu x86_64-apple-darwin
rustup component add rustfmt clippy

# Debian's packages, in one apt-get run: each is installed only if missing.
need=()
command -v qemu-system-arm >/dev/null || need+=(qemu-system-arm)     # the firmware under QEMU
command -v arm-none-eabi-nm >/dev/null || need+=(binutils-arm-none-eabi) # no soft float in the M0 firmware
[ -e /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core) # PNG plot labels
command -v tmux >/dev/null || need+=(tmux)                           # jog in a real terminal
python3 -m venv --help >/dev/null 2>&1 || need+=(python3-venv)       # the vendors' SDKs
command -v x86_64-w64-mingw32-gcc >/dev/null || need+=(gcc-mingw-w64-x86-64) # the Windows binary
[ -x /usr/lib/wine/wine64 ] || need+=(wine64)                        # ... run under wine
if [ ${#need[@]} -gt 0 ]; then
  step "apt: ${need[*]}"
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
fi

step "python: the vendors' SDKs from PyPI into target/sdk-venv (tests/sdk/requirements.txt)"
scripts/sdk-venv.sh

if ! cargo nextest --version >/dev/null 2>&1; then
  step "cargo install cargo-nextest (runs the test binaries side by side)"
  cargo install --locked cargo-nextest
fi

step "cargo fmt --check (the workspace, both firmwares, the fuzz targets, the ruckig benchmark)"
cargo fmt --all --check
for ws in examples/firmware examples/firmware-rp2040 core/fuzz benches/ruckig-compare python; do
  (cd "$ws" && cargo fmt --check)
done

# The builds, one after another (run side by side on this two-core
# machine they took longer in all: BENCHMARKS.md, "The test loop"), then
# the tests with nothing beside them, so that no build takes the CPU from
# the clocks they measure.
host_builds() {
  step "cargo clippy -D warnings: the workspace with every feature, the core with none, the simulator alone"
  # The host tool already turns the core's `fixed` on, so the workspace
  # with and without features differs only in `defmt`; the core alone,
  # without `fixed`, is the build a float-only firmware gets.
  cargo clippy --workspace --all-targets --all-features -- -D warnings
  cargo clippy -p servoease --all-targets -- -D warnings
  # servoease-cli without `cli`: the simulator a robot project depends on.
  cargo clippy -p servoease-cli --no-default-features --all-targets -- -D warnings
  step "test binaries, and the servoease binary the end-to-end tests run"
  cargo nextest run --workspace --features servoease-cli/ros2 --no-run
  cargo build -p servoease-cli --bin servoease
  step "core for the thumb targets, with and without its features (cargo check: it compiles for no_std)"
  # Without `fixed` on both (the firmware builds compile it with `fixed`).
  # Dev profile: the proc macros (defmt's) are then the ones clippy built.
  cargo check -p servoease --features defmt --target thumbv6m-none-eabi --target thumbv7em-none-eabihf
  cargo check -p servoease --features fixed,defmt --target thumbv6m-none-eabi
  step "cargo doc (warnings denied)"
  RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --all-features
}

firmware_builds() {
  step "firmware: clippy and release builds for both QEMU boards (the QEMU tests boot these)"
  (cd examples/firmware && cargo clippy --release --target thumbv7em-none-eabihf --target thumbv6m-none-eabi -- -D warnings \
    && cargo build --release --target thumbv7em-none-eabihf --target thumbv6m-none-eabi)
  step "firmware for a real board, built not run (Raspberry Pi Pico: rp2040-hal, the onboard executor)"
  (cd examples/firmware-rp2040 && cargo clippy --release -- -D warnings && cargo build --release)
  step "fuzz targets: built, not run (a decoder change that breaks one is caught)"
  (cd core/fuzz && cargo build --bins)
}

cross_builds() {
  step "Windows and macOS: clippy for both, the Windows binary (scripts/windows-macos.sh build)"
  scripts/windows-macos.sh build
}

logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
host_builds
firmware_builds
cross_builds

step "tests: unit, property and end-to-end (cargo nextest), then the doc tests"
skipped=$logs/skipped
log=$logs/tests.log
# The binary the end-to-end tests run, built once for all their processes.
SERVOEASE_BIN="$PWD/target/debug/servoease" SERVOEASE_SKIPPED="$skipped" \
  cargo nextest run --workspace --features servoease-cli/ros2 --no-fail-fast 2>&1 | tee "$log"
cargo test --workspace --doc 2>&1 | tee -a "$log"
# The simulator's examples again without the tool (`default-features =
# false`, as a robot project's dev-dependency has it).
cargo test -p servoease-cli --no-default-features --doc 2>&1 | tee -a "$log"
if [ -s "$skipped" ]; then
  echo "scripts/test.sh runs every test; these were skipped:" >&2
  cat "$skipped" >&2
  exit 1
fi
# One closing line for the whole run: nextest's summary and the doc tests.
summary=$(awk '
  /Summary \[/ { for (i = 1; i <= NF; i++) { if ($i ~ /^passed/) p += $(i - 1); if ($i ~ /^failed/) f += $(i - 1) } }
  /^test result:/ { p += $4; f += $6 }
  END { printf "%d passed, %d failed", p, f }' "$log")

step "python: pip install ./python into target/py-venv (scripts/py-venv.sh), clippy, pytest"
scripts/py-venv.sh
PYO3_PYTHON="$PWD/target/py-venv/bin/python" \
  cargo clippy -q --manifest-path python/Cargo.toml --all-targets --target-dir target -- -D warnings
# From the root, not python/: the source folder would shadow the
# installed package.
SERVOEASE_BIN="$PWD/target/debug/servoease" target/py-venv/bin/pytest -q -p no:cacheprovider python/tests 2>&1 | tee -a "$log"
pysummary=$(tail -n 1 "$log")

step "ROS 2: servoease ros on loopback, a ROS peer played by eclipse-zenoh and rosbags (tests/ros)"
# The binary with the ros2 feature again: the doc tests' builds above
# leave the workspace's servoease without it.
cargo build -q -p servoease-cli --features ros2
SERVOEASE_BIN="$PWD/target/debug/servoease" target/py-venv/bin/pytest -q -p no:cacheprovider tests/ros 2>&1 | tee -a "$log"
rossummary=$(tail -n 1 "$log")

step "Windows: the binary under wine (scripts/windows-macos.sh run)"
scripts/windows-macos.sh run

step "firmware under QEMU: its output must be the host's, to the last bit"
# Four firmwares, two at a time (each QEMU on one core; each output is
# checked against the host's, not timed). The first two print the sample
# count and end position of a move, to equal the host's plan of it; the
# fixed-point one two lines, the move evaluated on the MCU and the plans
# build.rs made on this host and wrote in as integers; the size goal's
# firmware (one kind of move, the table lookup and one codec) one.
want=$(cargo run -q -p servoease --example firmware_expect)
expect=$(cargo run -q -p servoease --features fixed --example fixed_expect)
# on_qemu NAME LINES EXPECTED CARGO-RUN-ARGS…: runs one and compares.
on_qemu() {
  local name=$1 lines=$2 expected=$3 out
  shift 3
  out=$(cd examples/firmware && timeout 60 cargo run -q --release "$@" 2>&1 | tail -n "$lines")
  echo "$name: $out"
  [ "$out" = "$expected" ] || { echo "$name said '$out', the host expects '$expected'" >&2; return 1; }
}
on_qemu "Cortex-M4 (MPS2-AN386)" 1 "$want" &
m4=$!
on_qemu "Cortex-M0 (micro:bit, f32 in soft float)" 1 "$want" --target thumbv6m-none-eabi
wait $m4
on_qemu "Cortex-M0, fixed point" 2 "$(echo "$expect" | head -n 2)" --target thumbv6m-none-eabi --bin fixed &
fixed=$!
on_qemu "Cortex-M0, small" 1 "$(echo "$expect" | tail -n 1)" --target thumbv6m-none-eabi --bin small
wait $fixed

step "the link under faults: 10 seeds on each MCU, idle and beside two busy loops"
# Issue 25's matrix, alone on the machine: the onboard demo through the
# byte-fault proxy (1 % of the bytes flipped, 1 % dropped, 1 % doubled each
# way, a 300 ms stall) to either QEMU board and to `servoease sim`, ten
# seeds each; every run must exit 0 with every tick equal to the plan and
# its trace within the limits (the test's assertions). Some 6 minutes.
faults() {
  SERVOEASE_BIN="$PWD/target/debug/servoease" SERVOEASE_FAULTS="0.01,0.01,0.01,300,10,$1" \
    cargo test -q -p servoease-e2e --test onboard measure_the_link_under_byte_faults -- --ignored --nocapture 2>&1 \
    | grep -E '^(seed|proxy|0\.01)|panicked'
}
for mcu in m4f m0 sim; do faults "$mcu"; done
busy=()
for _ in 1 2; do sh -c 'while :; do :; done' & busy+=($!); done
trap 'kill "${busy[@]}" 2>/dev/null; rm -rf "$logs"' EXIT
for mcu in m4f m0 sim; do faults "$mcu"; done
kill "${busy[@]}"
trap 'rm -rf "$logs"' EXIT

step "no soft-float routine in the fixed-point firmwares (nm)"
for elf in examples/firmware/target/thumbv6m-none-eabi/release/{fixed,small,onboard}; do
  # The compiler-builtins names for float arithmetic, comparison and
  # conversion (ARM EABI and generic), e.g. __aeabi_fadd, __addsf3, __floatsisf.
  float=$(arm-none-eabi-nm "$elf" | awk '{ print $NF }' \
    | grep -E 'compiler_builtins5float|^__aeabi_[fd]|^__aeabi_[ifu]*2[fd]|[sdt]f[23]$|^__(fix|float)[a-z]*[sdt]f|^__(eq|ne|lt|le|gt|ge|un|cmp)[sdt]f2$' || true)
  [ -z "$float" ] || { echo "soft-float routines in $elf: $float" >&2; exit 1; }
  arm-none-eabi-nm "$elf" | grep -c ' [tT] ' | xargs printf "$elf: %s functions, none of them soft-float\n"
done

step "the published crates package cleanly (cargo package, servoease and servoease-cli)"
cargo package -q --workspace --exclude servoease-e2e --no-verify

step "installed like any Rust CLI: cargo install --path host-cli"
root=$(mktemp -d)
cargo install -q --locked --debug --path host-cli --root "$root" --target-dir target
"$root/bin/servoease" --version
"$root/bin/servoease" completions bash | grep -q "complete -F _servoease"
rm -rf "$root"

step "all checks passed"
echo "tests: $summary; python: $pysummary; ros: $rossummary"
