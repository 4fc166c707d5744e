"""A calibrated leg's geometry as an affine set (the robot file's
``leg_sets`` key).

A box of the seven parameters ``x = (a, b, l)`` of one leg (base point,
platform point, offset) loses what calibration learns when two of them move
together; an affine set keeps it: ``x = centre + basis c``, with ``basis`` an
orthogonal 7×7 matrix (columns: directions, best-determined first) and every
coefficient ``c_j`` in ``[lo_j, hi_j]``. The leg's geometry is that set
*intersected with* the robot's ``nominal ± tolerance`` box, so every tool
that reads only the box stays sound; ``certify`` reads the set
(:mod:`gough_dk_ros.leg_sets`).

The numbers are the doubles they print: a calibration writes each one
in its shortest round-trip form and it is read back as that double, so the
set read is the set certified. (Hand-written entries elsewhere in a robot
file are read outward instead, since their decimal text is what they mean.)

In YAML, a list of six mappings::

    leg_sets:
      - centre: [a_x, a_y, a_z, b_x, b_y, b_z, l]
        basis: [[...7...], ...7 rows...]
        coefficients: [[lo, hi], ...7...]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ModelError

__all__ = ["LegSet", "leg_sets_from_yaml", "leg_sets_to_yaml", "N_PARAMS"]

N_PARAMS = 7
ORTHOGONALITY = 1e-9
"""Largest ``|Tᵀ T - I|`` entry accepted for a basis."""


@dataclass(frozen=True, eq=False)
class LegSet:
    """``centre`` (7,), ``basis`` (7, 7), ``coefficients`` (7, 2) ``[lo, hi]``."""

    centre: np.ndarray
    basis: np.ndarray
    coefficients: np.ndarray

    def coefficient_box(self):
        from ..interval import Interval

        return Interval(self.coefficients[:, 0], self.coefficients[:, 1])

    def key(self) -> tuple:
        return tuple(np.concatenate([self.centre, self.basis.ravel(), self.coefficients.ravel()]).tolist())


def _array(value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError("leg_sets", f"{where}: expected numbers of shape {shape}") from None
    if arr.shape != shape:
        raise ModelError("leg_sets", f"{where}: expected shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ModelError("leg_sets", f"{where}: every number must be finite")
    arr.setflags(write=False)
    return arr


def check_leg_set(centre: Any, basis: Any, coefficients: Any, where: str) -> LegSet:
    """A validated :class:`LegSet` (``where`` names it in errors)."""
    c = _array(centre, (N_PARAMS,), f"{where} centre")
    t = _array(basis, (N_PARAMS, N_PARAMS), f"{where} basis")
    k = _array(coefficients, (N_PARAMS, 2), f"{where} coefficients")
    if np.abs(t.T @ t - np.eye(N_PARAMS)).max() > ORTHOGONALITY:
        raise ModelError("leg_sets", f"{where} basis: the columns must be orthonormal (|TᵀT - I| <= {ORTHOGONALITY:g})")
    if not (k[:, 0] <= k[:, 1]).all():
        raise ModelError("leg_sets", f"{where} coefficients: each [lo, hi] needs lo <= hi")
    return LegSet(c, t, k)


def leg_sets_from_yaml(value: Any) -> tuple[LegSet, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != 6:
        raise ModelError("leg_sets", "expected a list of 6 mappings (centre, basis, coefficients), one per leg")
    out = []
    for i, entry in enumerate(value):
        if not isinstance(entry, dict) or set(entry) != {"centre", "basis", "coefficients"}:
            raise ModelError("leg_sets", f"leg {i + 1}: expected a mapping with exactly the keys centre, basis, coefficients")
        out.append(check_leg_set(entry["centre"], entry["basis"], entry["coefficients"], f"leg {i + 1}"))
    return tuple(out)


def leg_sets_to_yaml(sets: tuple[LegSet, ...]) -> list[dict[str, Any]]:
    return [{"centre": s.centre.tolist(), "basis": s.basis.tolist(), "coefficients": s.coefficients.tolist()} for s in sets]
