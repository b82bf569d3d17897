"""Types of servoease's compiled module (re-exported by ``servoease``)."""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, final, overload

import numpy as np
import numpy.typing as npt
from typing_extensions import TypeAlias

__all__ = [
    "Axis",
    "EASES",
    "Ease",
    "LinkError",
    "Motion",
    "MotionFileError",
    "PROTOCOLS",
    "Plan",
    "PlanError",
    "Profile",
    "Simulator",
    "Streamer",
    "Summary",
    "Tracker",
    "__version__",
]

__version__: str
EASES: List[str]
"""The eases by the names motion files give them."""
PROTOCOLS: List[str]
"""The controller protocols, as motion files spell them."""

_FloatArray: TypeAlias = npt.NDArray[np.float64]
_ArrayLike: TypeAlias = npt.ArrayLike
_PathLike: TypeAlias = Union[str, "os.PathLike[str]"]

class PlanError(ValueError):
    """A limit, target, rate, ease or motion file servoease refuses; the
    message names what and where."""

class MotionFileError(PlanError):
    """A motion file servoease refuses, with the tool's message."""

    file: str
    line: int
    """1-based; 0 where unknown."""
    column: int
    key: str
    """The key at fault, like ``moves[3].k1`` (empty where none)."""
    reason: str

class LinkError(OSError):
    """A port that cannot be opened or failed, or a controller that
    stopped answering. Raised by a failed stream with ``summary``: what
    was sent."""

    summary: "Summary"

@final
class Ease:
    """A normalized ease: progress ``s`` from 0 to 1 over ``t`` from 0 to 1."""

    def __new__(
        cls,
        name: str,
        *,
        k1: Optional[float] = None,
        k2: Optional[float] = None,
        t1: Optional[float] = None,
        t2: Optional[float] = None,
        keys: Optional[Sequence[Sequence[float]]] = None,
    ) -> "Ease": ...
    @property
    def name(self) -> str: ...
    @overload
    def __call__(self, t: float) -> float: ...
    @overload
    def __call__(self, t: _ArrayLike) -> _FloatArray: ...
    @overload
    def eval(self, t: float) -> Tuple[float, float, float]: ...
    @overload
    def eval(self, t: _ArrayLike) -> Tuple[_FloatArray, _FloatArray, _FloatArray]: ...

@final
class Profile:
    """A move of one or more axes over a finite time (seconds), clamped to
    ``[0, duration]``."""

    @staticmethod
    def time_optimal(
        start: float,
        end: float,
        max_velocity: float,
        max_acceleration: float,
        *,
        max_deceleration: Optional[float] = None,
        start_velocity: float = 0.0,
        shape: str = "constant",
    ) -> "Profile": ...
    @staticmethod
    def s_curve(
        start: float,
        end: float,
        max_velocity: float,
        max_acceleration: float,
        max_jerk: float,
        *,
        start_velocity: float = 0.0,
        start_acceleration: float = 0.0,
    ) -> "Profile": ...
    @staticmethod
    def eased(start: float, end: float, duration: float, ease: Union[str, Ease, None] = None) -> "Profile": ...
    @staticmethod
    def synchronized(
        start: Sequence[float],
        end: Sequence[float],
        max_velocity: Union[float, Sequence[float]],
        max_acceleration: Union[float, Sequence[float]],
        max_jerk: Union[float, Sequence[float], None] = None,
        *,
        shape: str = "constant",
    ) -> "Profile": ...
    @property
    def duration(self) -> float: ...
    @property
    def axes(self) -> int: ...
    def at(self, t: Union[float, _ArrayLike]) -> Tuple[Any, Any, Any]:
        """``(position, velocity, acceleration)``: floats for one axis and
        one ``t``, else arrays (``(len(t), axes)`` for several of each)."""
    def sample(self, rate: float) -> Tuple[_FloatArray, _FloatArray, _FloatArray, _FloatArray]:
        """``(t, position, velocity, acceleration)`` at ``k / rate`` and the
        exact end."""

@final
class Axis:
    """One tracked axis's limits."""

    def __new__(
        cls,
        min: float,
        max: float,
        max_velocity: float,
        max_acceleration: float,
        max_jerk: Optional[float] = None,
        *,
        name: Optional[str] = None,
    ) -> "Axis": ...
    name: Optional[str]
    @property
    def min(self) -> float: ...
    @property
    def max(self) -> float: ...
    @property
    def max_velocity(self) -> float: ...
    @property
    def max_acceleration(self) -> float: ...
    @property
    def max_jerk(self) -> Optional[float]: ...

