"""Tracker outcomes -> ROS messages (imports the rclpy message types).

The numbers come from :mod:`.bounds` (plain, so a bag writer with another
message library, or the serialized path of :mod:`.cdr`, reuses them).
"""

from __future__ import annotations

from typing import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from std_msgs.msg import Bool
from visualization_msgs.msg import Marker

from gough_dk_ros.results import CertifyResult
from gough_dk_ros.tracker import StopReason, TrackerStats

from .bounds import bounds_covariance, position_half_widths, unique_solution as _unique
from .stamps import ns_to_stamp

__all__ = [
    "MARKER_MIN_SCALE_M",
    "position_half_widths",
    "bounds_covariance",
    "pose_stamped",
    "pose_with_bounds",
    "stop_msg",
    "enclosure_marker",
    "delete_marker",
    "diagnostic_level",
    "diagnostics",
]

MARKER_MIN_SCALE_M = 1e-6
"""Smallest edge (m) of the enclosure cube, for display only: RViz does not
draw a zero-size cube. It only ever enlarges the drawn box."""


def _fill_header(header, stamp_ns: int, frame_id: str) -> None:
    s, ns = divmod(int(stamp_ns), 1_000_000_000)
    header.stamp.sec, header.stamp.nanosec = s, ns
    header.frame_id = frame_id


def _fill_pose(msg_pose, pose) -> None:
    position, o = msg_pose.position, msg_pose.orientation
    position.x, position.y, position.z = pose.position.tolist()
    o.x, o.y, o.z, o.w = pose.orientation.tolist()


def pose_stamped(result: CertifyResult, stamp_ns: int, frame_id: str, msg: PoseStamped | None = None) -> PoseStamped:
    """The certified pose (unique verdicts only), stamped with the sample's
    measurement time, in ``frame_id`` (the base frame). ``msg``: a message
    to fill instead of a new one (the node reuses its own)."""
    msg = PoseStamped() if msg is None else msg
    _fill_header(msg.header, stamp_ns, frame_id)
    _fill_pose(msg.pose, _unique(result).pose)
    return msg


def pose_with_bounds(
    result: CertifyResult, stamp_ns: int, frame_id: str, msg: PoseWithCovarianceStamped | None = None
) -> PoseWithCovarianceStamped:
    """The certified pose with its bounds as covariance (:func:`bounds_covariance`)."""
    msg = PoseWithCovarianceStamped() if msg is None else msg
    _fill_header(msg.header, stamp_ns, frame_id)
    _fill_pose(msg.pose.pose, _unique(result).pose)
    msg.pose.covariance = bounds_covariance(result)
    return msg


def stop_msg(stop: bool) -> Bool:
    return Bool(data=bool(stop))


def enclosure_marker(
    result: CertifyResult, stamp_ns: int, frame_id: str, ns: str = "enclosure", msg: Marker | None = None
) -> Marker:
    """A CUBE spanning the certified position bounds (axis-aligned in
    ``frame_id``), translucent green, id 0 in namespace ``ns``; each edge at
    least :data:`MARKER_MIN_SCALE_M`."""
    b = _unique(result).position_bounds.tolist()
    m = Marker() if msg is None else msg
    _fill_header(m.header, stamp_ns, frame_id)
    m.ns, m.id, m.type, m.action = ns, 0, Marker.CUBE, Marker.ADD
    m.pose.position.x, m.pose.position.y, m.pose.position.z = ((lo + hi) / 2 for lo, hi in b)
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = (max(hi - lo, MARKER_MIN_SCALE_M) for lo, hi in b)
    m.color.r, m.color.g, m.color.b, m.color.a = 0.1, 0.9, 0.2, 0.6
    m.frame_locked = False
    return m


def delete_marker(stamp_ns: int, frame_id: str, ns: str = "enclosure") -> Marker:
    """Removes the enclosure cube (published when the stop latches, so RViz
    does not keep showing a box that no longer holds)."""
    m = Marker()
    m.header.stamp = ns_to_stamp(stamp_ns)
    m.header.frame_id = frame_id
    m.ns, m.id, m.type, m.action = ns, 0, Marker.CUBE, Marker.DELETE
    return m


