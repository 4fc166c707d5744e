"""Input messages -> plain values.

Every function is duck-typed on the message fields (``header.stamp``,
``name``, ``position``, ``data``), so it takes rclpy messages and rosbags'
deserialised messages alike, and none imports rclpy. A message that cannot
become a plain value raises :class:`~msg_adapters.errors.AdapterError` with
the reason and the message's stamp; the caller counts and reports it
(:meth:`gough_dk_ros.tracker.Tracker.reject`).

Values (readings, half-widths) are *not* range-checked here beyond what the
shape requires: NaN, infinite and negative readings go through, and the
tracker rejects them with the same reasons whatever the input shape.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from gough_dk_ros.tracker import Measurement

from .errors import AdapterError
from .stamps import stamp_to_ns

__all__ = [
    "DEFAULT_LEG_NAMES",
    "check_leg_names",
    "legs_in_robot_order",
    "joint_state_to_measurement",
    "per_leg_joint_state",
    "float64_reading",
    "errors_from_multiarray",
]

N_LEGS = 6

DEFAULT_LEG_NAMES: tuple[str, ...] = tuple(f"leg{i}" for i in range(1, N_LEGS + 1))
"""Joint names of the legs in robot order, ``leg1`` .. ``leg6``."""


def check_leg_names(names: Sequence[str]) -> tuple[str, ...]:
    """Validate the ``leg_names`` setting: 6 distinct non-empty strings.

    Raises :class:`AdapterError` (an ``InputError``) naming ``leg_names``.
    """
    names = tuple(names)
    if len(names) != N_LEGS:
        raise AdapterError(f"leg_names: expected {N_LEGS} names, got {len(names)}")
    for n in names:
        if not isinstance(n, str) or not n:
            raise AdapterError(f"leg_names: every name must be a non-empty string, got {n!r}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise AdapterError(f"leg_names: duplicate names {dup}")
    return names


def _positions(msg, stamp: int) -> np.ndarray:
    try:
        return np.asarray(msg.position, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise AdapterError("position is not an array of numbers", stamp) from None


def legs_in_robot_order(names: Sequence[str], n_positions: int, leg_names: Sequence[str], stamp: int = 0) -> list[int] | None:
    """Where each leg's reading is among a JointState's ``position``: the
    index of ``leg_names[i]`` in ``names``, robot order; None when ``names``
    is empty and there are exactly 6 positions (robot order by convention).
    The rules are those of :func:`joint_state_to_measurement`.

    Raises :class:`AdapterError` with the reason and ``stamp``.
    """
    names = list(names)
    if not names:
        if n_positions != N_LEGS:
            raise AdapterError(f"no joint names and {n_positions} positions (need {N_LEGS} in robot order)", stamp)
        return None
    if n_positions != len(names):
        raise AdapterError(f"{len(names)} joint names but {n_positions} positions", stamp)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise AdapterError(f"duplicate joint names {dup}", stamp)
    missing = [n for n in leg_names if n not in names]
    extra = [n for n in names if n not in leg_names]
    if missing or extra:
        parts = ([f"missing legs {missing}"] if missing else []) + ([f"unexpected joints {extra}"] if extra else [])
        raise AdapterError("; ".join(parts) + f" (expected {list(leg_names)})", stamp)
    index = {n: i for i, n in enumerate(names)}
    return [index[n] for n in leg_names]


def joint_state_to_measurement(msg, leg_names: Sequence[str], errors) -> Measurement:
    """A ``sensor_msgs/JointState`` with the six legs -> :class:`Measurement`.

    Parameters
    ----------
    msg: the JointState. ``position`` holds the readings (m), ``header.stamp``
        the measurement time; ``velocity`` and ``effort`` are ignored.
    leg_names: the joint name of each leg, robot order (validated with
        :func:`check_leg_names` by the caller, once).
    errors: the half-widths (m) to apply, robot order (the latest known).

    Name matching (:func:`legs_in_robot_order`):

    - ``name`` lists each of ``leg_names`` exactly once, in any order, and
      nothing else; ``position`` has as many entries as ``name``. The readings
      are reordered to the robot's order.
    - A missing, an extra or a duplicated name rejects the message, with
      the names in the reason.
    - **Empty ``name`` with exactly 6 positions is accepted as robot order.**
      JointState allows empty arrays and simple drivers publish positions
      only; the order is then the robot's by convention. Any other size is
      rejected.

    The node reads the same message serialized, with
    :class:`msg_adapters.cdr.JointStateReader`, by the same rules.

    Raises
    ------
    AdapterError
        with the reason and the stamp.
    """
    stamp = stamp_to_ns(msg.header.stamp)
    pos = _positions(msg, stamp)
    order = legs_in_robot_order(msg.name, pos.size, leg_names, stamp)
    lengths = pos if order is None else pos[order]
    return Measurement(lengths, np.asarray(errors, dtype=float), stamp)


def per_leg_joint_state(msg, leg_name: str) -> tuple[float, int]:
    """One leg's reading and stamp (ns) from its own JointState topic.

    The entry named ``leg_name`` when ``name`` has it (exactly once);
    otherwise the only position when there is exactly one (the topic
    identifies the leg, whatever the driver calls its joint). Anything else
    is rejected.
    """
    stamp = stamp_to_ns(msg.header.stamp)
    pos = _positions(msg, stamp)
    names = list(msg.name)
    if names and len(names) != pos.size:
        raise AdapterError(f"{len(names)} joint names but {pos.size} positions", stamp)
    hits = [i for i, n in enumerate(names) if n == leg_name]
    if len(hits) > 1:
        raise AdapterError(f"joint {leg_name!r} appears {len(hits)} times", stamp)
    if hits:
        return float(pos[hits[0]]), stamp
    if pos.size == 1:
        return float(pos[0]), stamp
    raise AdapterError(f"no joint {leg_name!r} among {names} and {pos.size} positions (need 1)", stamp)


def float64_reading(msg, receive_ns: int) -> tuple[float, int]:
    """One leg's reading from a ``std_msgs/Float64``.

    Float64 has no stamp, so the **receive time** is the measurement time.
    It is later than the true sampling time by the transport latency, which
    the tracker cannot bound: ``linear_margin``/``angular_margin`` must
    cover it (prefer stamped JointState when the driver offers it).
    """
    try:
        return float(msg.data), int(receive_ns)
    except (TypeError, ValueError):
        raise AdapterError("data is not a number", receive_ns) from None


def errors_from_multiarray(msg) -> np.ndarray:
    """The six half-widths (m) of a ``std_msgs/Float64MultiArray``
    (``leg_errors``), robot order; ``layout`` is ignored.

    Raises :class:`AdapterError` unless there are exactly 6 finite values
    >= 0.
    """
    try:
        e = np.asarray(msg.data, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise AdapterError("leg_errors: data is not an array of numbers") from None
    if e.size != N_LEGS:
        raise AdapterError(f"leg_errors: expected {N_LEGS} half-widths, got {e.size}")
    if not np.isfinite(e).all():
        raise AdapterError(f"leg_errors: half-widths must be finite, got {e.tolist()}")
    if (e < 0).any():
        raise AdapterError(f"leg_errors: half-widths must be >= 0, got {e.tolist()}")
    e = e.copy()
    e.setflags(write=False)  # read-only: each Measurement shares it
    return e