@final
class Tracker:
    """The online tracker, stepped at ``rate`` Hz (ruckig's online
    semantics)."""

    def __new__(
        cls,
        axes: Sequence[Axis],
        rate: float,
        *,
        sync: str = "time",
        start: Optional[Sequence[float]] = None,
    ) -> "Tracker": ...
    def set_target(self, position: Sequence[float], velocity: Optional[Sequence[float]] = None) -> None: ...
    def step(self) -> _FloatArray:
        """The new state, shape ``(3, axes)``: rows position, velocity,
        acceleration."""
    def steps(self, ticks: int) -> Tuple[_FloatArray, _FloatArray, _FloatArray]: ...
    def halt(self) -> None: ...
    def set_state(
        self,
        position: Sequence[float],
        velocity: Optional[Sequence[float]] = None,
        acceleration: Optional[Sequence[float]] = None,
    ) -> None: ...
    @property
    def state(self) -> _FloatArray: ...
    @property
    def settled(self) -> bool: ...
    @property
    def time_to_target(self) -> List[float]: ...
    @property
    def clamped(self) -> int: ...
    @property
    def period(self) -> float: ...
    @property
    def axes(self) -> int: ...

@final
class Plan:
    """A motion's setpoints at a rate, as ``servoease plan`` prints them."""

    t: _FloatArray
    position: _FloatArray
    velocity: _FloatArray
    acceleration: _FloatArray
    axes: List[str]
    rate: float
    outside: int
    def __len__(self) -> int: ...

@final
class Summary:
    """What a stream did; ``str()`` is the tool's own summary."""

    frames: int
    bytes: int
    clamped: int
    elapsed: float
    lateness_p50: float
    lateness_p99: float
    lateness_max: float
    interrupted: bool
    on_stop: str
    targets: int
    latency_p99: float

@final
class Motion:
    """A validated motion file."""

    def __new__(cls, path: _PathLike) -> "Motion": ...
    @staticmethod
    def from_toml(text: str, path: Optional[_PathLike] = None, *, axes_only: bool = False) -> "Motion": ...
    @property
    def path(self) -> "os.PathLike[str]": ...
    @property
    def axes(self) -> List[str]: ...
    @property
    def axis_info(self) -> List[Dict[str, Any]]: ...
    @property
    def controllers(self) -> List[Dict[str, Any]]: ...
    @property
    def rate(self) -> float: ...
    @property
    def duration(self) -> float: ...
    def at(self, t: float) -> _FloatArray: ...
    def plan(self, rate: Optional[float] = None) -> Plan: ...
    def stream(
        self,
        *,
        port: Optional[str] = None,
        ports: Optional[Mapping[str, str]] = None,
        sim: bool = False,
        rate: Optional[float] = None,
        baud: Optional[int] = None,
        verify: bool = False,
        log: Optional[_PathLike] = None,
        on_stop: str = "hold",
        pacing: str = "auto",
    ) -> Summary: ...

@final
class Streamer:
    """Live targets from Python, tracked setpoints at the servo rate."""

    def __new__(
        cls,
        motion: Union[_PathLike, Motion],
        *,
        port: Optional[str] = None,
        ports: Optional[Mapping[str, str]] = None,
        sim: bool = False,
        rate: Optional[float] = None,
        baud: Optional[int] = None,
        verify: bool = False,
        log: Optional[_PathLike] = None,
        on_stop: str = "hold",
        pacing: str = "auto",
        sync: str = "time",
    ) -> "Streamer": ...
    def set_target(
        self,
        position: Union[Mapping[str, float], Sequence[float]],
        velocity: Union[Mapping[str, float], Sequence[float], None] = None,
    ) -> None: ...
    def hold(self) -> None: ...
    def resume(self) -> None: ...
    @property
    def held(self) -> bool: ...
    @property
    def axes(self) -> List[str]: ...
    @property
    def position(self) -> _FloatArray: ...
    @property
    def velocity(self) -> _FloatArray: ...
    @property
    def read_back(self) -> Optional[List[Optional[float]]]: ...
    @property
    def ticks(self) -> Tuple[int, float]: ...
    @property
    def running(self) -> bool: ...
    def wait_settled(self, timeout: Optional[float] = None) -> bool: ...
    def close(self) -> Summary: ...
    def stop(self) -> Summary: ...
    @property
    def summary(self) -> Optional[Summary]: ...
    def __enter__(self) -> "Streamer": ...
    def __exit__(self, exc_type: Optional[type], exc_value: Optional[BaseException], traceback: Optional[object]) -> bool: ...

@final
class Simulator:
    """A simulated controller on a fresh pseudo-terminal (Linux, macOS)."""

    def __new__(
        cls,
        protocol: str,
        *,
        ids: Optional[Sequence[int]] = None,
        baud: Optional[int] = None,
        start: Optional[Mapping[int, float]] = None,
        instant: bool = False,
        options: Optional[Mapping[str, Union[bool, int, str]]] = None,
        seed: Optional[int] = None,
    ) -> "Simulator": ...
    @property
    def port(self) -> str: ...
    @property
    def protocol(self) -> str: ...
    @property
    def running(self) -> bool: ...
    def record(self) -> List[Dict[str, Any]]: ...
    def goal_positions(self, id: int, command: str = "goal_position") -> Tuple[_FloatArray, _FloatArray]: ...
    def position(self, id: int) -> Optional[float]: ...
    def faults(self, line: str) -> None: ...
    def close(self) -> Tuple[int, int]: ...
    def __enter__(self) -> "Simulator": ...
    def __exit__(self, exc_type: Optional[type], exc_value: Optional[BaseException], traceback: Optional[object]) -> bool: ...
