#!/usr/bin/env bash
# The onboard demo on a fresh machine: installs what it needs (the thumb
# targets, qemu-system-arm), then streams examples/motions/onboard.toml to
# the onboard firmware under QEMU.
#   scripts/onboard-demo.sh          # the Cortex-M4F, f32
#   scripts/onboard-demo.sh m0       # the Cortex-M0, fixed point
set -euo pipefail
cd "$(dirname "$0")/.."
rustup target add thumbv6m-none-eabi thumbv7em-none-eabihf >/dev/null
if ! command -v qemu-system-arm >/dev/null; then
  if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq qemu-system-arm
fi
exec cargo run --release -q -p servoease-cli -- stream examples/motions/onboard.toml --qemu "${1:-m4f}"
