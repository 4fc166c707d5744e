"""Regularity and determinant signs of batches of interval matrices.

Three tests, cheapest first (Merlet §5.1.2):

- :func:`perron_regular`: ``ρ(|I - A|) < 1`` for the pre-conditioned ``A``.
  Then every eigenvalue ``λ`` of every member has ``|1 - λ| < 1``, so
  ``Re λ > 0`` and ``det A > 0``; moreover ``|det A| >= (1 - r)^n`` for any
  bound ``r`` of the Perron root. The root is bounded by Collatz–Wielandt
  (:func:`~gough_dk_ros.existence.perron_bound`).
- :func:`interval_det`: Gaussian elimination in interval arithmetic; a
  result without 0 fixes the sign over the box.
- :func:`rex_rohn`: all ``2^(2n-1)`` vertex matrices ``A^{uv}``
  (``a_ij = sup`` where ``u_i v_j = -1``, else ``inf``) have determinants of
  one sign ⇔ the interval matrix is regular (Rohn 1989; Rex and Rohn 1998);
  each vertex determinant's sign comes from :func:`interval_det` on the point
  matrix, so it is rigorous.
"""

from __future__ import annotations

import itertools

import numpy as np

from .. import rounding as rd
from ..existence import perron_bound
from ..interval import Interval

__all__ = ["det_sign", "interval_det", "perron_regular", "rex_rohn", "sign_of"]


def perron_regular(a: Interval) -> tuple[np.ndarray, np.ndarray]:
    """``(regular, det_lower)`` for each matrix of ``a`` (n, k, k): regular
    where ``ρ(|I - a|) < 1`` (then ``det > 0`` for every member), and the lower
    bound ``(1 - r)^k`` of ``det`` there (0 elsewhere)."""
    k = a.shape[-1]
    mag = (Interval(np.eye(k)) - a).mag()
    r = perron_bound(mag)
    regular = r < 1.0
    one_minus = np.where(regular, rd.down(1.0 - np.minimum(r, 1.0)), 0.0)
    low = one_minus.copy()
    for _ in range(k - 1):
        low = rd.down(low * one_minus)
    return regular, np.maximum(low, 0.0)


def interval_det(a: Interval, pivot: bool = False) -> Interval:
    """Enclosure of ``det`` of every member of each matrix of ``a`` (n, k, k)
    by interval Gaussian elimination (partial pivoting on the midpoints when
    ``pivot``); ``[-inf, inf]`` where a pivot holds 0."""
    lo, hi = a.lo.copy(), a.hi.copy()
    n, k = lo.shape[0], lo.shape[-1]
    sign = np.ones(n)
    det = Interval._raw(np.ones(n), np.ones(n), True)
    bad = np.zeros(n, bool)
    rows = np.arange(n)
    for j in range(k):
        if pivot:
            mid = np.abs(0.5 * (lo[:, j:, j] + hi[:, j:, j]))
            p = j + np.argmax(mid, axis=1)
            swap = p != j
            if swap.any():
                for arr in (lo, hi):
                    tmp = arr[rows, j].copy()
                    arr[rows, j] = arr[rows, p]
                    arr[rows, p] = tmp
                sign = np.where(swap, -sign, sign)
        plo, phi = lo[:, j, j], hi[:, j, j]
        zero = (plo <= 0) & (phi >= 0)
        bad |= zero
        safe = Interval._raw(np.where(zero, 1.0, plo), np.where(zero, 1.0, phi), True)
        det = det * safe
        if j + 1 < k:
            col = Interval._raw(lo[:, j + 1:, j], hi[:, j + 1:, j], True) / safe[:, None]  # (n, k-j-1)
            row = Interval._raw(lo[:, j, j + 1:], hi[:, j, j + 1:], True)  # (n, k-j-1)
            sub = Interval._raw(lo[:, j + 1:, j + 1:], hi[:, j + 1:, j + 1:], True) - col[:, :, None] * row[:, None, :]
            lo[:, j + 1:, j + 1:], hi[:, j + 1:, j + 1:] = sub.lo, sub.hi
    det = det * sign
    return Interval._raw(np.where(bad, -np.inf, det.lo), np.where(bad, np.inf, det.hi), True)


def det_sign(m: np.ndarray) -> np.ndarray:
    """The rigorous sign (+1, -1, or 0 when unproved) of ``det`` of each
    point matrix of ``m`` (n, k, k)."""
    return sign_of(interval_det(Interval._raw(m, m, True), pivot=True))


def sign_of(d: Interval) -> np.ndarray:
    """+1, -1 where the interval excludes 0 on that side, 0 elsewhere."""
    return np.where(d.lo > 0, 1, np.where(d.hi < 0, -1, 0))


def _vertex_masks(k: int) -> np.ndarray:
    """``(2^(2k-1), k, k)`` booleans: True where ``A^{uv}`` takes ``sup``
    (``u_i v_j = -1``), for ``u ∈ {±1}^k`` and ``v ∈ {±1}^k`` with ``v_0 = 1``
    (``A^{uv} = A^{-u,-v}``)."""
    us = np.array(list(itertools.product((1, -1), repeat=k)))
    vs = us[us[:, 0] == 1]
    prod = us[:, None, :, None] * vs[None, :, None, :]
    return (prod == -1).reshape(-1, k, k)


_MASKS: dict[int, np.ndarray] = {}


def rex_rohn(a: Interval, chunk: int = 8) -> np.ndarray:
    """For each matrix of ``a`` (n, k, k): +1 or -1 when every vertex
    determinant has that sign (the interval matrix is regular, every member's
    determinant has that sign), 0 otherwise."""
    k = a.shape[-1]
    masks = _MASKS.setdefault(k, _vertex_masks(k))
    out = np.zeros(a.shape[0], int)
    for s in range(0, a.shape[0], chunk):
        lo, hi = a.lo[s:s + chunk, None], a.hi[s:s + chunk, None]
        vertices = np.where(masks[None], hi, lo).reshape(-1, k, k)
        signs = det_sign(vertices).reshape(lo.shape[0], -1)
        out[s:s + chunk] = np.where(np.all(signs == 1, axis=1), 1, np.where(np.all(signs == -1, axis=1), -1, 0))
    return out
