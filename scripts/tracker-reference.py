#!/usr/bin/env python3
"""Writes the reference tables the tracker tests (core/src/track/tests.rs)
compare against, computed by the `ruckig` package (pip install
ruckig==0.19.4, the Community version):

- core/testdata/track-ruckig.csv: state-to-state moves, one axis or three,
  from a state in motion (position, velocity, acceleration) to a target
  position and velocity. One row per move:
      sync n  (p0 v0 a0 pf vf vmax amax jmax)*n  duration  (positions)*n
  where `positions` are each axis's 3 positions at k/4 of the duration
  (k = 1..3) and how far ruckig's own profile ends from the target
  position (its phases integrated in exact rational arithmetic: ruckig
  accepts a profile within 1e-8), ';'-separated, and jmax is `inf` for a
  move without a jerk limit (ruckig's second-order profiles).
- core/testdata/track-brake-ruckig.csv: the same rows, from states the
  first table leaves out: the acceleration ramped to zero would leave the
  velocity beyond its limit, and ruckig brakes first (its `brake`
  pre-trajectory); one axis and three in time sync.
- core/testdata/track-online-ruckig.csv: online runs, ruckig's `update`
  loop at a fixed rate with a new target every 33 ms:
      run SYNC RATE_HZ N
      limit VMAX AMAX JMAX          (one per axis)
      start P...
      target K P... V... D          (set before the K-th update; D the
                                    duration ruckig planned from it)
      tick K P...                   (new_position after the K-th update)
  Runs where a via point (target velocity not zero) is reached before the
  next target comes are drawn again: there ruckig coasts on at the target
  velocity and the tracker stops, by design.

Run from the repository root: python3 scripts/tracker-reference.py
"""
import math
import random
from fractions import Fraction

from ruckig import InputParameter, OutputParameter, Result, Ruckig, Synchronization, Trajectory

SYNC = {"time": Synchronization.Time, "phase": Synchronization.Phase, "none": Synchronization.No}


def limits(rng, second_order):
    vmax = rng.uniform(0.2, 5.0)
    amax = rng.uniform(0.2, 10.0)
    jmax = math.inf if second_order else rng.uniform(0.5, 200.0)
    return vmax, amax, jmax


def beyond(rng, vmax, amax, jmax):
    """A state inside the limits whose acceleration, ramped to zero,
    would carry the velocity past its limit."""
    while True:
        v0 = rng.uniform(-vmax, vmax)
        a0 = rng.uniform(-amax, amax)
        if abs(v0 + a0 * abs(a0) / (2.0 * jmax)) > vmax:
            return v0, a0


def state(rng, vmax, amax, jmax):
    """A state an axis under these limits can be in: the acceleration
    ramped to zero leaves the velocity within the limit."""
    while True:
        v0 = rng.uniform(-vmax, vmax)
        a0 = 0.0 if math.isinf(jmax) else rng.uniform(-amax, amax)
        stop = v0 if math.isinf(jmax) else v0 + a0 * abs(a0) / (2.0 * jmax)
        if abs(stop) <= vmax:
            return v0, a0


def axis_case(rng, second_order):
    vmax, amax, jmax = limits(rng, second_order)
    p0 = rng.uniform(-5.0, 5.0)
    scale = rng.choice([0.01, 0.3, 1.0, 5.0])
    pf = p0 + rng.uniform(-1.0, 1.0) * scale
    v0, a0 = state(rng, vmax, amax, jmax)
    vf = rng.uniform(-vmax, vmax) * rng.choice([0.1, 0.5, 1.0])
    return [p0, v0, a0, pf, vf, vmax, amax, jmax]


def set_limits(inp, axes):
    inp.max_velocity = [a[0] for a in axes]
    inp.max_acceleration = [a[1] for a in axes]
    inp.max_jerk = [a[2] for a in axes]


