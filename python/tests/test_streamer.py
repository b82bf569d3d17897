"""The background streamer: a 30 Hz action stream with jumps, as the
simulated servos received it, within every axis's limits; feed hold;
stop; a vanishing port; nothing left behind."""

import time

import numpy as np
import pytest

import servoease as se
from conftest import quiet

RATE = 100.0
AXES = {
    # name: (id, min, max, out_min, out_max, v, a)
    "pan": (1, -90.0, 90.0, 1024, 3072, 180.0, 720.0),
    "tilt": (2, -45.0, 45.0, 1536, 2560, 90.0, 360.0),
}


def arm_file(tmp_path, jerk=None):
    text = f"rate_hz = {RATE}\n[controller]\nprotocol = \"feetech\"\nbaud = 1000000\n"
    for name, (i, lo, hi, olo, ohi, v, a) in AXES.items():
        text += (
            f"[[axis]]\nname = \"{name}\"\nchannel = {i}\nmin = {lo}\nmax = {hi}\n"
            f"out_min = {olo}\nout_max = {ohi}\nhome = 0.0\nmax_velocity = {v}\nmax_acceleration = {a}\n"
        )
        if jerk:
            text += f"max_jerk = {jerk}\n"
    f = tmp_path / "arm.toml"
    f.write_text(text)
    return f


def received(sim, name):
    """Servo `name`'s goal positions, back in axis units, one per tick."""
    i, lo, hi, olo, ohi, _, _ = AXES[name]
    quiet(sim)
    _, ticks = sim.goal_positions(i)
    return lo + (ticks - olo) * (hi - lo) / (ohi - olo), (hi - lo) / (ohi - olo)


def test_a_30hz_stream_with_jumps_reaches_the_servos_within_each_axis_limits(tmp_path, no_leaks):
    rng = np.random.default_rng(30)
    with se.Simulator("feetech", ids=[1, 2], baud=1_000_000) as sim:
        with se.Streamer(arm_file(tmp_path), port=sim.port, verify=True) as s:
            for k in range(60):
                # Every 10th action jumps across the range; the rest jitter.
                if k % 10 == 0:
                    pan, tilt = rng.uniform(-90, 90), rng.uniform(-45, 45)
                s.set_target({"pan": pan + rng.normal(0, 2), "tilt": tilt + rng.normal(0, 1)})
                time.sleep(1 / 30)
            assert s.wait_settled(10.0)
            last = s.position.copy()
        summary = s.summary
        assert summary.targets == 60 and summary.lateness_p99 < 0.1
        for k, name in enumerate(AXES):
            _, lo, hi, _, _, v, a = AXES[name]
            pos, q = received(sim, name)
            dt = 1 / RATE
            assert len(pos) >= summary.frames
            assert np.all(pos >= lo - q) and np.all(pos <= hi + q)
            # Each goal is rounded to the nearest step (±q/2): a difference
            # is off by at most q, a second difference over w ticks by 4q.
            steps = np.abs(np.diff(pos))
            assert np.max(steps) <= v * dt + q + 1e-9, (name, np.max(steps) / dt)
            w = 5
            second = np.abs(pos[2 * w :] - 2 * pos[w:-w] + pos[: -2 * w]) / (w * dt) ** 2
            assert np.max(second) <= a + 4 * q / (w * dt) ** 2 + 1e-9, (name, np.max(second))
            # It moved: the jumps were followed, not filtered away.
            assert np.ptp(pos) > (hi - lo) / 4
            assert pos[-1] == pytest.approx(last[k], abs=q)


def test_feed_hold_rests_the_axes_and_resume_takes_the_latest_target(tmp_path, no_leaks):
    with se.Simulator("feetech", ids=[1, 2], baud=1_000_000) as sim:
        with se.Streamer(arm_file(tmp_path, jerk=5000.0), port=sim.port) as s:
            s.set_target({"pan": 80.0})
            time.sleep(0.15)
            s.hold()
            assert s.held
            s.set_target({"pan": -80.0})
            assert s.wait_settled(5.0)
            held_at = s.position[0]
            assert np.all(s.velocity == 0.0)
            # Stopped on the way, within its limits: short of either target.
            assert -80.0 < held_at < 80.0
            time.sleep(0.2)
            assert s.position[0] == held_at
            s.resume()
            assert s.wait_settled(5.0)
            assert s.position[0] == pytest.approx(-80.0)
        pos, q = received(sim, "pan")
        assert np.max(np.abs(np.diff(pos))) <= 180.0 / RATE + q + 1e-9


