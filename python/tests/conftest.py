"""Shared helpers: the repository's paths, the tool's binary, and what the
process holds (threads, pseudo-terminals) for the leak checks."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "motions"
CALIBRATION = ROOT / "examples" / "lerobot" / "so101_follower.json"


def servoease_bin() -> pathlib.Path:
    """The CLI the package is compared with: $SERVOEASE_BIN, else the
    workspace's debug build. Missing: the test fails saying so."""
    path = pathlib.Path(os.environ.get("SERVOEASE_BIN", ROOT / "target" / "debug" / "servoease"))
    if not path.is_file():
        pytest.fail(f"{path}: no servoease binary to compare with; run `cargo build -p servoease-cli` (or set SERVOEASE_BIN)")
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(servoease_bin()), *args], capture_output=True, text=True, timeout=120)


def threads() -> int:
    """OS threads of this process (Rust's included, which Python's
    threading module does not see)."""
    return len(os.listdir("/proc/self/task"))


def open_ttys() -> list:
    """This process's open file descriptors on pseudo-terminals."""
    out = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("/dev/pts/") or target == "/dev/ptmx":
            out.append(target)
    return out


@pytest.fixture
def no_leaks():
    """Fails a test that leaves a thread or a pseudo-terminal behind."""
    before_threads, before_ttys = threads(), sorted(open_ttys())
    yield
    import time

    # A thread that is joined may take a moment to leave /proc.
    for _ in range(100):
        if threads() <= before_threads:
            break
        time.sleep(0.01)
    assert threads() <= before_threads, f"{threads() - before_threads} threads left behind"
    assert sorted(open_ttys()) == before_ttys, f"pseudo-terminals left open: {open_ttys()}"


def quiet(sim, for_s: float = 0.05, at_most_s: float = 2.0) -> list:
    """The simulator's record once nothing new has come for `for_s`: it
    reads what a client wrote at its own pace."""
    import time

    rec, since, start = sim.record(), time.monotonic(), time.monotonic()
    while time.monotonic() - since < for_s and time.monotonic() - start < at_most_s:
        time.sleep(0.005)
        now = sim.record()
        if len(now) != len(rec):
            rec, since = now, time.monotonic()
    return rec