def diagnostic_level(stats: TrackerStats) -> bytes:
    """OK while tracking; WARN when not (yet) localised, or during a soft
    stop (it recovers by itself); ERROR on a latched stop (it needs
    ``~/reset``). In rclpy the level is ``bytes``."""
    if not stats.stopped:
        return DiagnosticStatus.OK
    if stats.latched and stats.stop_reason is not StopReason.NOT_LOCALISED:
        return DiagnosticStatus.ERROR
    return DiagnosticStatus.WARN


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return ", ".join(f"{k}={v[k]}" for k in sorted(v)) or "none"
    if hasattr(v, "value"):  # enums
        return str(v.value)
    return str(v)


def _episode_text(e) -> str:
    if e is None:
        return "none"
    kind = "hard" if e.hard else "soft"
    end = (f"came back by {e.recovered_by} after {e.duration_s * 1e3:.1f} ms without a certified pose"
           if e.duration_s is not None else ("ended by " + e.recovered_by if e.recovered_by else "open"))
    return f"{e.cause.value} ({kind}): {end}"


def diagnostics(
    stats: TrackerStats,
    node_name: str,
    stamp_ns: int,
    hardware_id: str = "",
    extra: Mapping[str, object] | None = None,
) -> DiagnosticArray:
    """One ``DiagnosticStatus`` named ``"<node_name>: tracker"`` with the
    tracker's counters as key/values (plus ``extra``)."""
    st = DiagnosticStatus()
    st.name = f"{node_name}: tracker"
    st.hardware_id = hardware_id
    st.level = diagnostic_level(stats)
    if stats.stopped:  # the cause, kept until the stop ends; the latest sample's message is a value
        kind = "latched until ~/reset" if stats.latched else "recovering"
        st.message = f"STOP ({stats.stop_reason.value}, {kind}): {stats.stop_message or stats.last_message}"
    else:
        st.message = f"tracking: {stats.last_message}"
    p50 = None if stats.solve_time_p50_s is None else stats.solve_time_p50_s * 1e3
    p99 = None if stats.solve_time_p99_s is None else stats.solve_time_p99_s * 1e3
    tmax = None if stats.solve_time_max_s is None else stats.solve_time_max_s * 1e3
    last = stats.episodes[-1] if stats.episodes else None
    values = {
        "stop": stats.stopped,
        "stop_reason": stats.stop_reason,
        "latched": stats.latched,
        "acquiring": stats.acquiring,
        "last_verdict": stats.last_verdict,
        "last_message": stats.last_message,
        "stop_message": stats.stop_message if stats.stopped else "",
        "stop_stamp_ns": stats.stop_stamp_ns if stats.stopped else 0,
        "samples": stats.samples,
        "accepted": stats.accepted,
        "unique": stats.unique,
        "multiple": stats.multiple,
        "none": stats.none,
        "undecided": stats.undecided,
        "rejected": stats.rejected,
        "rejected_by_reason": stats.rejected_by_reason,
        "stops": stats.stops,
        "stops_by_reason": stats.stops_by_reason,
        "soft_stops": stats.soft_stops,
        "hard_stops": stats.hard_stops,
        "recoveries": stats.recoveries,
        "recoveries_by": stats.recoveries_by,
        "rides": stats.rides,
        "missed_by_reason": stats.missed_by_reason,
        "uncertified_ms": 1e3 * stats.uncertified_s,
        "longest_uncertified_ms": 1e3 * stats.longest_uncertified_s,
        "stopped_total_s": stats.stopped_s,
        "excused_stall_ms": 1e3 * stats.excused_stall_s,
        "last_episode": _episode_text(last),
        "relocalisations": stats.relocalisations,
        "relocalisation_failures": stats.relocalisation_failures,
        "solve_time_p50_ms": p50,
        "solve_time_p99_ms": p99,
        "solve_time_max_ms": tmax,
        "position_half_width_max_m": stats.last_position_half_width_m,
        "orientation_bound_rad": stats.last_orientation_bound_rad,
        "errors_m": stats.errors,
    }
    values.update(extra or {})
    st.values = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_stamp(stamp_ns)
    arr.status = [st]
    return arr
