"""What the data determine of one leg: a certified affine set, not a box.

Daney, Papegay and Neumaier §IV run the parametric interval Newton on the
seven parameters ``x = (a, b, l)`` themselves, and the result is a box. On a
nearly vertical leg the data fix a combination of the base height ``a_z``
and the offset ``l`` (moving ``A`` along the leg by ``s`` and ``l`` by
``-s`` leaves every length almost unchanged) but not each alone: the box
keeps both at their initial width, and a tracker that reads the box sees
both whole.

The same operator in rotated coordinates keeps what the data fix. With a
centre ``x0`` and an orthogonal basis ``T`` whose columns are the right
singular vectors of the leg's sensitivities (the best-determined direction
first), every parameter vector is ``x = x0 + T c``, and the Newton step of
:mod:`.newton` runs on the coefficients ``c`` (:func:`_step`). ``f`` is
quadratic in ``x``, so around the float centre ``x~`` it is exactly ``f(x~)
+ g·d + dᵀ H d`` with the gradient ``g`` and a constant ``H``; in the
coefficients the remainder is ``δᵀ (Tᵀ H T) δ``, which nearly vanishes
along the directions that move the base point, the platform point and the
offset along the leg together. So the wide, badly determined coefficients
do not blur the others: the polyhedron of §IV-B, in ``c``, bounded by the
same rigorous LPs, shrinks the well-determined coefficients to the data's
precision, and the badly determined one keeps its width. The tracker's
enclosures (:mod:`gough_dk_ros.calibrated`) see it only through its tiny
effect on the lengths. Each parameter's own box then comes from the same
polyhedron (:func:`parameter_bounds`).

The centre is a float least-squares fit whose platform point lies in the
initial robot's platform plane (so that the tracker's nominal robot is
planar); it need not lie in the set. What is certified is unchanged: every
parameter vector in the initial box that fits every measurement within its
error bounds is ``x0 + T c`` with ``c`` in the coefficient box.
"""

from __future__ import annotations

import time

import numpy as np

from .. import rounding as rd
from ..interval import Interval, matmul, matvec
from ..robot.leg_sets import LegSet
from .model import MeasurementBoxes, N_PARAMS, residual, rotation, slope
from .newton import NewtonSettings, _norm1
from .safe_lp import box_bounds, linear_bounds

__all__ = ["leg_set", "coefficients_of_box", "parameter_bounds", "parameter_box"]


def parameter_box(s: LegSet) -> Interval:
    """An enclosure (7,) of ``x0 + T c`` over the coefficient box."""
    return Interval(s.centre) + matvec(Interval(s.basis), s.coefficient_box())


def coefficients_of_box(box: Interval, centre: np.ndarray, basis: np.ndarray) -> Interval:
    """An enclosure of every ``c`` with ``centre + basis c`` in ``box``.

    ``T c = d`` gives ``c = Tᵀ d + (I - Tᵀ T) c``; with ``η = ||I - Tᵀ T||_∞
    < 1``, ``||c||_∞ <= ||Tᵀ d||_∞ / (1 - η)``, so ``c`` lies in ``Tᵀ 𝐝 +
    (I - Tᵀ T)[-β, β]`` (every operation outward)."""
    t = Interval(basis)
    d = box - Interval(centre)
    td = matvec(t.T, d)
    err = Interval(np.eye(N_PARAMS)) - matmul(t.T, t)
    eta = float(np.max(rd.upper_bound(err.mag(), axis=1)))
    if not eta < 0.5:
        raise ValueError("the basis is not orthogonal")
    beta = rd.div_up(float(np.max(td.mag())), rd.down1(1.0 - eta))
    return td + matvec(err, Interval(np.full(N_PARAMS, -beta), np.full(N_PARAMS, beta)))


