"""servoease: smooth servo motion from Python.

Eases, time-optimal and S-curve profiles and synchronized moves, planned
and sampled into numpy arrays; motion files, loaded, validated, planned
and streamed exactly as the ``servoease`` tool does; the online tracker,
stepped from Python or run by a background ``Streamer`` that takes
targets at any rate and sends tracked setpoints to Dynamixel, Feetech,
LX-16A, Maestro and SSC-32 controllers at the servo rate; a simulated
controller for tests; and ``servoease.lerobot.Arm``, a drop-in follower
for LeRobot's SO-100/SO-101 and Koch arms.

Errors: ``PlanError`` (a ``ValueError``) for what the caller gave,
``MotionFileError`` (a ``PlanError``) for a motion file, with its line and
key, and ``LinkError`` (an ``OSError``) for ports and controllers.
"""

from ._servoease import (
    EASES,
    PROTOCOLS,
    Axis,
    Ease,
    LinkError,
    Motion,
    MotionFileError,
    Plan,
    PlanError,
    Profile,
    Simulator,
    Streamer,
    Summary,
    Tracker,
    __version__,
)

__all__ = [
    "EASES",
    "PROTOCOLS",
    "Axis",
    "Ease",
    "LinkError",
    "Motion",
    "MotionFileError",
    "Plan",
    "PlanError",
    "Profile",
    "Simulator",
    "Streamer",
    "Summary",
    "Tracker",
    "__version__",
]
