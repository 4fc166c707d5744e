"""Reading YAML input files and writing JSON answers, shared by the
file-driven subcommands (``calibrate``, ``check-workspace``).

Every problem becomes the caller's error class with a message that names the
file (and, from the callers, the key or record)."""

from __future__ import annotations

import json
import math
import os
from typing import Any, TextIO

import yaml

__all__ = ["answer", "finite_number", "read_yaml"]


def read_yaml(path: str | os.PathLike[str], error: type[Exception]) -> tuple[Any, str]:
    """``(data, source)`` of the YAML file at ``path``, read with the robot
    files' loader (YAML 1.2 floats, duplicated keys refused)."""
    from .robot.files import _UniqueKeySafeLoader

    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{source}: cannot read: {exc}") from None
    try:
        return yaml.load(text, Loader=_UniqueKeySafeLoader), source  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise error(f"{source}: not valid YAML: {exc}") from None
    except Exception as exc:  # the loader's own errors (a duplicated key) name the key
        raise error(f"{source}: {exc}") from None


def finite_number(value: Any, where: str, error: type[Exception]) -> float:
    """``value`` as a finite float (not a boolean), else ``error`` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{where}: expected a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:
        raise error(f"{where}: number too large") from None
    if not math.isfinite(x):
        raise error(f"{where}: expected a finite number, got {value!r}")
    return x


def answer(out: TextIO, obj: dict[str, Any], status: int) -> int:
    """Write ``obj`` as one JSON line on ``out`` and return ``status``."""
    out.write(json.dumps(obj) + "\n")
    out.flush()
    return status
