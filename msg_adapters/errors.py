"""Exceptions of the message adapters."""

from __future__ import annotations

from gough_dk_ros.errors import InputError

__all__ = ["AdapterError"]


class AdapterError(InputError):
    """A message cannot become a plain value (wrong names, sizes, values).

    ``stamp_ns`` is the message's stamp when it had one (0 otherwise), so
    that the rejection can be counted and reported against it.
    """

    def __init__(self, message: str, stamp_ns: int = 0):
        self.stamp_ns = int(stamp_ns)
        super().__init__(message)
