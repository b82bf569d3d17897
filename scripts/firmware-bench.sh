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
rustup target add thumbv7em-none-eabihf thumbv6m-none-eabi >/dev/null
plugin=$("$tools/qemu-insn-count/build.sh" target/insn_count.so)
mkdir -p target
# The regions of examples/firmware/src/main.rs `bench`, in order.
names="piecewise-sine|trapezoid-plan|slerp|table-lookup-256|encode-maestro-6|sync3-eval|sine|const-accel|trapezoid-eval|calibrate-6"
# measure TARGET SHORT QEMU-MACHINE-ARGS: size and instructions per operation.
measure() {
  local target=$1 short=$2; shift 2
  (cd examples/firmware && cargo build --release -q --target "$target")
  local elf=examples/firmware/target/$target/release/servoease-firmware
  echo "== $target: size (bytes; text = flash code, data + bss = RAM)"
  arm-none-eabi-size "$elf"
  arm-none-eabi-size "$elf" | awk -v t="$short" 'NR == 2 { printf "size %s text=%d data=%d bss=%d\n", t, $1, $2, $3 }'
  local start end
  start=$(arm-none-eabi-nm "$elf" | awk '/ bench_start$/{print "0x"$1}')
  end=$(arm-none-eabi-nm "$elf" | awk '/ bench_end$/{print "0x"$1}')
  echo "== $target: instructions per operation (each region runs it 100 times)"
  qemu-system-arm "$@" -nographic -semihosting-config enable=on,target=native \
    -plugin "$plugin,start=$start,end=$end" -kernel "$elf" 2>&1 >/dev/null \
    | awk -v names="$names" -v t="$short" '
        BEGIN { n = split(names, label, "|") }
        /region #/ { k++; gsub(":", "", $3); printf "insns %s f32 %s %.1f\n", t, label[k], $4 / 100 }
        /total/ { print }'
}
measure thumbv7em-none-eabihf thumbv7em -cpu cortex-m4 -machine mps2-an386
# The Cortex-M0 has no FPU: every f32 operation here is a soft-float call.
measure thumbv6m-none-eabi thumbv6m -machine microbit -monitor none
