#!/usr/bin/env bash
# Every test, on a fresh machine: sets up what it needs, then runs the lot.
#   scripts/test.sh
# Set SERVOEASE_SKIP_QEMU=1 to skip the firmware run under QEMU (the firmware
# is still built and linked), PROPTEST_RNG_SEED=N for other property-test
# inputs.
set -euo pipefail
cd "$(dirname "$0")/.."
# The property tests draw from one fixed seed here, so that a run on a clean
# clone is the run that was checked; set PROPTEST_RNG_SEED to another number
# (or run `cargo test` directly) to explore new inputs.
export PROPTEST_RNG_SEED="${PROPTEST_RNG_SEED:-20261217}"

step() { printf '\n==> %s\n' "$*"; }
# apt_install PACKAGE...: from Debian's archive, as root or through sudo.
apt_install() {
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "$@"
}

step "toolchain: thumb targets, rustfmt, clippy"
rustup target add thumbv6m-none-eabi thumbv7em-none-eabihf
rustup component add rustfmt clippy

if [ "${SERVOEASE_SKIP_QEMU:-0}" != 1 ] && ! command -v qemu-system-arm >/dev/null; then
  step "apt: qemu-system-arm (runs the firmware example)"
  apt_install qemu-system-arm
fi

if [ ! -e /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then
  step "apt: fonts-dejavu-core (labels in plots; the plot tests need it)"
  apt_install fonts-dejavu-core
fi

if ! command -v tmux >/dev/null; then
  step "apt: tmux (the jog UI is tested in a real terminal)"
  apt_install tmux
fi

if ! python3 -m venv --help >/dev/null 2>&1; then
  step "apt: python3-venv (the vendors' SDKs run in a virtual environment)"
  apt_install python3-venv
fi
step "python: the vendors' SDKs from PyPI into target/sdk-venv (tests/sdk/requirements.txt)"
scripts/sdk-venv.sh

step "cargo fmt --check"
cargo fmt --all --check
(cd examples/firmware && cargo fmt --check)
(cd examples/firmware-rp2040 && cargo fmt --check)
(cd core/fuzz && cargo fmt --check)

step "cargo clippy --workspace --all-targets -- -D warnings (and with the core's fixed feature)"
cargo clippy --workspace --all-targets -- -D warnings
cargo clippy --workspace --all-targets --all-features -- -D warnings

step "cargo test --workspace --all-features (the core's fixed-point path included)"
log=$(mktemp)
cargo test --workspace --all-features 2>&1 | tee "$log"
# One closing line for the whole run (cargo prints one per test binary).
summary=$(awk '/^test result:/ { p += $4; f += $6 } END { printf "%d passed, %d failed", p, f }' "$log")
rm -f "$log"

step "core for the thumb targets"
cargo build -p servoease --release --target thumbv6m-none-eabi
cargo build -p servoease --release --target thumbv7em-none-eabihf
cargo build -p servoease --release --features fixed --target thumbv6m-none-eabi
cargo build -p servoease --release --features fixed,defmt --target thumbv6m-none-eabi
cargo build -p servoease --release --features defmt --target thumbv7em-none-eabihf

step "firmware link check (no_std, no_main, thumbv7em-none-eabihf and thumbv6m-none-eabi)"
(cd examples/firmware && cargo clippy --release -- -D warnings && cargo build --release)
(cd examples/firmware && cargo clippy --release --target thumbv6m-none-eabi -- -D warnings \
  && cargo build --release --target thumbv6m-none-eabi)

step "firmware for a real board, built not run (Raspberry Pi Pico: rp2040-hal, the onboard executor)"
(cd examples/firmware-rp2040 && cargo clippy --release -- -D warnings && cargo build --release)

if [ "${SERVOEASE_SKIP_QEMU:-0}" != 1 ]; then
  step "firmware under QEMU (Cortex-M4, MPS2-AN386)"
  out=$(cd examples/firmware && timeout 60 cargo run --release 2>&1 | tail -n 1)
  echo "$out"
  # The firmware prints its sample count and end position; compare with the
  # plan the host computes for the same move.
  want=$(cargo run -q -p servoease --example firmware_expect)
  [ "$out" = "$want" ] || { echo "firmware said '$out', host expects '$want'" >&2; exit 1; }

  step "firmware under QEMU (Cortex-M0, micro:bit: f32 in soft-float, 16 KiB of RAM)"
  out=$(cd examples/firmware && timeout 60 cargo run --release --target thumbv6m-none-eabi 2>&1 | tail -n 1)
  echo "$out"
  [ "$out" = "$want" ] || { echo "Cortex-M0 firmware said '$out', host expects '$want'" >&2; exit 1; }

  step "fixed-point firmware under QEMU (Cortex-M0): the host's bits, no soft-float routine"
  # Two lines: the move evaluated on the MCU, and the plans build.rs made
  # on this host and wrote into the firmware as integers.
  out=$(cd examples/firmware && timeout 60 cargo run --release --target thumbv6m-none-eabi --bin fixed 2>&1 | tail -n 2)
  echo "$out"
  expect=$(cargo run -q -p servoease --features fixed --example fixed_expect)
  want=$(echo "$expect" | head -n 2)
  [ "$out" = "$want" ] || { echo "fixed firmware said '$out', host expects '$want'" >&2; exit 1; }
  # One kind of move, the table lookup and one codec: the size goal's firmware.
  out=$(cd examples/firmware && timeout 60 cargo run --release --target thumbv6m-none-eabi --bin small 2>&1 | tail -n 1)
  echo "$out"
  want=$(echo "$expect" | tail -n 1)
  [ "$out" = "$want" ] || { echo "small firmware said '$out', host expects '$want'" >&2; exit 1; }
fi

step "no soft-float routine in the fixed-point firmwares (nm)"
command -v arm-none-eabi-nm >/dev/null || apt_install binutils-arm-none-eabi
(cd examples/firmware && cargo build -q --release --target thumbv6m-none-eabi --bin fixed --bin small --bin onboard)
for elf in examples/firmware/target/thumbv6m-none-eabi/release/{fixed,small,onboard}; do
  # The compiler-builtins names for float arithmetic, comparison and
  # conversion (ARM EABI and generic), e.g. __aeabi_fadd, __addsf3, __floatsisf.
  float=$(arm-none-eabi-nm "$elf" | awk '{ print $NF }' \
    | grep -E 'compiler_builtins5float|^__aeabi_[fd]|^__aeabi_[ifu]*2[fd]|[sdt]f[23]$|^__(fix|float)[a-z]*[sdt]f|^__(eq|ne|lt|le|gt|ge|un|cmp)[sdt]f2$' || true)
  [ -z "$float" ] || { echo "soft-float routines in $elf: $float" >&2; exit 1; }
  arm-none-eabi-nm "$elf" | grep -c ' [tT] ' | xargs printf "$elf: %s functions, none of them soft-float\n"
done

step "Windows and macOS: clippy for both, the Windows binary under wine (scripts/windows-macos.sh)"
if ! command -v x86_64-w64-mingw32-gcc >/dev/null || [ ! -x /usr/lib/wine/wine64 ]; then
  apt_install gcc-mingw-w64-x86-64 wine64
fi
scripts/windows-macos.sh

step "installed like any Rust CLI: cargo install --path host-cli"
root=$(mktemp -d)
cargo install -q --locked --debug --path host-cli --root "$root" --target-dir target
"$root/bin/servoease" --version
"$root/bin/servoease" completions bash | grep -q "complete -F _servoease"
rm -rf "$root"

step "cargo doc (warnings denied)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --all-features

step "all checks passed"
echo "tests: $summary"
