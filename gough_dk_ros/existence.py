"""Existence and uniqueness operators around an approximate solution.

All three work for every length vector in the error box at once: the
right-hand side ``rhs`` is an interval and the Jacobian does not depend on it.

- :func:`kantorovich`: Merlet §3.3, with rigorous constants. ``A0`` bounds
  ``||J(x0)^-1||`` through the approximate inverse ``C`` and a Neumann series,
  ``||J^-1|| <= ||C|| / (1 - ||I - C J||)``; ``B0`` bounds
  ``||J^-1 F(x0, rho)||`` over the whole error box; ``L`` is the structure
  constant of :class:`~gough_dk_ros.formulation.Formulation` (§4.2.2).
- :func:`inflation_radius`: the closed-form radius of the largest cube around
  ``x0`` on which the preconditioned interval Jacobian is strictly diagonally
  dominant (Merlet §4.2.2, eq. 6–7). For a quadratic system
  ``F(x) - F(y) = J((x + y) / 2)(x - y)`` exactly, so a regular ``J`` on a
  convex box means at most one solution there.
- :func:`krawczyk`: ``K(X) = m - C F(m) + (I - C J(X))(X - m)``
  (Neumaier 1990, Thm. 5.1.8): every solution in ``X`` lies in ``K(X)``, and
  ``K(X)`` in the interior of ``X`` proves exactly one. Batched over boxes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import rounding as rd
from .formulation import Formulation
from .interval import Interval, matvec
from .results import Proof

__all__ = ["tighten", "perron_bound", "newton", "NEWTON_STALL", "Analysis", "analyse", "kantorovich", "inflation_radius", "krawczyk",
           "quadratic_krawczyk"]

_EYE = np.eye(9)


def newton(form: Formulation, target: np.ndarray, x0: np.ndarray, *, max_iter: int = 12, tol: float = 1e-14):
    """Plain Newton on ``g(x) = target`` (float; gives estimates only).

    Returns ``(x, converged)``. Converged means the last step was below
    ``tol`` times the size of ``x``, or below :data:`NEWTON_STALL` times it
    and no smaller than half the step before: the iteration has reached the
    float noise of ``g`` (about the condition number times the round-off),
    which near a singularity can exceed ``tol``. Either way ``x`` is only
    where the existence tests look; they prove or refuse on their own.
    Default ``max_iter = 12``: from a good start Newton needs 2–4 steps, more
    means it is wandering.
    """
    x = np.array(x0, dtype=float)
    scale = 1.0 + np.abs(x).max()
    lim, stall = tol * scale, NEWTON_STALL * scale
    solve = np.linalg.solve
    prev = np.inf
    for _ in range(max_iter):
        p = form.offsets(x)
        jac = (form._twocoef * p[:, None, :]).reshape(9, 9)
        try:
            dx = solve(jac, (p * p).sum(axis=1) - target)
        except np.linalg.LinAlgError:
            return x, False
        x -= dx
        step = np.abs(dx).max()
        if not step < np.inf:
            return x, False
        if step <= lim or (step <= stall and step > 0.5 * prev):
            return x, True
        prev = step
    return x, False


NEWTON_STALL = 1e-9
"""Relative step below which a Newton iteration that no longer halves its
step has stalled at the float noise (see :func:`newton`)."""


@dataclass(frozen=True, eq=False)
class Analysis:
    """What the operators proved around one point ``x``.

    ``existence`` is None when no existence test succeeded. ``uniqueness``
    radius ``r`` means: for every length vector, at most one solution lies in
    the cube ``|y - x|_inf <= r``.
    """

    x: np.ndarray
    existence: Interval | None
    existence_proof: Proof | None
    uniqueness_radius: float
    uniqueness_proof: Proof | None


def _norm_inf_upper(mag: np.ndarray) -> float:
    return float(np.max(rd.upper_bound(mag, axis=-1)))


def kantorovich(form: Formulation, x0, c, r0_mag, cf: Interval):
    """Kantorovich test (Merlet §3.3). Returns ``(t_star, t_uniq)`` or None.

    ``r0_mag`` bounds ``|I - C J(x0)|``, ``cf`` encloses ``C F(x0, rho)``.
    With ``delta = ||I - C J||`` < 1: ``A0 = ||C|| / (1 - delta)``,
    ``B0 = ||C F|| / (1 - delta)``, ``h = A0 B0 L``. If ``h <= 1/2`` there is
    a solution within ``t* = 2 B0 / (1 + sqrt(1 - 2h))`` of ``x0`` and no
    other within ``t** = (1 + sqrt(1 - 2h)) / (A0 L)`` (Ortega–Rheinboldt
    12.6.2; Merlet's condition ``2 n A0 B0 C <= 1`` with ``n C`` replaced by
    ``L``).
    """
    delta = _norm_inf_upper(r0_mag)
    if not delta < 1.0:
        return None
    one_m = rd.down(1.0 - delta)
    a0 = rd.up(_norm_inf_upper(np.abs(c)) / one_m)
    b0 = rd.up(float(np.max(cf.mag())) / one_m)
    h = rd.up(rd.up(a0 * b0) * form.lipschitz)
    if not h <= 0.5:
        return None
    sq = rd.sqrt_down(rd.down(1.0 - 2.0 * h))
    t_star = rd.up(2.0 * b0 / rd.down(1.0 + sq))
    t_uniq = rd.down(rd.down(1.0 + sq) / rd.up(a0 * form.lipschitz))
    return float(t_star), float(t_uniq)


def inflation_radius(form: Formulation, c, m0: Interval) -> float:
    """Largest ``eps`` with ``C J(X)`` strictly diagonally dominant on
    ``X = x0 ± eps`` (Merlet §4.2.2, eq. 6–7), rounded down; 0 if none.

    ``m0`` encloses ``C J(x0)``. ``C (J(x0 + d) - J(x0))`` has entry
    ``(i, 3k + c) = sum_l (C quad)[i, k, l] d_(l, c)``, bounded by
    ``eps * zeta[i, k]`` with ``zeta[i, k] = sum_l |(C quad)[i, k, l]|``
    (the ``zeta_ij`` of eq. 6). Row ``i`` stays dominant while
    ``mig(m0_ii) - sum_{j != i} |m0_ij| > eps * 3 sum_k zeta[i, k]``.
    """
    qm, qr = form.quad_midrad
    lo, hi = rd.matmul_bounds(c, qm, qr)
    cq = np.maximum(np.abs(lo), np.abs(hi)).reshape(9, 3, 3)
    zeta = rd.upper_bound(cq, axis=-1)  # (9, 3)
    row = rd.mul_up(3.0, rd.upper_bound(zeta, axis=-1))  # (9,)
    mag = m0.mag()
    diag = np.diagonal(m0.mig()).copy()
    off = rd.upper_bound(mag * (1.0 - _EYE), axis=-1)
    num = rd.down(diag - off)
    if not (num > 0).all():
        return 0.0
    eps = rd.div_down(num, row)
    return float(np.min(eps))


def krawczyk(
    form: Formulation, rhs: Interval, box: Interval, mid: np.ndarray, c: np.ndarray, cf: Interval | None = None
) -> Interval:
    """Batched Krawczyk operator: boxes (N, 9), points ``mid`` (N, 9) inside
    them, C (N, 9, 9); ``cf`` may pass a precomputed ``C F(mid, rhs)``.

    ``(I - C J(X))(X - m)`` is bounded by ``|I - C J(X)| w`` with
    ``w = max(hi - m, m - lo)``, rounded up.
    """
    if cf is None:
        f = form.g_enclosure(Interval._raw(mid, mid, True)) - rhs  # (N, 9)
        cf = matvec(c, f)
    cj = c @ form.jacobian_enclosure(box)  # (N, 9, 9)
    rmag = (_EYE - cj).mag()
    w = np.maximum(rd.up(box.hi - mid), rd.up(mid - box.lo))
    spread = rd.upper_bound(rd.mul_up(rmag, w[..., None, :]), axis=-1)
    lo = rd.down(rd.down(mid - cf.hi) - spread)
    hi = rd.up(rd.up(mid - cf.lo) + spread)
    return Interval._raw(lo, hi)


def gauss_seidel(form: Formulation, rhs: Interval, lo: np.ndarray, hi: np.ndarray):
    """Interval Newton by Gauss-Seidel on the preconditioned system (Hansen
    and Sengupta 1981; Neumaier 1990, §4.3), one sweep on boxes (N, 9).

    With ``m`` the box's midpoint, ``C`` the float inverse of ``J(m)``,
    ``A = C J(X)`` and ``b = -C (g(m) - rhs)``, every solution ``x`` in the
    box satisfies ``A' (x - m) = b'`` for some ``A'`` in ``A``, ``b'`` in
    ``b`` (the mean value theorem per equation, ``J(X)`` over the box and
    the anchor boxes, and ``C J'`` in ``C J(X)`` for a point ``C``). So,
    row by row and with the rows already narrowed,
    ``x_i - m_i in (b_i - sum_{j != i} A_ij (x_j - m_j)) / A_ii`` where
    ``0`` is not in ``A_ii`` (a row whose ``A_ii`` holds 0 is skipped).
    Outward rounding throughout (Lemmas 1–3). Returns contracted
    ``(lo, hi)``: an empty box (``lo > hi``) holds no solution; nothing is
    claimed about existence. Compiled twin: ``native/csrc/search.c``,
    ``gauss_seidel``.
    """
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    box = Interval._raw(lo, hi)
    m = box.mid()
    jac = form.jacobian(m)
    ok = np.isfinite(jac).all(axis=(1, 2))
    ok &= np.abs(np.linalg.det(np.where(ok[:, None, None], jac, np.eye(9)))) > 1e-300
    c = np.zeros_like(jac)
    for i in np.flatnonzero(ok):
        try:
            c[i] = np.linalg.inv(jac[i])
        except np.linalg.LinAlgError:
            ok[i] = False
    ok &= np.isfinite(c).all(axis=(1, 2))
    if not ok.any():
        return lo, hi
    rows = np.flatnonzero(ok)
    c = c[rows]
    mm = m[rows]
    cf = matvec(c, form.g_enclosure(Interval._raw(mm, mm, True)) - rhs)  # C F(m)
    a = c @ form.jacobian_enclosure(box[rows])  # C J(X), (n, 9, 9)
    dlo, dhi = rd.down(lo[rows] - mm), rd.up(hi[rows] - mm)
    dead = np.zeros(len(rows), bool)
    for i in range(9):
        alo, ahi = a.lo[:, i, i], a.hi[:, i, i]
        live = ~((alo <= 0.0) & (ahi >= 0.0))
        if not live.any():
            continue
        t = Interval._raw(a.lo[:, i, :], a.hi[:, i, :]) * Interval._raw(dlo, dhi)  # A_ij (x_j - m_j)
        terms_lo = np.concatenate([-cf.hi[:, i:i + 1], -np.delete(t.hi, i, axis=1)], axis=1)  # negations: exact
        terms_hi = np.concatenate([-cf.lo[:, i:i + 1], -np.delete(t.lo, i, axis=1)], axis=1)
        slo, shi = rd.sum_bounds(terms_lo, terms_hi, axis=-1)  # Lemma 2
        y = Interval._raw(slo[live], shi[live]) / Interval._raw(alo[live], ahi[live])
        dlo[live, i] = np.maximum(dlo[live, i], y.lo)
        dhi[live, i] = np.minimum(dhi[live, i], y.hi)
        dead |= dlo[:, i] > dhi[:, i]
    nlo = np.maximum(lo[rows], rd.down(mm + dlo))
    nhi = np.minimum(hi[rows], rd.up(mm + dhi))
    nlo[dead], nhi[dead] = np.inf, -np.inf
    lo[rows], hi[rows] = nlo, nhi
    return lo, hi


def quadratic_krawczyk(form: Formulation, rhs: Interval, box: Interval, mid: np.ndarray, c: np.ndarray) -> Interval:
    """Batched enclosure of the solutions in boxes (N, 9) by the exact
    second-order expansion of the system, for points ``mid`` (N, 9) inside
    them and any matrices C (N, 9, 9).

    Each equation is ``g_e = |P_e|^2`` with ``P_e`` affine in x (Merlet
    eq. 3-5): with ``d = x - m`` and ``L_e(d) = sum_k c_ek d_k``,
    ``g(m + d) = g(m) + J(m) d + Q(d)`` exactly, ``Q_e(d) = |L_e(d)|^2 >= 0``,
    for every anchor in its box. So a solution ``x`` in the box satisfies
    ``x = m - C (g(m) - rhs) + (I - C J(m)) d - C Q(d)``, which is enclosed
    (Lemmas 1-3 of :mod:`~gough_dk_ros.rounding`). Unlike :func:`krawczyk`,
    whose ``(I - C J(X)) (X - m)`` term is of the second order too but
    bounds ``J(X) - J(m)`` and ``d`` independently, ``Q`` is bounded as
    one square: four times narrower. Used only to enclose (the
    intersection with the box keeps every solution, Neumaier 1990
    Thm. 5.1.7's argument with this expansion); no proof rests on it.
    """
    point = Interval._raw(mid, mid, True)
    cf = matvec(c, form.g_enclosure(point) - rhs)
    r0 = (_EYE - c @ form.jacobian_enclosure(point)).mag()
    w = np.maximum(rd.up(box.hi - mid), rd.up(mid - box.lo))
    lin = rd.upper_bound(rd.mul_up(r0, w[..., None, :]), axis=-1)
    d = Interval._raw(rd.down(box.lo - mid), rd.up(box.hi - mid), True)
    dm, dr = d.reshape(d.shape[:-1] + (3, 3)).midrad()
    llo, lhi = rd.matmul_bounds(form.coef, dm, dr)  # L_e(d), (N, 9, 3): one product per entry
    cq = matvec(c, Interval._raw(llo, lhi, True).sqr().sum(axis=-1))
    lo = rd.down(rd.down(rd.down(mid - cf.hi) - cq.hi) - lin)
    hi = rd.up(rd.up(rd.up(mid - cf.lo) - cq.lo) + lin)
    return Interval._raw(lo, hi)


def analyse(form: Formulation, rhs: Interval, x: np.ndarray, *, krawczyk_steps: int = 1) -> Analysis:
    """Run the existence tests around ``x`` (a Newton estimate).

    Order: Kantorovich (existence ball and a uniqueness ball), inflation
    (usually the larger uniqueness cube), then Krawczyk, which proves
    existence when Kantorovich failed and tightens the existence box.
    ``krawczyk_steps = 1``: one step brings a Kantorovich box to within a
    percent of the spread the error box itself causes (measured on the
    default robot), further steps gain almost nothing.
    """
    x = np.asarray(x, float)
    try:
        c = np.linalg.inv(form.jacobian(x))
    except np.linalg.LinAlgError:
        return Analysis(x, None, None, 0.0, None)
    if not np.isfinite(c).all():
        return Analysis(x, None, None, 0.0, None)
    p = form.offsets_enclosure(Interval._raw(x, x, True))  # P at x, shared by J and F
    m0 = c @ form.jacobian_of_offsets(p)
    cf = matvec(c, p.sqr().sum(axis=-1) - rhs)
    r0_mag = (_EYE - m0).mag()

    existence, ex_proof, r_u, u_proof = None, None, 0.0, None
    kant = kantorovich(form, x, c, r0_mag, cf)
    if kant is not None:
        t_star, t_uniq = kant
        existence = Interval._raw(rd.down(x - t_star), rd.up(x + t_star))
        ex_proof, r_u, u_proof = Proof.KANTOROVICH, t_uniq, Proof.KANTOROVICH
    eps = inflation_radius(form, c, m0)
    if eps > r_u:
        r_u, u_proof = eps, Proof.INFLATION

    cb = c[None]
    if existence is None:
        # Krawczyk with epsilon-inflation (Rump): a few growing cubes.
        w = rd.up(2.0 * float(np.max(cf.mag())) + 1e-15 * (1.0 + float(np.abs(x).max())))
        for _ in range(4):
            box = Interval._raw(rd.down(x - w), rd.up(x + w))[None]
            k = krawczyk(form, rhs, box, x[None], cb)
            if k.interior(box).all():
                existence, ex_proof = k[0], Proof.KRAWCZYK
                if w > r_u:  # the cube x ± w holds exactly one solution
                    r_u, u_proof = float(w), Proof.KRAWCZYK
                break
            w = rd.up(4.0 * w)
    if existence is not None and krawczyk_steps > 0:
        # First step about x itself (any point of the box will do), reusing C F(x).
        k = krawczyk(form, rhs, existence[None], x[None], cb, cf[None])[0]
        existence = existence.intersect(k)
        if krawczyk_steps > 1 and not existence.is_empty().any():
            existence = tighten(form, rhs, existence, c, steps=krawczyk_steps - 1)
    return Analysis(x, existence, ex_proof, r_u, u_proof)


def tighten(form: Formulation, rhs: Interval, box: Interval, c: np.ndarray | None = None, *, steps: int = 2) -> Interval:
    """``X <- X ∩ K(X)`` a few times, about the midpoint of the current box
    (the Krawczyk operator needs ``m`` in ``X``). ``c`` defaults to the
    inverse Jacobian at the midpoint, recomputed each step."""
    for _ in range(steps):
        m = box.mid()
        ci = c
        if ci is None:
            try:
                ci = np.linalg.inv(form.jacobian(m))
            except np.linalg.LinAlgError:
                return box
        box = box.intersect(krawczyk(form, rhs, box[None], m[None], ci[None])[0])
    return box


def perron_bound(m: np.ndarray) -> np.ndarray:
    """Rigorous upper bounds of the Perron root ``ρ(m)`` of nonnegative
    matrices ``m`` (…, k, k), by Collatz–Wielandt: for any ``v > 0``,
    ``ρ(m) <= max_i (m v)_i / v_i``. ``v`` is the float Perron vector estimate
    (kept ``> 0``); the products and quotients are rounded up, so only the
    bound's tightness depends on it. ``inf`` where ``m`` is not finite."""
    m = np.asarray(m, float)
    finite = np.isfinite(m).all(axis=(-2, -1))
    safe = np.where(finite[..., None, None], m, 0.0)
    w, vecs = np.linalg.eig(safe)
    top = np.argmax(np.abs(w), axis=-1)
    v = np.abs(np.real(np.take_along_axis(vecs, top[..., None, None], axis=-1)[..., 0])) + 1e-3
    v = v / v.max(axis=-1, keepdims=True)
    mv = rd.upper_bound(rd.mul_up(safe, v[..., None, :]), axis=-1)
    r = np.max(rd.div_up(mv, v), axis=-1)
    return np.where(finite, r, np.inf)

