"""Contractors on batches of boxes (N, 9): an empty result proves no solution.

- :func:`hc4`: 2B consistency by forward–backward propagation over the nine
  distance equations (Merlet §3.1; IBEX's HC4). All nine equations are
  projected at once against the same box (Jacobi order) and the projections
  intersected, which vectorises over the batch; a few passes approach the
  sequential fixed point.
- :func:`shave` (3B): 2B consistency enforced at the bounds of each
  variable (Lhomme 1993; Grandon, Daney, Papegay §4.1): a slice at a bound
  that HC4 proves empty is cut off, a slice HC4 contracts moves the bound to
  its contracted end. All slices of all boxes run as one HC4 batch.
- :class:`LinearFilter` and :func:`linear_contract`: constraints
  ``a . x >= b`` (platform above the base, passive-joint limits of Merlet
  §4.2.3 eq. 8), projected on each variable.

Each projection is a set inclusion: a point of the box that satisfies the
equation for some right-hand side in ``rhs`` stays in the contracted box.

:func:`hc4` runs compiled (``native/csrc/contractors.c``, the twin of :func:`_hc4`,
operation for operation) when the extension is built
(:mod:`~gough_dk_ros.native`); this module is its executable specification.
"""

from __future__ import annotations

import math
import time

from dataclasses import dataclass

import numpy as np

from . import native
from . import rounding as rd
from .formulation import Formulation
from .interval import Interval

__all__ = ["hc4", "shave", "contract", "LinearFilter", "linear_contract", "box_empty"]