def plan(sync, cases, brake=None):
    """Ruckig's plan of a move: its duration and each axis's positions at
    the quarters, or None if it fails or (brake None) an axis brakes
    first, or (brake "first") the first axis does not."""
    n = len(cases)
    inp = InputParameter(n)
    inp.current_position = [c[0] for c in cases]
    inp.current_velocity = [c[1] for c in cases]
    inp.current_acceleration = [c[2] for c in cases]
    inp.target_position = [c[3] for c in cases]
    inp.target_velocity = [c[4] for c in cases]
    set_limits(inp, [c[5:8] for c in cases])
    inp.synchronization = SYNC[sync]
    traj = Trajectory(n)
    if Ruckig(n).calculate(inp, traj) != Result.Working:
        return None
    brakes = [traj.profiles[0][k].brake.duration != 0.0 for k in range(n)]
    if (brake is None and any(brakes)) or (brake == "first" and not brakes[0]):
        return None
    positions = [[] for _ in range(n)]
    for i in range(1, 4):
        p, _, _ = traj.at_time(traj.duration * i / 4.0)
        for k in range(n):
            positions[k].append(p[k])
    for k in range(n):
        positions[k].append(miss(cases[k], traj.profiles[0][k]))
    return traj.duration, positions


def miss(case, prof):
    """Where ruckig's profile for one axis ends, less the target position,
    exactly: its phases integrated from the start in rationals."""
    p, v, a = (Fraction(x) for x in case[0:3])
    second_order = math.isinf(case[7])
    if not second_order:
        # The brake first, if any.
        for t, j in zip(prof.brake.t, prof.brake.j):
            t, j = Fraction(t), Fraction(j)
            p += t * (v + t * (a / 2 + t * j / 6))
            v += t * (a + t * j / 2)
            a += t * j
    for i, t in enumerate(prof.t):
        t = Fraction(t)
        if second_order:
            a, j = Fraction(prof.a[i]), Fraction(0)
        else:
            j = Fraction(prof.j[i])
        p += t * (v + t * (a / 2 + t * j / 6))
        v += t * (a + t * j / 2)
        a += t * j
    return float(p - Fraction(case[3]))


def moves(rng):
    rows = []
    # One axis: jerk-limited (nine in ten) and second-order.
    while len(rows) < 3200:
        c = axis_case(rng, second_order=len(rows) % 10 == 9)
        got = plan("none", [c])
        if got is None:
            continue
        rows.append(("none", [c], got))
    # Three axes, each synchronization.
    for sync in ["time", "phase", "none"]:
        made = 0
        while made < 300:
            second = made % 10 == 9
            cases = [axis_case(rng, second) for _ in range(3)]
            if sync == "phase" and made % 2 == 0:
                # In proportion, so that phase synchronization applies.
                # Powers of two keep the products exact, as ruckig's
                # test (to a machine epsilon, absolute) needs.
                k = [1.0] + [rng.choice([-2.0, -1.0, -0.5, 0.5, 2.0, 0.25]) for _ in (1, 2)]
                base = cases[0]
                for i in (1, 2):
                    c = cases[i]
                    c[0] = base[0] * k[i]
                    c[1] = base[1] * k[i]
                    c[2] = base[2] * k[i]
                    c[3] = base[3] * k[i]
                    c[4] = base[4] * k[i]
                    for j in (5, 6, 7):
                        c[j] = base[j] * max(abs(k[i]), 1.0) * rng.uniform(1.0, 1.5)
            got = plan(sync, cases)
            if got is None:
                continue
            rows.append((sync, cases, got))
            made += 1
    return rows_out(rows)


def brake_moves(rng):
    """Rows from states past the velocity limit's reach (one axis 400,
    three in time sync 200 with the first axis so): ruckig brakes first."""
    rows = []
    while len(rows) < 400:
        c = axis_case(rng, second_order=False)
        c[1], c[2] = beyond(rng, c[5], c[6], c[7])
        got = plan("none", [c], brake="first")
        if got is not None:
            rows.append(("none", [c], got))
    made = 0
    while made < 200:
        cases = [axis_case(rng, False) for _ in range(3)]
        cases[0][1], cases[0][2] = beyond(rng, cases[0][5], cases[0][6], cases[0][7])
        got = plan("time", cases, brake="first")
        if got is not None:
            rows.append(("time", cases, got))
            made += 1
    return rows_out(rows)


