"""ROS messages <-> the plain types of :mod:`gough_dk_ros.tracker`.

No node logic lives here: each function converts one message (or one
outcome) and nothing else.

- :mod:`.inputs` (no rclpy import, duck-typed, works on rosbags messages):
  ``sensor_msgs/JointState`` -> :class:`~gough_dk_ros.tracker.Measurement`
  with name matching; per-leg JointState / ``std_msgs/Float64`` readings;
  ``std_msgs/Float64MultiArray`` -> half-widths.
- :mod:`.sync` (plain Python): :class:`LegSynchroniser` for six per-leg
  topics, and the skew widening of the half-widths.
- :mod:`.cdr` (plain Python): serialized JointState in, serialized
  PoseStamped and PoseWithCovarianceStamped out, for the 1 kHz path.
- :mod:`.bounds` (plain): the certified half-widths and the covariance
  diagonal that carries them.
- :mod:`.outputs` (rclpy message types): PoseStamped,
  PoseWithCovarianceStamped (bounds as covariance), Bool, Marker,
  DiagnosticArray. Imported on first use, so the input side works without
  the ROS message packages.
"""

from __future__ import annotations

import importlib

from .bounds import bounds_covariance, bounds_diagonal, position_half_widths
from .cdr import JointStateReader, PoseWriter
from .errors import AdapterError
from .inputs import (
    DEFAULT_LEG_NAMES,
    check_leg_names,
    errors_from_multiarray,
    float64_reading,
    joint_state_to_measurement,
    legs_in_robot_order,
    per_leg_joint_state,
)
from .stamps import ns_to_stamp, stamp_to_ns
from .sync import LegSynchroniser, SyncedSample, SyncStats, skew_inflated_errors

_OUTPUTS = (
    "MARKER_MIN_SCALE_M",
    "pose_stamped",
    "pose_with_bounds",
    "stop_msg",
    "enclosure_marker",
    "delete_marker",
    "diagnostic_level",
    "diagnostics",
)

__all__ = [
    "AdapterError",
    "DEFAULT_LEG_NAMES",
    "check_leg_names",
    "legs_in_robot_order",
    "joint_state_to_measurement",
    "per_leg_joint_state",
    "float64_reading",
    "errors_from_multiarray",
    "stamp_to_ns",
    "ns_to_stamp",
    "LegSynchroniser",
    "SyncedSample",
    "SyncStats",
    "skew_inflated_errors",
    "position_half_widths",
    "bounds_diagonal",
    "bounds_covariance",
    "JointStateReader",
    "PoseWriter",
    *_OUTPUTS,
]


def __getattr__(name: str):
    if name in _OUTPUTS:
        return getattr(importlib.import_module(".outputs", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
