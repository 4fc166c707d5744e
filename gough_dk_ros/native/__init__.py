"""The compiled path, in one room: the extension ``gough_dk_ros.native._kernel``,
its loader and the switch to the numpy reference.

- ``csrc/``: the C99 sources. Each ``X.c`` is the compiled twin of the numpy
  reference ``gough_dk_ros/X.py``, with the same function names and the same
  rounding lemmas (``csrc/rounding.h``, cited at each use): ``fastpath.c``
  (certify's small-ball path), ``contractors.c`` (HC4, the shared linear
  filter), ``search.c`` (the whole point search), ``regions.c`` (uncertain
  geometry's tightening and continuation proof), ``hulls.c`` (the grouping
  of leaves), ``calibrated.c`` (certify with a calibration's leg sets: the
  widening and the true robot's Krawczyk step); ``module.c`` is the Python
  binding.
- this module: loading the extension, :func:`status`, the switch, and the
  robot's constants packed by the kernel's own layout;
- :mod:`gough_dk_ros.native.fastpath`: the binding of the compiled fast
  path. The other twins are called from their reference modules, beside the
  numpy code they mirror.

``setup.py`` builds the extension at install with ``-O2 -ffp-contract=off
-fno-fast-math`` and no ``-march``: the build flags are part of the proof
(no fused multiply-add, no reassociation; ``test/test_kernel.py``
disassembles the built binary to check it).

When it is missing (no compiler at install time) the package runs the numpy
reference and says so: a one-time :class:`RuntimeWarning` and
:func:`status`, which the node reports in ``/diagnostics``. Setting the
environment variable ``GOUGH_DK_KERNEL=0`` selects the numpy reference on
purpose (the test suite runs once each way).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import warnings

import numpy as np

from ..formulation import Formulation
from ..kinematics import _ROT_ROWS

try:
    from . import _kernel
except ImportError as exc:  # not built: the numpy reference runs
    _kernel = None
    IMPORT_ERROR: ImportError | None = exc
else:
    IMPORT_ERROR = None

__all__ = ["ENV_VAR", "available", "status", "extension", "reference_only", "warn_missing", "pack_constants", "constants"]

ENV_VAR = "GOUGH_DK_KERNEL"
"""``GOUGH_DK_KERNEL=0`` (or ``off``, ``no``, ``false``) selects the numpy
reference even when the kernel is built."""


def disabled() -> bool:
    """True when ``GOUGH_DK_KERNEL`` turns the kernel off."""
    return os.environ.get(ENV_VAR, "").strip().lower() in ("0", "off", "no", "false")


def available() -> bool:
    """True when the compiled kernel runs."""
    return _kernel is not None and not disabled()


_REFERENCE = contextvars.ContextVar("gough_dk_reference_only", default=False)


def extension():
    """The extension module when it runs, else None (read at each call, so
    that ``GOUGH_DK_KERNEL`` can change in a running process, and inside
    :func:`reference_only`)."""
    if _kernel is None or _REFERENCE.get() or disabled():
        return None
    return _kernel


@contextlib.contextmanager
def reference_only(on: bool = True):
    """Within the block (when ``on``), this thread or task runs the numpy
    reference: ``DKSolver(compiled=False)`` uses it for its searches."""
    if not on:
        yield
        return
    token = _REFERENCE.set(True)
    try:
        yield
    finally:
        _REFERENCE.reset(token)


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


def _slices(entries) -> dict[str, slice]:
    return {name: slice(off, off + n) for name, off, n in entries}


_LAYOUT = _kernel.layout() if _kernel is not None else {}
_C = _slices(_LAYOUT.get("constants", ()))
_N_CONST = max((s.stop for s in _C.values()), default=0)


def pack_constants(form: Formulation, krawczyk_steps: int) -> np.ndarray:
    """The kernel's constants of one formulation, by the layout's names."""
    robot = form.robot
    qm, qr = form.quad_midrad
    lin, eta, kappa = form.pose_coef
    values = {
        "coef": form.coef, "anchor": form.anchor, "anchor_lo": form.anchor_iv.lo, "anchor_hi": form.anchor_iv.hi,
        "quad_mid": qm, "quad_rad": qr, "lipschitz": form.lipschitz, "residual": form.residual,
        "offset_tol": form.offset_tol, "leg_offsets": robot.leg_offsets, "rho_cap": form.rho_cap,
        "dist2_lo": form.dist2.lo, "dist2_hi": form.dist2.hi,
        "leg_min": robot.leg_range[:, 0], "leg_max": robot.leg_range[:, 1],
        "ref_points": form.ref_points, "ref_norms": form.ref_norms, "ref_spread": form.ref_spread,
        "rot_rows": _ROT_ROWS, "frame_lo": form.platform_frame.lo, "frame_hi": form.platform_frame.hi,
        "frame_float": form.platform_frame_float, "pose_lin_lo": lin.lo, "pose_lin_hi": lin.hi,
        "pose_eta_lo": eta.lo, "pose_eta_hi": eta.hi, "pose_kappa_lo": kappa.lo, "pose_kappa_hi": kappa.hi,
        "distance_form": float(form.distance_form),
        "ref_tol": np.asarray(robot.platform_tolerance, dtype=float)[list(form.refs)],
        "krawczyk_steps": float(krawczyk_steps),
    }
    if set(values) != set(_C):
        raise RuntimeError(f"kernel layout mismatch: {sorted(set(values) ^ set(_C))}")
    packed = np.zeros(_N_CONST)
    for name, s in _C.items():
        v = np.asarray(values[name], dtype=float).ravel()
        if v.size != s.stop - s.start:
            raise RuntimeError(f"kernel layout mismatch: {name} has {v.size} values, the kernel expects {s.stop - s.start}")
        packed[s] = v
    packed.setflags(write=False)
    return packed




def constants(form: Formulation) -> np.ndarray:
    """:func:`pack_constants` of ``form`` for the search's kernels (which
    read no Krawczyk step count), packed once per formulation."""
    c = form.__dict__.get("_kernel_constants")
    if c is None:
        c = form.__dict__.setdefault("_kernel_constants", pack_constants(form, 1))
    return c
