#!/usr/bin/env python3
"""Writes a motion file of many joint moves, for the memory benchmark in
BENCHMARKS.md:  scripts/many-moves.py MEGABYTES > FILE

Two Maestro axes, one eased joint move per [[move]] (about 72 bytes each),
positions from a fixed seed so every run writes the same file."""
import random
import sys

size = int(float(sys.argv[1]) * 1_000_000) if len(sys.argv) > 1 else 50_000_000
random.seed(2)
out = sys.stdout
head = """rate_hz = 50
[controller]
protocol = "maestro"
[[axis]]
name = "pan"
channel = 0
min = -90
max = 90
max_velocity = 5000
max_acceleration = 200000
[[axis]]
name = "tilt"
channel = 1
min = -90
max = 90
max_velocity = 5000
max_acceleration = 200000
"""
out.write(head)
written = len(head)
while written < size:
    m = '[[move]]\nto = { pan = %.1f, tilt = %.1f }\nduration = 0.1\nease = "sine"\n' % (
        random.uniform(-80, 80),
        random.uniform(-80, 80),
    )
    out.write(m)
    written += len(m)
