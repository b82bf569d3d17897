"""The LeRobot arm class: LeRobot's calibration format and normalization,
actions and observations on the simulated SO-101 and Koch buses."""

import json
import time

import numpy as np
import pytest
from conftest import CALIBRATION, quiet

import servoease as se
from servoease import lerobot
from servoease.lerobot import Arm, MotorCalibration, MotorNormMode

JOINTS = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper"]


def test_the_calibration_file_round_trips_in_lerobots_format(tmp_path):
    original = json.loads(CALIBRATION.read_text())
    cal = lerobot.load_calibration(CALIBRATION)
    assert list(cal) == JOINTS
    assert cal["gripper"] == MotorCalibration(6, 0, 1154, 2031, 3456)
    out = tmp_path / "again.json"
    lerobot.save_calibration(cal, out)
    # The same JSON, and the same text as LeRobot's draccus writes (indent 4).
    assert json.loads(out.read_text()) == original
    assert out.read_text().strip() == CALIBRATION.read_text().strip()
    assert lerobot.load_calibration(original) == cal


def test_a_bad_calibration_names_the_joint_and_key(tmp_path):
    bad = json.loads(CALIBRATION.read_text())
    del bad["elbow_flex"]["range_max"]
    with pytest.raises(se.PlanError, match="elbow_flex: missing range_max"):
        lerobot.load_calibration(bad)
    bad = json.loads(CALIBRATION.read_text())
    bad["gripper"]["range_min"] = bad["gripper"]["range_max"]
    with pytest.raises(ValueError, match="gripper: range_min and range_max are equal"):
        lerobot.load_calibration(bad)
    f = tmp_path / "broken.json"
    f.write_text("{\n  \"shoulder_pan\": ")
    with pytest.raises(se.PlanError, match="broken.json:2:.*not JSON"):
        lerobot.load_calibration(f)
    partial = json.loads(CALIBRATION.read_text())
    del partial["wrist_roll"]
    with pytest.raises(se.PlanError, match="no entry for wrist_roll"):
        Arm("/dev/null", calibration=partial)


def test_normalization_is_lerobots_closed_forms():
    c = MotorCalibration(1, 0, 0, 1000, 3000)
    flipped = MotorCalibration(1, 1, 0, 1000, 3000)
    M100, R100, DEG = MotorNormMode.RANGE_M100_100, MotorNormMode.RANGE_0_100, MotorNormMode.DEGREES
    # The range's ends and middle.
    assert lerobot.normalize(1000, c, M100) == -100 and lerobot.normalize(3000, c, M100) == 100
    assert lerobot.normalize(2000, c, M100) == 0 and lerobot.normalize(2500, c, R100) == 75
    # Bounded to the range; drive_mode mirrors (on a bus that applies it).
    assert lerobot.normalize(5000, c, M100) == 100
    assert lerobot.normalize(1500, flipped, M100) == 50
    assert lerobot.normalize(1500, flipped, M100, applies_drive_mode=False) == -50
    assert lerobot.normalize(1500, flipped, R100) == 75
    # Degrees: (value - mid) * 360 / (resolution - 1), not bounded.
    assert lerobot.normalize(2000 + 4095 / 4, c, DEG) == pytest.approx(90.0)
    assert lerobot.normalize(0, c, DEG) == pytest.approx(-2000 * 360 / 4095)
    # Back: truncated, as LeRobot's int().
    for mode in (M100, R100, DEG):
        for raw in (1000, 1234, 2000, 2999):
            assert abs(lerobot.unnormalize(lerobot.normalize(raw, c, mode), c, mode) - raw) <= 1
    assert lerobot.unnormalize(150.0, c, M100) == 3000


def settled_goal(sim, servo_id):
    """The last goal of a servo whose joint has come to rest (the stream
    goes on sending it every tick)."""
    _, v = sim.goal_positions(servo_id)
    assert len(v) > 10 and np.all(v[-5:] == v[-1]), v[-10:]
    return v[-1]


