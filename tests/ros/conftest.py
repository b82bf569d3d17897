"""A ROS 2 node's peer, played with eclipse-zenoh and rosbags: the node
under test is `servoease ros` on loopback (it listens, the test
connects), on the simulated controllers."""

import csv
import os
import pathlib
import socket
import subprocess
import sys
import time

import pytest
import zenoh

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import rostypes  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
TYPES = rostypes.typestore()


def servoease_bin() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("SERVOEASE_BIN", ROOT / "target" / "debug" / "servoease"))
    if not path.is_file():
        pytest.fail(f"{path}: no servoease binary; run `cargo build -p servoease-cli --features ros2` (or set SERVOEASE_BIN)")
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Node:
    """`servoease ros FILE --sim --listen tcp/127.0.0.1:PORT …`, and a
    Zenoh session connected to it."""

    def __init__(self, tmp_path, motion, *extra, port=None):
        """`port`: the node's endpoint comes from its own config (`extra`),
        on this port; else it is told to listen on a free one."""
        self.port = port or free_port()
        self.record = tmp_path / "record.csv"
        self.stderr_path = tmp_path / "node.err"
        endpoint = [] if port else ["--listen", f"tcp/127.0.0.1:{self.port}", "--connect", f"tcp/127.0.0.1:{self.port}"]
        args = [str(servoease_bin()), "ros", str(motion), "--sim", "--sim-record", str(self.record), *endpoint, *extra]
        self.err = open(self.stderr_path, "w")
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self.err)
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{self.port}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", "[]")
        deadline = time.monotonic() + 20
        self.session = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                pytest.fail(f"the node exited ({self.proc.returncode}): {self.stderr()}")
            try:
                self.session = zenoh.open(conf)
                if self.tokens():
                    break
                self.session.close()
                self.session = None
            except zenoh.ZError:
                self.session = None
            time.sleep(0.1)
        if self.session is None:
            self.stop()
            pytest.fail(f"no Zenoh session with the node on {self.port}: {self.stderr()}")

    def tokens(self):
        return [str(r.ok.key_expr) for r in self.session.liveliness().get("@ros2_lv/**", timeout=2.0) if r.ok]

    def stderr(self):
        if not self.err.closed:
            self.err.flush()
        return self.stderr_path.read_text()

    def stop(self):
        if self.session is not None:
            self.session.close()
            self.session = None
        if self.proc.poll() is None:
            self.proc.send_signal(2)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if not self.err.closed:
            self.err.close()
        return self.proc.returncode

    def rows(self):
        with open(self.record) as f:
            return list(csv.DictReader(f))


@pytest.fixture
def node_factory(tmp_path):
    made = []

    def make(motion, *extra, port=None):
        n = Node(tmp_path, motion, *extra, port=port)
        made.append(n)
        return n

    yield make
    for n in made:
        n.stop()
