"""``builtin_interfaces/Time`` <-> integer nanoseconds.

:func:`stamp_to_ns` is duck-typed (``sec`` and ``nanosec``), so it works on
rclpy messages and on rosbags' deserialised ones alike.
"""

from __future__ import annotations

__all__ = ["stamp_to_ns", "ns_to_stamp"]

_NS = 1_000_000_000


def stamp_to_ns(stamp) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time`` (``sec * 1e9 + nanosec``)."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def ns_to_stamp(stamp_ns: int):
    """A ``builtin_interfaces/Time`` for ``stamp_ns`` (>= 0)."""
    from builtin_interfaces.msg import Time

    s, ns = divmod(int(stamp_ns), _NS)
    return Time(sec=s, nanosec=ns)
