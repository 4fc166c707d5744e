"""Rigorous bounds on linear programs solved in floating point.

A floating-point LP optimum is not a certificate: the solver stops within
its tolerances, on either side of the true optimum. For

    min cᵀx  subject to  U x <= u,  x ∈ X (a box),

weak duality gives a bound from *any* multipliers ``y >= 0``: for every
feasible ``x``, ``yᵀ U x <= yᵀ u``, hence

    cᵀx = (c + Uᵀy)ᵀ x - yᵀ U x >= inf((c + Uᵀy)ᵀ 𝐗) - yᵀ u,

and the right-hand side, evaluated in outward interval arithmetic, is a
rigorous lower bound (Neumaier and Shcherbina, *Safe bounds in linear and
mixed-integer linear programming*, Math. Program. 99, 2004, §2). The solver's
dual solution only makes the bound tight; its errors never make it wrong.

The same inequality with ``c = 0`` certifies that the polyhedron misses the
box: if ``inf((Uᵀy)ᵀ 𝐗) - yᵀu > 0`` for some ``y >= 0``, no ``x ∈ 𝐗`` has
``U x <= u`` (a Farkas certificate with bounds). HiGHS (through
``scipy.optimize.linprog``) supplies the multipliers.
"""

from __future__ import annotations

import numpy as np

from ..interval import Interval, matmul

__all__ = ["box_bounds", "dual_bound", "linear_bounds", "misses_box"]


