"""LeRobot's follower arms on servoease's tracker, without LeRobot.

``Arm`` speaks LeRobot's language: the SO-100/SO-101's and Koch's joint
names and servo models, LeRobot's calibration JSON and its normalization
modes, ``send_action(dict)`` taking the action dict a LeRobot policy or
leader arm produces, and ``get_observation()`` returning the same
``"<joint>.pos"`` keys. Between two actions the tracker moves every joint
smoothly, within its limits, at the servo rate (100 Hz by default) on a
thread of its own; the gripper runs at half torque, as LeRobot sets it.

It does not import LeRobot (which pulls torch): the calibration format
and the normalization are reproduced from LeRobot's ``MotorsBus``
(``lerobot/motors/motors_bus.py``). Like LeRobot's ``get_observation``,
positions are the servos' Present Position, which includes the Homing
Offset that LeRobot's calibration wrote into them: calibrate once with
LeRobot (``lerobot-calibrate``), then use the same JSON file here.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple, Union

from ._servoease import LinkError, Motion, PlanError, Streamer, Summary

__all__ = [
    "ROBOTS",
    "Arm",
    "Motor",
    "MotorCalibration",
    "MotorNormMode",
    "calibration_path",
    "load_calibration",
    "normalize",
    "save_calibration",
    "unnormalize",
]


class MotorNormMode(str, Enum):
    """LeRobot's normalization modes (``lerobot.motors.MotorNormMode``)."""

    RANGE_0_100 = "range_0_100"
    RANGE_M100_100 = "range_m100_100"
    DEGREES = "degrees"


@dataclass(frozen=True)
class MotorCalibration:
    """One motor's entry of a LeRobot calibration file."""

    id: int
    drive_mode: int
    homing_offset: int
    range_min: int
    range_max: int


@dataclass(frozen=True)
class Motor:
    """A joint's servo: its ID and model, as LeRobot's follower names them."""

    id: int
    model: str
    resolution: int = 4096


@dataclass(frozen=True)
class Robot:
    """A LeRobot follower: its bus, its motors and its defaults."""

    name: str
    protocol: str
    baud: int
    motors: Mapping[str, Motor]
    # LeRobot's `use_degrees` default for this robot's body joints.
    use_degrees: bool
    # Whether LeRobot applies `drive_mode` on this bus (Feetech: yes).
    applies_drive_mode: bool


_SO = {
    "shoulder_pan": Motor(1, "sts3215"),
    "shoulder_lift": Motor(2, "sts3215"),
    "elbow_flex": Motor(3, "sts3215"),
    "wrist_flex": Motor(4, "sts3215"),
    "wrist_roll": Motor(5, "sts3215"),
    "gripper": Motor(6, "sts3215"),
}

ROBOTS: Dict[str, Robot] = {
    "so100": Robot("so_follower", "feetech", 1_000_000, _SO, True, True),
    "so101": Robot("so_follower", "feetech", 1_000_000, _SO, True, True),
    "koch": Robot(
        "koch_follower",
        "dynamixel",
        1_000_000,
        {
            "shoulder_pan": Motor(1, "xl430-w250"),
            "shoulder_lift": Motor(2, "xl430-w250"),
            "elbow_flex": Motor(3, "xl330-m288"),
            "wrist_flex": Motor(4, "xl330-m288"),
            "wrist_roll": Motor(5, "xl330-m288"),
            "gripper": Motor(6, "xl330-m288"),
        },
        False,
        False,
    ),
}
"""The arms by name: ``"so100"``, ``"so101"``, ``"koch"``."""

# Default limits per normalization mode, in its units per second (degrees,
# or percent of the calibrated range): brisk but gentle for a 30 Hz policy.
_LIMITS = {
    MotorNormMode.DEGREES: {"max_velocity": 180.0, "max_acceleration": 900.0, "max_jerk": 9000.0},
    MotorNormMode.RANGE_M100_100: {"max_velocity": 150.0, "max_acceleration": 750.0, "max_jerk": 7500.0},
    MotorNormMode.RANGE_0_100: {"max_velocity": 100.0, "max_acceleration": 500.0, "max_jerk": 5000.0},
}


def calibration_path(robot_id: str, robot: str = "so101") -> Path:
    """Where LeRobot keeps the calibration of the follower ``robot_id``:
    ``$HF_LEROBOT_CALIBRATION/robots/<so_follower|koch_follower>/<id>.json``
    (``HF_LEROBOT_CALIBRATION`` defaults to
    ``$HF_LEROBOT_HOME/calibration``, that to ``$HF_HOME/lerobot``, that to
    ``~/.cache/huggingface``)."""
    kind = _robot(robot)
    base = os.environ.get("HF_LEROBOT_CALIBRATION")
    if base is None:
        home = os.environ.get("HF_LEROBOT_HOME")
        if home is None:
            hf = os.environ.get("HF_HOME", os.path.join("~", ".cache", "huggingface"))
            home = os.path.join(hf, "lerobot")
        base = os.path.join(home, "calibration")
    return Path(base).expanduser() / "robots" / kind.name / f"{robot_id}.json"


