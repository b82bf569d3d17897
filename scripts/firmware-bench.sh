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
# The regions of examples/firmware/src/main.rs `bench` (f32) and of
# src/bin/fixed.rs `bench` (I16F16), in order.
f32_names="piecewise-sine|trapezoid-plan|slerp|table-lookup-256|encode-maestro-6|sync3-eval|sine|const-accel|trapezoid-eval|calibrate-6|onboard-tick-6|onboard-coast-6|onboard-still-6|onboard-segment-6|tracker-tick-6|tracker-replan-6"
fixed_names="piecewise-sine|sine|const-accel|eased3-eval|calibrate-and-encode-maestro-6|trapezoid-eval|sync3-eval|table-lookup-256|keyed5-eval|mul-fixed-crate|mul-core|onboard-tick-6|onboard-coast-6|onboard-still-6|onboard-segment-6"
# measure TARGET SHORT BIN TYPE NAMES QEMU-MACHINE-ARGS: size and
# instructions per operation.
measure() {
  local target=$1 short=$2 bin=$3 type=$4 names=$5; shift 5
  (cd examples/firmware && cargo build --release -q --target "$target" --bin "$bin")
  local elf=examples/firmware/target/$target/release/$bin
  echo "== $target $bin: size (bytes; text = flash code, data + bss = RAM)"
  arm-none-eabi-size "$elf"
  arm-none-eabi-size "$elf" | awk -v t="$short" -v b="$bin" 'NR == 2 { printf "size %s text=%d data=%d bss=%d bin=%s\n", t, $1, $2, $3, b }'
  local start end
  start=$(arm-none-eabi-nm "$elf" | awk '/ bench_start$/{print "0x"$1}')
  end=$(arm-none-eabi-nm "$elf" | awk '/ bench_end$/{print "0x"$1}')
  echo "== $target $bin: instructions per operation (each region runs it 100 times)"
  qemu-system-arm "$@" -nographic -semihosting-config enable=on,target=native \
    -plugin "$plugin,start=$start,end=$end" -kernel "$elf" 2>&1 >/dev/null \
    | awk -v names="$names" -v t="$short" -v ty="$type" '
        BEGIN { n = split(names, label, "|") }
        /region #/ { k++; gsub(":", "", $3); printf "insns %s %s %s %.1f\n", t, ty, label[k], $4 / 100 }
        /total/ { print }'
}
m4="-cpu cortex-m4 -machine mps2-an386"
m0="-machine microbit -monitor none"
measure thumbv7em-none-eabihf thumbv7em servoease-firmware f32 "$f32_names" $m4
# The Cortex-M0 has no FPU: every f32 operation here is a soft-float call.
measure thumbv6m-none-eabi thumbv6m servoease-firmware f32 "$f32_names" $m0
# The fixed-point path: integer instructions only.
measure thumbv6m-none-eabi thumbv6m fixed i16f16 "$fixed_names" $m0
measure thumbv7em-none-eabihf thumbv7em fixed i16f16 "$fixed_names" $m4
# The onboard firmware (the link's MCU) on both boards.
for t in thumbv7em-none-eabihf:thumbv7em thumbv6m-none-eabi:thumbv6m; do
  (cd examples/firmware && cargo build --release -q --target "${t%%:*}" --bin onboard)
  arm-none-eabi-size "examples/firmware/target/${t%%:*}/release/onboard" \
    | awk -v s="${t##*:}" 'NR == 2 { printf "size %s text=%d data=%d bss=%d bin=onboard\n", s, $1, $2, $3 }'
done
# One kind of move, the table lookup and one codec: the size goal.
(cd examples/firmware && cargo build --release -q --target thumbv6m-none-eabi --bin small)
arm-none-eabi-size examples/firmware/target/thumbv6m-none-eabi/release/small \
  | awk 'NR == 2 { printf "size thumbv6m text=%d data=%d bss=%d bin=small\n", $1, $2, $3 }'
