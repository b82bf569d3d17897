#!/usr/bin/env python3
"""Writes core/testdata/scurve-ruckig.csv: time-optimal jerk-limited moves
to rest, planned by the `ruckig` package (pip install ruckig==0.19.4), that
the S-curve tests in core/src/profile/scurve.rs compare against.

Each row: p0 v0 a0 pf vmax amax jmax duration switches, where `switches` is
the ';'-separated list of times (from the start) at which the jerk changes,
phases shorter than 1e-12 s left out and neighbours of equal jerk merged.

Run from the repository root: python3 scripts/ruckig-reference.py
"""
import random

from ruckig import InputParameter, Result, Ruckig, Trajectory


def case(rng, from_rest):
    vmax = rng.uniform(0.2, 5.0)
    amax = rng.uniform(0.2, 10.0)
    jmax = rng.uniform(0.5, 200.0)
    p0 = rng.uniform(-5.0, 5.0)
    # A few moves so short that neither limit is reached, some long.
    scale = rng.choice([0.01, 0.3, 1.0, 5.0])
    pf = p0 + rng.uniform(-1.0, 1.0) * scale
    v0 = a0 = 0.0
    if not from_rest:
        while True:
            v0 = rng.uniform(-vmax, vmax)
            a0 = rng.uniform(-amax, amax)
            # A state the move could be in: its velocity can stay in limits.
            if abs(v0 + a0 * abs(a0) / (2.0 * jmax)) <= vmax:
                break
    return p0, v0, a0, pf, vmax, amax, jmax


def plan(p0, v0, a0, pf, vmax, amax, jmax):
    inp = InputParameter(1)
    inp.current_position = [p0]
    inp.current_velocity = [v0]
    inp.current_acceleration = [a0]
    inp.target_position = [pf]
    inp.max_velocity = [vmax]
    inp.max_acceleration = [amax]
    inp.max_jerk = [jmax]
    traj = Trajectory(1)
    assert Ruckig(1).calculate(inp, traj) == Result.Working
    prof = traj.profiles[0][0]
    assert prof.brake.duration == 0.0, "no brake for a state within limits"
    phases = []
    for t, j in zip(prof.t, prof.j):
        if t < 1e-12:
            continue
        if phases and phases[-1][1] == j:
            phases[-1][0] += t
        else:
            phases.append([t, j])
    switches, acc = [], 0.0
    for t, _ in phases[:-1]:
        acc += t
        switches.append(acc)
    return traj.duration, switches


def main():
    rng = random.Random(20261215)
    rows = []
    for k in range(3000):
        c = case(rng, from_rest=k % 2 == 0)
        if c[0] == c[3]:
            continue
        duration, switches = plan(*c)
        fields = [repr(x) for x in c] + [repr(duration), ";".join(repr(s) for s in switches)]
        rows.append(" ".join(fields))
    with open("core/testdata/scurve-ruckig.csv", "w") as f:
        f.write("# p0 v0 a0 pf vmax amax jmax duration switches (ruckig 0.19.4; scripts/ruckig-reference.py)\n")
        f.write("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
