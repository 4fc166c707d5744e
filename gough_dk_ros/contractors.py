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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import rounding as rd
from .formulation import Formulation
from .interval import Interval

__all__ = ["hc4", "shave", "contract", "LinearFilter", "linear_contract", "box_empty"]


def box_empty(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) True where a box (N, 9) has an empty component."""
    return (lo > hi).any(axis=-1)


def _sqr_preimage(u: Interval, s: Interval) -> Interval:
    """Hull of ``{v in u : v^2 in s}`` (``s`` already intersected with
    ``[0, inf)``; an empty ``s`` gives an empty result)."""
    e = s.is_empty() | u.is_empty()
    slo = np.where(e, 0.0, s.lo)
    shi = np.where(e, 0.0, s.hi)
    r_lo = np.maximum(rd.down(np.sqrt(slo)), 0.0)  # sqrt correctly rounded
    r_hi = rd.sqrt_up(shi)
    pos = u.intersect(Interval._raw(r_lo, r_hi))
    neg = u.intersect(Interval._raw(-r_hi, -r_lo))
    lo = np.minimum(neg.lo, pos.lo)  # empty parts have lo = +inf, hi = -inf
    hi = np.maximum(neg.hi, pos.hi)
    lo = np.where(e, np.inf, lo)
    hi = np.where(e, -np.inf, hi)
    return Interval._raw(lo, hi)


def hc4(form: Formulation, rhs: Interval, lo: np.ndarray, hi: np.ndarray, passes: int = 2):
    """HC4 on boxes ``[lo, hi]`` (N, 9); returns contracted ``(lo, hi)``.

    ``passes = 2``: the second pass usually gains a further few percent,
    a third rarely pays for itself inside branch-and-prune.
    """
    coef = form.hc4_coef  # (m eq, 3 k): the nine, then redundant distances
    nz = coef != 0.0
    cpos = coef > 0
    anchor = form.hc4_anchor_iv  # (m, 3 c), boxes under uncertain base geometry
    rhs = form.hc4_rhs(rhs)
    coef_i = Interval._raw(coef[:, :, None], coef[:, :, None])
    for _ in range(passes):
        b = Interval._raw(lo.reshape(-1, 1, 3, 3), hi.reshape(-1, 1, 3, 3))  # (N, 1, k, c)
        t = coef_i * b  # (N, e, k, c)
        u = t.sum(axis=-2) - anchor  # (N, e, c)
        s = u.sqr()
        tot = s.sum(axis=-1).intersect(rhs)  # (N, e)
        # backward: s_c in tot - (sum of the other two)
        others = s[..., [1, 2, 0]] + s[..., [2, 0, 1]]
        s = s.intersect(Interval._raw(tot.lo[..., None], tot.hi[..., None]) - others)
        s = s.intersect(Interval._raw(np.zeros(1), np.full(1, np.inf)))
        u = _sqr_preimage(u, s)
        # t_k in (u + a) - sum of the other t
        upa = u + anchor  # sum_k t_k = u + a for some a in the anchor box
        t_oth = t[..., [1, 2, 0], :] + t[..., [2, 0, 1], :]
        t = t.intersect(Interval._raw(upa.lo[..., None, :], upa.hi[..., None, :]) - t_oth)
        # B_k in t_k / c_ek (coefficient zero: no information)
        c = np.where(nz, coef, 1.0)[:, :, None]
        q_a = rd.div_down(t.lo, c)
        q_b = rd.div_down(t.hi, c)
        p_a = rd.div_up(t.lo, c)
        p_b = rd.div_up(t.hi, c)
        pos = cpos[:, :, None]
        plo = np.where(pos, q_a, q_b)
        phi = np.where(pos, p_b, p_a)
        emp = t.lo > t.hi
        plo = np.where(emp, np.inf, plo)
        phi = np.where(emp, -np.inf, phi)
        plo = np.where(nz[:, :, None], plo, -np.inf)
        phi = np.where(nz[:, :, None], phi, np.inf)
        nlo = np.maximum(b.lo[:, 0], plo.max(axis=1)).reshape(-1, 9)
        nhi = np.minimum(b.hi[:, 0], phi.min(axis=1)).reshape(-1, 9)
        lo, hi = nlo, nhi
    return lo, hi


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
    tot_hi = rd.upper_bound(t.hi, axis=-1)  # upper bound of a . x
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
    """2B on the linear equations of legs sharing a platform point
    (:meth:`~gough_dk_ros.formulation.Formulation.shared_rows`), with
    interval coefficients: ``G_v x_v in R - sum_{u != v} G_u x_u``."""
    mask, g, r = form.shared_rows(rhs)
    if g is None:
        return lo, hi
    x = Interval._raw(lo[:, None, :], hi[:, None, :])  # (N, 1, 9)
    t = g[None] * x  # (N, P, 9)
    t_lo = np.where(mask, t.lo, 0.0)
    t_hi = np.where(mask, t.hi, 0.0)
    s_lo, s_hi = rd.sum_bounds(t_lo, t_hi)  # (N, P)
    oth_lo = rd.down(s_lo[..., None] - t_lo)  # <= sum of the others' lower ends
    oth_hi = rd.up(s_hi[..., None] - t_hi)
    oth_lo = np.where(np.isnan(oth_lo), -np.inf, oth_lo)
    oth_hi = np.where(np.isnan(oth_hi), np.inf, oth_hi)
    tv = Interval._raw(r.lo[None, :, None], r.hi[None, :, None]) - Interval._raw(oth_lo, oth_hi)
    usable = mask[None] & ((g.lo > 0) | (g.hi < 0))[None] & np.isfinite(oth_lo) & np.isfinite(oth_hi)
    gs = Interval._raw(np.where(usable, g.lo, 1.0), np.where(usable, g.hi, 1.0))
    tv = Interval._raw(np.where(usable, tv.lo, -1.0), np.where(usable, tv.hi, 1.0))
    q = tv / gs  # (N, P, 9)
    qlo = np.where(usable, q.lo, -np.inf).max(axis=1)
    qhi = np.where(usable, q.hi, np.inf).min(axis=1)
    return np.maximum(lo, qlo), np.minimum(hi, qhi)


def contract(form: Formulation, rhs: Interval, lo, hi, filt: "LinearFilter | None" = None, passes: int = 2):
    """2B: HC4, the shared-joint equations and the linear filters; the
    contractor every search uses."""
    lo, hi = hc4(form, rhs, lo, hi, passes)
    if form.shared_pairs:
        lo, hi = shared_contract(form, rhs, lo, hi)
        lo, hi = hc4(form, rhs, lo, hi, 1)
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
    min_slice_ratio: float = 1.0 / 64,
    max_rounds: int = 24,
    restarts: int = 2,
    passes: int = 2,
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
    moves in ``O(log(width / slice))`` rounds. ``min_slice_ratio = 1/64``
    stops at 1.6 % of the width: on Grandon et al.'s example 1/128 gains
    under 1 % more for 20 % more time. When every bound is final the pass
    restarts on the shrunk box (shaving one variable helps the others), at
    most ``restarts = 2`` times, or earlier once no width shrank by 1 %.
    ``max_rounds = 24`` rounds a pass, each one 2B batch of ``18 N``
    slices with ``passes = 2`` HC4 passes.
    """
    lo, hi = contract(form, rhs, lo.copy(), hi.copy(), filt, passes)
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
            clo, chi = contract(form, rhs, blo, bhi, filt, passes)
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
            lo, hi = contract(form, rhs, new_lo, new_hi, filt, passes)
            live = ~box_empty(lo, hi)
            w = np.maximum(hi - lo, 0.0)
            s_lo = np.minimum(s_lo, np.maximum(w, min_s))
            s_hi = np.minimum(s_hi, np.maximum(w, min_s))
        w = np.where(live[:, None], np.maximum(hi - lo, 0.0), 0.0)
        if not (w < 0.99 * width0).any():
            break
    return lo, hi
