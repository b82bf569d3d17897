"""The `.pyi` stub says what the compiled module has (mypy's stubtest
compares them), and the package type-checks strictly against it."""

import shutil
import subprocess
import sys

import pytest


def run(*args: str) -> subprocess.CompletedProcess:
    if shutil.which("mypy") is None and subprocess.run([sys.executable, "-c", "import mypy"]).returncode:
        pytest.fail("mypy is not installed here: pip install mypy (it is in the test extras)")
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=300)


def test_the_stub_matches_the_compiled_module():
    out = run("mypy.stubtest", "--ignore-disjoint-bases", "servoease._servoease")
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_package_type_checks_strictly():
    out = run("mypy", "--strict", "-p", "servoease")
    assert out.returncode == 0, out.stdout + out.stderr
