"""Binding of the compiled fast path (``gough_dk_ros.native._kernel``).

The kernel's ``certify_fast_path`` is the C99 twin of
:func:`gough_dk_ros.fastpath.certify_fast_path` (``native/csrc/fastpath.c``). One
call per sample takes three flat float64 arrays: the robot's constants
(packed once, by the names of the kernel's own layout), the sample's inputs,
and the outputs. Loading the extension and the switch to the numpy
reference (``GOUGH_DK_KERNEL=0``) live in the package, :mod:`gough_dk_ros.native`.
"""

from __future__ import annotations

import numpy as np

from ..fastpath import Decision, FastPath, certify_fast_path
from ..formulation import Formulation
from ..interval import Interval
from ..kinematics import Pose, make_pose
from . import _LAYOUT, ENV_VAR, _kernel, _slices, available, disabled, pack_constants, status, warn_missing
from ..results import Certificate, Proof, Solution
from ..search import Found

__all__ = ["ENV_VAR", "available", "status", "CompiledFastPath", "compiled_fast_path"]

_RHO_CAP, _FALLBACK, _INVALID = 5, 6, 7  # the kernel's own decisions (csrc/fastpath.h)
_PROOFS = {1.0: Proof.KANTOROVICH, 2.0: Proof.KRAWCZYK, 3.0: Proof.INFLATION}


if _kernel is not None:
    _O = _slices(_LAYOUT["outputs"])
    _N_OUT = max(s.stop for s in _O.values())
    # __call__ concatenates the inputs in this order, and reads the outputs here
    assert [e[0] for e in _LAYOUT["inputs"]] == ["readings", "errors", "position", "orientation", "linear_radius", "angular_radius"]
    _RHS_LO, _RHS_HI, _BOX_LO, _BOX_HI = _O["rhs_lo"], _O["rhs_hi"], _O["box_lo"], _O["box_hi"]
    _EX_LO, _EX_HI, _CUBE_LO, _CUBE_HI, _X = _O["existence_lo"], _O["existence_hi"], _O["cube_lo"], _O["cube_hi"], _O["x"]
    _POSE_P, _POSE_Q = _O["pose_position"], _O["pose_orientation"]
    _LEG, _FOUND, _HAS_CUBE = _O["leg"].start, _O["found"].start, _O["has_cube"].start
    _EX_PROOF, _U_PROOF, _ORIENTATION = _O["existence_proof"].start, _O["uniqueness_proof"].start, _O["orientation_bound"].start
    assert _O["position_hi"].start == _O["position_lo"].stop
    _BOUNDS = slice(_O["position_lo"].start, _O["position_hi"].stop)


class CompiledFastPath:
    """:func:`~gough_dk_ros.fastpath.certify_fast_path` of one formulation,
    compiled: call it with the same arguments (but the formulation and the
    Krawczyk steps, fixed here)."""

    def __init__(self, form: Formulation, krawczyk_steps: int):
        self.form = form
        self.krawczyk_steps = krawczyk_steps
        self.constants = pack_constants(form, krawczyk_steps)

    def __call__(self, readings: np.ndarray, errors: np.ndarray, center: Pose, linear_radius: float,
                 angular_radius: float) -> FastPath | None:
        """The fast path on float arrays of 6 readings and 6 half-widths and
        a centre with a (3,) position and a (4,) quaternion, not yet
        normalised: the kernel checks them as certify does and normalises
        the quaternion. None when they fail those checks (certify's own
        checks then say why)."""
        inp = np.array([*readings.tolist(), *errors.tolist(), *center.position.tolist(), *center.orientation.tolist(),
                        linear_radius, angular_radius])  # a list is quicker than np.concatenate of small arrays
        out = np.empty(_N_OUT)
        d = _kernel.certify_fast_path(self.constants, inp, out)
        if d == _INVALID:
            return None
        if d == _RHO_CAP:
            with np.errstate(all="ignore"):  # as on the numpy path
                self.form.rhs(readings, errors)  # raises the InputError that names the leg
            d = _FALLBACK
        if d == _FALLBACK:
            center = make_pose(center.position, center.orientation)
            with np.errstate(all="ignore"):
                return certify_fast_path(
                    self.form, readings, errors, center, linear_radius, angular_radius, self.krawczyk_steps
                )
        if d == Decision.LEG_RANGE:
            return FastPath(Decision.LEG_RANGE, Interval._raw(out[_RHS_LO], out[_RHS_HI], True), None, None, None,
                            int(out[_LEG]))
        f = None
        if out[_FOUND]:
            e = Interval._raw(out[_EX_LO], out[_EX_HI], True)
            cube = Interval._raw(out[_CUBE_LO], out[_CUBE_HI])
            f = Found(e, [cube] if out[_HAS_CUBE] else [], _PROOFS[out[_EX_PROOF]], _PROOFS[out[_U_PROOF]], out[_X])
        if d == Decision.UNIQUE:  # certify needs neither rhs nor the box: no search follows
            cert = Certificate(e, cube, f.existence_proof, f.uniqueness_proof)
            pose = Pose(out[_POSE_P], out[_POSE_Q])
            bounds = out[_BOUNDS].reshape(2, 3).T  # rows [lo, hi]
            sol = Solution(pose, e.reshape(3, 3), bounds, float(out[_ORIENTATION]), cert)
            return FastPath(Decision.UNIQUE, None, None, f, sol)
        rhs = Interval._raw(out[_RHS_LO], out[_RHS_HI], True)
        return FastPath(Decision(d), rhs, Interval._raw(out[_BOX_LO], out[_BOX_HI], True), f)

    def newton(self, target: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, bool]:
        """:func:`~gough_dk_ros.existence.newton`, compiled (12 iterations,
        tolerance 1e-14): the benchmark's plain-Newton baseline."""
        x = np.array(x0, dtype=float)
        return x, _kernel.newton(self.constants, np.ascontiguousarray(target, dtype=float), x)


def compiled_fast_path(form: Formulation, krawczyk_steps: int) -> CompiledFastPath | None:
    """The compiled fast path of ``form``, or None (with a one-time warning
    when the kernel is not built) when the numpy reference must run."""
    if _kernel is None:
        warn_missing()
        return None
    if disabled():
        return None
    return CompiledFastPath(form, krawczyk_steps)