def _quadratic(t: Interval, m: MeasurementBoxes, d: Interval) -> Interval:
    """``q_k(δ) = (T δ)ᵀ H_k (T δ)`` (p,) over the box ``δ``: the exact
    second-order remainder of ``f(x, M_k)`` (quadratic in ``x``), with
    ``H_k = [[I, -R_k, 0], [-R_kᵀ, I, 0], [0, 0, -1]]`` (``|R d_b - d_a|² -
    d_l²``). Formed as ``δᵀ Q_k δ`` with ``Q_k = Tᵀ H_k T`` entry by entry:
    along a direction that moves the base point, the platform point and the
    offset along the leg together, ``Q_k`` nearly vanishes, and so does the
    remainder (a box evaluation of ``|R d_b - d_a|²`` alone would not see
    it)."""
    ta, tb, tl = t[0:3], t[3:6], t[6:7]
    g0 = matmul(ta.T, ta) + matmul(tb.T, tb) - matmul(tl.T, tl)  # (7, 7)
    r = rotation(m.rodrigues)  # (p, 3, 3)
    cross = matmul(ta.T, matmul(r, tb))  # (p, 7, 7): T_aᵀ R T_b
    q = g0 - cross - Interval._raw(cross.lo.swapaxes(-1, -2), cross.hi.swapaxes(-1, -2))
    outer = d[:, None] * d[None, :]
    n = len(d.lo)
    diag = d.sqr()
    outer = Interval._raw(np.where(np.eye(n, dtype=bool), diag.lo[:, None] * np.ones(n), outer.lo),
                          np.where(np.eye(n, dtype=bool), diag.hi[:, None] * np.ones(n), outer.hi))
    return (q * outer).sum(-1).sum(-1)


def _inclusion(cbox: Interval, s: LegSet, xbox: Interval, m: MeasurementBoxes):
    """The linear inclusion of :func:`_step`: ``(A0, r, d, c~, x0 + T c~)``
    with every fitting ``δ = c - c~`` in ``d`` satisfying ``A0 δ ∈ r``, or
    None when it proves the box empty."""
    t = Interval(s.basis)
    c_mid = cbox.mid()
    span = (Interval(s.centre) + matvec(t, cbox)).intersect(xbox)
    if span.is_empty().any():
        return None
    x_exact = Interval(s.centre) + matvec(t, Interval(c_mid))
    x_t = x_exact.mid()
    e = x_exact - x_t  # x0 + T c~ - x~, the rounding of the centre
    f = residual(x_t, m)
    grad = slope(Interval(x_t), x_t, m)  # (p, 7): the gradient at x~
    a = matmul(grad, t)
    d = cbox - c_mid
    q = _quadratic(t, m, d)
    # the e terms of q: |(T δ + e)ᵀ H (T δ + e) - δᵀ Q δ| <= |e| (2 |H| |T δ| + |H| |e|), |H| entries <= 1
    e_mag, td = float(np.max(e.mag())), float(np.max(matvec(t, d).mag()))
    slack = rd.up1(rd.mul_up(rd.mul_up(7.0 * 7.0, e_mag), rd.up1(rd.mul_up(2.0, td) + e_mag)))
    rest = matvec(grad, e) + q + Interval(np.full(len(f.lo), -slack), np.full(len(f.lo), slack))
    g = f + rest + matvec(a, d)
    if ((g.lo > 0) | (g.hi < 0)).any():
        return None
    a0 = a.mid()
    return a0, -f - rest - matvec(a - a0, d), d, c_mid, x_exact


def _step(cbox: Interval, s: LegSet, xbox: Interval, m: MeasurementBoxes) -> Interval | None:
    """``𝐜 ∩ N(𝐜)``, the Newton step of §IV in the coefficients, or None
    when proved empty. Around the float point ``x~`` (the value of ``x0 + T
    c~``, rounding ``e`` enclosed) the quadratic ``f`` is exactly

        f(x) = f(x~) + g (T δ + e) + q(T δ + e),   δ = c - c~,

    with ``g`` the gradient at ``x~`` (the slope of :func:`~.model.slope`
    over the point box) and ``q`` the second-order remainder
    (:func:`_quadratic`; ``e`` is below the doubles' resolution, and its
    terms are bounded by ``|e| (2 |H T δ| + |H e|)``). So ``A δ ∈ -f(x~) - g
    e - q`` with ``A = g T``, whose width comes from the measurement boxes
    alone; the polyhedron of §IV-B and its LPs follow as in
    :func:`~.newton.newton_step`. ``xbox`` holds every ``x0 + T c`` that
    fits (the leg's box result)."""
    inc = _inclusion(cbox, s, xbox, m)
    if inc is None:
        return None
    a0, r, d, c_mid, _ = inc
    new_d = box_bounds(np.vstack([a0, -a0]), np.concatenate([r.hi, -r.lo]), d)
    if new_d is None:
        return None
    out = (new_d + c_mid).intersect(cbox)
    return None if out.is_empty().any() else out


