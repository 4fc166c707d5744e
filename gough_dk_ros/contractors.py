"""Contractors on batches of boxes (N, 9): an empty result proves no solution.

- :func:`hc4`: 2B consistency by forward–backward propagation over the nine
  distance equations (Merlet §3.1; IBEX's HC4). All nine equations are
  projected at once against the same box (Jacobi order) and the projections
  intersected, which vectorises over the batch; a few passes approach the
  sequential fixed point.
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

__all__ = ["hc4", "LinearFilter", "linear_contract", "box_empty"]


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
    anchor = form.hc4_anchor  # (m, 3 c)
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
        upa = u + anchor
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
