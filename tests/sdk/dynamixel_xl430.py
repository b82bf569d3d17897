"""ROBOTIS's own dynamixel-sdk drives `servoease sim --protocol dynamixel
--ids 1,2,5` as a user's script would drive three XL430-W250s.

Usage: python dynamixel_xl430.py PORT BAUD
Every check is an assert; the exit status says whether all held.
"""

import sys
import time

import dynamixel_sdk.port_handler

from dynamixel_sdk import (
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

PORT, BAUD = sys.argv[1], int(sys.argv[2])
# e-Manual, XL430-W250 control table.
MODEL_NUMBER, ID, RETURN_DELAY, OPERATING_MODE = 0, 7, 9, 11
MAX_POSITION_LIMIT, TORQUE_ENABLE, PROFILE_VELOCITY = 48, 64, 112
PROFILE_ACCELERATION, GOAL_POSITION, MOVING = 108, 116, 122
PRESENT_VELOCITY, PRESENT_POSITION, PRESENT_VOLTAGE = 128, 132, 144
PRESENT_TEMPERATURE = 146
DATA_RANGE_ERROR, DATA_LIMIT_ERROR, ACCESS_ERROR, CRC_ERROR = 4, 6, 7, 3

# The SDK waits for a reply twice its LATENCY_TIMER (16 ms, an FTDI
# adapter's) plus the line time. The simulator on a pseudo-terminal of a
# busy two-core machine can be descheduled longer than that; a user with a
# slow adapter raises it the same way.
dynamixel_sdk.port_handler.LATENCY_TIMER = 100
port = PortHandler(PORT)
assert port.openPort() and port.setBaudRate(BAUD)
ph = PacketHandler(2.0)


def ok(result, error, what):
    assert result == COMM_SUCCESS, f"{what}: {ph.getTxRxResult(result)}"
    assert error == 0, f"{what}: {ph.getRxPacketError(error)}"


# Scan the bus: exactly the three servos answer, each an XL430-W250 (1060).
found, result = ph.broadcastPing(port)
assert result == COMM_SUCCESS, ph.getTxRxResult(result)
assert sorted(found) == [1, 2, 5], found
assert all(found[i][0] == 1060 for i in found), found
for i in range(0, 8):
    model, result, error = ph.ping(port, i)
    if i in (1, 2, 5):
        ok(result, error, f"ping {i}")
        assert model == 1060
    else:
        assert result != COMM_SUCCESS, f"ID {i} is not on the bus but answered"

# Factory settings read back at their sizes.
v, r, e = ph.read2ByteTxRx(port, 1, MODEL_NUMBER)
ok(r, e, "model")
assert v == 1060
v, r, e = ph.read1ByteTxRx(port, 1, RETURN_DELAY)
ok(r, e, "return delay")
assert v == 250
v, r, e = ph.read1ByteTxRx(port, 1, OPERATING_MODE)
ok(r, e, "operating mode")
assert v == 3
v, r, e = ph.read4ByteTxRx(port, 1, MAX_POSITION_LIMIT)
ok(r, e, "max position")
assert v == 4095
v, r, e = ph.read2ByteTxRx(port, 1, PRESENT_VOLTAGE)
ok(r, e, "voltage")
assert 100 <= v <= 120, v
v, r, e = ph.read1ByteTxRx(port, 1, PRESENT_TEMPERATURE)
ok(r, e, "temperature")
assert 20 <= v <= 50, v

# A profile, torque on, and a move of 1024 ticks: at 100 × 0.229 rpm =
# 1563 ticks/s and 50 × 214.577 rev/min² = 12207 ticks/s², the trapezoid
# takes 1024/1563 + 1563/12207 = 0.783 s.
ok(*ph.write4ByteTxRx(port, 1, PROFILE_VELOCITY, 100), "profile velocity")
ok(*ph.write4ByteTxRx(port, 1, PROFILE_ACCELERATION, 50), "profile acceleration")
ok(*ph.write1ByteTxRx(port, 1, TORQUE_ENABLE, 1), "torque on")
start_pos, r, e = ph.read4ByteTxRx(port, 1, PRESENT_POSITION)
ok(r, e, "present position")
ok(*ph.write4ByteTxRx(port, 1, GOAL_POSITION, start_pos + 1024), "goal")
t0 = time.monotonic()
seen_moving = False
top_speed = 0
while True:
    moving, r, e = ph.read1ByteTxRx(port, 1, MOVING)
    ok(r, e, "moving")
    vel, r, e = ph.read4ByteTxRx(port, 1, PRESENT_VELOCITY)
    ok(r, e, "velocity")
    top_speed = max(top_speed, vel)
    if moving:
        seen_moving = True
    elif seen_moving:
        break
    assert time.monotonic() - t0 < 3.0, "never arrived"
took = time.monotonic() - t0
pos, r, e = ph.read4ByteTxRx(port, 1, PRESENT_POSITION)
ok(r, e, "arrived")
assert pos == start_pos + 1024, pos
assert 0.6 < took < 1.1, took
assert 95 <= top_speed <= 100, top_speed

# EEPROM is locked while torque is on: Access Error; the ID is unchanged.
r, e = ph.write1ByteTxRx(port, 1, ID, 9)
assert r == COMM_SUCCESS and e & 0x7F == ACCESS_ERROR, (r, e)
model, r, e = ph.ping(port, 1)
ok(r, e, "still ID 1")
# Out of range (Operating Mode 17) and beyond a limit (Goal Position past
# Max Position Limit): the device's own error numbers.
ok(*ph.write1ByteTxRx(port, 2, TORQUE_ENABLE, 0), "torque off 2")
r, e = ph.write1ByteTxRx(port, 2, OPERATING_MODE, 17)
assert r == COMM_SUCCESS and e & 0x7F == DATA_RANGE_ERROR, (r, e)
r, e = ph.write4ByteTxRx(port, 2, GOAL_POSITION, 5000)
assert r == COMM_SUCCESS and e & 0x7F == DATA_LIMIT_ERROR, (r, e)

# Sync write goals to all three, sync read them back until they arrive.
for i in (2, 5):
    ok(*ph.write1ByteTxRx(port, i, TORQUE_ENABLE, 1), f"torque on {i}")
sw = GroupSyncWrite(port, ph, GOAL_POSITION, 4)
goals = {1: 1000, 2: 3000, 5: 2100}
for i, g in goals.items():
    assert sw.addParam(i, list(g.to_bytes(4, "little")))
assert sw.txPacket() == COMM_SUCCESS
sr = GroupSyncRead(port, ph, PRESENT_POSITION, 4)
for i in goals:
    assert sr.addParam(i)
t0 = time.monotonic()
while True:
    assert sr.txRxPacket() == COMM_SUCCESS
    got = {i: sr.getData(i, PRESENT_POSITION, 4) for i in goals}
    if got == goals:
        break
    assert time.monotonic() - t0 < 3.0, got
# With no profile (IDs 2 and 5), the move of 952 ticks at 57 rpm takes
# about a quarter of a second, not no time at all.
assert time.monotonic() - t0 > 0.15

# A corrupted CRC gets the device's CRC Error status.
pkt = bytes([0xFF, 0xFF, 0xFD, 0x00, 5, 3, 0, 0x01, 0x00, 0x00])
port.ser.reset_input_buffer()
port.ser.write(pkt)
time.sleep(0.05)
back = port.ser.read(port.ser.in_waiting)
assert back[:9] == bytes([0xFF, 0xFF, 0xFD, 0x00, 5, 4, 0, 0x55, CRC_ERROR]), back

port.closePort()
print("dynamixel-sdk: all checks held")
