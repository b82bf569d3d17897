"""pylx16a drives `servoease sim --protocol lx16a --ids 1,2,5` as a user's
script drives three HiWonder LX-16As.

Usage: python lx16a.py PORT
Every check is an assert; the exit status says whether all held.
"""

import sys
import time

from pylx16a.lx16a import LX16A, ServoTimeoutError

PORT = sys.argv[1]
# The read timeout, generous: the simulator on a pseudo-terminal of a busy
# two-core machine can be descheduled for tens of milliseconds.
LX16A.initialize(PORT, 0.2)

# Scan: the constructor reads offset, limits, voltage and temperature
# limits, mode, torque and LED state; exactly 1, 2 and 5 answer.
servos = {}
for i in range(0, 8):
    try:
        servos[i] = LX16A(i)
    except ServoTimeoutError:
        pass
assert sorted(servos) == [1, 2, 5], sorted(servos)

s = servos[1]
# Factory settings, as the protocol document gives them.
assert s.get_angle_limits(poll_hardware=True) == (0.0, 240.0)
assert s.get_vin_limits(poll_hardware=True) == (4500, 12000)
assert s.get_temp_limit(poll_hardware=True) == 85
assert s.is_motor_mode(poll_hardware=True) is False
assert s.get_id(poll_hardware=True) == 1
assert 7000 <= s.get_vin() <= 7500, s.get_vin()
assert 20 <= s.get_temp() <= 50, s.get_temp()
assert s.is_torque_enabled(poll_hardware=True) is True  # the constructor
start = s.get_physical_angle()
assert abs(start - 120.0) < 0.3, start

# A move in 800 ms: it arrives when it should, moving linearly between.
s.move(180.0, time=800)
t0 = time.monotonic()
mid = None
while True:
    a = s.get_physical_angle()
    now = time.monotonic() - t0
    if mid is None and 0.35 < now < 0.45:
        mid = (now, a)
    if abs(a - 180.0) < 0.3:
        break
    assert now < 2.0, a
took = time.monotonic() - t0
assert 0.7 < took < 1.0, took
assert mid is not None
want = 120.0 + 60.0 * mid[0] / 0.8
assert abs(mid[1] - want) < 6.0, (mid, want)
assert s.get_last_instant_move_hw() == (180.0, 800)

# Too fast a move takes as long as the motor needs (0.16 s/60°).
s.move(60.0, time=0)
t0 = time.monotonic()
while abs(s.get_physical_angle() - 60.0) >= 0.3:
    assert time.monotonic() - t0 < 2.0
assert time.monotonic() - t0 > 0.25

# Settings write and read back; out-of-range ones are ignored.
s.set_angle_limits(30.0, 192.0)
assert s.get_angle_limits(poll_hardware=True) == (30.0, 192.0)
LX16A._send_packet([1, 7, 20, 0xE8, 0x03, 0x00, 0x00])  # lower > upper
assert s.get_angle_limits(poll_hardware=True) == (30.0, 192.0)
s.set_temp_limit(70)
assert s.get_temp_limit(poll_hardware=True) == 70
s.set_angle_offset(5)
assert s.get_angle_offset(poll_hardware=True) == round(5 * 25 / 6) * 6 / 25
s.led_power_off()
assert s.is_led_power_on(poll_hardware=True) is False

# Wait-then-start moves several servos together.
goals = {2: 144.0, 5: 168.0}  # 600 and 700 units of 0.24°
for i, g in goals.items():
    servos[i].move(g, time=300, wait=True)
    assert servos[i].get_last_delayed_move_hw() == (g, 300)
    assert abs(servos[i].get_physical_angle() - 120.0) < 0.3  # waiting
for i in goals:
    servos[i].move_start()
time.sleep(0.5)
for i, g in goals.items():
    assert abs(servos[i].get_physical_angle() - g) < 0.3

# Torque off: it stays where it is and reads back so.
servos[2].disable_torque()
assert servos[2].is_torque_enabled(poll_hardware=True) is False

# Motor mode turns; the reading changes.
m = servos[5]
m.motor_mode(500)
assert m.is_motor_mode(poll_hardware=True) and m.get_motor_speed(poll_hardware=True) == 500
a = m.get_physical_angle()
time.sleep(0.2)
assert m.get_physical_angle() != a
m.servo_mode()

# A bad checksum gets no answer.
LX16A._controller.write(bytes([0x55, 0x55, 1, 3, 28, 0x00]))
assert LX16A._controller.read(8) == b""

print("pylx16a: all checks held")
