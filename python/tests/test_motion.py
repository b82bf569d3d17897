"""Motion files from Python: the same plan as `servoease plan`, the same
errors, and a stream to the simulated controllers."""

import csv
import io

import numpy as np
import pytest
from conftest import EXAMPLES, run_cli

import servoease as se


@pytest.mark.parametrize("example", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_plan_equals_the_clis_plan_for_every_example(example):
    path = EXAMPLES / example
    m = se.Motion(path)
    # The hour-long example at 2 Hz (7200 rows, not 180 000): the same
    # file, planned and sampled by the same code.
    rate = m.rate if m.duration * m.rate <= 200_000 else 2.0
    out = run_cli("plan", str(path), "--derivatives", "--rate", repr(rate))
    assert out.returncode == 0, out.stderr
    rows = list(csv.reader(io.StringIO(out.stdout)))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    plan = m.plan(rate)
    n = len(m.axes)
    assert header == ["t", *m.axes, *(f"{a}_vel" for a in m.axes), *(f"{a}_acc" for a in m.axes)]
    assert len(plan) == len(body)
    # The CLI prints the shortest decimal that reads back: exact equality.
    np.testing.assert_array_equal(plan.t, body[:, 0])
    np.testing.assert_array_equal(plan.position, body[:, 1 : 1 + n])
    np.testing.assert_array_equal(plan.velocity, body[:, 1 + n : 1 + 2 * n])
    np.testing.assert_array_equal(plan.acceleration, body[:, 1 + 2 * n :])


def test_a_bad_motion_file_raises_the_clis_message_with_its_place(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        'rate_hz = 50\n[controller]\nprotocol = "maestro"\n'
        '[[axis]]\nname = "pan"\nchannel = 0\nmin = -90.0\nmax = 90.0\nmax_velocity = -5.0\n'
        "[[move]]\nto = { pan = 10.0 }\n"
    )
    cli = run_cli("plan", str(f))
    assert cli.returncode == 2
    with pytest.raises(se.MotionFileError) as e:
        se.Motion(f)
    assert isinstance(e.value, ValueError)
    assert str(e.value) in cli.stderr
    assert (e.value.line, e.value.key) == (9, "axis[0].max_velocity")
    assert e.value.file == str(f) and "positive" in e.value.reason
    with pytest.raises(se.MotionFileError, match="cannot read"):
        se.Motion(tmp_path / "missing.toml")


SHORT = """rate_hz = 50
[controller]
protocol = "dynamixel"
baud = 1000000
[[axis]]
name = "base"
channel = 1
min = -180.0
max = 180.0
max_velocity = 180.0
max_acceleration = 720.0
[[move]]
to = { base = 30.0 }
"""


def test_stream_to_the_simulator_sends_every_planned_frame(tmp_path, no_leaks):
    m = se.Motion.from_toml(SHORT)
    log = tmp_path / "log.csv"
    s = m.stream(sim=True, verify=True, log=log)
    assert not s.interrupted
    # The approach from where the servo stood comes first, then the plan.
    assert s.frames == len(m.plan())
    assert "sent" in str(s) and s.lateness_p99 < 0.1
    assert log.read_text().count("\n") > len(m.plan())


def test_stream_options_are_checked_before_anything_opens(tmp_path):
    m = se.Motion.from_toml(SHORT)
    with pytest.raises(se.PlanError, match="give port=PATH"):
        m.stream()
    with pytest.raises(se.PlanError, match="not several"):
        m.stream(sim=True, port="/dev/null")
    with pytest.raises(se.PlanError, match="on_stop=\"later\""):
        m.stream(sim=True, on_stop="later")
    with pytest.raises(se.PlanError, match="rate=0"):
        m.stream(sim=True, rate=0)
    with pytest.raises(se.LinkError, match="/nonexistent/port"):
        m.stream(port="/nonexistent/port")