def _robot(robot: str) -> Robot:
    try:
        return ROBOTS[robot]
    except KeyError:
        raise PlanError(f"robot {robot!r}: give one of {', '.join(ROBOTS)}") from None


def load_calibration(source: Union[str, "os.PathLike[str]", Mapping[str, Any]]) -> Dict[str, MotorCalibration]:
    """Reads a LeRobot calibration: a JSON file (as LeRobot writes it) or
    the dict it holds, ``{joint: {"id", "drive_mode", "homing_offset",
    "range_min", "range_max"}}``. Raises ``PlanError`` naming the joint and
    key at fault."""
    where = "calibration"
    if isinstance(source, Mapping):
        data: Any = source
    else:
        where = os.fspath(source)
        try:
            with open(source, encoding="utf-8") as f:
                data = json.load(f)
        except OSError as e:
            raise PlanError(f"{where}: cannot read: {e.strerror or e}") from None
        except json.JSONDecodeError as e:
            raise PlanError(f"{where}:{e.lineno}:{e.colno}: is not JSON: {e.msg}") from None
    if not isinstance(data, Mapping):
        raise PlanError(f"{where}: expected an object of joints, got {type(data).__name__}")
    out: Dict[str, MotorCalibration] = {}
    keys = ("id", "drive_mode", "homing_offset", "range_min", "range_max")
    for joint, entry in data.items():
        if not isinstance(entry, Mapping):
            raise PlanError(f"{where}: {joint}: expected an object with {', '.join(keys)}")
        missing = [k for k in keys if k not in entry]
        if missing:
            raise PlanError(f"{where}: {joint}: missing {', '.join(missing)}")
        extra = [k for k in entry if k not in keys]
        if extra:
            raise PlanError(f"{where}: {joint}: unknown key {extra[0]!r} (a joint has {', '.join(keys)})")
        values = {}
        for k in keys:
            v = entry[k]
            if isinstance(v, bool) or not isinstance(v, int):
                raise PlanError(f"{where}: {joint}.{k} = {v!r} is not a whole number")
            values[k] = v
        if values["range_min"] == values["range_max"]:
            raise PlanError(f"{where}: {joint}: range_min and range_max are equal ({values['range_min']})")
        out[str(joint)] = MotorCalibration(**values)
    return out


def save_calibration(calibration: Mapping[str, MotorCalibration], path: Union[str, "os.PathLike[str]"]) -> None:
    """Writes ``calibration`` as LeRobot does (JSON, indent 4, joints in
    order), so that LeRobot reads it back."""
    with open(path, "w", encoding="utf-8") as f:
        json.dump({j: asdict(c) for j, c in calibration.items()}, f, indent=4)


def normalize(
    value: float,
    calibration: MotorCalibration,
    mode: MotorNormMode,
    resolution: int = 4096,
    applies_drive_mode: bool = True,
) -> float:
    """A servo position (its own units) in LeRobot's normalized units, as
    ``MotorsBus._normalize`` computes it."""
    lo, hi = calibration.range_min, calibration.range_max
    flip = applies_drive_mode and bool(calibration.drive_mode)
    if mode is MotorNormMode.DEGREES:
        return (value - (lo + hi) / 2) * 360 / (resolution - 1)
    bounded = min(hi, max(lo, value))
    if mode is MotorNormMode.RANGE_M100_100:
        norm = (bounded - lo) / (hi - lo) * 200 - 100
        return -norm if flip else norm
    norm = (bounded - lo) / (hi - lo) * 100
    return 100 - norm if flip else norm


def unnormalize(
    value: float,
    calibration: MotorCalibration,
    mode: MotorNormMode,
    resolution: int = 4096,
    applies_drive_mode: bool = True,
) -> int:
    """Normalized units back to a servo position, as
    ``MotorsBus._unnormalize`` computes it (truncating, as LeRobot does)."""
    lo, hi = calibration.range_min, calibration.range_max
    flip = applies_drive_mode and bool(calibration.drive_mode)
    if mode is MotorNormMode.DEGREES:
        return int(value * (resolution - 1) / 360 + (lo + hi) / 2)
    if mode is MotorNormMode.RANGE_M100_100:
        v = -value if flip else value
        v = min(100.0, max(-100.0, v))
        return int((v + 100) / 200 * (hi - lo) + lo)
    v = 100 - value if flip else value
    v = min(100.0, max(0.0, v))
    return int(v / 100 * (hi - lo) + lo)


