"""Reading and writing rosbag2 bags with `rosbags` (pure Python, MCAP or
sqlite3 storage, rosbag2 format version 9, the ROS 2 Jazzy type store):
neither rosbag2 nor DDS is needed. :mod:`gough_dk_ros.ros.bags` (replay,
play) and :mod:`gough_dk_ros.ros.sim_legs` (its ``bag_path``) both use it.

- :class:`BagWriter` writes rclpy messages. It converts each one field by
  field into the rosbags message of the same type (:func:`to_rosbags`) and
  serialises that with rosbags, because rclpy's own CDR carries trailing
  padding that rosbags refuses to read back.
- :func:`open_reader` and :func:`select` open a bag and pick a topic's
  connections by name and type.

rosbags is imported when a function needs it, not when this module is
imported.
"""

from __future__ import annotations

import os
from typing import Any, Iterable

import numpy as np

from ..errors import GoughDKError, InputError

__all__ = ["BagError", "BagWriter", "STORAGES", "matching", "msgtype_of", "open_reader", "select", "to_rosbags"]

STORAGES = ("mcap", "sqlite3")
"""Storage plugins :class:`BagWriter` can write (``bag_storage``)."""


class BagError(GoughDKError):
    """A bag cannot be read or written, or lacks a topic; the message says which."""



# --------------------------------------------------------------------------- #
# rclpy message -> rosbags message
# --------------------------------------------------------------------------- #
_NUMPY_TYPES = {
    "double": np.float64,
    "float": np.float32,
    "float64": np.float64,
    "float32": np.float32,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "octet": np.uint8,
    "char": np.uint8,
    "byte": np.uint8,
    "boolean": np.bool_,
}


def msgtype_of(msg: Any) -> str:
    """``pkg/msg/Name`` of an rclpy message (instance or class)."""
    cls = msg if isinstance(msg, type) else type(msg)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def _element_type(spec: str) -> tuple[str, bool]:
    """``("double", True)`` for ``sequence<double>``, ``double[36]`` or
    ``sequence<double, 5>``; ``("std_msgs/Header", False)`` for a scalar."""
    if spec.startswith("sequence<"):
        return spec[len("sequence<") : -1].split(",")[0].strip(), True
    if spec.endswith("]"):
        return spec[: spec.index("[")], True
    return spec, False


def to_rosbags(msg: Any, typestore: Any) -> Any:
    """The rosbags message equal, field by field, to the rclpy message ``msg``.

    Primitive arrays become numpy arrays of the rosbags dtype, strings stay
    strings, nested messages are converted recursively.
    """
    cls = typestore.types[msgtype_of(msg)]
    values = {}
    for name, spec in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        base, is_array = _element_type(spec)
        if "/" in base:  # nested message(s)
            values[name] = [to_rosbags(v, typestore) for v in value] if is_array else to_rosbags(value, typestore)
        elif is_array and base in _NUMPY_TYPES:
            if isinstance(value, list) and value and isinstance(value[0], bytes):  # rclpy's octet sequences
                value = b"".join(value)
            if isinstance(value, (bytes, bytearray)):
                values[name] = np.frombuffer(value, dtype=np.uint8).copy()
            else:
                values[name] = np.asarray(value, dtype=_NUMPY_TYPES[base])
        elif is_array:  # strings
            values[name] = list(value)
        elif base in ("octet", "byte", "char") and isinstance(value, bytes):
            values[name] = value[0]
        else:
            values[name] = value
    return cls(**values)


# --------------------------------------------------------------------------- #
# Writing
# --------------------------------------------------------------------------- #
def _storage_plugin(storage: str) -> Any:
    from rosbags.rosbag2 import StoragePlugin

    try:
        return {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    except KeyError:
        raise InputError(f"bag storage must be one of {', '.join(STORAGES)}, got {storage!r}") from None


def _latched_qos() -> Any:
    """rosbags description of the latched QoS of ``stop``."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(sec=9223372036, nsec=854775807)
    return Qos(
        QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
        never, never, QosLiveliness.AUTOMATIC, never, False,
    )


class BagWriter:
    """A rosbag2 bag (format version 9) being written with rosbags.

    Parameters
    ----------
    path: the bag folder to create; it must not exist.
    storage: ``"mcap"`` (default, what Jazzy's ``ros2 bag record`` writes)
        or ``"sqlite3"``.

    Connections are added on a topic's first message, with its type taken
    from the message. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = "mcap"):
        from rosbags.rosbag2 import Writer, WriterError
        from rosbags.typesys import Stores, get_typestore

        self.path = os.fspath(path)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._conns: dict[str, Any] = {}
        self.count = 0
        plugin = _storage_plugin(storage)
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=plugin)
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"{self.path}: cannot create bag: {exc}") from None

    def write(self, topic: str, msg: Any, t_ns: int, *, latched: bool = False) -> None:
        """Append the rclpy message ``msg`` on ``topic`` at ``t_ns``.
        ``latched`` records the offered QoS as reliable + transient-local
        (for ``stop``), so that :func:`play` offers it the same way."""
        conn = self._conns.get(topic)
        if conn is None:
            qos = (_latched_qos(),) if latched else ()
            conn = self._writer.add_connection(topic, msgtype_of(msg), typestore=self.typestore, offered_qos_profiles=qos)
            self._conns[topic] = conn
        self._writer.write(conn, int(t_ns), self.serialize(msg))
        self.count += 1

    def serialize(self, msg: Any) -> bytes:
        """The CDR this writer stores for the rclpy message ``msg``."""
        return self.typestore.serialize_cdr(to_rosbags(msg, self.typestore), msgtype_of(msg))

    def close(self) -> None:
        """Finish the bag (writes its metadata); idempotent."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# --------------------------------------------------------------------------- #
# Reading
# --------------------------------------------------------------------------- #
def open_reader(path: str | os.PathLike[str]) -> Any:
    from rosbags.rosbag2 import Reader, ReaderError

    path = os.fspath(path)
    if not os.path.exists(path):
        raise BagError(f"{path}: no such bag")
    if os.path.isdir(path) and not os.path.exists(os.path.join(path, "metadata.yaml")):
        raise BagError(f"{path}: not a rosbag2 bag: the folder has no metadata.yaml")
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, ValueError, KeyError, TypeError) as exc:  # rosbags' own, and a damaged file's
        raise BagError(f"{path}: not a readable rosbag2 bag: {exc}") from None
    return reader


def matching(conns: Iterable[Any], name: str) -> list[Any]:
    """Connections whose topic is ``name``, or ends with ``/name`` (so
    ``legs`` matches ``/legs`` and ``/robot1/legs``)."""
    name = name.rstrip("/")
    if name.startswith("/"):
        return [c for c in conns if c.topic == name]
    return [c for c in conns if c.topic == name or c.topic.endswith("/" + name)]


def select(reader: Any, name: str, msgtype: str, *, required: bool) -> Any | None:
    conns = matching(reader.connections, name)
    if not conns:
        if required:
            have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
            raise BagError(f"{reader.path}: no topic {name!r} (topics: {have})")
        return None
    topics = sorted({c.topic for c in conns})
    if len(topics) > 1:
        raise BagError(f"{reader.path}: several topics match {name!r} ({', '.join(topics)}); name one")
    wrong = [c for c in conns if c.msgtype != msgtype]
    if wrong:
        raise BagError(f"{reader.path}: topic {topics[0]} has type {wrong[0].msgtype}, expected {msgtype}")
    return conns
