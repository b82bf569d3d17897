"""Feetech's feetech-servo-sdk meets an overload set by `servoease sim
--protocol feetech --ids 1,2 --fault 2=overload`, as it would meet the
product's: the status byte's bit 5 in every reply, the Status item (65),
torque off (Unloading Condition's factory 44 has overload).

Usage: python feetech_faults.py PORT
Every check is an assert; the exit status says whether all held.
"""

import sys

import scservo_sdk.port_handler

from scservo_sdk import COMM_SUCCESS, PacketHandler, PortHandler

PORT = sys.argv[1]
TORQUE_ENABLE, STATUS = 40, 65
OVERLOAD = 0x20
scservo_sdk.port_handler.LATENCY_TIMER = 100
port = PortHandler(PORT)
assert port.openPort() and port.setBaudRate(1_000_000)
ph = PacketHandler(0)

_, r, e = ph.ping(port, 1)
assert r == COMM_SUCCESS and e == 0, (ph.getTxRxResult(r), e)
_, r, e = ph.ping(port, 2)
assert r == COMM_SUCCESS, ph.getTxRxResult(r)
assert e & OVERLOAD, f"status byte {e:#x}: {ph.getRxPacketError(e)}"
v, r, e = ph.read1ByteTxRx(port, 2, STATUS)
assert r == COMM_SUCCESS and v == OVERLOAD, (r, v)
v, r, e = ph.read1ByteTxRx(port, 2, TORQUE_ENABLE)
assert r == COMM_SUCCESS and v == 0, (r, v)
port.closePort()
print("feetech-servo-sdk faults: all checks held")