class Arm:
    """A LeRobot follower arm (SO-100/SO-101 or Koch) driven through
    servoease's tracker: a drop-in for LeRobot's ``SO101Follower`` or
    ``KochFollower`` in a teleoperation or policy loop.

    ``port``: the bus's serial port. ``calibration``: a LeRobot
    calibration file (or its dict). ``use_degrees``: body joints in
    degrees (LeRobot's ``DEGREES``), else ``RANGE_M100_100``; the gripper
    is ``RANGE_0_100``; default as LeRobot's config for that robot (SO:
    degrees, Koch: range). ``limits``: per joint, any of
    ``max_velocity``, ``max_acceleration``, ``max_jerk`` in the joint's
    normalized units. ``gripper_torque``: percent of the gripper servo's
    maximum (LeRobot: 50). ``rate``: the servo rate, Hz.
    ``disable_torque_on_disconnect``: as LeRobot's config.

    ::

        arm = Arm("/dev/ttyACM0", calibration="my_follower.json")
        arm.connect()
        while True:
            obs = arm.get_observation()         # {"shoulder_pan.pos": ..., ...}
            arm.send_action(policy(obs))        # the same keys
        arm.disconnect()
    """

    def __init__(
        self,
        port: Optional[str] = None,
        *,
        calibration: Union[str, "os.PathLike[str]", Mapping[str, Any]],
        robot: str = "so101",
        use_degrees: Optional[bool] = None,
        limits: Optional[Mapping[str, Mapping[str, float]]] = None,
        gripper_torque: float = 50.0,
        rate: float = 100.0,
        baud: Optional[int] = None,
        disable_torque_on_disconnect: bool = True,
        log: Optional[Union[str, "os.PathLike[str]"]] = None,
    ) -> None:
        self.robot = _robot(robot)
        self.port = port
        self.calibration = load_calibration(calibration)
        missing = [j for j in self.robot.motors if j not in self.calibration]
        if missing:
            raise PlanError(f"calibration: no entry for {', '.join(missing)} (the {robot}'s joints: {', '.join(self.robot.motors)})")
        extra = [j for j in self.calibration if j not in self.robot.motors]
        if extra:
            raise PlanError(f"calibration: {extra[0]!r} is not a joint of the {robot} ({', '.join(self.robot.motors)})")
        for j, m in self.robot.motors.items():
            if self.calibration[j].id != m.id:
                raise PlanError(f"calibration: {j}.id = {self.calibration[j].id}, but the {robot}'s {j} is ID {m.id}")
        degrees = self.robot.use_degrees if use_degrees is None else use_degrees
        body = MotorNormMode.DEGREES if degrees else MotorNormMode.RANGE_M100_100
        self.norm_modes: Dict[str, MotorNormMode] = {
            j: (MotorNormMode.RANGE_0_100 if j == "gripper" else body) for j in self.robot.motors
        }
        if not (0 < gripper_torque <= 100):
            raise PlanError(f"gripper_torque = {gripper_torque}: a percentage, above 0 and at most 100")
        self.limits: Dict[str, Dict[str, float]] = {}
        for j in self.robot.motors:
            self.limits[j] = dict(_LIMITS[self.norm_modes[j]])
        for j, given in (limits or {}).items():
            if j not in self.limits:
                raise PlanError(f"limits: {j!r} is not a joint of the {robot} ({', '.join(self.robot.motors)})")
            for k, v in given.items():
                if k not in ("max_velocity", "max_acceleration", "max_jerk"):
                    raise PlanError(f"limits[{j!r}]: unknown key {k!r} (max_velocity, max_acceleration, max_jerk)")
                if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                    raise PlanError(f"limits[{j!r}][{k!r}] = {v!r} must be a positive number")
                self.limits[j][k] = float(v)
        self.gripper_torque = float(gripper_torque)
        self.rate = float(rate)
        self.baud = baud if baud is not None else self.robot.baud
        self.disable_torque_on_disconnect = disable_torque_on_disconnect
        self.log = log
        self.motion_toml = self._motion_file()
        # Validated now: a bad limit or range says so before connect().
        self._motion = Motion.from_toml(self.motion_toml, f"<{robot} arm>", axes_only=True)
        self._stream: Optional[Streamer] = None

    def _range(self, joint: str) -> Tuple[float, float, int, int]:
        """The joint's normalized range and the servo positions at its ends."""
        c = self.calibration[joint]
        mode = self.norm_modes[joint]
        res = self.robot.motors[joint].resolution
        lo, hi = c.range_min, c.range_max
        if mode is MotorNormMode.DEGREES:
            mid = (lo + hi) / 2
            return (lo - mid) * 360 / (res - 1), (hi - mid) * 360 / (res - 1), lo, hi
        top = 100.0
        bottom = -100.0 if mode is MotorNormMode.RANGE_M100_100 else 0.0
        if self.robot.applies_drive_mode and c.drive_mode:
            return bottom, top, hi, lo
        return bottom, top, lo, hi

    def _motion_file(self) -> str:
        lines = [
            f"# The {self.robot.name} as servoease drives it (servoease.lerobot.Arm).",
            f"rate_hz = {self.rate!r}",
            "",
            "[controller]",
            f'protocol = "{self.robot.protocol}"',
            f"baud = {self.baud}",
        ]
        for j, m in self.robot.motors.items():
            lo, hi, out_lo, out_hi = self._range(j)
            lines += [
                "",
                "[[axis]]",
                f'name = "{j}"',
                f"channel = {m.id}",
                f"min = {float(lo)!r}",
                f"max = {float(hi)!r}",
                f"out_min = {int(out_lo)}",
                f"out_max = {int(out_hi)}",
            ]
            for k, v in self.limits[j].items():
                lines.append(f"{k} = {v!r}")
            if j == "gripper":
                lines.append(f"max_torque = {self.gripper_torque!r}")
        return "\n".join(lines) + "\n"

    @property
    def action_features(self) -> Dict[str, type]:
        """``{"<joint>.pos": float}``, as LeRobot's follower."""
        return {f"{j}.pos": float for j in self.robot.motors}

    @property
    def observation_features(self) -> Dict[str, type]:
        """``{"<joint>.pos": float}`` (no cameras here)."""
        return self.action_features

    @property
    def is_connected(self) -> bool:
        return self._stream is not None and self._stream.running

    def connect(self) -> None:
        """Opens the bus: every servo must answer (its position is read,
        and the joints stay there until the first action), then torque on
        and the gripper's torque limit. Raises ``LinkError`` otherwise."""
        if self.is_connected:
            raise LinkError(f"{self.robot.name} on {self.port} is already connected")
        if self.port is None:
            raise PlanError("port: give the bus's serial port (e.g. /dev/ttyACM0, COM3)")
        self._stream = Streamer(
            self._motion,
            port=self.port,
            verify=True,
            on_stop="off" if self.disable_torque_on_disconnect else "hold",
            log=self.log,
        )

    def _connected(self) -> Streamer:
        if self._stream is None:
            raise LinkError(f"{self.robot.name} on {self.port} is not connected: call connect()")
        return self._stream

    def send_action(self, action: Mapping[str, Any]) -> Dict[str, float]:
        """Takes a LeRobot action, ``{"<joint>.pos": value}`` in the
        joints' normalized units (other keys are ignored, as LeRobot does);
        the tracker moves each joint there within its limits. Returns the
        action as sent: each value bounded to its joint's range."""
        stream = self._connected()
        goal: Dict[str, float] = {}
        for key, value in action.items():
            if not key.endswith(".pos"):
                continue
            joint = key[: -len(".pos")]
            if joint not in self.robot.motors:
                raise PlanError(f"action: {key!r} is not a joint of the {self.robot.name} ({', '.join(self.action_features)})")
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise PlanError(f"action[{key!r}] = {value!r} is not a number") from None
            if not math.isfinite(v):
                raise PlanError(f"action[{key!r}] = {v} is not a finite number")
            lo, hi, _, _ = self._range(joint)
            goal[joint] = min(max(v, lo), hi)
        if goal:
            stream.set_target(goal)
        return {f"{j}.pos": v for j, v in goal.items()}

    def get_observation(self) -> Dict[str, float]:
        """``{"<joint>.pos": value}``: where each joint was last read back
        (the last setpoint sent, for a joint not read back yet), in its
        normalized units."""
        stream = self._connected()
        read = stream.read_back or []
        sent = stream.position
        out: Dict[str, float] = {}
        for k, j in enumerate(self.robot.motors):
            got = read[k] if k < len(read) else None
            v = float(sent[k]) if got is None else got
            if self.norm_modes[j] is not MotorNormMode.DEGREES:
                # LeRobot bounds a position to the calibrated range first.
                lo, hi, _, _ = self._range(j)
                v = min(max(v, lo), hi)
            out[f"{j}.pos"] = float(v)
        return out

    def disconnect(self) -> Summary:
        """Brings the joints to rest within their limits, then switches the
        torque off (with ``disable_torque_on_disconnect``) and closes the
        port. Returns the stream's ``Summary``."""
        stream = self._connected()
        self._stream = None
        return stream.stop()

    def __enter__(self) -> "Arm":
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._stream is not None:
            self.disconnect()

    def __repr__(self) -> str:
        state = "connected" if self.is_connected else "not connected"
        return f"<Arm {self.robot.name} on {self.port}: {state}>"
