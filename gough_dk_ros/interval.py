"""Rigorous interval arrays: one type, vectorised over numpy arrays.

:class:`Interval` holds two float64 arrays ``lo`` and ``hi`` of one shape.
Every operation returns an enclosure of the exact real result, rounded
outward through :mod:`gough_dk_ros.rounding` (the proofs are there).

Edge cases (IEEE 1788-2015 set semantics):

=========================  ==================================================
case                       behaviour
=========================  ==================================================
empty                      a value: ``lo = +inf, hi = -inf``; any arithmetic
                           with an empty element gives an empty element;
                           ``mid``/``rad`` of an empty element raise
entire                     ``[-inf, +inf]``; ``mid`` is 0
half-unbounded             ``mid`` of ``[a, +inf]`` is ``max(a, MAX_FLOAT)``
                           clipped into the interval, and symmetrically
NaN input                  raises :class:`~gough_dk_ros.errors.InputError` at
                           construction (and for NaN operands)
``0 * inf``                0 (``0 * x = 0`` for every real ``x``)
``x / y``, ``0 in y``      raises :class:`ZeroDivisionError`, never NaN
``sqrt`` of ``lo < 0``     raises :class:`DomainError`: an enclosure that had
                           to clip its argument cannot enter a proof
``sqr``                    dependency-aware: ``[-1, 2]**2 = [0, 4]``, never
                           below 0
=========================  ==================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import rounding as rd
from .errors import InputError

__all__ = ["Interval", "DomainError", "matmul", "matvec", "stack"]

_MAX = np.finfo(float).max


class DomainError(ValueError):
    """A function was applied outside its domain on part of an interval."""


def _as_array(x: Any, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if np.isnan(a).any():
        raise InputError(f"{what}: NaN is not a number an interval can hold")
    return a


class Interval:
    """An array of closed real intervals ``[lo, hi]``.

    Parameters
    ----------
    lo, hi:
        Array-likes broadcast to one shape. ``hi`` defaults to ``lo`` (point
        intervals). ``lo > hi`` is an error, except the empty marker
        ``(+inf, -inf)``; use :meth:`empty` to build empties.
    """

    __slots__ = ("lo", "hi", "ne")  # ne: known to have no empty element
    __array_priority__ = 1000  # numpy defers `ndarray op Interval` to us

    def __init__(self, lo: Any, hi: Any = None):
        lo_a = _as_array(lo, "lo")
        hi_a = lo_a if hi is None else _as_array(hi, "hi")
        lo_a, hi_a = np.broadcast_arrays(lo_a, hi_a)
        bad = (lo_a > hi_a) & ~((lo_a == np.inf) & (hi_a == -np.inf))
        if bad.any():
            raise InputError("interval with lo > hi (use Interval.empty for empties)")
        if ((lo_a == np.inf) & (hi_a == np.inf)).any() or ((lo_a == -np.inf) & (hi_a == -np.inf)).any():
            raise InputError("[inf, inf] and [-inf, -inf] hold no real number")
        self.lo = np.array(lo_a, dtype=float)
        self.hi = np.array(hi_a, dtype=float)
        self.ne = not bool((self.lo > self.hi).any())

    # -- construction -------------------------------------------------
    @classmethod
    def _raw(cls, lo: np.ndarray, hi: np.ndarray, ne: bool = False) -> "Interval":
        """Wrap already-sound bounds without checks (internal use); ``ne``
        asserts that no element is empty."""
        obj = cls.__new__(cls)
        obj.lo = lo
        obj.hi = hi
        obj.ne = ne
        return obj

    @classmethod
    def empty(cls, shape: tuple[int, ...] = ()) -> "Interval":
        return cls._raw(np.full(shape, np.inf), np.full(shape, -np.inf))

    @classmethod
    def entire(cls, shape: tuple[int, ...] = ()) -> "Interval":
        return cls._raw(np.full(shape, -np.inf), np.full(shape, np.inf), True)

    @classmethod
    def around(cls, centre: Any, radius: Any) -> "Interval":
        """Enclosure of ``[centre - radius, centre + radius]`` (rounded out)."""
        c = _as_array(centre, "centre")
        r = _as_array(radius, "radius")
        if (r < 0).any():
            raise InputError("radius must be >= 0")
        if not np.isfinite(c).all():
            raise InputError("around: the centre must be finite")
        return cls._raw(rd.down(c - r), rd.up(c + r), True)

    # -- array protocol -----------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def ndim(self) -> int:
        return self.lo.ndim

    def __len__(self) -> int:
        return len(self.lo)

    def __getitem__(self, key) -> "Interval":
        return Interval._raw(self.lo[key], self.hi[key], self.ne)

    def __setitem__(self, key, value) -> None:
        raise TypeError("Interval is immutable: build a new one (e.g. with stack or np.where on lo/hi)")

    @property
    def T(self) -> "Interval":
        return Interval._raw(self.lo.T, self.hi.T, self.ne)

    def reshape(self, *shape) -> "Interval":
        return Interval._raw(self.lo.reshape(*shape), self.hi.reshape(*shape), self.ne)

    def copy(self) -> "Interval":
        return Interval._raw(self.lo.copy(), self.hi.copy(), self.ne)

    def __repr__(self) -> str:
        if self.ndim == 0:
            return f"Interval({self.lo!r}, {self.hi!r})"
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    # -- set operations -----------------------------------------------
    def is_empty(self) -> np.ndarray:
        return self.lo > self.hi

    def contains(self, x: Any) -> np.ndarray:
        """Elementwise ``x in self`` for reals ``x`` (floats or arrays)."""
        x = np.asarray(x, dtype=float)
        return (self.lo <= x) & (x <= self.hi)

    def subset(self, other: "Interval") -> np.ndarray:
        """Elementwise ``self ⊆ other`` (the empty set is a subset of all)."""
        return self.is_empty() | ((other.lo <= self.lo) & (self.hi <= other.hi))

    def interior(self, other: "Interval") -> np.ndarray:
        """Elementwise ``self ⊂ interior(other)``."""
        return self.is_empty() | ((other.lo < self.lo) & (self.hi < other.hi))

    def intersect(self, other: Any) -> "Interval":
        o = _coerce(other)
        lo = np.maximum(self.lo, o.lo)
        hi = np.minimum(self.hi, o.hi)
        e = lo > hi
        if e.any():
            lo = np.where(e, np.inf, lo)
            hi = np.where(e, -np.inf, hi)
            return Interval._raw(lo, hi)
        return Interval._raw(lo, hi, True)

    def hull(self, other: Any) -> "Interval":
        o = _coerce(other)
        return Interval._raw(np.minimum(self.lo, o.lo), np.maximum(self.hi, o.hi), self.ne or o.ne)

    # -- measures -----------------------------------------------------
    def _check_nonempty(self, what: str) -> None:
        if self.is_empty().any():
            raise DomainError(f"{what} of an empty interval")

    def mid(self) -> np.ndarray:
        """A double inside each interval, near its centre (see the table)."""
        self._check_nonempty("mid")
        m = 0.5 * self.lo + 0.5 * self.hi  # no overflow; inf + -inf -> nan
        m = np.where(np.isnan(m), 0.0, m)
        m = np.clip(m, np.maximum(self.lo, -_MAX), np.minimum(self.hi, _MAX))
        return m

    def rad(self) -> np.ndarray:
        """Upper bound of the largest distance from :meth:`mid` to a bound."""
        return self.midrad()[1]

    def midrad(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mid, rad)`` with every element inside ``[mid - rad, mid + rad]``."""
        m = self.mid()
        return m, np.maximum(rd.up(self.hi - m), rd.up(m - self.lo))

    def width(self) -> np.ndarray:
        """Upper bound of ``hi - lo`` (0 for empty elements)."""
        return np.where(self.is_empty(), 0.0, rd.up(self.hi - self.lo))

    def mag(self) -> np.ndarray:
        """``max |x|`` over each interval (exact)."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def mig(self) -> np.ndarray:
        """``min |x|`` over each interval (exact)."""
        m = np.minimum(np.abs(self.lo), np.abs(self.hi))
        return np.where((self.lo <= 0) & (self.hi >= 0), 0.0, m)

    # -- arithmetic ---------------------------------------------------
    def _empty_like(self, o: "Interval", lo: np.ndarray, hi: np.ndarray) -> "Interval":
        if self.ne and o.ne:
            return Interval._raw(lo, hi, True)
        e = (self.lo > self.hi) | (o.lo > o.hi)
        if e.any():
            e = np.broadcast_to(e, lo.shape)
            lo = np.where(e, np.inf, lo)
            hi = np.where(e, -np.inf, hi)
            return Interval._raw(lo, hi)
        return Interval._raw(lo, hi, True)

    def __neg__(self) -> "Interval":
        return Interval._raw(-self.hi, -self.lo, self.ne)

    def __pos__(self) -> "Interval":
        return self

    def __add__(self, other: Any) -> "Interval":
        o = _coerce(other)
        return self._empty_like(o, rd.down(self.lo + o.lo), rd.up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other: Any) -> "Interval":
        o = _coerce(other)
        return self._empty_like(o, rd.down(self.lo - o.hi), rd.up(self.hi - o.lo))

    def __rsub__(self, other: Any) -> "Interval":
        return _coerce(other) - self

    def __mul__(self, other: Any) -> "Interval":
        o = _coerce(other)
        lo, hi = _mul_bounds(self.lo, self.hi, o.lo, o.hi)
        return self._empty_like(o, lo, hi)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> "Interval":
        o = _coerce(other)
        if ((o.lo <= 0) & (o.hi >= 0)).any():
            raise ZeroDivisionError("interval division by an interval containing 0")
        cands = [(a, b) for a in (self.lo, self.hi) for b in (o.lo, o.hi)]
        lo = np.minimum.reduce([rd.div_down(a, b) for a, b in cands])
        hi = np.maximum.reduce([rd.div_up(a, b) for a, b in cands])
        return self._empty_like(o, lo, hi)

    def __rtruediv__(self, other: Any) -> "Interval":
        return _coerce(other) / self

    def sqr(self) -> "Interval":
        """``{x**2}``: dependency-aware, never below 0."""
        l2_lo, l2_hi = rd.mul_down(self.lo, self.lo), rd.mul_up(self.lo, self.lo)
        h2_lo, h2_hi = rd.mul_down(self.hi, self.hi), rd.mul_up(self.hi, self.hi)
        pos = self.lo >= 0
        neg = self.hi <= 0
        lo = np.where(pos, l2_lo, np.where(neg, h2_lo, 0.0))
        hi = np.where(pos, h2_hi, np.where(neg, l2_hi, np.maximum(l2_hi, h2_hi)))
        lo = np.maximum(lo, 0.0)
        return self._empty_like(self, lo, hi)

    def sqrt(self) -> "Interval":
        """``{sqrt(x)}``; raises :class:`DomainError` if any ``lo < 0``."""
        e = self.is_empty()
        if ((self.lo < 0) & ~e).any():
            raise DomainError("sqrt of an interval reaching below 0")
        return self._empty_like(self, rd.sqrt_down(np.where(e, 0.0, self.lo)), rd.sqrt_up(np.where(e, 0.0, self.hi)))

    def sum(self, axis: int = -1) -> "Interval":
        """Enclosure of the sum along ``axis``."""
        lo, hi = rd.sum_bounds(self.lo, self.hi, axis=axis)
        if self.ne:
            return Interval._raw(lo, hi, True)
        e = self.is_empty().any(axis=axis)
        if e.any():
            lo = np.where(e, np.inf, lo)
            hi = np.where(e, -np.inf, hi)
        return Interval._raw(lo, hi)

    def norm(self, axis: int = -1) -> "Interval":
        """Euclidean norm along ``axis``. A sum of squares is never negative,
        so its lower bound is clamped at 0 before the square root."""
        s = self.sqr().sum(axis=axis)
        return Interval._raw(np.maximum(s.lo, 0.0), s.hi).sqrt()

    def __matmul__(self, other: Any) -> "Interval":
        return matmul(self, other)

    def __rmatmul__(self, other: Any) -> "Interval":
        return matmul(other, self)

    def dot(self, other: Any) -> "Interval":
        """Inner product over the last axis (broadcast over the others)."""
        return (self * _coerce(other)).sum(axis=-1)


def _mul_bounds(alo, ahi, blo, bhi):
    """Bounds of ``[alo, ahi] * [blo, bhi]``: min/max of the four endpoint
    products, then one outward step (``down`` and ``up`` are monotone, so
    ``min(down(p_i)) = down(min(p_i))``)."""
    if alo is ahi or blo is bhi:  # a point factor: two products suffice
        a, b1, b2 = (alo, blo, bhi) if alo is ahi else (blo, alo, ahi)
        p1, p2 = a * b1, a * b2
        lo, hi = np.minimum(p1, p2), np.maximum(p1, p2)
        if not (np.isnan(lo).any() or np.isnan(hi).any()):
            return rd.down(lo), rd.up(hi)
    p1 = alo * blo
    p2 = alo * bhi
    p3 = ahi * blo
    p4 = ahi * bhi
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    if np.isnan(lo).any() or np.isnan(hi).any():  # 0 * inf products are 0
        ps = [np.where(np.isnan(p), 0.0, p) for p in (p1, p2, p3, p4)]
        lo = np.minimum.reduce(ps)
        hi = np.maximum.reduce(ps)
    return rd.down(lo), rd.up(hi)


def _coerce(x: Any) -> Interval:
    if isinstance(x, Interval):
        return x
    a = _as_array(x, "operand")
    return Interval._raw(a, a, True)


def matmul(a: Any, b: Any) -> Interval:
    """Enclosure of the matrix product ``a @ b`` (numpy broadcasting rules).

    A point matrix ``a`` (both bounds the same array) times an interval
    matrix uses the midpoint-radius form with BLAS (Lemma 3 of
    :mod:`gough_dk_ros.rounding`; exact range up to rounding). Otherwise each
    product term is bounded by Lemma 1 and the sums by Lemma 2.
    """
    x, y = _coerce(a), _coerce(b)
    if (not x.ne and x.is_empty().any()) or (not y.ne and y.is_empty().any()):
        raise DomainError("matmul with empty elements")
    xvec, yvec = x.ndim == 1, y.ndim == 1
    if x.ndim == 0 or y.ndim == 0:
        raise ValueError("matmul: scalar operands are not allowed")
    xlo, xhi = (x.lo[None, :], x.hi[None, :]) if xvec else (x.lo, x.hi)
    ylo, yhi = (y.lo[:, None], y.hi[:, None]) if yvec else (y.lo, y.hi)
    if xlo.shape[-1] != ylo.shape[-2]:
        raise ValueError(f"matmul: inner dimensions differ ({xlo.shape[-1]} vs {ylo.shape[-2]})")
    # (..., m, n, 1) * (..., 1, n, p) -> sum over n
    ym = yr = None
    if xlo is xhi:  # point matrix: midpoint-radius form with BLAS (Lemma 3)
        ym, yr = Interval._raw(ylo, yhi).midrad()
        if not (np.isfinite(yr).all() and np.isfinite(xlo).all()):
            ym = None  # 0 * inf inside BLAS would be NaN: take the exact path
    if ym is not None:
        slo, shi = rd.matmul_bounds(xlo, ym, yr)
    else:
        lo, hi = _mul_bounds(xlo[..., :, :, None], xhi[..., :, :, None], ylo[..., None, :, :], yhi[..., None, :, :])
        slo, shi = rd.sum_bounds(lo, hi, axis=-2)
    if yvec:
        slo, shi = slo[..., 0], shi[..., 0]
    if xvec:
        slo, shi = slo[..., 0, :] if not yvec else slo[..., 0], shi[..., 0, :] if not yvec else shi[..., 0]
    return Interval._raw(slo, shi, True)


def matvec(a: Any, x: Any) -> Interval:
    """Batched matrix-vector product: ``a`` (..., m, n), ``x`` (..., n) ->
    (..., m). (``matmul`` follows numpy and treats a 2-D ``x`` as a matrix.)"""
    xi = _coerce(x)
    r = matmul(a, Interval._raw(xi.lo[..., None], xi.hi[..., None], xi.ne))
    return r[..., 0]


def stack(items, axis: int = 0) -> Interval:
    """Stack intervals along a new axis."""
    its = [_coerce(i) for i in items]
    return Interval._raw(np.stack([i.lo for i in its], axis), np.stack([i.hi for i in its], axis), all(i.ne for i in its))
