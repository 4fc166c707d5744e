"""Tests of gough_dk_ros.rounding against an exact oracle (exact arithmetic with fractions.Fraction, and hypothesis).

Each lemma of the module docstring is checked directly: the exact real
result, computed with :class:`fractions.Fraction`, must lie between the
returned bounds, and the bounds must be tight enough to be useful.
"""

from __future__ import annotations

import math
import operator
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gough_dk_ros import rounding as rd

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

INF = math.inf
MAX = float(np.finfo(float).max)
SUB = 2.0**-1074
NORMAL_MIN = 2.0**-1022
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example])

SPECIAL = [
    0.0,
    -0.0,
    SUB,
    -SUB,
    3 * SUB,
    NORMAL_MIN,
    -NORMAL_MIN,
    NORMAL_MIN - SUB,
    1e-300,
    1.0,
    -1.0,
    1.0 + 2.0**-52,
    1e16,
    -1e16,
    2.0**53,
    1e300,
    -1e300,
    MAX,
    -MAX,
    float(np.nextafter(MAX, 0.0)),
]


def finite_floats() -> st.SearchStrategy[float]:
    """Ordinary, huge, tiny and subnormal doubles and signed zeros."""
    return st.one_of(
        st.floats(allow_nan=False, allow_infinity=False),
        st.floats(-1e3, 1e3),
        st.sampled_from(SPECIAL),
        st.builds(lambda k, s: s * (k * SUB), st.integers(1, 2**52 + 7), st.sampled_from([1.0, -1.0])),
    )


def ext(x) -> Fraction | float:
    x = float(x)
    assert not math.isnan(x), "NaN bound"
    return Fraction(x) if math.isfinite(x) else x


def exact_sum(values) -> Fraction:
    return sum((Fraction(float(v)) for v in values), Fraction(0))


# -- Lemma 1: one correctly rounded operation -----------------------------


@settings(max_examples=300, **SETTINGS)
@given(x=finite_floats())
def test_down_up_bracket_strictly_and_tightly(x):
    d, u = rd.down(x), rd.up(x)
    assert d < x < u
    # the neighbouring doubles: at most one spacing away (or +-inf past MAX)
    step = Fraction(float(np.spacing(abs(x)))) if abs(x) < MAX else None
    if step is not None:
        assert Fraction(x) - ext(d) <= step and ext(u) - Fraction(x) <= step


def test_down_up_on_arrays_and_infinities():
    x = np.array([0.0, -0.0, 1.0, MAX, -MAX])
    assert (rd.down(x) < x).all() and (rd.up(x) > x).all()
    assert rd.down(0.0) == -SUB and rd.up(0.0) == SUB
    # an overflowed result fl(z) = +inf means z > MAX: MAX is a lower bound
    assert rd.down(INF) == MAX and rd.up(INF) == INF
    assert rd.up(-INF) == -MAX and rd.down(-INF) == -INF


OPS = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}


@pytest.mark.parametrize("op", list(OPS))
@settings(max_examples=150, **SETTINGS)
@given(a=finite_floats(), b=finite_floats())
def test_lemma1_for_each_operation(op, a, b):
    """down(fl(z)) <= z <= up(fl(z)) for the exact z, also on overflow and
    underflow."""
    if op == "/" and b == 0:
        return
    with np.errstate(all="ignore"):
        fl = OPS[op](np.float64(a), np.float64(b))
    z = OPS[op](Fraction(a), Fraction(b))
    assert ext(rd.down(fl)) <= z <= ext(rd.up(fl))


@settings(max_examples=200, **SETTINGS)
@given(a=finite_floats(), b=finite_floats())
def test_mul_and_div_bounds(a, b):
    z = Fraction(a) * Fraction(b)
    assert ext(rd.mul_down(a, b)) <= z <= ext(rd.mul_up(a, b))
    if b != 0:
        q = Fraction(a) / Fraction(b)
        assert ext(rd.div_down(a, b)) <= q <= ext(rd.div_up(a, b))


def test_zero_times_infinity_is_zero():
    for a, b in [(0.0, INF), (-0.0, INF), (INF, 0.0), (0.0, -INF)]:
        lo, hi = rd.mul_down(a, b), rd.mul_up(a, b)
        assert not (np.isnan(lo) or np.isnan(hi))
        assert lo <= 0.0 <= hi and -NORMAL_MIN < lo and hi < NORMAL_MIN


def test_div_inf_by_inf_is_the_widest_bound():
    assert rd.div_down(INF, INF) == -INF and rd.div_up(INF, INF) == INF
    assert rd.div_down(1.0, INF) <= 0.0 <= rd.div_up(1.0, INF)


