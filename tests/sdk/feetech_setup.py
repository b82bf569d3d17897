"""Feetech's own feetech-servo-sdk sets up a factory STS3215 on
`servoease sim --protocol feetech` as LeRobot's setup_motor does: the port
closed and reopened between steps (each program run, each baud change).

Usage: python feetech_setup.py PORT
Every check is an assert; the exit status says whether all held.
"""

import sys

import scservo_sdk.port_handler

from scservo_sdk import COMM_SUCCESS, PacketHandler, PortHandler

PORT = sys.argv[1]
ID, BAUD_RATE, TORQUE_ENABLE, LOCK = 5, 6, 40, 55
scservo_sdk.port_handler.LATENCY_TIMER = 100
ph = PacketHandler(0)


def opened(baud):
    port = PortHandler(PORT)
    assert port.openPort() and port.setBaudRate(baud), f"open at {baud}"
    return port


def ok(result, error, what):
    assert result == COMM_SUCCESS, f"{what}: {ph.getTxRxResult(result)}"
    assert error == 0, f"{what}: {ph.getRxPacketError(error)}"


# 1. A factory servo: ID 1 at 1 000 000 baud, nothing at 500 000.
port = opened(1_000_000)
model, r, e = ph.ping(port, 1)
ok(r, e, "factory ping")
assert model == 777, model
port.closePort()
port = opened(500_000)
_, r, _ = ph.ping(port, 1)
assert r != COMM_SUCCESS, "answered at a rate it is not at"
port.closePort()

# 2. A new run: unlock, write ID 5, lock at the new ID.
port = opened(1_000_000)
ok(*ph.write1ByteTxRx(port, 1, TORQUE_ENABLE, 0), "torque off")
ok(*ph.write1ByteTxRx(port, 1, LOCK, 0), "unlock")
ph.write1ByteTxRx(port, 1, ID, 5)
ok(*ph.write1ByteTxRx(port, 5, LOCK, 1), "lock at 5")
port.closePort()

# 3. Reopened: it is ID 5, not 1.
port = opened(1_000_000)
_, r, e = ph.ping(port, 5)
ok(r, e, "ping 5")
_, r, _ = ph.ping(port, 1)
assert r != COMM_SUCCESS, "still answers at ID 1"
# 4. Baud Rate 1 (500 000): answered at the old rate, then only the new.
ok(*ph.write1ByteTxRx(port, 5, LOCK, 0), "unlock")
ok(*ph.write1ByteTxRx(port, 5, BAUD_RATE, 1), "baud 500 000")
port.closePort()
port = opened(500_000)
ok(*ph.write1ByteTxRx(port, 5, LOCK, 1), "lock at 500 000")
v, r, e = ph.read1ByteTxRx(port, 5, BAUD_RATE)
ok(r, e, "baud item")
assert v == 1, v
port.closePort()
port = opened(1_000_000)
_, r, _ = ph.ping(port, 5)
assert r != COMM_SUCCESS, "answers at its old rate"
port.closePort()
print("feetech-servo-sdk setup: all checks held")
