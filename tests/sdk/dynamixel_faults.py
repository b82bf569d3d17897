"""ROBOTIS's dynamixel-sdk meets the faults `servoease sim --protocol
dynamixel --ids 1,2,3` injects, as it would meet the products' faults.

Usage: python dynamixel_faults.py PORT MODE
MODE servo: `--ids 1-5 --fault 2=overload --silent 3 --reply-delay 1=40
--fault 4=voltage --fault 5=overheat`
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
MIN_VOLTAGE_LIMIT, TEMPERATURE_LIMIT = 34, 31
PRESENT_INPUT_VOLTAGE, PRESENT_TEMPERATURE = 144, 146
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
    # Voltage: bit 0, the reading below Min Voltage Limit; torque stays
    # on (Shutdown's factory 0x34 has no voltage bit).
    ok = lambda r, what: r == COMM_SUCCESS or sys.exit(f"{what}: {ph.getTxRxResult(r)}")
    r, e = ph.write1ByteTxRx(port, 4, TORQUE_ENABLE, 1)
    ok(r, "torque 4")
    v, r, e = ph.read1ByteTxRx(port, 4, HARDWARE_ERROR_STATUS)
    ok(r, "error 4")
    assert v == 0x01 and e & ALERT, (v, e)
    volts, r, _ = ph.read2ByteTxRx(port, 4, PRESENT_INPUT_VOLTAGE)
    low, r2, _ = ph.read2ByteTxRx(port, 4, MIN_VOLTAGE_LIMIT)
    assert volts < low, (volts, low)
    v, r, _ = ph.read1ByteTxRx(port, 4, TORQUE_ENABLE)
    assert v == 1, v
    # Overheat: bit 2, past Temperature Limit, torque off.
    v, r, e = ph.read1ByteTxRx(port, 5, HARDWARE_ERROR_STATUS)
    ok(r, "error 5")
    assert v == 0x04, v
    temp, r, _ = ph.read1ByteTxRx(port, 5, PRESENT_TEMPERATURE)
    limit, r, _ = ph.read1ByteTxRx(port, 5, TEMPERATURE_LIMIT)
    assert temp > limit, (temp, limit)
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
