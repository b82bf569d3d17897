"""servoease from Python, beside ruckig's Python package in the same run:
planning and sampling 10 000 moves, a tracker step, and the streamer's
pacing while Python code spins in the same process.

    PY_PROFILE=release scripts/py-venv.sh
    target/py-venv/bin/python python/bench/bench.py

Times are the best of REPEAT runs (the machine's other load shows as
spread, not in the best)."""

import platform
import random
import time

import numpy as np
import ruckig

import servoease as se

MOVES = 10_000
RATE = 100.0
REPEAT = 3


def moves(seed=28):
    rng = random.Random(seed)
    return [
        (rng.uniform(-90, 90), rng.uniform(-90, 90), rng.uniform(30, 180), rng.uniform(100, 720), rng.uniform(1000, 7200))
        for _ in range(MOVES)
    ]


def best(f):
    out = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        r = f()
        out.append(time.perf_counter() - t0)
    return min(out), r


def servoease_plan(ms):
    return [se.Profile.s_curve(p0, p1, v, a, j) for p0, p1, v, a, j in ms]


def servoease_plan_and_sample(ms):
    n = 0
    for p0, p1, v, a, j in ms:
        t, pos, vel, acc = se.Profile.s_curve(p0, p1, v, a, j).sample(RATE)
        n += len(t)
    return n


def ruckig_plan(ms):
    otg = ruckig.Ruckig(1)
    inp = ruckig.InputParameter(1)
    out = []
    for p0, p1, v, a, j in ms:
        inp.current_position, inp.target_position = [p0], [p1]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        traj = ruckig.Trajectory(1)
        otg.calculate(inp, traj)
        out.append(traj)
    return out


def ruckig_plan_and_sample(ms):
    # ruckig's Python API samples one time per call.
    n = 0
    for traj in ruckig_plan(ms):
        ts = np.arange(0.0, traj.duration, 1 / RATE)
        for t in ts:
            traj.at_time(t)
        traj.at_time(traj.duration)
        n += len(ts) + 1
    return n


def tracker_steps(axes=6, ticks=20_000):
    lim = [se.Axis(-180, 180, 120, 500, 5000) for _ in range(axes)]
    tr = se.Tracker(lim, RATE)
    rng = random.Random(3)
    t0 = time.perf_counter()
    for k in range(ticks):
        if k % 33 == 0:
            tr.set_target([rng.uniform(-90, 90) for _ in range(axes)])
        tr.step()
    return (time.perf_counter() - t0) / ticks


def tracker_batch(axes=6, ticks=20_000):
    """The same ticks from one call (no retarget): the Rust alone."""
    lim = [se.Axis(-180, 180, 120, 500, 5000) for _ in range(axes)]
    tr = se.Tracker(lim, RATE)
    tr.set_target([90.0] * axes)
    t0 = time.perf_counter()
    tr.steps(ticks)
    return (time.perf_counter() - t0) / ticks


def ruckig_updates(axes=6, ticks=20_000):
    otg = ruckig.Ruckig(axes, 1 / RATE)
    inp = ruckig.InputParameter(axes)
    out = ruckig.OutputParameter(axes)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [120.0] * axes, [500.0] * axes, [5000.0] * axes
    rng = random.Random(3)
    t0 = time.perf_counter()
    for k in range(ticks):
        if k % 33 == 0:
            inp.target_position = [rng.uniform(-90, 90) for _ in range(axes)]
        otg.update(inp, out)
        out.pass_to_input(inp)
    return (time.perf_counter() - t0) / ticks


ARM = """rate_hz = 100
[controller]
protocol = "feetech"
baud = 1000000
""" + "".join(
    f"""[[axis]]
name = "j{k}"
channel = {k + 1}
min = -90.0
max = 90.0
max_velocity = 120.0
max_acceleration = 600.0
max_jerk = 6000.0
"""
    for k in range(6)
)


def streamer_lateness(busy: bool, seconds=5.0):
    """p99 lateness of a 6-servo, 100 Hz stream with read-back, while
    Python sets targets at 30 Hz and (busy) spins between them."""
    m = se.Motion.from_toml(ARM, axes_only=True)
    with se.Simulator("feetech", ids=range(1, 7), baud=1_000_000) as sim:
        with se.Streamer(m, port=sim.port, verify=True, pacing="auto") as s:
            t0 = time.perf_counter()
            k = 0
            while time.perf_counter() - t0 < seconds:
                s.set_target({f"j{i}": 60 * np.sin(k / 10 + i) for i in range(6)})
                k += 1
                due = t0 + k / 30
                if busy:
                    x = 0
                    while time.perf_counter() < due:
                        x += 1  # pure Python, holding the GIL
                else:
                    time.sleep(max(0.0, due - time.perf_counter()))
        sm = s.summary
    return sm.lateness_p99, sm.lateness_max, sm.frames


def main():
    print(f"machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}, servoease {se.__version__}, ruckig {ruckig.__version__ if hasattr(ruckig, '__version__') else '?'}")
    ms = moves()
    t_se, _ = best(lambda: servoease_plan(ms))
    t_rk, _ = best(lambda: ruckig_plan(ms))
    print(f"plan {MOVES} S-curves:             servoease {t_se * 1e3:8.1f} ms ({t_se / MOVES * 1e6:5.2f} µs each)   ruckig {t_rk * 1e3:8.1f} ms ({t_rk / MOVES * 1e6:5.2f} µs each)")
    t_se, n_se = best(lambda: servoease_plan_and_sample(ms))
    t_rk, n_rk = best(lambda: ruckig_plan_and_sample(ms))
    print(f"plan and sample at {RATE:.0f} Hz:        servoease {t_se * 1e3:8.1f} ms ({n_se} samples)   ruckig {t_rk * 1e3:8.1f} ms ({n_rk} samples)")
    st = min(tracker_steps() for _ in range(REPEAT))
    ru = min(ruckig_updates() for _ in range(REPEAT))
    sb = min(tracker_batch() for _ in range(REPEAT))
    print(f"one tick, 6 axes (retarget every 33): servoease Tracker.step {st * 1e6:6.2f} µs   ruckig update {ru * 1e6:6.2f} µs")
    print(f"one tick, 6 axes, inside Tracker.steps(20000): {sb * 1e6:6.3f} µs (the call and its array are the rest)")
    for busy in (False, True):
        p99, worst, frames = streamer_lateness(busy)
        what = "Python spinning between targets" if busy else "Python sleeping between targets"
        print(f"streamer, 6 Feetech servos, 100 Hz, verify, {what}: p99 lateness {p99 * 1e3:.3f} ms, max {worst * 1e3:.3f} ms ({frames} frames)")


if __name__ == "__main__":
    main()
