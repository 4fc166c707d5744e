"""Reading YAML input files and writing JSON answers, shared by the
subcommands of ``gough-dk`` (the JSON-lines filters, ``calibrate``,
``check-workspace``, ``replay`` and ``play``), and their exit statuses.

Every problem becomes the caller's error class with a message that names the
file (and, from the callers, the key or record)."""

from __future__ import annotations

import json
import math
import os
from typing import Any, Callable, TextIO

from . import yaml12

__all__ = ["PROG", "EXIT_OK", "EXIT_BAD_LINE", "EXIT_USAGE", "PLOT_FORMATS", "answer", "finite_number", "output_problem",
           "read_yaml"]

PROG = "gough-dk"

EXIT_OK = 0
"""Every line was answered (or the command did its work)."""
EXIT_BAD_LINE = 1
"""At least one line got an ``{"error": ...}`` answer (or stdout was closed)."""
EXIT_USAGE = 2
"""Bad command line or robot file (argparse's own usage status)."""


def read_yaml(path: str | os.PathLike[str], error: type[Exception]) -> tuple[Any, str]:
    """``(data, source)`` of the YAML file at ``path``, read by the project's
    YAML 1.2 reader (:mod:`gough_dk_ros.yaml12`)."""
    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{source}: cannot read: {exc}") from None
    return yaml12.parse(text, source, error), source


PLOT_FORMATS = (".png", ".pdf", ".svg")
"""The plot files the commands write (matplotlib's formats, by the name's ending)."""


def output_problem(path: str | None, option: str, *, endings: tuple[str, ...] = (), needs: str | None = None,
                   new_folder: bool = False) -> str | None:
    """Why the command's output ``path`` (given with ``option``) cannot be
    written, or None: checked before the work, so that a typo or a missing
    plotting library does not cost the run and its result. ``endings``: the
    name must end with one of them; ``needs``: a module the writer imports;
    ``new_folder``: the path is a folder still to be made (a bag)."""
    if path is None:
        return None
    if not path.strip():
        return f"{option}: the path is empty"
    if endings and not path.lower().endswith(endings):
        return f"{option} {path}: expected a file name ending in {', '.join(endings)}"
    if new_folder:
        if os.path.exists(path):
            return f"{option} {path}: already exists (a new folder is written)"
    elif os.path.isdir(path):
        return f"{option} {path}: is a folder; give a file name"
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        return f"{option} {path}: the folder {parent} does not exist"
    if not os.access(parent, os.W_OK):
        return f"{option} {path}: the folder {parent} is not writable"
    if not new_folder:  # try it: a permission check does not see /proc or a read-only mount
        existed = os.path.exists(path)
        try:
            with open(path, "a", encoding="utf-8"):
                pass
        except OSError as exc:
            return f"{option} {path}: cannot be written: {exc.strerror or exc}"
        if not existed:
            os.unlink(path)
    if needs is not None:
        import importlib.util

        if importlib.util.find_spec(needs) is None:
            return f"{option} needs {needs}, which is not installed (pip install {needs})"
    return None


def finite_number(value: Any, where: str, error: type[Exception], describe: Callable[[Any], str] = repr) -> float:
    """``value`` as a finite float (not a boolean), else ``error`` naming
    ``where`` and spelling the value with ``describe``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{where}: expected a number, got {describe(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise error(f"{where}: number too large: {describe(value)}") from None
    if not math.isfinite(x):
        raise error(f"{where}: expected a finite number, got {describe(value)}")
    return x


def answer(out: TextIO, obj: dict[str, Any], status: int) -> int:
    """Write ``obj`` as one JSON line on ``out`` and return ``status``."""
    out.write(json.dumps(obj) + "\n")
    out.flush()
    return status