def test_stop_brakes_to_rest_then_runs_the_on_stop_action(tmp_path, no_leaks):
    with se.Simulator("feetech", ids=[1, 2], baud=1_000_000) as sim:
        s = se.Streamer(arm_file(tmp_path), port=sim.port, on_stop="off")
        s.set_target({"pan": 90.0, "tilt": 45.0})
        time.sleep(0.2)
        summary = s.stop()
        assert summary.interrupted and "off" in summary.on_stop
        assert s.stop() is summary or str(s.stop()) == str(summary)
        assert not s.running
        torque = [r for r in quiet(sim) if r["command"] == "torque_enable"]
        assert torque[-1]["value"] == "0", torque
        pos, q = received(sim, "pan")
        assert pos[-1] < 90.0 - q, "it stopped short, braking, not at the target"
        with pytest.raises(se.LinkError, match="ended"):
            s.set_target({"pan": 0.0})


def test_a_port_that_vanishes_ends_the_stream_with_a_link_error(tmp_path, no_leaks):
    sim = se.Simulator("feetech", ids=[1, 2], baud=1_000_000)
    s = se.Streamer(arm_file(tmp_path), port=sim.port, verify=True)
    s.set_target({"pan": 45.0})
    time.sleep(0.1)
    sim.close()
    with pytest.raises(se.LinkError) as e:
        for _ in range(300):
            s.set_target({"pan": -45.0})
            time.sleep(0.01)
        s.close()
    assert isinstance(e.value, OSError)
    assert "/dev/pts/" in str(e.value) or "port" in str(e.value)
    del s


def test_bad_targets_are_refused_at_once(tmp_path, no_leaks):
    with se.Simulator("feetech", ids=[1, 2], baud=1_000_000) as sim:
        with se.Streamer(arm_file(tmp_path), port=sim.port) as s:
            with pytest.raises(se.PlanError, match="unknown axis \"elbow\".*pan, tilt"):
                s.set_target({"elbow": 1.0})
            with pytest.raises(se.PlanError, match="not a finite number"):
                s.set_target({"pan": float("nan")})
            with pytest.raises(se.PlanError, match="1 values for 2 axes"):
                s.set_target([1.0])
            with pytest.raises(se.PlanError, match="velocity names \"tilt\""):
                s.set_target({"pan": 1.0}, velocity={"tilt": 1.0})
            s.set_target([10.0, 5.0])
            assert s.wait_settled(5.0)
            np.testing.assert_allclose(s.position, [10.0, 5.0])
    with pytest.raises(se.LinkError):
        se.Streamer(arm_file(tmp_path), port="/nonexistent/tty")
    with pytest.raises(se.PlanError, match="max_velocity and max_acceleration"):
        f = tmp_path / "slow.toml"
        f.write_text('rate_hz = 50\n[controller]\nprotocol = "feetech"\n[[axis]]\nname = "a"\nchannel = 1\nmin = 0.0\nmax = 1.0\n')
        se.Streamer(f, port="/dev/null")


def test_several_buses_at_once_by_controller_name(no_leaks):
    """The example's Dynamixel arm and Maestro head, each on its own
    simulated port, from one Streamer."""
    from conftest import EXAMPLES

    with se.Simulator("dynamixel", ids=[1, 2], baud=1_000_000) as arm, se.Simulator("maestro") as head:
        ports = {"arm": arm.port, "head": head.port}
        with se.Streamer(EXAMPLES / "arm-and-head.toml", ports=ports) as s:
            s.set_target({"shoulder": 45.0, "elbow": 90.0, "pan": -30.0, "tilt": 20.0})
            assert s.wait_settled(10.0)
        assert "arm" in str(s.summary) and "head" in str(s.summary)
        quiet(arm)
        quiet(head)
        # The file's calibrations: shoulder -90..90 on 1024..3072 ticks; pan
        # -90..90 on the Maestro's default 1000..2000 µs (quarter-µs units).
        assert arm.goal_positions(1)[1][-1] == round(1024 + (45 + 90) / 180 * 2048)
        assert head.goal_positions(0, "set_target")[1][-1] == round(4 * (1000 + (-30 + 90) / 180 * 1000))  # to the nearest quarter-µs
        with pytest.raises(se.PlanError, match="no port for controller \"head\" .*arm, head"):
            se.Streamer(EXAMPLES / "arm-and-head.toml", ports={"arm": arm.port})
        with pytest.raises(se.PlanError, match="\"legs\" is not a controller"):
            se.Streamer(EXAMPLES / "arm-and-head.toml", ports={**ports, "legs": arm.port})
        with pytest.raises(se.PlanError, match="port=: the file has 2 controllers"):
            se.Motion(EXAMPLES / "arm-and-head.toml").stream(port=arm.port)