def parameter_bounds(s: LegSet, xbox: Interval, m: MeasurementBoxes) -> Interval | None:
    """The box of the seven parameters over the polyhedron of the last step:
    ``x = x0 + T c~ + T δ`` with ``A0 δ ∈ r``, each ``x_i``'s range by two
    rigorous LPs (:func:`~.safe_lp.linear_bounds`), intersected with
    ``xbox``. Tighter than the projection of the coefficient box, which
    forgets how the coefficients move together."""
    inc = _inclusion(s.coefficient_box(), s, xbox, m)
    if inc is None:
        return None
    a0, r, d, _, x_exact = inc
    lo, hi = linear_bounds(s.basis, np.vstack([a0, -a0]), np.concatenate([r.hi, -r.lo]), d)
    out = Interval._raw(rd.down(x_exact.lo + lo), rd.up(x_exact.hi + hi)).intersect(xbox)
    return None if out.is_empty().any() else out


def _centre(xbox: Interval, m: MeasurementBoxes, plane: tuple[np.ndarray, float]) -> np.ndarray:
    """A float least-squares fit of the seven parameters, from the box's
    midpoint, with the platform point then moved into ``plane`` (normal,
    offset) and ``a``, ``l`` refitted (a hint: the proofs never assume it)."""
    from scipy.optimize import least_squares

    mid = m.mid()
    pos, reads = mid.position.mid(), mid.reading.mid()
    rot = rotation(mid.rodrigues).mid()  # §III's R(q) at the midpoint measurements (floats suffice for a hint)

    def res(v, b=None):
        b = v[3:6] if b is None else b
        a, l = (v[0:3], v[-1])
        return np.linalg.norm(pos + rot @ b - a, axis=1) - (reads + l)

    with np.errstate(all="ignore"):
        x = least_squares(res, xbox.mid(), x_scale=1e-3).x
        n, off = plane
        b = x[3:6] - (float(n @ x[3:6]) - off) * n
        al = least_squares(lambda v: res(v, b), np.concatenate([x[0:3], [x[6]]]), x_scale=1e-3).x
    out = np.concatenate([al[0:3], b, al[3:4]])
    return out if np.isfinite(out).all() else xbox.mid()


def _basis(x: np.ndarray, m: MeasurementBoxes) -> np.ndarray:
    """Orthogonal ``T``: the right singular vectors of the length-form
    sensitivities ``∂|P + R b - a| / ∂x`` at ``x`` (rows of the slope over
    ``2 (L + l)``), best-determined first."""
    mid = m.mid()
    s = slope(Interval(x), x, mid).mid() / (2.0 * (mid.reading.mid() + x[6]))[:, None]
    _, _, vt = np.linalg.svd(s)
    return np.ascontiguousarray(vt.T)


def leg_set(xbox: Interval, m: MeasurementBoxes, plane: tuple[np.ndarray, float], settings: NewtonSettings,
            deadline: float | None) -> LegSet | None:
    """The certified affine set of the leg whose parameters (within the
    initial box) lie in ``xbox``: the Newton of §IV in rotated coordinates
    (module docstring), iterated to §IV-A's stop criterion. None when the
    step proves the leg inconsistent (the box result then already is)."""
    x0 = _centre(xbox, m, plane)
    t = _basis(x0, m)
    s = LegSet(x0, t, np.zeros((N_PARAMS, 2)))
    cbox = coefficients_of_box(xbox, x0, t)
    prev = _norm1(cbox)
    for _ in range(settings.max_iterations):
        if deadline is not None and time.monotonic() >= deadline:
            break
        new = _step(cbox, s, xbox, m)
        if new is None:
            return None
        cbox = new
        now = _norm1(cbox)
        if prev - now < settings.delta:
            break
        prev = now
    return LegSet(x0, t, np.column_stack([cbox.lo, cbox.hi]))
