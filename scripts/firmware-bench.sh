#!/usr/bin/env bash
# Flash/RAM size of the firmware example and exact instruction counts of
# core operations on an emulated Cortex-M4 (QEMU mps2-an386 with the
# instruction-counting plugin from ../shared/tools/qemu-insn-count).
#   scripts/firmware-bench.sh
# Figures go to BENCHMARKS.md. Needs qemu-system-arm, binutils-arm-none-eabi
# (installed here if missing) and gcc.
set -euo pipefail
cd "$(dirname "$0")/.."
tools=${SERVOEASE_TOOLS:-../shared/tools}
if ! command -v arm-none-eabi-size >/dev/null || ! command -v qemu-system-arm >/dev/null; then
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq qemu-system-arm binutils-arm-none-eabi
fi
rustup target add thumbv7em-none-eabihf >/dev/null
(cd examples/firmware && cargo build --release -q)
elf=examples/firmware/target/thumbv7em-none-eabihf/release/servoease-firmware
mkdir -p target
plugin=$("$tools/qemu-insn-count/build.sh" target/insn_count.so)
echo "== size (bytes; text = flash code, data + bss = RAM)"
arm-none-eabi-size "$elf"
start=$(arm-none-eabi-nm "$elf" | awk '/ bench_start$/{print "0x"$1}')
end=$(arm-none-eabi-nm "$elf" | awk '/ bench_end$/{print "0x"$1}')
echo "== instructions per operation (each region runs it 100 times)"
qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
  -semihosting-config enable=on,target=native \
  -plugin "$plugin,start=$start,end=$end" -kernel "$elf" 2>&1 >/dev/null \
  | awk -v names="piecewise-sine eval (f32)|time-optimal trapezoid plan (f32)|slerp (f32)|U(s) lookup, 256 entries (f32)|Maestro 6-channel frame encode|3-axis synchronized move eval (f32)" '
      BEGIN { n = split(names, label, "|") }
      /region #/ { k++; gsub(":", "", $3); printf "%-40s %8.1f insns\n", label[k], $4 / 100 }
      /total/ { print }'
