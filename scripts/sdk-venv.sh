#!/usr/bin/env bash
# The vendors' Python SDKs (tests/sdk/requirements.txt, from PyPI) in a
# virtual environment at target/sdk-venv, for tests/tests/vendor_sdks.rs.
# Does nothing when it is already there with those versions.
#   scripts/sdk-venv.sh
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/sdk-venv
req=tests/sdk/requirements.txt
if [ -x "$venv/bin/python" ] && cmp -s "$req" "$venv/requirements.txt"; then
  exit 0
fi
python3 -m venv "$venv"
# PyQt6 comes with pylx16a's dependencies and is not needed here.
"$venv/bin/pip" install -q --disable-pip-version-check -r "$req" --no-deps
cp "$req" "$venv/requirements.txt"