def rows_out(rows):
    out = []
    for sync, cases, (duration, positions) in rows:
        fields = [sync, str(len(cases))]
        for c in cases:
            fields += [repr(x) for x in c]
        fields.append(repr(duration))
        fields += [";".join(repr(p) for p in ps) for ps in positions]
        out.append(" ".join(fields))
    return out


def online(rng, sync, n, rate, seconds):
    """One online run, or None if a via point is reached before the next
    target comes."""
    axes = [limits(rng, False) for _ in range(n)]
    span = 3.0
    start = [rng.uniform(-span, span) for _ in range(n)]
    otg = Ruckig(n, 1.0 / rate)
    inp = InputParameter(n)
    out = OutputParameter(n)
    inp.current_position = list(start)
    inp.current_velocity = [0.0] * n
    inp.current_acceleration = [0.0] * n
    inp.target_position = list(start)
    inp.target_velocity = [0.0] * n
    set_limits(inp, axes)
    inp.synchronization = SYNC[sync]
    ticks = int(seconds * rate)
    # The k-th update at or after each multiple of 33 ms sets a target.
    at = {}
    j = 0
    while True:
        k = max(1, math.ceil(round(j * 0.033 * rate, 9)))
        if k > ticks * 2 // 3:
            break
        last = (j + 1) * 0.033 * rate > ticks * 2 // 3
        p = [rng.uniform(-span, span) for _ in range(n)]
        v = [0.0 if last else rng.uniform(-0.5, 0.5) * a[0] for a in axes]
        at[k] = (p, v)
        j += 1
    lines = [f"run {sync} {rate} {n}"]
    lines += [f"limit {a[0]!r} {a[1]!r} {a[2]!r}" for a in axes]
    lines.append("start " + " ".join(repr(x) for x in start))
    for k in range(1, ticks + 1):
        if k in at:
            p, v = at[k]
            inp.target_position = p
            inp.target_velocity = v
        res = otg.update(inp, out)
        if res not in (Result.Working, Result.Finished):
            return None
        if k in at:
            d = out.trajectory.duration
            lines.append(f"target {k} " + " ".join(repr(x) for x in p + v + [d]))
        # Each axis's own duration (they differ without synchronization).
        own = out.trajectory.independent_min_durations if sync == "none" else [out.trajectory.duration] * n
        if any(v[k] != 0.0 and out.time >= own[k] for k in range(n)):
            return None
        lines.append(f"tick {k} " + " ".join(repr(x) for x in out.new_position))
        out.pass_to_input(inp)
    return lines


def main():
    rng = random.Random(20261218)
    rows = moves(rng)
    with open("core/testdata/track-ruckig.csv", "w") as f:
        f.write("# sync n (p0 v0 a0 pf vf vmax amax jmax)*n duration (positions at k/4;miss)*n"
                " (ruckig 0.19.4; scripts/tracker-reference.py)\n")
        f.write("\n".join(rows) + "\n")
    runs = []
    for sync, n in [("none", 3), ("none", 1), ("time", 3), ("time", 2), ("phase", 3)]:
        made = 0
        while made < 2:
            lines = online(rng, sync, n, 250, 2.0)
            if lines is None:
                continue
            runs += lines
            made += 1
    with open("core/testdata/track-online-ruckig.csv", "w") as f:
        f.write("# ruckig 0.19.4 online runs; scripts/tracker-reference.py\n")
        f.write("\n".join(runs) + "\n")
    # Drawn apart, so that the tables above stay as they were.
    brake = brake_moves(random.Random(20261224))
    with open("core/testdata/track-brake-ruckig.csv", "w") as f:
        f.write("# as track-ruckig.csv, from states ruckig brakes from first"
                " (ruckig 0.19.4; scripts/tracker-reference.py)\n")
        f.write("\n".join(brake) + "\n")


if __name__ == "__main__":
    main()
