#!/usr/bin/env python3
# Baseline for BENCHMARKS.md: how late does this machine wake a thread that
# sleeps to 10 ms deadlines (800 of them)? No servoease code involved.
import time
t0=time.perf_counter(); lat=[]
for k in range(1,801):
    due=t0+k*0.01
    while True:
        now=time.perf_counter()
        if now>=due: break
        if due-now>0.0003: time.sleep(due-now-0.0002)
    lat.append((time.perf_counter()-due)*1000)
lat.sort(); print("p50 %.3f p99 %.3f max %.3f ms"%(lat[400],lat[792],lat[-1]))
