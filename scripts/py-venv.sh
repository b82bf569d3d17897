#!/usr/bin/env bash
# The Python package (python/) built and installed into a virtual
# environment at target/py-venv, with its test tools
# (python/requirements-test.txt) and, for the README's dynamixel-sdk
# example, the vendors' SDKs (tests/sdk/requirements.txt), all from PyPI.
# The extension builds with maturin into target/ (the workspace's own
# folder: its dependencies are the tool's, already built there), in the
# dev profile unless PY_PROFILE=release (the benchmarks).
#   scripts/py-venv.sh
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/py-venv
stamp="$venv/requirements.txt"
if ! { [ -x "$venv/bin/python" ] && cat python/requirements-test.txt tests/sdk/requirements.txt | cmp -s - "$stamp"; }; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r python/requirements-test.txt
  # PyQt6 comes with pylx16a's dependencies and is not needed here.
  "$venv/bin/pip" install -q --disable-pip-version-check -r tests/sdk/requirements.txt --no-deps
  cat python/requirements-test.txt tests/sdk/requirements.txt >"$stamp"
fi
# `pip install ./python`, as the README says (maturin comes into a
# build environment of its own, from pyproject.toml), into the
# workspace's target folder.
CARGO_TARGET_DIR="$PWD/target" MATURIN_PEP517_ARGS="--profile ${PY_PROFILE:-dev}" \
  "$venv/bin/pip" install -q --disable-pip-version-check --force-reinstall --no-deps ./python