def test_send_action_moves_each_joint_to_lerobots_position_smoothly(no_leaks):
    cal = lerobot.load_calibration(CALIBRATION)
    with se.Simulator("feetech", ids=range(1, 7), baud=1_000_000) as sim:
        with Arm(sim.port, calibration=CALIBRATION, robot="so101") as arm:
            assert arm.is_connected
            obs = arm.get_observation()
            assert list(obs) == [f"{j}.pos" for j in JOINTS]
            # The simulated servos stand at 2048: what LeRobot would read.
            for j in JOINTS:
                mode = arm.norm_modes[j]
                assert obs[f"{j}.pos"] == pytest.approx(lerobot.normalize(2048, cal[j], mode), abs=1e-9)
            action = {f"{j}.pos": 20.0 for j in JOINTS if j != "gripper"}
            action["gripper.pos"] = 75.0
            action["other"] = "ignored, as LeRobot does"
            sent = arm.send_action(action)
            assert set(sent) == {f"{j}.pos" for j in JOINTS}
            # The joints arrive together (the tracker's time sync), then rest.
            assert arm._stream.wait_settled(5.0)
            time.sleep(0.1)
            for j in JOINTS:
                want = lerobot.unnormalize(sent[f"{j}.pos"], cal[j], arm.norm_modes[j])
                # LeRobot truncates, servoease rounds: one step apart at most.
                assert abs(settled_goal(sim, cal[j].id) - want) <= 1, j
            obs = arm.get_observation()
            assert obs["gripper.pos"] == pytest.approx(75.0, abs=0.1)
            assert obs["shoulder_pan.pos"] == pytest.approx(20.0, abs=0.2)
            with pytest.raises(se.PlanError, match="'knee.pos' is not a joint"):
                arm.send_action({"knee.pos": 1.0})
            with pytest.raises(se.PlanError, match="not a finite number"):
                arm.send_action({"gripper.pos": float("inf")})
        rec = quiet(sim)
        # The gripper at half torque before its first goal, as LeRobot sets it.
        limit = [r for r in rec if r["command"] == "torque_limit"]
        assert [(r["id"], r["value"]) for r in limit] == [(6, "500")]
        # Torque off on disconnect (LeRobot's disable_torque_on_disconnect).
        assert [r for r in rec if r["command"] == "torque_enable"][-1]["value"] == "0"
    with pytest.raises(se.LinkError, match="not connected"):
        arm.get_observation()


def test_a_30hz_policy_with_jumps_stays_within_each_joints_limits(no_leaks):
    cal = lerobot.load_calibration(CALIBRATION)
    rng = np.random.default_rng(101)
    with se.Simulator("feetech", ids=range(1, 7), baud=1_000_000) as sim:
        arm = Arm(sim.port, calibration=CALIBRATION, limits={"shoulder_pan": {"max_velocity": 90.0}})
        arm.connect()
        for k in range(45):
            if k % 15 == 0:
                target = {f"{j}.pos": rng.uniform(-60, 60) for j in JOINTS if j != "gripper"}
                target["gripper.pos"] = rng.uniform(0, 100)
            arm.send_action({key: v + rng.normal(0, 1.0) for key, v in target.items()})
            time.sleep(1 / 30)
        arm.disconnect()
        quiet(sim)
        for j in JOINTS:
            lo, hi, out_lo, out_hi = arm._range(j)
            _, ticks = sim.goal_positions(cal[j].id)
            pos = lo + (ticks - out_lo) * (hi - lo) / (out_hi - out_lo)
            q = abs((hi - lo) / (out_hi - out_lo))
            v = arm.limits[j]["max_velocity"]
            assert np.max(np.abs(np.diff(pos))) <= v / 100.0 + q + 1e-9, j
            assert np.ptp(pos) > 5.0, j


def test_koch_runs_on_dynamixel_with_its_own_models_and_modes(no_leaks):
    cal = json.loads(CALIBRATION.read_text())
    with se.Simulator("dynamixel", ids=range(1, 7), baud=1_000_000) as sim:
        arm = Arm(sim.port, calibration=cal, robot="koch")
        # LeRobot's Koch config: use_degrees False, so RANGE_M100_100.
        assert arm.norm_modes["elbow_flex"] is MotorNormMode.RANGE_M100_100
        assert 'protocol = "dynamixel"' in arm.motion_toml
        arm.connect()
        arm.send_action({"elbow_flex.pos": 50.0})
        assert arm._stream.wait_settled(5.0)
        time.sleep(0.1)
        c = lerobot.load_calibration(cal)["elbow_flex"]
        want = lerobot.unnormalize(50.0, c, MotorNormMode.RANGE_M100_100, applies_drive_mode=False)
        assert abs(settled_goal(sim, 3) - want) <= 1
        arm.disconnect()
        pwm = [r for r in quiet(sim) if r["command"] == "goal_pwm"]
        assert [(r["id"], r["value"]) for r in pwm] == [(6, str(int(885 * 0.5 + 0.5)))]  # half up, as the Rust rounds
