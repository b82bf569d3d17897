"""The tracker stepped from Python against ruckig's online generator."""

import numpy as np
import pytest
import ruckig

import servoease as se


def test_tracker_steps_equal_ruckigs_online_updates_through_a_retarget():
    v, a, j = [120.0, 60.0, 200.0], [500.0, 300.0, 900.0], [5000.0, 2000.0, 9000.0]
    axes = [se.Axis(-180, 180, v[k], a[k], j[k]) for k in range(3)]
    tr = se.Tracker(axes, 100.0, start=[0.0, 10.0, -20.0])
    otg = ruckig.Ruckig(3, 0.01)
    inp = ruckig.InputParameter(3)
    out = ruckig.OutputParameter(3)
    inp.current_position = [0.0, 10.0, -20.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = v, a, j
    targets = {0: [90.0, -30.0, 45.0], 40: [-45.0, 0.0, 100.0], 41: [-40.0, 5.0, 90.0]}
    worst = 0.0
    for k in range(400):
        if k in targets:
            tr.set_target(targets[k])
            inp.target_position = targets[k]
        pos, vel, acc = tr.step()
        otg.update(inp, out)
        out.pass_to_input(inp)
        worst = max(worst, float(np.max(np.abs(pos - np.array(out.new_position)))))
        np.testing.assert_allclose(vel, out.new_velocity, atol=1e-5)
    assert worst < 1e-6, worst
    assert tr.settled
    np.testing.assert_allclose(tr.state[0], targets[41], atol=1e-9)


def test_steps_return_one_row_per_tick_and_targets_are_clamped():
    tr = se.Tracker([se.Axis(-10, 10, 5, 20), se.Axis(0, 1, 1, 1)], 50.0)
    tr.set_target([100.0, 0.5])
    assert tr.clamped == 1
    pos, vel, acc = tr.steps(500)
    assert pos.shape == (500, 2)
    assert pos[-1, 0] == pytest.approx(10.0) and pos[-1, 1] == pytest.approx(0.5)
    assert np.all(np.abs(vel[:, 0]) <= 5 + 1e-9) and np.all(np.abs(acc[:, 0]) <= 20 + 1e-9)
    # Velocity and acceleration are the positions' differences (the same
    # profile, evaluated per tick).
    dp = np.diff(pos[:, 0]) * 50.0
    assert np.max(np.abs(dp)) <= 5 + 1e-9


def test_tracker_errors_name_what_is_wrong():
    with pytest.raises(se.PlanError, match="min=1.*max=0"):
        se.Axis(1, 0, 1, 1)
    with pytest.raises(se.PlanError, match="position has 1 values for 2 axes"):
        se.Tracker([se.Axis(0, 1, 1, 1)] * 2, 100).set_target([0.5])
    with pytest.raises(se.PlanError, match="start\\[0\\] = 5 is outside"):
        se.Tracker([se.Axis(0, 1, 1, 1)], 100, start=[5.0])
    with pytest.raises(se.PlanError, match="sync \"fast\""):
        se.Tracker([se.Axis(0, 1, 1, 1)], 100, sync="fast")
    with pytest.raises(ValueError, match="set_target"):
        se.Tracker([se.Axis(0, 1, 1, 1)], 100).set_target([float("nan")])
    with pytest.raises(se.PlanError, match="1 to 16"):
        se.Tracker([], 100)
