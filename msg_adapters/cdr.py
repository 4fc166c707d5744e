"""Serialized (CDR) messages on the 1 kHz path, without rclpy.

The node takes ``legs`` as serialized bytes and publishes ``pose`` and
``pose_with_bounds`` as serialized bytes: converting a message between its
C and Python forms is most of what a sample costs a Python node. The layouts
are fixed by the ROS 2 message definitions and plain CDR (OMG DDS-XTypes,
XCDR version 1, as Fast DDS writes it): a 4-byte encapsulation header
(``00 01 00 00``: little-endian CDR), then each field aligned to its own
size, counted from the end of the header; a string is a ``uint32`` length
(its NUL included), the bytes and the NUL; a sequence is a ``uint32`` count
and its elements.

- :class:`JointStateReader` reads a ``sensor_msgs/JointState`` into the
  stamp and the six readings in robot order, by the same name matching as
  :func:`msg_adapters.joint_state_to_measurement` (one function,
  :func:`msg_adapters.inputs.legs_in_robot_order`, serves both). Malformed
  bytes raise :class:`AdapterError`, never anything else.
- :class:`PoseWriter` writes ``geometry_msgs/PoseStamped`` and
  ``geometry_msgs/PoseWithCovarianceStamped`` into preallocated buffers.

Tests check both against rclpy's own serialisation
(``rclpy.serialization``) on random messages.
"""

from __future__ import annotations

import struct
from typing import Sequence

from gough_dk_ros.results import CertifyResult

from .bounds import bounds_diagonal, unique_solution
from .errors import AdapterError
from .inputs import legs_in_robot_order

__all__ = ["CDR_LE_HEADER", "JointStateReader", "PoseWriter"]

CDR_LE_HEADER = b"\x00\x01\x00\x00"
"""Encapsulation header of little-endian plain CDR (the only one read here)."""

_NS = 1_000_000_000
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_MAX_COUNT = 1 << 20  # a sequence longer than this is no leg message


class JointStateReader:
    """Reads serialized ``sensor_msgs/JointState`` messages.

    ``leg_names``: the joint name of each leg, robot order (validated by
    :func:`msg_adapters.check_leg_names` by the caller). The name order of
    the last message is cached, so a driver that always sends the same names
    costs one comparison.
    """

    def __init__(self, leg_names: Sequence[str]):
        self.leg_names = tuple(leg_names)
        self._names_key: bytes | None = None  # the names section of the last message read, its count
        self._n_names = -1
        self._order: list[int] | None = None

    def read(self, raw: bytes) -> tuple[int, list[float]]:
        """``(stamp_ns, readings)``: the six readings (m) in robot order.

        Raises
        ------
        AdapterError
            naming the problem (with the stamp when it could be read).
        """
        n = len(raw)
        if n < 16 or raw[:2] != b"\x00\x01":
            kind = "too short" if n < 16 else f"encapsulation {bytes(raw[:4]).hex()} (expected little-endian CDR 00010000)"
            raise AdapterError(f"serialized JointState: {kind}")
        sec, nsec = _STAMP.unpack_from(raw, 4)
        stamp = sec * _NS + nsec
        try:
            p = _skip_string(raw, 12, n)  # header.frame_id
            names_at = p
            count, p = _count(raw, p, n)
            for _ in range(count):
                p = _skip_string(raw, p, n)
            names_key = raw[names_at:p]
            count_pos, p = _count(raw, p, n)
            p = _align(p, 8)
            if p + 8 * count_pos > n:
                raise AdapterError(f"serialized JointState: {count_pos} positions but {n - p} bytes left", stamp)
            positions = list(struct.unpack_from(f"<{count_pos}d", raw, p))
            if names_key == self._names_key and count_pos == self._n_names:  # the names of the last message
                order = self._order
            else:
                q = _count(raw, names_at, n)[1]
                names: list[str] = []
                for _ in range(count):
                    s, q = _string(raw, q, n)
                    names.append(s)
                order = legs_in_robot_order(names, count_pos, self.leg_names, stamp)
                self._names_key, self._n_names, self._order = names_key, count, order
        except struct.error:
            raise AdapterError("serialized JointState: truncated", stamp) from None
        return stamp, positions if order is None else [positions[i] for i in order]


def _align(p: int, k: int) -> int:
    """``p`` rounded up to a multiple of ``k`` counted from the payload (byte 4)."""
    return 4 + ((p - 4 + k - 1) & -k)


def _count(raw, p: int, n: int) -> tuple[int, int]:
    p = _align(p, 4)
    (c,) = _U32.unpack_from(raw, p)
    if c > _MAX_COUNT:
        raise AdapterError(f"serialized JointState: a sequence of {c} entries")
    return c, p + 4


def _skip_string(raw, p: int, n: int) -> int:
    """The end of the string at ``p`` (checked: a length, the bytes, a NUL)."""
    p = _align(p, 4)
    (length,) = _U32.unpack_from(raw, p)
    end = p + 4 + length
    if length == 0 or end > n or raw[end - 1] != 0:
        raise AdapterError("serialized JointState: a malformed string")
    return end


def _string(raw, p: int, n: int) -> tuple[str, int]:
    end = _skip_string(raw, p, n)
    try:
        return bytes(raw[_align(p, 4) + 4 : end - 1]).decode("utf-8"), end
    except UnicodeDecodeError:
        raise AdapterError("serialized JointState: a joint name that is not UTF-8") from None


class PoseWriter:
    """Serialized ``PoseStamped`` and ``PoseWithCovarianceStamped`` of a
    unique verdict, in ``frame_id``. The header bytes are built once; each
    call packs the stamp, the pose and, for the second, the covariance
    diagonal (:func:`msg_adapters.bounds.bounds_diagonal`; the other 30
    entries stay 0) into the writer's own buffer and returns the bytes."""

    def __init__(self, frame_id: str):
        if "\x00" in frame_id:
            raise ValueError(f"frame_id {frame_id!r} holds a NUL character")
        try:
            fid = frame_id.encode("utf-8") + b"\x00"
        except UnicodeEncodeError:
            raise ValueError(f"frame_id {frame_id!r} is not UTF-8 text (a lone surrogate)") from None
        head = CDR_LE_HEADER + b"\x00" * 8 + _U32.pack(len(fid)) + fid
        self._pose_at = _align(len(head), 8)
        head = head.ljust(self._pose_at, b"\x00")
        self._pose = bytearray(head + b"\x00" * 56)
        self._bounds = bytearray(head + b"\x00" * (56 + 288))
        self._pack_pose = struct.Struct("<7d").pack_into
        self._cov_at = self._pose_at + 56
        self._cov_diag = [self._cov_at + 8 * 7 * i for i in range(6)]
        self._f64 = struct.Struct("<d").pack_into

    def _fill(self, buf: bytearray, stamp_ns: int, pose) -> None:
        s, ns = divmod(int(stamp_ns), _NS)
        _STAMP.pack_into(buf, 4, s, ns)
        self._pack_pose(buf, self._pose_at, *pose.position.tolist(), *pose.orientation.tolist())

    def pose_stamped(self, result: CertifyResult, stamp_ns: int) -> bytes:
        self._fill(self._pose, stamp_ns, unique_solution(result).pose)
        return bytes(self._pose)

    def pose_with_bounds(self, result: CertifyResult, stamp_ns: int) -> bytes:
        buf = self._bounds
        self._fill(buf, stamp_ns, unique_solution(result).pose)
        for at, v in zip(self._cov_diag, bounds_diagonal(result)):
            self._f64(buf, at, v)
        return bytes(buf)
