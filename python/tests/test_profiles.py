"""Eases and profiles against closed forms and ruckig's Python package."""

import math
import random

import numpy as np
import pytest
import ruckig

import servoease as se


def test_eases_match_their_closed_forms_scalar_and_vectorized():
    t = np.linspace(0.0, 1.0, 101)
    closed = {
        "linear": t,
        "sine": (1 - np.cos(np.pi * t)) / 2,
        "cubic": 3 * t**2 - 2 * t**3,
    }
    for name, want in closed.items():
        e = se.Ease(name)
        np.testing.assert_allclose(e(t), want, atol=1e-12)
        assert e(0.3) == pytest.approx(float(want[30]), abs=1e-12)
        s, v, a = e.eval(t)
        # Derivatives against central differences of the closed form.
        h = 1e-6
        inner = t[1:-1]
        fd = (e(inner + h) - e(inner - h)) / (2 * h)
        np.testing.assert_allclose(v[1:-1], fd, atol=1e-6)
    assert set(se.EASES) >= {"linear", "sine", "cubic", "piecewise-sine", "const-accel", "keyed", "velocity"}


def test_parameterized_eases_take_only_their_own_keys():
    e = se.Ease("piecewise-sine", k1=0.2, k2=0.8)
    assert e(0.0) == 0.0 and e(1.0) == pytest.approx(1.0)
    with pytest.raises(se.PlanError, match="does not take t1"):
        se.Ease("piecewise-sine", t1=0.2)
    with pytest.raises(se.PlanError, match="needs keys"):
        se.Ease("keyed")
    with pytest.raises(ValueError, match="unknown ease \"wobble\".*linear"):
        se.Ease("wobble")
    k = se.Ease("keyed", keys=[[0, 0], [0.5, 0.8], [1, 1]])
    assert k(0.5) == pytest.approx(0.8)


def test_time_optimal_is_the_trapezoid_and_the_triangle():
    # d > v²/a: d/v + v/a.  d < v²/a: 2 sqrt(d/a).
    p = se.Profile.time_optimal(0.0, 90.0, 180.0, 360.0)
    assert p.duration == pytest.approx(90 / 180 + 180 / 360, abs=1e-12)
    q = se.Profile.time_optimal(10.0, 11.0, 180.0, 360.0)
    assert q.duration == pytest.approx(2 * math.sqrt(1 / 360), abs=1e-12)
    pos, vel, acc = p.at(p.duration / 2)
    assert pos == pytest.approx(45.0) and vel == pytest.approx(180.0)
    t, pos, vel, acc = p.sample(50.0)
    np.testing.assert_allclose(t[:-1], np.arange(len(t) - 1) / 50.0, atol=1e-12)
    assert t[-1] == p.duration and pos[-1] == 90.0 and pos[0] == 0.0
    assert np.all(np.abs(vel) <= 180.0 + 1e-9) and np.all(np.abs(acc) <= 360.0 + 1e-9)
    # at() on an array is sample() at those times.
    ap, av, aa = p.at(t)
    np.testing.assert_array_equal(ap, pos)


def _ruckig_1dof(p0, p1, v, a, j, v0=0.0, a0=0.0):
    otg = ruckig.Ruckig(1)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [p0], [v0], [a0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [p1], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    assert otg.calculate(inp, traj) == ruckig.Result.Working
    return traj


def test_s_curves_equal_ruckigs_on_random_moves():
    rng = random.Random(28)
    for _ in range(300):
        p0, p1 = rng.uniform(-100, 100), rng.uniform(-100, 100)
        v, a, j = rng.uniform(1, 200), rng.uniform(1, 800), rng.uniform(10, 8000)
        v0 = rng.uniform(-v, v) if rng.random() < 0.5 else 0.0
        ours = se.Profile.s_curve(p0, p1, v, a, j, start_velocity=v0)
        theirs = _ruckig_1dof(p0, p1, v, a, j, v0)
        assert ours.duration == pytest.approx(theirs.duration, rel=1e-6, abs=1e-6)
        for frac in (0.1, 0.37, 0.5, 0.81, 1.0):
            t = frac * theirs.duration
            rp, rv, ra = (x[0] for x in theirs.at_time(t))
            op, ov, oa = ours.at(t)
            scale = max(1.0, abs(p1 - p0))
            assert op == pytest.approx(rp, abs=1e-5 * scale)
            assert ov == pytest.approx(rv, abs=1e-4 * max(1.0, v))


def test_synchronized_moves_take_ruckigs_time_and_arrive_together():
    rng = random.Random(7)
    for _ in range(100):
        n = rng.randint(2, 6)
        p0 = [rng.uniform(-90, 90) for _ in range(n)]
        p1 = [rng.uniform(-90, 90) for _ in range(n)]
        v = [rng.uniform(10, 200) for _ in range(n)]
        a = [rng.uniform(50, 800) for _ in range(n)]
        j = [rng.uniform(500, 8000) for _ in range(n)]
        ours = se.Profile.synchronized(p0, p1, v, a, j)
        otg = ruckig.Ruckig(n)
        inp = ruckig.InputParameter(n)
        inp.current_position, inp.target_position = p0, p1
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = v, a, j
        traj = ruckig.Trajectory(n)
        assert otg.calculate(inp, traj) == ruckig.Result.Working
        assert ours.duration == pytest.approx(traj.duration, rel=1e-6, abs=1e-6)
        t, pos, vel, acc = ours.sample(100.0)
        assert pos.shape == (len(t), n)
        np.testing.assert_allclose(pos[-1], p1, atol=1e-9)
        assert np.all(np.abs(vel) <= np.array(v) * (1 + 1e-9) + 1e-9)


def test_bad_parameters_are_value_errors_naming_what():
    with pytest.raises(se.PlanError, match="max_velocity, max_acceleration: .*zero or negative"):
        se.Profile.time_optimal(0, 1, 0.0, 1.0)
    with pytest.raises(ValueError, match="not finite|NaN|infinite"):
        se.Profile.s_curve(float("nan"), 1, 1, 1, 1)
    with pytest.raises(se.PlanError, match="end has 1 values for 2 axes"):
        se.Profile.synchronized([0, 0], [1], 1, 1)
    with pytest.raises(se.PlanError, match="shape \"square\""):
        se.Profile.time_optimal(0, 1, 1, 1, shape="square")
    with pytest.raises(se.PlanError, match="rate"):
        se.Profile.eased(0, 1, 1.0).sample(0.0)
    assert issubclass(se.MotionFileError, se.PlanError) and issubclass(se.LinkError, OSError)