def dual_bound(c: np.ndarray, u_mat: np.ndarray, u_vec: np.ndarray, box: Interval, y: np.ndarray) -> float:
    """The rigorous lower bound ``inf((c + Uᵀy)ᵀ𝐗 - yᵀu)`` of ``min cᵀx`` over
    ``{U x <= u} ∩ 𝐗``, for any ``y`` (negative entries are set to 0). A lower
    bound above ``sup`` of the objective over the box proves the set empty."""
    y = np.maximum(np.nan_to_num(np.asarray(y, float), nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    g = matmul(Interval(u_mat.T), Interval(y)) + Interval(np.asarray(c, float))
    value = (g * box).sum() - (Interval(y) * Interval(u_vec)).sum()
    return float(value.lo)


def misses_box(u_mat: np.ndarray, u_vec: np.ndarray, box: Interval, y: np.ndarray) -> bool:
    """True only if ``y`` proves that no ``x`` in ``box`` satisfies ``U x <= u``."""
    return dual_bound(np.zeros(u_mat.shape[1]), u_mat, u_vec, box, y) > 0.0


def _linprog():
    from scipy.optimize import linprog

    return linprog


def _multipliers(res, rows: int) -> np.ndarray | None:
    """HiGHS's multipliers of the ``<=`` rows as ``y >= 0`` (scipy reports
    the marginals ``∂ optimum / ∂ u <= 0`` of a minimisation)."""
    marg = getattr(getattr(res, "ineqlin", None), "marginals", None)
    if marg is None or len(marg) != rows:
        return None
    return -np.asarray(marg, float)


def box_bounds(u_mat: np.ndarray, u_vec: np.ndarray, box: Interval) -> Interval | None:
    """An enclosure of ``{x ∈ box : U x <= u}``: for each coordinate, the
    rigorous bounds of ``min x_i`` and ``max x_i`` (Daney et al. §IV-B: the
    2n linear programs), intersected with ``box``. None when the set is
    proved empty. A coordinate whose LP fails keeps the box's bounds (an
    LP failure only costs tightness).

    The LPs run on scaled variables (``x = m + r z``, ``z`` in about
    ``[-1, 1]``) and unit-norm rows, so that HiGHS's absolute tolerances
    mean the same for every coordinate; the bounds are evaluated on the
    unscaled data with the multipliers mapped back (any ``y >= 0`` is valid)."""
    linprog = _linprog()
    n = u_mat.shape[1]
    mid, rad = box.mid(), np.maximum(box.rad(), 1e-300)
    scaled = u_mat * rad
    norms = np.linalg.norm(scaled, axis=1)
    norms = np.where(norms > 0, norms, 1.0)
    a_ub = scaled / norms[:, None]
    b_ub = (u_vec - u_mat @ mid) / norms
    zb = list(zip((box.lo - mid) / rad, (box.hi - mid) / rad))
    if not (np.isfinite(a_ub).all() and np.isfinite(b_ub).all() and np.isfinite(zb).all()):
        return box  # numbers beyond the doubles: no LP, the box's own bounds (sound, only loose)
    lo, hi = box.lo.copy(), box.hi.copy()
    for i in range(n):
        for sign in (1.0, -1.0):
            c = np.zeros(n)
            c[i] = sign
            res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=zb, method="highs")
            if res.status == 2:  # infeasible: look for a certificate
                return None if _certify_empty(a_ub, b_ub, zb, u_mat, u_vec, box, norms) else box
            y = _multipliers(res, len(u_vec)) if res.status == 0 else None
            if y is None:
                continue
            bound = dual_bound(c, u_mat, u_vec, box, y * rad[i] / norms)
            if sign > 0:
                lo[i] = max(lo[i], bound)
            else:
                hi[i] = min(hi[i], -bound)
            if lo[i] > hi[i]:
                return None  # a rigorous bound beyond the box: empty
    return Interval(lo, hi)


def _certify_empty(a_ub, b_ub, zb, u_mat, u_vec, box, norms) -> bool:
    """Elastic LP ``min Σ s`` s.t. ``A z - s <= b``, ``s >= 0``: its
    multipliers ``y ∈ [0, 1]`` are the Farkas certificate that
    :func:`misses_box` checks rigorously on the unscaled data."""
    linprog = _linprog()
    m, n = a_ub.shape
    c = np.concatenate([np.zeros(n), np.ones(m)])
    a = np.hstack([a_ub, -np.eye(m)])
    res = linprog(c, A_ub=a, b_ub=b_ub, bounds=list(zb) + [(0, None)] * m, method="highs")
    y = _multipliers(res, m) if res.status == 0 else None
    return y is not None and misses_box(u_mat, u_vec, box, y / norms)


def linear_bounds(objectives: np.ndarray, u_mat: np.ndarray, u_vec: np.ndarray, box: Interval) -> tuple[np.ndarray, np.ndarray]:
    """Rigorous ``[min, max]`` of each row ``c`` of ``objectives`` (k, n) as
    ``cᵀx`` over ``{x ∈ box : U x <= u}``: :func:`dual_bound` of HiGHS's
    multipliers, on the scaled problem of :func:`box_bounds`. A failed LP
    gives the box's own range of ``cᵀx`` (sound, only loose)."""
    linprog = _linprog()
    mid, rad = box.mid(), np.maximum(box.rad(), 1e-300)
    scaled = u_mat * rad
    norms = np.linalg.norm(scaled, axis=1)
    norms = np.where(norms > 0, norms, 1.0)
    a_ub, b_ub = scaled / norms[:, None], (u_vec - u_mat @ mid) / norms
    zb = list(zip((box.lo - mid) / rad, (box.hi - mid) / rad))
    plain = (Interval(objectives) * box[None, :]).sum(-1)
    lo, hi = plain.lo.copy(), plain.hi.copy()
    if not (np.isfinite(a_ub).all() and np.isfinite(b_ub).all() and np.isfinite(zb).all()):
        return lo, hi
    for k, c in enumerate(objectives):
        for sign in (1.0, -1.0):
            res = linprog(sign * c * rad, A_ub=a_ub, b_ub=b_ub, bounds=zb, method="highs")
            y = _multipliers(res, len(u_vec)) if res.status == 0 else None
            if y is None:
                continue
            bound = dual_bound(sign * c, u_mat, u_vec, box, y / norms)
            if sign > 0:
                lo[k] = max(lo[k], bound)
            else:
                hi[k] = min(hi[k], -bound)
    return lo, hi