@settings(max_examples=200, **SETTINGS)
@given(a=finite_floats().map(abs))
def test_sqrt_bounds(a):
    lo, hi = rd.sqrt_down(a), rd.sqrt_up(a)
    assert lo >= 0
    assert Fraction(float(lo)) ** 2 <= Fraction(a)
    assert ext(hi) ** 2 >= Fraction(a)
    # a perfect square is bracketed within an ulp
    if a != 0 and 1e-150 < a < 1e150:
        s = math.sqrt(a)
        assert hi - lo <= 4 * np.spacing(s)


# -- Lemma 2: a sum of n doubles ------------------------------------------


def with_cancellation(v: np.ndarray, how: np.ndarray) -> np.ndarray:
    """Append partners of ``v``'s entries: ``-a`` (exact cancellation) or
    ``a * (1 + 2**-52)``; ``how`` picks none/negated/nudged per entry."""
    with np.errstate(over="ignore"):
        nudged = v * (1 + 2.0**-52)
    nudged = np.where(np.isfinite(nudged), nudged, v)
    extra = np.concatenate([-v[how == 1], -nudged[how == 2]])
    return np.concatenate([v, extra])


@st.composite
def term_arrays(draw, max_n=12):
    n = draw(st.integers(0, max_n))
    v = draw(hnp.arrays(np.float64, n, elements=finite_floats()))
    how = draw(hnp.arrays(np.int64, n, elements=st.integers(0, 2)))
    t = with_cancellation(v, how)
    perm = draw(st.permutations(range(len(t))))
    return t[list(perm)]


@settings(max_examples=200, **SETTINGS)
@given(lo_terms=term_arrays(), hi_terms=term_arrays())
def test_sum_bounds_encloses_exact_sums(lo_terms, hi_terms):
    n = min(len(lo_terms), len(hi_terms))
    lo_terms, hi_terms = lo_terms[:n], hi_terms[:n]
    lo, hi = rd.sum_bounds(lo_terms, hi_terms)
    assert not (np.isnan(lo) or np.isnan(hi))
    assert ext(lo) <= exact_sum(lo_terms)
    assert ext(hi) >= exact_sum(hi_terms)


@settings(max_examples=60, **SETTINGS)
@given(
    shape=st.sampled_from([(3, 4), (9, 9), (2, 3, 5)]),
    data=st.data(),
)
def test_sum_bounds_along_every_axis(shape, data):
    t = data.draw(hnp.arrays(np.float64, shape, elements=finite_floats()))
    if data.draw(st.booleans()):
        t = np.asfortranarray(t)  # another memory order, another summation order
    for axis in range(-t.ndim, t.ndim):
        lo, hi = rd.sum_bounds(t, t, axis=axis)
        moved = np.moveaxis(t, axis, -1)
        for idx in np.ndindex(moved.shape[:-1]):
            s = exact_sum(moved[idx])
            assert ext(lo[idx]) <= s <= ext(hi[idx]), (axis, idx)


