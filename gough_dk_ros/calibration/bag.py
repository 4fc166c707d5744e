"""Calibration records from a rosbag2 bag (MCAP or sqlite3, read with
rosbags): ``geometry_msgs/PoseStamped`` from the external measuring device
and ``sensor_msgs/JointState`` legs, matched by stamp.

Each pose is matched to the legs message nearest in stamp; a pair farther
apart than the tolerance is skipped (and counted), and a legs message is
used once at most. The legs are read with the node's adapter (names in any
order, or empty names with six positions in robot order). Every problem is
a :class:`~.measurements.CalibrationDataError` naming the bag and stamp.
"""

from __future__ import annotations

import bisect
import os
from dataclasses import dataclass

import numpy as np

from .measurements import CalibrationDataError, Measurements

__all__ = ["BagRecords", "read_bag"]

POSE_TYPE = "geometry_msgs/msg/PoseStamped"
LEGS_TYPE = "sensor_msgs/msg/JointState"


@dataclass(frozen=True)
class BagRecords:
    """The matched records and what was left out."""

    measurements: Measurements
    unmatched_poses: int
    legs_messages: int


def read_bag(path: str | os.PathLike[str], *, pose_topic: str, legs_topic: str, tolerance_s: float,
             leg_names=None) -> BagRecords:
    """Records from the bag at ``path`` (error bounds not set: give them
    with :meth:`Measurements.with_errors`)."""
    from msg_adapters.errors import AdapterError
    from msg_adapters.inputs import DEFAULT_LEG_NAMES, joint_state_to_measurement
    from rosbags.typesys import Stores, get_typestore

    from ..ros.bagio import BagError, open_reader, select
    from ..ros.bags import pose_messages

    if not (np.isfinite(tolerance_s) and tolerance_s >= 0):
        raise CalibrationDataError(f"sync tolerance: expected a finite number >= 0 (seconds), got {tolerance_s!r}")
    source = os.fspath(path)
    names = DEFAULT_LEG_NAMES if leg_names is None else tuple(leg_names)
    ts = get_typestore(Stores.ROS2_JAZZY)
    try:
        reader = open_reader(source)
    except BagError as exc:
        raise CalibrationDataError(str(exc)) from None
    try:
        try:
            pose_conns = select(reader, pose_topic, POSE_TYPE, required=True)
            legs_conns = select(reader, legs_topic, LEGS_TYPE, required=True)
        except BagError as exc:
            raise CalibrationDataError(str(exc)) from None
        legs: dict[int, np.ndarray] = {}
        for conn, _, raw in reader.messages(connections=legs_conns):
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            try:
                m = joint_state_to_measurement(msg, names, np.zeros(6))
            except AdapterError as exc:
                raise CalibrationDataError(f"{source}: legs message: {exc}") from None
            if not np.isfinite(m.lengths).all():
                raise CalibrationDataError(f"{source}: legs message stamped {m.stamp_ns} ns: a reading is not finite")
            legs[m.stamp_ns] = m.lengths
        poses = list(pose_messages(reader, pose_conns))
    finally:
        reader.close()
    stamps = sorted(legs)
    tol_ns = int(round(tolerance_s * 1e9))
    used: set[int] = set()
    pos, quat, readings, labels = [], [], [], []
    unmatched = 0
    for stamp, p, q in sorted(poses, key=lambda r: r[0]):
        k = bisect.bisect_left(stamps, stamp)
        near = [s for s in stamps[max(k - 1, 0):k + 1] if s not in used]
        best = min(near, key=lambda s: abs(s - stamp), default=None)
        if best is None or abs(best - stamp) > tol_ns:
            unmatched += 1
            continue
        used.add(best)
        pos.append(p)
        quat.append(q)
        readings.append(legs[best])
        labels.append(f"{source} pose stamped {stamp} ns")
    if not labels:
        raise CalibrationDataError(
            f"{source}: no pose on {pose_topic!r} has a legs message on {legs_topic!r} within {tolerance_s:g} s "
            f"({len(poses)} poses, {len(legs)} legs messages)"
        )
    m = Measurements(np.array(pos, float), np.array(quat, float), np.array(readings, float), None, tuple(labels), source)
    return BagRecords(m, unmatched, len(legs))
