#!/usr/bin/env python3
# Baselines for BENCHMARKS.md, no servoease code involved.
#   python3 scripts/sleep-jitter.py          how late does this machine wake a
#                                            thread that sleeps to 10 ms
#                                            deadlines (800 of them)?
#   python3 scripts/sleep-jitter.py spin 60  how often is a thread that never
#                                            sleeps stalled, over 60 s, and how
#                                            many 2 ms deadlines would that
#                                            make more than 1 ms late?
import sys, time

if len(sys.argv) > 1 and sys.argv[1] == "spin":
    dur = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
    period = 0.002
    t0 = time.perf_counter(); last = t0; gaps = []
    while True:
        t = time.perf_counter()
        if t - last > 2e-4:
            gaps.append((last - t0, t - t0))
        last = t
        if t - t0 > dur:
            break
    late = 0
    for s, e in gaps:
        for k in range(int(s / period) + 1, int(e / period) + 1):
            if e - k * period > 1e-3:
                late += 1
    big = [e - s for s, e in gaps if e - s > 1e-3]
    n = int(dur / period)
    print("spin %.0f s: %d stalls > 1 ms, longest %.1f ms, %.2f %% of the time; "
          "%d of %d deadlines (%.2f %%) would be > 1 ms late"
          % (dur, len(big), max(big, default=0) * 1e3, 100 * sum(big) / dur,
             late, n, 100 * late / n))
else:
    t0 = time.perf_counter(); lat = []
    for k in range(1, 801):
        due = t0 + k * 0.01
        while True:
            now = time.perf_counter()
            if now >= due:
                break
            if due - now > 0.0003:
                time.sleep(due - now - 0.0002)
        lat.append((time.perf_counter() - due) * 1000)
    lat.sort()
    print("p50 %.3f p99 %.3f max %.3f ms" % (lat[400], lat[792], lat[-1]))
