"""Outward rounding: the one home of directed rounding in gough_dk_ros.

Every bound computed anywhere in the package goes through the functions of
this module. The FPU stays in its default mode,
round-to-nearest-even, because ROS executors may run callbacks on several
threads; we never change it.

Three lemmas carry every enclosure.

**Lemma 1 (one correctly rounded operation).** For ``op`` in ``+ - * / sqrt``
numpy returns ``fl(z)``, the IEEE-754 binary64 result of the exact real ``z``
rounded to nearest. ``z`` lies between two consecutive doubles ``a <= z <= b``
(``a`` may be ``-inf`` and ``b`` may be ``+inf`` when ``z`` overflows) and
``fl(z)`` is ``a`` or ``b``. Hence ``nextafter(fl(z), -inf) <= a <= z`` and
``z <= b <= nextafter(fl(z), +inf)``. Consecutive doubles are used, not a
relative error bound, so this holds in the subnormal range and on
underflow to zero as well (``nextafter(0, inf)`` is the smallest subnormal).
Functions: :func:`down`, :func:`up` and the ``*_down`` / ``*_up`` helpers.

**Lemma 2 (a sum of n doubles).** For any order of evaluation (numpy's
pairwise summation included) the computed sum ``s^`` of ``a_1 .. a_n``
satisfies ``|s^ - s| <= g(n-1) * sum|a_i|`` with ``g(k) = k u / (1 - k u)``
and ``u = 2**-53`` (Higham, *Accuracy and Stability of Numerical
Algorithms*, 2nd ed., eq. 4.4). Additions never underflow with a loss (a
sum of doubles that lands in the subnormal range is exact), so the bound has
no absolute term. The computed ``T^ = fl(sum|a_i|)`` satisfies
``sum|a_i| <= T^ / (1 - g(n-1))``, so for ``n u < 1/4``::

    |s^ - s| <= g(n-1) / (1 - g(n-1)) * T^ <= (2n + 2) u T^ .

The product ``(2n+2) u T^`` is rounded up by Lemma 1 and the final
subtraction or addition too. Function: :func:`sum_bounds`.

**Lemma 3 (a floating-point matrix product).** For any evaluation order,
with or without FMA (so for any BLAS), the computed ``Z = fl(A B)`` with
inner dimension ``n`` satisfies ``|Z - A B| <= g(n) |A| |B| + n eta``
(Higham eq. 3.13, plus ``eta = 2**-1074`` per product for underflow). With
``T = fl(|A| |B|)`` and ``n u < 1/4``: ``|A| |B| <= (1 + 2 g(n)) T + 2 n eta``,
so ``|Z - A B| <= 2 g(n) T + 3 n eta <= (3n + 3) u T + 3 n eta``. Used by
:func:`matmul_bounds` for a point matrix times an interval matrix in
midpoint-radius form, where the radius part ``|A| R`` is bounded the same
way; all remaining operations are rounded up by Lemma 1.

Elsewhere, products inside a sum are formed one by one (each bounded by
Lemma 1) and only then summed (Lemma 2). NaN never leaves this module: ``0 * inf`` is
``0`` (IEEE 1788 set semantics: ``0 * x = 0`` for every real ``x``), and
the undefined ``inf - inf`` of an unbounded sum becomes the widest bound.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "U",
    "check_fpu",
    "down",
    "up",
    "down1",
    "up1",
    "mul_down",
    "mul_up",
    "div_down",
    "div_up",
    "sqrt_down",
    "sqrt_up",
    "sum_bounds",
    "matmul_bounds",
    "upper_bound",
    "RAD_FLOOR",
]

U = 2.0**-53  # unit round-off of binary64
_NEG_INF = -np.inf
_POS_INF = np.inf


def down(x):
    """Largest double strictly below ``x`` (Lemma 1): a lower bound of the
    exact result whose correct rounding is ``x``."""
    return np.nextafter(x, _NEG_INF)


def up(x):
    """Smallest double strictly above ``x`` (Lemma 1)."""
    return np.nextafter(x, _POS_INF)


def up1(x: float) -> float:
    """:func:`up` of one Python float (no array overhead)."""
    return math.nextafter(x, math.inf)


def down1(x: float) -> float:
    """:func:`down` of one Python float."""
    return math.nextafter(x, -math.inf)


def check_fpu() -> None:
    """Raise RuntimeError unless the FPU rounds to nearest with gradual
    underflow, which Lemmas 1 and 2 assume (checked at import)."""
    one = np.float64(1.0)
    h = np.float64(2.0**-53)
    ok = (
        one + h == one  # a tie rounds to even (down here) ...
        and one + np.float64(3 * 2.0**-54) > one  # ... and 3/4 ulp rounds up: nearest
        and -one - h == -one
        and np.float64(2.0**-1022) * np.float64(0.5) > 0  # no flush-to-zero
    )
    if not ok:
        raise RuntimeError("the FPU is not in IEEE round-to-nearest mode with gradual underflow")


check_fpu()


def _product(a, b):
    p = np.multiply(a, b)
    # NaN only arises from 0 * inf here (inputs are never NaN): it is 0.
    return np.where(np.isnan(p), 0.0, p)


def mul_down(a, b):
    """Lower bound of the exact ``a * b`` (Lemma 1, ``0 * inf = 0``)."""
    return down(_product(a, b))


def mul_up(a, b):
    """Upper bound of the exact ``a * b`` (Lemma 1, ``0 * inf = 0``)."""
    return up(_product(a, b))


def div_down(a, b):
    """Lower bound of ``a / b`` for ``b != 0`` (Lemma 1); ``inf / inf``
    gives ``-inf``, the widest sound bound."""
    q = np.divide(a, b)
    q = down(q)
    return np.where(np.isnan(q), _NEG_INF, q)


def div_up(a, b):
    """Upper bound of ``a / b`` for ``b != 0`` (Lemma 1); ``inf / inf``
    gives ``+inf``."""
    q = up(np.divide(a, b))
    return np.where(np.isnan(q), _POS_INF, q)


def sqrt_down(a):
    """Lower bound of ``sqrt(a)`` for ``a >= 0``, never below 0."""
    return np.maximum(down(np.sqrt(a)), 0.0)


def sqrt_up(a):
    """Upper bound of ``sqrt(a)`` for ``a >= 0``."""
    return up(np.sqrt(a))


def sum_bounds(lo_terms, hi_terms, axis=-1):
    """Enclose ``sum(lo_terms)`` from below and ``sum(hi_terms)`` from above.

    Lemma 2: each float sum is widened by ``(2n + 2) u`` times the float sum
    of the magnitudes, rounded up, where ``n`` is the number of terms.
    Returns ``(lo, hi)`` with ``lo <= exact sum of lo_terms`` and
    ``hi >= exact sum of hi_terms``.
    """
    lo_terms = np.asarray(lo_terms, dtype=float)
    hi_terms = np.asarray(hi_terms, dtype=float)
    n = lo_terms.shape[axis]
    c = (2 * n + 2) * U  # exact: a small integer times a power of two
    s_lo = np.sum(lo_terms, axis=axis)
    s_hi = np.sum(hi_terms, axis=axis)
    e_lo = up(np.sum(np.abs(lo_terms), axis=axis) * c)
    e_hi = up(np.sum(np.abs(hi_terms), axis=axis) * c)
    lo = down(s_lo - e_lo)
    hi = up(s_hi + e_hi)
    # inf - inf: an unbounded sum; take the widest bound.
    if np.isnan(lo).any() or np.isnan(hi).any():
        lo = np.where(np.isnan(lo), _NEG_INF, lo)
        hi = np.where(np.isnan(hi), _POS_INF, hi)
    return lo, hi


_ETA = 2.0**-1074

RAD_FLOOR = 2.0**-600
"""Smallest radius :func:`matmul_bounds` works with. A point interval's
radius is ``up(0)``, a subnormal, and arithmetic on subnormals is about 15
times slower on common CPUs; a larger radius only widens the bounds, and
2**-600 is far below any bound the package reports."""


def matmul_bounds(a, y_mid, y_rad):
    """Bounds of ``a @ y`` for every ``y`` with ``|y - y_mid| <= y_rad``
    (``a`` a float matrix; numpy matmul broadcasting). Lemma 3.

    Returns ``(lo, hi)``. The exact range of each entry is
    ``(a y_mid)_i ± (|a| y_rad)_i``; the bounds add the BLAS error. Radii
    below :data:`RAD_FLOOR` are raised to it (a wider ``y``, so still sound).
    """
    a = np.asarray(a, dtype=float)
    n = a.shape[-1]
    aa = np.abs(a)
    z = np.matmul(a, y_mid)
    t1 = np.matmul(aa, np.abs(y_mid))
    t2 = np.matmul(aa, np.maximum(y_rad, RAD_FLOOR))
    # r >= t2 + (t1 + t2) (3n + 6) u + (6n + 6) eta, the bound of Lemma 3,
    # with one outward step: the three inner operations act on non-negative
    # numbers, so their rounding (relative u each, eta for the product's
    # underflow) is covered by the extra 4u in c and the extra 2 eta; the
    # last addition is rounded up by Lemma 1.
    c = (3 * n + 10) * U
    r = up((t2 + (t1 + t2) * c) + (6 * n + 8) * _ETA)
    lo = down(z - r)
    hi = up(z + r)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        lo = np.where(np.isnan(lo), -np.inf, lo)
        hi = np.where(np.isnan(hi), np.inf, hi)
    return lo, hi


def upper_bound(nonneg_terms, axis=-1):
    """Upper bound of the exact sum of non-negative doubles (Lemma 2)."""
    t = np.asarray(nonneg_terms, dtype=float)
    n = t.shape[axis]
    s = np.sum(t, axis=axis)
    return up(s + up(s * ((2 * n + 2) * U)))