@pytest.mark.parametrize("n", [7, 8, 9, 127, 128, 129, 1000, 4099])
def test_sum_bounds_long_sums_with_cancellation(n):
    """Lengths around numpy's pairwise-summation blocks (8 and 128)."""
    rng = np.random.default_rng(n)
    big = rng.uniform(-1, 1, n // 2) * 10.0 ** rng.integers(-300, 300, n // 2)
    small = rng.uniform(-1, 1, n - 2 * (n // 2)) * 1e-3
    t = np.concatenate([big, -big * (1 + (rng.random(n // 2) < 0.5) * 2.0**-52), small])
    t = rng.permutation(t)
    lo, hi = rd.sum_bounds(t, t)
    s = exact_sum(t)
    assert ext(lo) <= s <= ext(hi)
    assert ext(hi) - ext(lo) <= Fraction(1, 10**9) * exact_sum(np.abs(t)) + Fraction(1e-300)


def test_sum_bounds_classic_cancellation():
    t = np.array([1e16, 1.0, -1e16])  # float sum: 0, exact sum: 1
    lo, hi = rd.sum_bounds(t, t)
    assert lo <= 1.0 <= hi
    assert hi - lo <= 1e-12 * 2e16


def test_sum_bounds_subnormals_are_exact_but_bounded():
    t = np.array([SUB, 3 * SUB, -SUB, NORMAL_MIN - SUB])
    lo, hi = rd.sum_bounds(t, t)
    s = exact_sum(t)
    assert ext(lo) <= s <= ext(hi)
    assert hi - lo <= 32 * SUB  # a few subnormal steps: the error term underflows to SUB


def test_sum_bounds_overflow_and_infinities():
    t = np.array([MAX, MAX, -MAX, -MAX])  # exact 0, float sum overflows
    lo, hi = rd.sum_bounds(t, t)
    assert lo <= 0.0 <= hi
    lo, hi = rd.sum_bounds([-INF, 1.0], [1.0, INF])
    assert lo == -INF and hi == INF
    lo, hi = rd.sum_bounds([-INF, INF], [-INF, INF])  # undefined: widest
    assert lo == -INF and hi == INF


@settings(max_examples=60, **SETTINGS)
@given(t=hnp.arrays(np.float64, st.integers(2, 40), elements=st.floats(-1e6, 1e6, allow_subnormal=False)))
def test_sum_bounds_is_tight(t):
    lo, hi = rd.sum_bounds(t, t)
    s = exact_sum(t)
    slack = Fraction(1, 10**12) * exact_sum(np.abs(t)) + Fraction(1e-300)
    assert s - Fraction(float(lo)) <= slack and Fraction(float(hi)) - s <= slack


@settings(max_examples=150, **SETTINGS)
@given(t=term_arrays(max_n=30).map(np.abs), axis_2d=st.booleans())
def test_upper_bound_of_non_negative_sums(t, axis_2d):
    ub = rd.upper_bound(t)
    s = exact_sum(t)
    assert ext(ub) >= s
    if math.isfinite(ub) and s > 0:
        assert Fraction(float(ub)) <= s * (1 + Fraction(1, 10**12)) + Fraction(1e-300)
    if axis_2d and len(t):
        m = np.stack([t, t[::-1], np.zeros_like(t)])
        for axis in (0, 1):
            ubs = rd.upper_bound(m, axis=axis)
            moved = np.moveaxis(m, axis, -1)
            for idx in np.ndindex(moved.shape[:-1]):
                assert ext(ubs[idx]) >= exact_sum(moved[idx])


# -- Lemma 3: a floating-point matrix product (midpoint-radius) -------------


def _exact(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    out = np.empty(a.shape, dtype=object)
    for idx in np.ndindex(a.shape):
        out[idx] = Fraction(float(a[idx]))
    return out


def _check_matmul_bounds(a, ym, yr, tight=False):
    lo, hi = rd.matmul_bounds(a, ym, yr)
    assert not np.isnan(lo).any() and not np.isnan(hi).any()
    ea, em, er = _exact(a), _exact(ym), _exact(yr)
    centre = np.matmul(ea, em)
    spread = np.matmul(np.abs(ea), er)
    mag = np.matmul(np.abs(ea), np.abs(em) + er)
    assert np.shape(lo) == np.shape(centre)
    for idx in np.ndindex(np.shape(centre)):
        l, h = ext(np.asarray(lo)[idx]), ext(np.asarray(hi)[idx])
        assert l <= centre[idx] - spread[idx], ("lower", idx)
        assert h >= centre[idx] + spread[idx], ("upper", idx)
        if tight:
            assert h - l <= 2 * spread[idx] + Fraction(1, 10**12) * mag[idx] + Fraction(1e-300), idx


@pytest.mark.parametrize("sa,sy", [((3, 4), (4, 2)), ((3, 4), (4,)), ((2, 3, 4), (2, 4, 1)), ((1, 5), (5, 5))])
@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_matmul_bounds_encloses_exact_range(sa, sy, data):
    a = data.draw(hnp.arrays(np.float64, sa, elements=finite_floats()))
    ym = data.draw(hnp.arrays(np.float64, sy, elements=finite_floats()))
    yr = np.abs(data.draw(hnp.arrays(np.float64, sy, elements=finite_floats())))
    if data.draw(st.booleans()):  # exact cancellation inside the product
        a[..., -1] = a[..., 0]
        if ym.ndim == 1:
            ym[-1] = -ym[0]
        else:
            ym[..., -1, :] = -ym[..., 0, :]
    _check_matmul_bounds(a, ym, yr)


@pytest.mark.parametrize("n", [9, 64, 150])
def test_matmul_bounds_blas_sized_products(n):
    """Sizes where BLAS switches to blocked / FMA kernels; tiny and subnormal
    entries exercise the underflow term."""
    rng = np.random.default_rng(n)
    a = rng.uniform(-10, 10, (n, n))
    a[rng.random((n, n)) < 0.1] = 3 * SUB
    ym = rng.uniform(-10, 10, (n, 2))
    ym[rng.random((n, 2)) < 0.1] = 1e-300
    yr = np.where(rng.random((n, 2)) < 0.3, 0.0, rng.uniform(0, 1, (n, 2)))
    _check_matmul_bounds(a, ym, yr, tight=True)
    _check_matmul_bounds(a * 1e-160, ym * 1e-160, yr * 1e-160)  # products underflow


def test_check_fpu_passes_and_unit_roundoff():
    rd.check_fpu()
    assert rd.U == 2.0**-53