def box_empty(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) True where a box (N, 9) has an empty component."""
    return (lo > hi).any(axis=-1)


def _hc4_data(form: Formulation):
    """Per-formulation constants of :func:`hc4`, computed once."""
    d = form.__dict__.get("_hc4_data")
    if d is None:
        coef = form.hc4_coef  # (m eq, 3 k)
        c = coef[:, :, None]  # (m, k, 1)
        unit = bool(np.isin(coef, (-1.0, 0.0, 1.0)).all())  # products and quotients exact
        a = form.hc4_anchor_iv
        d = form.__dict__.setdefault(
            "_hc4_data", (c, c != 0.0, c > 0, np.where(c != 0.0, c, 1.0), unit, a.lo, a.hi)
        )
    return d


def hc4(
    form: Formulation, rhs: Interval, lo: np.ndarray, hi: np.ndarray, passes: int = 2, tol: float = 0.0,
    deadline: float = math.inf, equations: int | None = None,
):
    """HC4 on boxes ``[lo, hi]`` (N, 9); returns contracted ``(lo, hi)``.

    Equation ``sum_c (sum_k c_ek x_kc - a_ec)^2 = rhs_e`` as the tree
    ``t = c x -> u = sum_k t - a -> s = u^2 -> sum_c s``: forward
    evaluation, intersection with ``rhs``, backward projection (Benhamou et
    al. 1999), on raw bound arrays with every bound rounded outward
    (:mod:`~gough_dk_ros.rounding`); products and quotients by coefficients
    in {-1, 0, 1} are exact and skip the rounding. A box with an empty
    intermediate interval comes out empty (``lo = inf``, ``hi = -inf``).
    In a pass the equations come one after the other, each on the box the
    ones before it narrowed.

    ``passes = 2``: the second pass usually gains a further few percent,
    a third rarely pays for itself inside branch-and-prune. ``tol > 0``
    stops early once no width shrank by more than ``tol`` of itself in a
    pass (used by :func:`shave`, which wants the fixed point). No pass
    after the first starts after ``deadline`` (every pass's result is
    sound); compiled, the check is per box, and the boxes reached after
    ``deadline`` are left as they are. ``equations``: only the first ones
    (the system's nine come first, then the redundant distances); a subset
    of the equations holds every solution of them all.
    """
    r = form.hc4_rhs(rhs)
    m = len(r.lo) if equations is None else int(equations)
    ext = native.extension()
    if ext is not None:
        return _hc4_compiled(ext, form, r, lo, hi, passes, tol, deadline, m)
    with np.errstate(all="ignore"):  # 0 * inf and inf - inf are masked explicitly
        return _hc4(form, r, lo, hi, passes, tol, deadline, m)


def _hc4_compiled(ext, form, r: Interval, lo, hi, passes, tol, deadline=math.inf, m: int | None = None):
    """:func:`_hc4` in the extension (``native/csrc/contractors.c``), on copies;
    ``r`` the right-hand sides of all the equations (``form.hc4_rhs``), of
    which the first ``m`` are used (all by default)."""
    coef, alo, ahi, unit = _hc4_system(form)
    m = len(coef) if m is None else m
    lo = np.array(lo, dtype=float, order="C")
    hi = np.array(hi, dtype=float, order="C")
    left = deadline - time.perf_counter() if deadline != math.inf else math.inf
    f = np.ascontiguousarray
    ext.hc4(f(coef[:m]), f(alo[:m]), f(ahi[:m]), f(r.lo[:m], dtype=float), f(r.hi[:m], dtype=float), lo, hi,
            unit, int(passes), float(tol), float(left))
    return lo, hi


def _hc4_system(form: Formulation):
    """The equations of :func:`hc4` as the extension takes them (C-contiguous
    float64), once per formulation."""
    d = form.__dict__.get("_hc4_system")
    if d is None:
        _, _, _, _, unit, alo, ahi = _hc4_data(form)
        arrays = (np.ascontiguousarray(a, dtype=float) for a in (form.hc4_coef, alo, ahi))
        d = form.__dict__.setdefault("_hc4_system", (*arrays, unit))
    return d


def _hc4(form, r: Interval, lo, hi, passes, tol, deadline=math.inf, m: int | None = None):
    """:func:`hc4`, numpy, with ``r`` the right-hand sides of all the
    equations (``form.hc4_rhs``), of which the first ``m`` are used (all by
    default)."""
    c, nz, cpos, csafe, unit, alo, ahi = (a if isinstance(a, bool) else a[:m] for a in _hc4_data(form))
    rlo, rhi = r.lo[:m], r.hi[:m]
    lo, hi = lo.copy(), hi.copy()
    dead = (lo > hi).any(axis=1)
    lo[dead], hi[dead] = np.inf, -np.inf
    act = np.flatnonzero(~dead)
    for k in range(passes):
        if not len(act) or (k and time.perf_counter() > deadline):
            break
        nlo, nhi = _hc4_pass(lo[act], hi[act], c, nz, cpos, csafe, unit, alo, ahi, rlo, rhi)
        keep = ~(nlo > nhi).any(axis=1)  # empty boxes are final
        if tol > 0:
            w_old = hi[act] - lo[act]
            keep &= ((w_old - np.maximum(nhi - nlo, 0.0)) > tol * w_old).any(axis=1)
        lo[act], hi[act] = nlo, nhi
        act = act[keep]
    return lo, hi


def _hc4_pass(lo, hi, c, nz, cpos, csafe, unit, alo, ahi, rlo, rhi):
    """One forward-backward pass of :func:`hc4` on live boxes (N, 9): the
    equations one after the other, each projected on the box the ones
    before it narrowed (HC4-revise's order; with the box of the pass's
    start for every equation, the narrowing of one would reach the others
    only a pass later, and the same contraction takes about a fifth more
    work)."""
    lo, hi = lo.copy(), hi.copy()
    bad = np.zeros(len(lo), bool)
    for e in range(len(c)):
        s = slice(e, e + 1)
        ql, qh, b = _hc4_project(lo, hi, c[s], nz[s], cpos[s], csafe[s], unit, alo[s], ahi[s], rlo[s], rhi[s])
        lo, hi = np.maximum(lo, ql), np.minimum(hi, qh)
        bad |= b
    dead = bad | (lo > hi).any(axis=1) | np.isnan(lo).any(axis=1) | np.isnan(hi).any(axis=1)
    lo[dead], hi[dead] = np.inf, -np.inf
    return lo, hi


def _hc4_project(lo, hi, c, nz, cpos, csafe, unit, alo, ahi, rlo, rhi):
    """The projections of the equations ``c`` (m, ...) on boxes (N, 9):
    their bounds on each variable (N, 9), and which boxes they prove empty."""
    down, up = rd.down, rd.up
    n = len(lo)
    blo = lo.reshape(n, 1, 3, 3)  # (N, 1, k, c)
    bhi = hi.reshape(n, 1, 3, 3)
    p1, p2 = c * blo, c * bhi  # (N, m, k, c); 0 * inf is nan, masked below
    tl = np.where(nz, np.minimum(p1, p2), 0.0)
    th = np.where(nz, np.maximum(p1, p2), 0.0)
    if not unit:
        tl, th = down(tl), up(th)
    ul = down(down(down(tl[:, :, 0] + tl[:, :, 1]) + tl[:, :, 2]) - ahi)  # (N, m, c)
    uh = up(up(up(th[:, :, 0] + th[:, :, 1]) + th[:, :, 2]) - alo)
    pos, neg = ul >= 0, uh <= 0
    sl = np.where(pos, down(ul * ul), np.where(neg, down(uh * uh), 0.0))
    sh = np.where(pos, up(uh * uh), np.where(neg, up(ul * ul), up(np.maximum(ul * ul, uh * uh))))
    totl = np.maximum(down(down(sl[..., 0] + sl[..., 1]) + sl[..., 2]), rlo)  # (N, m)
    toth = np.minimum(up(up(sh[..., 0] + sh[..., 1]) + sh[..., 2]), rhi)
    bad = (totl > toth).any(axis=1)
    # s_c in tot - (the other two), and s_c >= 0
    ol = down(sl[..., [1, 2, 0]] + sl[..., [2, 0, 1]])
    oh = up(sh[..., [1, 2, 0]] + sh[..., [2, 0, 1]])
    snl = np.maximum(np.maximum(down(totl[..., None] - oh), sl), 0.0)
    snh = np.minimum(up(toth[..., None] - ol), sh)
    bad |= (snl > snh).any(axis=(1, 2))
    # u_c in +-sqrt(s_c), intersected with u_c
    qlo = np.maximum(down(np.sqrt(np.maximum(snl, 0.0))), 0.0)  # sqrt is correctly rounded
    qhi = rd.sqrt_up(np.maximum(snh, 0.0))
    pl, ph = np.maximum(ul, qlo), np.minimum(uh, qhi)
    nl, nh = np.maximum(ul, -qhi), np.minimum(uh, -qlo)
    pe, ne = pl > ph, nl > nh
    bad |= (pe & ne).any(axis=(1, 2))
    ul = np.where(pe, nl, np.where(ne, pl, np.minimum(pl, nl)))
    uh = np.where(pe, nh, np.where(ne, ph, np.maximum(ph, nh)))
    # t_k in (u + a) - (the other two t)
    vl = down(ul + alo)[:, :, None, :]
    vh = up(uh + ahi)[:, :, None, :]
    otl = down(tl[:, :, [1, 2, 0]] + tl[:, :, [2, 0, 1]])
    oth = up(th[:, :, [1, 2, 0]] + th[:, :, [2, 0, 1]])
    tnl = np.maximum(tl, down(vl - oth))
    tnh = np.minimum(th, up(vh - otl))
    bad |= ((tnl > tnh) & nz).any(axis=(1, 2, 3))
    # x_k in t_k / c_ek (coefficient zero: no information)
    if unit:
        qa, qb = tnl / csafe, tnh / csafe
    else:
        qa, qb = rd.div_down(tnl, csafe), rd.div_up(tnh, csafe)
    if unit:
        ql, qh = np.where(cpos, qa, qb), np.where(cpos, qb, qa)
    else:
        ql = np.where(cpos, qa, rd.div_down(tnh, csafe))
        qh = np.where(cpos, qb, rd.div_up(tnl, csafe))
    ql = np.where(nz, ql, -np.inf)
    qh = np.where(nz, qh, np.inf)
    return ql.max(axis=1).reshape(n, 9), qh.min(axis=1).reshape(n, 9), bad


@dataclass(frozen=True)
class LinearFilter:
    """Constraints ``a @ x >= b_prune`` (necessary, used to discard and
    contract boxes) and ``a @ x >= b_keep`` (sufficient, used to accept a
    solution's whole existence box). ``a`` is (m, 9)."""

    a: np.ndarray
    b_prune: np.ndarray
    b_keep: np.ndarray
    names: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.a)

    def evaluate(self, box: Interval) -> Interval:
        """Enclosure of ``a @ x`` over one box (9,)."""
        return (Interval._raw(self.a, self.a) * box).sum(axis=-1)


def linear_contract(filt: LinearFilter, lo: np.ndarray, hi: np.ndarray):
    """Project each ``a . x >= b_prune`` on each variable (2B on a linear
    constraint). Returns contracted ``(lo, hi)``; empty where violated."""
    if filt.size == 0:
        return lo, hi
    a = filt.a[None]  # (1, m, 9)
    x = Interval._raw(lo[:, None, :], hi[:, None, :])
    t = Interval._raw(a, a) * x  # (N, m, 9)
    _, tot_hi = rd.sum_bounds(t.lo, t.hi, axis=-1)  # upper bound of a . x (Lemma 2, terms of any sign)
    # a_j x_j >= b - sum_{i != j} max(a_i x_i)
    rest = rd.up(tot_hi[..., None] - t.hi)  # upper bound of the others (>= exact)
    need = rd.down(filt.b_prune[None, :, None] - rest)
    nz = a != 0.0
    safe_a = np.where(nz, a, 1.0)
    bound_pos = rd.div_down(need, safe_a)  # x_j >= need / a_j  (a_j > 0)
    bound_neg = rd.div_up(need, safe_a)  # x_j <= need / a_j  (a_j < 0)
    new_lo = np.where(nz & (a > 0), bound_pos, -np.inf).max(axis=1)
    new_hi = np.where(nz & (a < 0), bound_neg, np.inf).min(axis=1)
    lo = np.maximum(lo, new_lo)
    hi = np.minimum(hi, new_hi)
    violated = tot_hi < filt.b_prune[None]
    if violated.any():
        v = violated.any(axis=1)
        lo = np.where(v[:, None], np.inf, lo)
        hi = np.where(v[:, None], -np.inf, hi)
    return lo, hi


def shared_contract(form: Formulation, rhs: Interval, lo: np.ndarray, hi: np.ndarray):
    """2B on the differences of equations sharing a reference point
    (:meth:`~gough_dk_ros.formulation.Formulation.shared_rows`):
    ``u_c = 2 B_kc - S_c`` gets ``u_c in (R - sum_{c' != c} D_c' u_c') / D_c``
    (where ``0`` is not in ``D_c``), then ``B_kc in (u_c + S_c) / 2``."""
    rows = form.shared_rows(rhs)
    if rows is None:
        return lo, hi
    ext = native.extension()
    if ext is not None:
        return _shared_compiled(ext, form, rows, lo, hi)
    return _shared_numpy(form, rows, lo, hi)


def shared_table(form: Formulation, rows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shared-point equations' indices (P, 3) and the legs' anchor boxes
    (6, 3) as the extension takes them, once per formulation; ``rows`` from
    ``form.shared_rows``."""
    table = form.__dict__.get("_shared_table")
    if table is None:
        k, pe, pf, _ = rows
        a = form.anchor_iv[:6]
        table = form.__dict__.setdefault("_shared_table", (
            np.ascontiguousarray(np.column_stack([k, pe, pf]), dtype=float),
            np.ascontiguousarray(a.lo, dtype=float), np.ascontiguousarray(a.hi, dtype=float),
        ))
    return table


def _shared_compiled(ext, form: Formulation, rows, lo, hi):
    """:func:`_shared_numpy` in the extension (``native/csrc/contractors.c``), on copies."""
    r = rows[3]
    idx, alo, ahi = shared_table(form, rows)
    lo = np.array(lo, dtype=float, order="C")
    hi = np.array(hi, dtype=float, order="C")
    ext.shared_contract(idx, np.ascontiguousarray(r.lo, dtype=float), np.ascontiguousarray(r.hi, dtype=float), alo, ahi, lo, hi)
    return lo, hi


def _shared_numpy(form: Formulation, rows, lo, hi):
    """:func:`shared_contract` in numpy; ``rows`` from ``form.shared_rows``."""
    k, pe, pf, r = rows
    n = len(lo)
    a = form.anchor_iv[:6]
    ends = Interval._raw(
        np.concatenate([np.broadcast_to(a.lo, (n, 6, 3)), lo.reshape(n, 3, 3)], axis=1),
        np.concatenate([np.broadcast_to(a.hi, (n, 6, 3)), hi.reshape(n, 3, 3)], axis=1),
    )  # (N, 9 endpoints, 3)
    d = ends[:, pf] - ends[:, pe]  # (N, P, 3)
    sm = ends[:, pf] + ends[:, pe]
    cols = 3 * k[:, None] + np.arange(3)  # (P, 3) variables of B_k
    b = Interval._raw(lo[:, cols], hi[:, cols])
    t = d * (2.0 * b - sm)
    s_lo, s_hi = rd.sum_bounds(t.lo, t.hi)  # (N, P)
    oth_lo = rd.down(s_lo[..., None] - t.lo)  # <= sum of the others' lower ends
    oth_hi = rd.up(s_hi[..., None] - t.hi)
    usable = ((d.lo > 0) | (d.hi < 0)) & np.isfinite(oth_lo) & np.isfinite(oth_hi)
    rhs_t = Interval._raw(r.lo[None, :, None], r.hi[None, :, None]) - Interval._raw(
        np.where(usable, oth_lo, 0.0), np.where(usable, oth_hi, 0.0)
    )
    ds = Interval._raw(np.where(usable, d.lo, 1.0), np.where(usable, d.hi, 1.0))
    bn = 0.5 * (rhs_t / ds + sm)  # halving is exact
    nlo = np.where(usable, bn.lo, -np.inf)
    nhi = np.where(usable, bn.hi, np.inf)
    lo, hi = lo.copy(), hi.copy()
    for p in range(len(k)):
        c = cols[p]
        lo[:, c] = np.maximum(lo[:, c], nlo[:, p])
        hi[:, c] = np.minimum(hi[:, c], nhi[:, p])
    return lo, hi


def contract(
    form: Formulation, rhs: Interval, lo, hi, filt: "LinearFilter | None" = None, passes: int = 2, tol: float = 0.0,
    deadline: float = math.inf, equations: int | None = None,
):
    """2B: HC4, the shared-point equations and the linear filters; the
    contractor every search uses (``passes``, ``tol``, ``deadline`` and
    ``equations`` as in :func:`hc4`)."""
    if form.shared_pairs:
        lo, hi = shared_contract(form, rhs, lo, hi)
    lo, hi = hc4(form, rhs, lo, hi, passes, tol, deadline, equations)
    if filt is not None and filt.size:
        lo, hi = linear_contract(filt, lo, hi)
    return lo, hi


def shave(
    form: Formulation,
    rhs: Interval,
    lo: np.ndarray,
    hi: np.ndarray,
    filt: "LinearFilter | None" = None,
    *,
    min_slice_ratio: float = 1.0 / 256,
    max_rounds: int = 40,
    restarts: int = 6,
    passes: int = 20,
    tol: float = 1e-3,
    deadline: float = math.inf,
    slices_on_system: bool = False,
):
    """3B consistency on boxes (N, 9); returns contracted ``(lo, hi)``.

    For each variable ``v`` and each bound, the slice ``x_v in [lo_v, lo_v +
    s]`` (resp. ``[hi_v - s, hi_v]``) gets 2B (:func:`contract`). Empty: the
    bound moves to the slice's far end and the next slice there is twice
    as wide. Not empty: the bound moves to the slice's contracted end (a
    sound 2B result) and the slice halves. A bound is final when its slice
    is narrower than ``min_slice_ratio`` times the variable's width.

    Slice width (Grandon et al. do not give theirs): it starts at a quarter
    of the variable's width and adapts by doubling and halving, so a bound
    moves in ``O(log(width / slice))`` rounds; ``min_slice_ratio = 1/256``
    of the width. The 2B inside runs HC4 to its fixed point (``passes =
    20``, stopping per box once no width shrinks by ``tol = 1e-3``): on
    Grandon et al.'s example the HC4 passes, not the slice width, decide
    how close 3B gets (2 passes: 6 % wider than 20). When every bound is
    final the pass restarts on the shrunk box (shaving one variable helps
    the others), at most ``restarts = 6`` times, or earlier once no width
    shrank by 1 %; ``max_rounds = 40`` rounds a pass. At ``deadline`` (a
    ``time.perf_counter()`` value) it stops after the current round: every
    round's result is sound, only less contracted.

    ``slices_on_system``: the slices get 2B on the system's own nine
    equations alone, without the redundant distances (the box itself still
    gets all of them): on the planar 6-6 ``solve_all`` that halves the
    time for 13 % more boxes.
    """
    slice_eqs = len(rhs.lo) if slices_on_system else None
    with np.errstate(all="ignore"):  # empty boxes carry inf bounds
        return _shave(form, rhs, lo, hi, filt, min_slice_ratio, max_rounds, restarts, passes, tol, deadline, slice_eqs)


def _shave(form, rhs, lo, hi, filt, min_slice_ratio, max_rounds, restarts, passes, tol, deadline=math.inf,
           slice_eqs=None):
    lo, hi = contract(form, rhs, lo.copy(), hi.copy(), filt, passes, tol, deadline)
    n = len(lo)
    if n == 0:
        return lo, hi
    eye = np.eye(9, dtype=bool)
    for _ in range(restarts + 1):
        live = ~box_empty(lo, hi)
        width0 = np.where(live[:, None] & np.isfinite(hi - lo), hi - lo, 0.0)
        min_s = np.maximum(min_slice_ratio * width0, 1e-300)
        s_lo = 0.25 * width0
        s_hi = 0.25 * width0
        for _ in range(max_rounds):
            if time.perf_counter() > deadline:
                return lo, hi
            act_lo = (s_lo >= min_s) & live[:, None] & (width0 > 0)
            act_hi = (s_hi >= min_s) & live[:, None] & (width0 > 0)
            if not (act_lo.any() or act_hi.any()):
                break
            cut_lo = np.minimum(lo + s_lo, hi)  # upper end of the low slice
            cut_hi = np.maximum(hi - s_hi, lo)  # lower end of the high slice
            l_lo = np.broadcast_to(lo[:, None, :], (n, 9, 9))
            l_hi = np.where(eye, cut_lo[:, :, None], hi[:, None, :])
            u_lo = np.where(eye, cut_hi[:, :, None], lo[:, None, :])
            u_hi = np.broadcast_to(hi[:, None, :], (n, 9, 9))
            sel = np.concatenate([act_lo, act_hi], axis=1)  # (N, 18)
            blo = np.concatenate([l_lo, u_lo], axis=1)[sel]
            bhi = np.concatenate([l_hi, u_hi], axis=1)[sel]
            clo, chi = contract(form, rhs, blo, bhi, filt, passes, tol, deadline, slice_eqs)
            emp = box_empty(clo, chi)
            rows, cols = np.nonzero(sel)
            var = cols % 9
            k = np.arange(len(rows))
            low = cols < 9
            new_lo, new_hi = lo.copy(), hi.copy()
            # low side: empty slice -> cut it off (the whole range: no solution)
            m = low & emp
            r_, v_ = rows[m], var[m]
            new_lo[r_, v_] = np.where(cut_lo[r_, v_] >= hi[r_, v_], np.inf, cut_lo[r_, v_])
            s_lo[r_, v_] *= 2.0
            m = low & ~emp
            r_, v_ = rows[m], var[m]
            new_lo[r_, v_] = np.maximum(lo[r_, v_], clo[k[m], v_])
            s_lo[r_, v_] *= 0.5
            # high side
            m = ~low & emp
            r_, v_ = rows[m], var[m]
            new_hi[r_, v_] = np.where(cut_hi[r_, v_] <= lo[r_, v_], -np.inf, cut_hi[r_, v_])
            s_hi[r_, v_] *= 2.0
            m = ~low & ~emp
            r_, v_ = rows[m], var[m]
            new_hi[r_, v_] = np.minimum(hi[r_, v_], chi[k[m], v_])
            s_hi[r_, v_] *= 0.5
            lo, hi = contract(form, rhs, new_lo, new_hi, filt, passes, tol, deadline)
            live = ~box_empty(lo, hi)
            w = np.maximum(hi - lo, 0.0)
            s_lo = np.minimum(s_lo, np.maximum(w, min_s))
            s_hi = np.minimum(s_hi, np.maximum(w, min_s))
        w = np.where(live[:, None], np.maximum(hi - lo, 0.0), 0.0)
        if not (w < 0.99 * width0).any():
            break
    return lo, hi
