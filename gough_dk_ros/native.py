"""The compiled extension ``gough_dk_ros._kernel``, and the switch to the
numpy reference.

The extension (C99, ``gough_dk_ros/csrc/``) holds the compiled twins of the
fast path of certify (:mod:`gough_dk_ros.kernel`) and of the search's
contractors (:mod:`gough_dk_ros.contractors`). ``setup.py`` builds it at
install with ``-O2 -ffp-contract=off -fno-fast-math`` and no ``-march``: the
build flags are part of the proof (no fused multiply-add, no reassociation;
see ``csrc/rounding.h``).

When it is missing (no compiler at install time) the package runs the numpy
reference and says so: a one-time :class:`RuntimeWarning` and
:func:`status`, which the node reports in ``/diagnostics``. Setting the
environment variable ``GOUGH_DK_KERNEL=0`` selects the numpy reference on
purpose (the test suite runs once each way).
"""

from __future__ import annotations

import os
import warnings

try:
    from . import _kernel
except ImportError as exc:  # not built: the numpy reference runs
    _kernel = None
    IMPORT_ERROR: ImportError | None = exc
else:
    IMPORT_ERROR = None

__all__ = ["ENV_VAR", "available", "status", "extension", "warn_missing"]

ENV_VAR = "GOUGH_DK_KERNEL"
"""``GOUGH_DK_KERNEL=0`` (or ``off``, ``no``, ``false``) selects the numpy
reference even when the kernel is built."""


def disabled() -> bool:
    """True when ``GOUGH_DK_KERNEL`` turns the kernel off."""
    return os.environ.get(ENV_VAR, "").strip().lower() in ("0", "off", "no", "false")


def available() -> bool:
    """True when the compiled kernel runs."""
    return _kernel is not None and not disabled()


def extension():
    """The extension module when it runs, else None (read at each call, so
    that ``GOUGH_DK_KERNEL`` can change in a running process)."""
    return _kernel if _kernel is not None and not disabled() else None


def status() -> str:
    """Which code runs, and why: for logs and ``/diagnostics``."""
    if _kernel is None:
        return f"numpy reference (the compiled kernel is not built: {IMPORT_ERROR})"
    if disabled():
        return f"numpy reference ({ENV_VAR}={os.environ[ENV_VAR]})"
    return f"compiled kernel ({_kernel.COMPILER})"


_warned = False


def warn_missing() -> None:
    """Warn once that the extension is not built."""
    global _warned
    if not _warned:
        _warned = True
        warnings.warn(
            f"gough_dk_ros: {status()}; certify is about 20 times slower and the search about 5 times. "
            "Reinstall with a C compiler (gcc) available to build it.",
            RuntimeWarning,
            stacklevel=3,
        )
