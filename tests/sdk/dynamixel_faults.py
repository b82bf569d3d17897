"""ROBOTIS's dynamixel-sdk meets the faults `servoease sim --protocol
dynamixel --ids 1,2,3` injects, as it would meet the products' faults.

Usage: python dynamixel_faults.py PORT MODE
MODE servo: `--fault 2=overload --silent 3 --reply-delay 1=40`
MODE line: `--drop-replies 1` (then `--corrupt-replies 1` for `corrupt`)
Every check is an assert; the exit status says whether all held.
"""

import sys
import time

import dynamixel_sdk.port_handler

from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    PacketHandler,
    PortHandler,
)

PORT, MODE = sys.argv[1], sys.argv[2]
TORQUE_ENABLE, HARDWARE_ERROR_STATUS = 64, 70
ALERT = 0x80
dynamixel_sdk.port_handler.LATENCY_TIMER = 100
port = PortHandler(PORT)
assert port.openPort() and port.setBaudRate(57600)
ph = PacketHandler(2.0)

if MODE == "servo":
    # Overload: the Alert bit in every status, Hardware Error Status bit 5,
    # torque off (Shutdown has overload at the factory) and kept off.
    model, r, e = ph.ping(port, 2)
    assert r == COMM_SUCCESS, ph.getTxRxResult(r)
    assert e & ALERT, f"no Alert bit: {e:#x}"
    v, r, e = ph.read1ByteTxRx(port, 2, HARDWARE_ERROR_STATUS)
    assert r == COMM_SUCCESS and v == 0x20, (r, v)
    v, r, e = ph.read1ByteTxRx(port, 2, TORQUE_ENABLE)
    assert r == COMM_SUCCESS and v == 0, (r, v)
    # Reboot clears it.
    r, e = ph.reboot(port, 2)
    assert r == COMM_SUCCESS, ph.getTxRxResult(r)
    time.sleep(0.1)
    v, r, e = ph.read1ByteTxRx(port, 2, HARDWARE_ERROR_STATUS)
    assert r == COMM_SUCCESS and v == 0 and e == 0, (r, v, e)
    # The silent servo: the SDK's timeout, as for a servo unplugged.
    _, r, _ = ph.ping(port, 3)
    assert r == COMM_RX_TIMEOUT, ph.getTxRxResult(r)
    # The late one answers, 40 ms later than its neighbour.
    def ping_time(i):
        t0 = time.monotonic()
        _, r, e = ph.ping(port, i)
        assert r == COMM_SUCCESS, ph.getTxRxResult(r)
        return time.monotonic() - t0

    late = min(ping_time(1) for _ in range(5))
    prompt = min(ping_time(2) for _ in range(5))
    assert late - prompt > 0.035, (late, prompt)
elif MODE == "drop":
    for i in (1, 2, 3):
        _, r, _ = ph.ping(port, i)
        assert r == COMM_RX_TIMEOUT, ph.getTxRxResult(r)
elif MODE == "corrupt":
    results = [ph.ping(port, i)[1] for i in (1, 2, 3) for _ in range(4)]
    assert COMM_SUCCESS not in results, results
    assert all(r in (COMM_RX_CORRUPT, COMM_RX_TIMEOUT) for r in results), results
    assert COMM_RX_CORRUPT in results, results
else:
    raise SystemExit(f"unknown mode {MODE}")
port.closePort()
print(f"dynamixel-sdk faults ({MODE}): all checks held")
