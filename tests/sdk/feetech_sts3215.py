"""Feetech's own feetech-servo-sdk (scservo_sdk) drives `servoease sim
--protocol feetech --ids 1,2,5` as a user's script drives three STS3215s;
with `scs`, one SCS0009 (big-endian words) at ID 1.

Usage: python feetech_sts3215.py PORT BAUD [scs]
Every check is an assert; the exit status says whether all held.
"""

import sys
import time

import scservo_sdk.port_handler

from scservo_sdk import (
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

PORT, BAUD = sys.argv[1], int(sys.argv[2])
SCS = len(sys.argv) > 3 and sys.argv[3] == "scs"
# STS3215 / SCS0009 memory tables.
MODEL, ID, MIN_ANGLE, MAX_ANGLE, TORQUE_ENABLE = 3, 5, 9, 11, 40
ACCELERATION, GOAL_POSITION, GOAL_SPEED = 41, 42, 46
PRESENT_POSITION, PRESENT_SPEED, PRESENT_VOLTAGE = 56, 58, 62
PRESENT_TEMPERATURE, MOVING = 63, 66

# The SDK waits for a reply twice its LATENCY_TIMER (16 ms, an FTDI
# adapter's) plus the line time. The simulator on a pseudo-terminal of a
# busy two-core machine can be descheduled longer than that; a user with a
# slow adapter raises it the same way.
scservo_sdk.port_handler.LATENCY_TIMER = 100
port = PortHandler(PORT)
assert port.openPort() and port.setBaudRate(BAUD)
# protocol_end: 0 for STS (low byte first), 1 for SCS.
ph = PacketHandler(1 if SCS else 0)


def ok(result, error, what):
    assert result == COMM_SUCCESS, f"{what}: {ph.getTxRxResult(result)}"
    assert error == 0, f"{what}: {ph.getRxPacketError(error)}"


if SCS:
    model, r, e = ph.ping(port, 1)
    ok(r, e, "ping")
    assert model == 1284, model
    v, r, e = ph.read2ByteTxRx(port, 1, MAX_ANGLE)
    ok(r, e, "max angle")
    assert v == 1023, v
    ok(*ph.write1ByteTxRx(port, 1, TORQUE_ENABLE, 1), "torque")
    ok(*ph.write2ByteTxRx(port, 1, GOAL_SPEED, 500), "speed")
    ok(*ph.write2ByteTxRx(port, 1, GOAL_POSITION, 1000), "goal")
    t0 = time.monotonic()
    while True:
        pos, r, e = ph.read2ByteTxRx(port, 1, PRESENT_POSITION)
        ok(r, e, "position")
        if pos == 1000:
            break
        assert time.monotonic() - t0 < 3.0, pos
    # 488 steps at 500 steps/s: about a second.
    took = time.monotonic() - t0
    assert 0.8 < took < 1.4, took
    port.closePort()
    print("feetech-servo-sdk (SCS): all checks held")
    sys.exit(0)

# Scan the bus: ping finds exactly 1, 2 and 5, each an STS3215 (777).
found = []
for i in range(0, 8):
    model, r, e = ph.ping(port, i)
    if r == COMM_SUCCESS:
        assert model == 777, model
        found.append(i)
assert found == [1, 2, 5], found

# Factory settings.
v, r, e = ph.read2ByteTxRx(port, 1, MAX_ANGLE)
ok(r, e, "max angle")
assert v == 4095
v, r, e = ph.read1ByteTxRx(port, 1, PRESENT_VOLTAGE)
ok(r, e, "voltage")
assert 60 <= v <= 80, v
v, r, e = ph.read1ByteTxRx(port, 1, PRESENT_TEMPERATURE)
ok(r, e, "temperature")
assert 20 <= v <= 50, v

# Torque on, speed 1000 steps/s, acceleration 50 × 100 steps/s²: 1000
# steps take 1000/1000 + 1000/5000 = 1.2 s.
ok(*ph.write1ByteTxRx(port, 1, TORQUE_ENABLE, 1), "torque on")
ok(*ph.write1ByteTxRx(port, 1, ACCELERATION, 50), "acceleration")
ok(*ph.write2ByteTxRx(port, 1, GOAL_SPEED, 1000), "speed")
start, r, e = ph.read2ByteTxRx(port, 1, PRESENT_POSITION)
ok(r, e, "present")
ok(*ph.write2ByteTxRx(port, 1, GOAL_POSITION, start + 1000), "goal")
t0 = time.monotonic()
seen = False
top = 0
while True:
    moving, r, e = ph.read1ByteTxRx(port, 1, MOVING)
    ok(r, e, "moving")
    speed, r, e = ph.read2ByteTxRx(port, 1, PRESENT_SPEED)
    ok(r, e, "speed")
    top = max(top, speed)
    if moving:
        seen = True
    elif seen:
        break
    assert time.monotonic() - t0 < 3.0
took = time.monotonic() - t0
pos, r, e = ph.read2ByteTxRx(port, 1, PRESENT_POSITION)
ok(r, e, "arrived")
assert pos == start + 1000, pos
assert 1.0 < took < 1.6, took
assert 950 <= top <= 1000, top

# Goal Position is held within the angle limits.
ok(*ph.write2ByteTxRx(port, 2, MAX_ANGLE, 3000), "max angle 2")
ok(*ph.write1ByteTxRx(port, 2, TORQUE_ENABLE, 1), "torque on 2")
ok(*ph.write2ByteTxRx(port, 2, GOAL_POSITION, 3500), "goal 2")
time.sleep(0.6)
pos, r, e = ph.read2ByteTxRx(port, 2, PRESENT_POSITION)
ok(r, e, "held")
assert pos == 3000, pos
# An out-of-range value (Acceleration 255) is not carried out.
r, e = ph.write1ByteTxRx(port, 2, ACCELERATION, 255)
assert r == COMM_SUCCESS
v, r, e = ph.read1ByteTxRx(port, 2, ACCELERATION)
ok(r, e, "acceleration 2")
assert v == 0, v

# Sync write and sync read.
ok(*ph.write1ByteTxRx(port, 5, TORQUE_ENABLE, 1), "torque on 5")
sw = GroupSyncWrite(port, ph, GOAL_POSITION, 2)
goals = {1: 1500, 2: 2500, 5: 1000}
for i, g in goals.items():
    assert sw.addParam(i, [g & 0xFF, g >> 8])
assert sw.txPacket() == COMM_SUCCESS
sr = GroupSyncRead(port, ph, PRESENT_POSITION, 2)
for i in goals:
    assert sr.addParam(i)
t0 = time.monotonic()
while True:
    assert sr.txRxPacket() == COMM_SUCCESS
    got = {i: sr.getData(i, PRESENT_POSITION, 2) for i in goals}
    if got == goals:
        break
    assert time.monotonic() - t0 < 4.0, got

# A bad checksum gets no answer, as from the servo.
port.ser.reset_input_buffer()
port.ser.write(bytes([0xFF, 0xFF, 1, 2, 1, 0x00]))
time.sleep(0.05)
assert port.ser.in_waiting == 0
# An ID that is not on the bus neither.
model, r, e = ph.ping(port, 3)
assert r != COMM_SUCCESS

port.closePort()
print("feetech-servo-sdk (STS): all checks held")
