"""Tests of gough_dk_ros.interval against an exact oracle (exact arithmetic with fractions.Fraction, and hypothesis).

Every enclosure claim is checked with :class:`fractions.Fraction`: a double is
converted exactly, the real result is computed exactly, and the test asserts
``Fraction(lo) <= exact <= Fraction(hi)`` element by element. Two kinds of
check are made:

* **exact range**: for operations where each variable occurs once
  (``+ - * /``, ``sqr``, ``sum``, ``dot``, each entry of ``@``), the exact
  hull of the range is computed from the endpoints and must lie inside the
  result, so every real point is covered at once;
* **sample points**: exact rational points inside the operands (endpoints,
  points strictly between, reals beyond the largest double for unbounded
  operands) are pushed through exact arithmetic.

Only the public API is used, so the tests stay valid when the implementation
changes (e.g. a midpoint-radius ``matmul`` or new fast paths). Tightness
checks allow what such changes may legitimately cost: a few ulps, an
a-priori rounding bound of ``1e-12`` times the magnitude, and for an
interval-times-interval product Rump's factor 1.5 on the radius (S. M. Rump,
"Fast and parallel interval arithmetic", BIT 39(3), 1999, Prop. 2.1).
"""

from __future__ import annotations

import functools
import math
import operator
import random
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gough_dk_ros.errors import InputError
from gough_dk_ros.interval import DomainError, Interval, matmul, matvec, stack

# inf - inf and 0 * inf inside the implementation are expected and handled.
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

INF = math.inf
MAX = float(np.finfo(float).max)
SUB = 2.0**-1074  # smallest subnormal
NORMAL_MIN = 2.0**-1022
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.large_base_example])

# -- the exact oracle -----------------------------------------------------
# Extended reals: a Fraction when finite, the float +-inf otherwise. Python
# compares Fractions with +-inf correctly; arithmetic on infinities is done by
# hand so that no float conversion of a huge Fraction (OverflowError) occurs.


def ext(x) -> Fraction | float:
    """A double as an exact extended real."""
    x = float(x)
    assert not math.isnan(x), "NaN in an interval bound"
    return Fraction(x) if math.isfinite(x) else x


def _mul(a, b):
    """Exact extended product, with IEEE 1788's ``0 * inf = 0``."""
    if a == 0 or b == 0:
        return Fraction(0)
    if isinstance(a, Fraction) and isinstance(b, Fraction):
        return a * b
    return INF if (a > 0) == (b > 0) else -INF


def _add(a, b):
    """Exact extended sum; ``inf - inf`` never arises for sound bounds."""
    infs = {v for v in (a, b) if not isinstance(v, Fraction)}
    if infs:
        assert len(infs) == 1, "inf - inf in the oracle"
        return infs.pop()
    return a + b


def _neg(a):
    return -a


def _div(a, b):
    """Exact quotient of finite reals, ``b != 0``."""
    return a / b


EMUL = np.frompyfunc(_mul, 2, 1)
EADD = np.frompyfunc(_add, 2, 1)
ENEG = np.frompyfunc(_neg, 1, 1)
EDIV = np.frompyfunc(_div, 2, 1)
EXT = np.frompyfunc(ext, 1, 1)


def _omin(*arrs):
    return functools.reduce(np.minimum, arrs)


def _omax(*arrs):
    return functools.reduce(np.maximum, arrs)


def exact_bounds(iv: Interval) -> tuple[np.ndarray, np.ndarray]:
    """The bounds of ``iv`` as object arrays of exact extended reals."""
    return np.asarray(EXT(iv.lo), dtype=object), np.asarray(EXT(iv.hi), dtype=object)


def as_exact(x) -> np.ndarray:
    return np.asarray(EXT(np.asarray(x, dtype=float)), dtype=object)


def assert_no_nan(iv: Interval) -> None:
    assert not np.isnan(iv.lo).any(), f"NaN lower bound: {iv!r}"
    assert not np.isnan(iv.hi).any(), f"NaN upper bound: {iv!r}"


def assert_encloses(iv: Interval, lo_exact, hi_exact=None) -> None:
    """``iv`` contains the exact set ``[lo_exact, hi_exact]`` elementwise
    (``hi_exact`` defaults to ``lo_exact``: exact points)."""
    assert_no_nan(iv)
    lo_exact = np.asarray(lo_exact, dtype=object)
    hi_exact = lo_exact if hi_exact is None else np.asarray(hi_exact, dtype=object)
    assert iv.shape == lo_exact.shape, (iv.shape, lo_exact.shape)
    lo, hi = exact_bounds(iv)
    for idx in np.ndindex(iv.shape):
        assert lo[idx] <= lo_exact[idx], ("lower bound above the exact value", idx, iv.lo[idx], lo_exact[idx])
        assert hi_exact[idx] <= hi[idx], ("upper bound below the exact value", idx, iv.hi[idx], hi_exact[idx])


def exact_width(lo, hi) -> np.ndarray:
    return EADD(hi, ENEG(lo))


def assert_tight(iv: Interval, lo_exact, hi_exact, mag, factor: int | Fraction = 1) -> None:
    """Width of ``iv`` <= ``factor`` * exact width + 1e-12 * mag + 1e-300
    (finite data only)."""
    lo, hi = exact_bounds(iv)
    lo_exact, hi_exact = np.asarray(lo_exact, dtype=object), np.asarray(hi_exact, dtype=object)
    mag = np.asarray(mag, dtype=object)
    slack = Fraction(1, 10**12)
    assert np.isfinite(iv.lo).all() and np.isfinite(iv.hi).all(), ("infinite bound for finite data", iv)
    for idx in np.ndindex(iv.shape):
        w = hi[idx] - lo[idx]
        w_exact = hi_exact[idx] - lo_exact[idx]
        allowed = factor * w_exact + slack * mag[idx] + Fraction(1e-300)
        assert w <= allowed, ("enclosure too wide", idx, float(w), float(w_exact), float(mag[idx]))


# Exact ranges. Each variable occurs once, so the hull of the endpoint
# combinations is the exact hull of the range (IEEE 1788 uses the same
# endpoint formulas, with 0 * inf = 0).


def range_add(x, y):
    (xl, xh), (yl, yh) = x, y
    return EADD(xl, yl), EADD(xh, yh)


def range_sub(x, y):
    (xl, xh), (yl, yh) = x, y
    return EADD(xl, ENEG(yh)), EADD(xh, ENEG(yl))


def range_mul(x, y):
    (xl, xh), (yl, yh) = x, y
    ps = [EMUL(a, b) for a in (xl, xh) for b in (yl, yh)]
    return _omin(*ps), _omax(*ps)


def range_div(x, y):
    """Finite bounds and ``0 not in y``: ``x / y`` is monotone in each
    argument on the box, so the corners give the extremes."""
    (xl, xh), (yl, yh) = x, y
    qs = [EDIV(a, b) for a in (xl, xh) for b in (yl, yh)]
    return _omin(*qs), _omax(*qs)


def range_sqr(x):
    xl, xh = x
    l2, h2 = EMUL(xl, xl), EMUL(xh, xh)
    pos = np.vectorize(lambda v: v >= 0, otypes=[bool])(xl)
    neg = np.vectorize(lambda v: v <= 0, otypes=[bool])(xh)
    lo = np.where(pos, l2, np.where(neg, h2, Fraction(0)))
    hi = np.where(pos, h2, np.where(neg, l2, _omax(l2, h2)))
    return lo.astype(object), hi.astype(object)


def range_sum(x, axis=-1):
    xl, xh = x
    return _reduce_add(xl, axis), _reduce_add(xh, axis)


def _reduce_add(a, axis):
    a = np.moveaxis(np.asarray(a, dtype=object), axis, -1)
    out = np.empty(a.shape[:-1], dtype=object)
    for idx in np.ndindex(out.shape):
        out[idx] = functools.reduce(_add, a[idx], Fraction(0))
    return out


def range_matmul(x, y):
    """Exact hull of each entry of ``x @ y`` (numpy's shape rules)."""
    (xl, xh), (yl, yh) = x, y
    xv, yv = xl.ndim == 1, yl.ndim == 1
    if xv:
        xl, xh = xl[None, :], xh[None, :]
    if yv:
        yl, yh = yl[:, None], yh[:, None]
    a = [v[..., :, :, None] for v in (xl, xh)]
    b = [v[..., None, :, :] for v in (yl, yh)]
    lo, hi = range_mul((a[0], a[1]), (b[0], b[1]))
    lo, hi = _reduce_add(lo, -2), _reduce_add(hi, -2)
    if xv and yv:
        return lo[..., 0, 0], hi[..., 0, 0]
    if xv:
        return lo[..., 0, :], hi[..., 0, :]
    if yv:
        return lo[..., 0], hi[..., 0]
    return lo, hi


def exact_mag(x):
    xl, xh = x
    return _omax(np.abs(xl), np.abs(xh))


# -- sample points --------------------------------------------------------


def pick(lo: float, hi: float, rnd: random.Random) -> Fraction:
    """An exact real in ``[lo, hi]``: an endpoint, a rational strictly
    between, or (unbounded side) a real possibly beyond the largest double."""
    lo_e, hi_e = ext(lo), ext(hi)
    r = rnd.random()
    far = Fraction(2) ** rnd.choice([0, 3, 60, 1000, 1023, 1100]) * rnd.randint(1, 1000)
    if isinstance(lo_e, Fraction) and isinstance(hi_e, Fraction):
        if r < 0.25:
            return lo_e
        if r < 0.5:
            return hi_e
        return lo_e + (hi_e - lo_e) * Fraction(rnd.randint(1, 2**40 - 1), 2**40)
    if isinstance(lo_e, Fraction):  # [lo, +inf]
        return lo_e if r < 0.3 else lo_e + far
    if isinstance(hi_e, Fraction):  # [-inf, hi]
        return hi_e if r < 0.3 else hi_e - far
    return Fraction(0) if r < 0.2 else rnd.choice([-1, 1]) * far


def points(iv: Interval, rnd: random.Random) -> np.ndarray:
    out = np.empty(iv.shape, dtype=object)
    for idx in np.ndindex(iv.shape):
        out[idx] = pick(iv.lo[idx], iv.hi[idx], rnd)
    return out


# -- strategies -------------------------------------------------------------

SPECIAL = [
    0.0,
    -0.0,
    SUB,
    -SUB,
    3 * SUB,
    NORMAL_MIN,
    -NORMAL_MIN,
    NORMAL_MIN - SUB,  # largest subnormal
    1e-300,
    1.0,
    -1.0,
    1.0 + 2.0**-52,
    -(1.0 + 2.0**-52),
    1e16,
    -1e16,
    2.0**53,
    1e300,
    -1e300,
    MAX,
    -MAX,
    MAX / 2,
    float(np.nextafter(MAX, 0.0)),
]


def adversarial(allow_inf: bool = False) -> st.SearchStrategy[float]:
    """Ordinary, huge, tiny and subnormal doubles, signed zeros; +-inf on request."""
    parts = [
        st.floats(allow_nan=False, allow_infinity=False),
        st.floats(-1e3, 1e3),
        st.sampled_from(SPECIAL),
        st.builds(lambda k, s: s * (k * SUB), st.integers(1, 2**52 + 7), st.sampled_from([1.0, -1.0])),
    ]
    if allow_inf:
        parts.append(st.sampled_from([INF, -INF]))
    return st.one_of(parts)


def moderate() -> st.SearchStrategy[float]:
    """Finite doubles where every result stays in the normal range (no
    magnitude below 1e-6, so that even quotients cannot overflow)."""
    return st.one_of(
        st.floats(-1e6, 1e6, allow_subnormal=False).filter(lambda v: abs(v) >= 1e-6),
        st.sampled_from([0.0, 1.0, -1.0, 0.5]),
    )


@st.composite
def interval_arrays(draw, shape, elements=None, allow_inf=False):
    el = elements if elements is not None else adversarial(allow_inf)
    a = draw(hnp.arrays(np.float64, shape, elements=el))
    b = draw(hnp.arrays(np.float64, shape, elements=el))
    thin = draw(hnp.arrays(np.bool_, shape))
    b = np.where(thin, a, b)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    # [+inf, +inf] and [-inf, -inf] hold no real: not intervals (see the
    # xfail test below); make them half-unbounded.
    lo = np.where(lo == INF, -1.0, lo)
    hi = np.where(hi == -INF, 1.0, hi)
    return Interval(lo, hi)


def _partner(x: Interval, how: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds built from ``x``'s own endpoints: exact cancellation pairs
    (``a, -a``), equal operands and ``a * (1 + 2**-52)``."""
    with np.errstate(over="ignore", invalid="ignore"):
        nl, nh = x.lo * (1 + 2.0**-52), x.hi * (1 + 2.0**-52)
    nl = np.where(np.isfinite(nl) | ~np.isfinite(x.lo), nl, x.lo)
    nh = np.where(np.isfinite(nh) | ~np.isfinite(x.hi), nh, x.hi)
    cands_lo = [-x.hi, x.lo, np.minimum(nl, nh)]
    cands_hi = [-x.lo, x.hi, np.maximum(nl, nh)]
    lo = np.choose(how, cands_lo)
    hi = np.choose(how, cands_hi)
    return lo, hi


@st.composite
def interval_pairs(draw, shape, allow_inf=False, elements=None):
    """Two intervals of one shape; some elements of the second are built
    from the first's endpoints (cancellation)."""
    x = draw(interval_arrays(shape, elements=elements, allow_inf=allow_inf))
    y = draw(interval_arrays(shape, elements=elements, allow_inf=allow_inf))
    how = draw(hnp.arrays(np.int64, shape, elements=st.integers(0, 5)))
    plo, phi = _partner(x, np.minimum(how, 2))
    use = how <= 2
    lo, hi = np.where(use, plo, y.lo), np.where(use, phi, y.hi)
    lo = np.where(lo == INF, -1.0, lo)
    hi = np.where(hi == -INF, 1.0, hi)
    return x, Interval(lo, hi)


def sign_definite(y: Interval, signs: np.ndarray, zero_to: float = SUB) -> Interval:
    """Reflect ``y`` into an interval excluding 0 (for denominators); a zero
    bound becomes ``zero_to``."""
    a, b = np.abs(y.lo), np.abs(y.hi)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    lo = np.where(lo == 0, zero_to, lo)
    hi = np.where(hi < lo, lo, hi)
    lo = np.where(lo == INF, 1.0, lo)
    return Interval(np.where(signs, lo, -hi), np.where(signs, hi, -lo))


def operand(iv: Interval, form: str):
    """``iv`` as the caller passes it: an Interval, an ndarray or a float
    (point forms only when ``iv`` is thin)."""
    if form == "interval" or not np.array_equal(iv.lo, iv.hi):
        return iv
    if form == "array":
        return iv.lo.copy()
    return float(iv.lo) if iv.ndim == 0 else iv.lo.copy()


class SeededRandom(random.Random):
    """A ``random.Random`` whose repr names its seed (for failure reports)."""

    def __init__(self, seed: int):
        super().__init__(seed)
        self.seed_value = seed

    def __repr__(self) -> str:
        return f"SeededRandom({self.seed_value})"


# Sample points come from a seeded generator rather than st.randoms(): the
# many draws of a large matrix would exhaust hypothesis's entropy budget.
RANDOMS = st.integers(0, 2**32 - 1).map(SeededRandom)
SHAPES = st.sampled_from([(), (1,), (3,), (2, 3)])
FORMS = st.sampled_from(["interval", "array", "float"])
BINARY = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}
RANGES = {"+": range_add, "-": range_sub, "*": range_mul, "/": range_div}


def _binary_case(data, op, allow_inf, elements=None):
    shape = data.draw(SHAPES, label="shape")
    x, y = data.draw(interval_pairs(shape, allow_inf=allow_inf, elements=elements), label="x, y")
    if op == "/":
        signs = data.draw(hnp.arrays(np.bool_, shape), label="signs")
        y = sign_definite(y, signs, SUB if elements is None else 0.5)
    fx, fy = data.draw(FORMS, label="form x"), data.draw(FORMS, label="form y")
    if not isinstance(operand(x, fx), Interval) and not isinstance(operand(y, fy), Interval):
        fx = "interval"  # at least one operand is an Interval
    return x, y, BINARY[op](operand(x, fx), operand(y, fy))


# -- arithmetic: soundness ------------------------------------------------


@pytest.mark.parametrize("op", ["+", "-", "*", "/"])
@settings(max_examples=70, **SETTINGS)
@given(data=st.data())
def test_binary_encloses_exact_range_and_points(op, data):
    x, y, z = _binary_case(data, op, allow_inf=False)
    ex, ey = exact_bounds(x), exact_bounds(y)
    lo, hi = RANGES[op](ex, ey)
    assert_encloses(z, lo, hi)
    rnd = data.draw(RANDOMS, label="rnd")
    f = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}[op]
    for _ in range(3):
        assert_encloses(z, f(points(x, rnd), points(y, rnd)))


@pytest.mark.parametrize("op", ["+", "-", "*", "/"])
@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_binary_with_infinite_bounds_is_sound(op, data):
    x, y, z = _binary_case(data, op, allow_inf=True)
    assert_no_nan(z)
    if op != "/":
        lo, hi = RANGES[op](exact_bounds(x), exact_bounds(y))
        assert_encloses(z, lo, hi)
    rnd = data.draw(RANDOMS, label="rnd")
    f = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}[op]
    for _ in range(3):
        assert_encloses(z, f(points(x, rnd), points(y, rnd)))


@settings(max_examples=70, **SETTINGS)
@given(x=SHAPES.flatmap(lambda s: interval_arrays(s, allow_inf=True)), rnd=RANDOMS)
def test_neg_sqr_encloses(x, rnd):
    assert_encloses(-x, ENEG(exact_bounds(x)[1]), ENEG(exact_bounds(x)[0]))
    s = x.sqr()
    lo, hi = range_sqr(exact_bounds(x))
    assert_encloses(s, lo, hi)
    assert (s.lo >= 0).all(), "a square below 0"
    p = points(x, rnd)
    assert_encloses(s, p * p)


@settings(max_examples=70, **SETTINGS)
@given(x=SHAPES.flatmap(lambda s: interval_arrays(s, allow_inf=True)), rnd=RANDOMS)
def test_sqrt_encloses(x, rnd):
    x = Interval(x.mig(), x.mag())  # the non-negative interval of |x|
    r = x.sqrt()
    assert_no_nan(r)
    assert (r.lo >= 0).all()
    lo, hi = exact_bounds(r)
    xlo, xhi = exact_bounds(x)
    for idx in np.ndindex(x.shape):
        # sqrt is increasing: lo**2 <= x_lo and hi**2 >= x_hi prove it.
        assert _mul(lo[idx], lo[idx]) <= xlo[idx], (idx, r.lo[idx], x.lo[idx])
        assert _mul(hi[idx], hi[idx]) >= xhi[idx], (idx, r.hi[idx], x.hi[idx])
    p = points(x, rnd)
    for idx in np.ndindex(x.shape):
        assert _mul(lo[idx], lo[idx]) <= p[idx] <= _mul(hi[idx], hi[idx]), idx


@settings(max_examples=100, **SETTINGS)
@given(
    data=st.data(),
    shape=st.sampled_from([(1,), (5,), (2, 4), (3, 9)]),
    allow_inf=st.booleans(),
)
def test_sum_encloses(data, shape, allow_inf):
    x = data.draw(interval_arrays(shape, allow_inf=allow_inf))
    # exact cancellation inside the sum: append the negation of x
    x = stack([x, -x], axis=-1).reshape(*shape[:-1], 2 * shape[-1]) if data.draw(st.booleans()) else x
    for axis in range(-x.ndim, x.ndim):
        s = x.sum(axis=axis)
        lo, hi = range_sum(exact_bounds(x), axis)
        assert_encloses(s, lo, hi)
    rnd = data.draw(RANDOMS)
    assert_encloses(x.sum(), _reduce_add(points(x, rnd), -1))


@settings(max_examples=100, **SETTINGS)
@given(data=st.data(), n=st.integers(1, 9), allow_inf=st.booleans())
def test_dot_encloses(data, n, allow_inf):
    x, y = data.draw(interval_pairs((n,), allow_inf=allow_inf))
    d = x.dot(y)
    plo, phi = range_mul(exact_bounds(x), exact_bounds(y))
    assert_encloses(d, _reduce_add(plo, -1), _reduce_add(phi, -1))
    rnd = data.draw(RANDOMS)
    px, py = points(x, rnd), points(y, rnd)
    assert_encloses(d, _reduce_add(px * py, -1))
    # a point (ndarray) operand
    if np.isfinite(y.lo).all():
        assert_encloses(x.dot(y.lo), _reduce_add(EMUL(px, as_exact(y.lo)), -1))


@settings(max_examples=100, **SETTINGS)
@given(data=st.data(), shape=st.sampled_from([(3,), (4, 3), (2, 9)]), allow_inf=st.booleans())
def test_norm_encloses(data, shape, allow_inf):
    x = data.draw(interval_arrays(shape, allow_inf=allow_inf))
    nrm = x.norm(axis=-1)
    assert_no_nan(nrm)
    assert (nrm.lo >= 0).all()
    sq_lo, sq_hi = range_sum(range_sqr(exact_bounds(x)), -1)
    lo, hi = exact_bounds(nrm)
    for idx in np.ndindex(nrm.shape):
        assert _mul(lo[idx], lo[idx]) <= sq_lo[idx], idx
        assert _mul(hi[idx], hi[idx]) >= sq_hi[idx], idx
    rnd = data.draw(RANDOMS)
    p = points(x, rnd)
    s2 = _reduce_add(p * p, -1)
    for idx in np.ndindex(nrm.shape):
        assert _mul(lo[idx], lo[idx]) <= s2[idx] <= _mul(hi[idx], hi[idx]), idx


@settings(max_examples=70, **SETTINGS)
@given(
    c=hnp.arrays(np.float64, st.sampled_from([(), (3,)]), elements=adversarial()),
    r=hnp.arrays(np.float64, st.sampled_from([(), (3,)]), elements=adversarial()),
    rnd=RANDOMS,
)
def test_around_encloses(c, r, rnd):
    r = np.abs(r)
    iv = Interval.around(c, r)
    cc, rr = np.broadcast_arrays(as_exact(c), as_exact(r))
    assert_encloses(iv, cc - rr, cc + rr)


def test_around_rejects_negative_radius_and_nan():
    with pytest.raises(InputError, match="radius"):
        Interval.around(0.0, -1.0)
    with pytest.raises(InputError, match="NaN"):
        Interval.around(np.nan, 1.0)
    with pytest.raises(InputError, match="NaN"):
        Interval.around(0.0, np.nan)


def test_around_infinite_radius_is_entire():
    iv = Interval.around(3.0, INF)
    assert iv.lo == -INF and iv.hi == INF


# -- matmul -----------------------------------------------------------------

MATMUL_SHAPES = [
    ((3, 4), (4, 2)),  # matrix-matrix
    ((3, 4), (4,)),  # matrix-vector
    ((4,), (4, 3)),  # vector-matrix
    ((4,), (4,)),  # inner product, shape ()
    ((2, 3, 4), (2, 4, 2)),  # batched
    ((2, 3, 4), (4, 2)),  # broadcast right
    ((3, 4), (2, 4, 2)),  # broadcast left
    ((2, 3, 3), (2, 3, 1)),  # batched matrix-vector in numpy's form
]
KINDS = ["ii", "pi", "ip", "PI"]  # interval/point operands; P: point as Interval


def _finite(v: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(v), v, np.copysign(1e300, v))


def _matmul_operands(data, sa, sb, elements=None, allow_inf=False):
    kind = data.draw(st.sampled_from(KINDS), label="kind")
    a = data.draw(interval_arrays(sa, elements=elements, allow_inf=allow_inf), label="a")
    b = data.draw(interval_arrays(sb, elements=elements, allow_inf=allow_inf), label="b")
    if kind in ("pi", "PI"):  # a point matrix: finite, so a real matrix
        a = Interval(_finite(a.lo if data.draw(st.booleans()) else a.hi))
    if kind == "ip":
        b = Interval(_finite(b.lo))
    ao = a.lo.copy() if kind == "pi" else a
    bo = b.lo.copy() if kind == "ip" else b
    return kind, a, b, ao, bo


@pytest.mark.parametrize("sa,sb", MATMUL_SHAPES)
@settings(max_examples=40, **SETTINGS)
@given(data=st.data())
def test_matmul_encloses(sa, sb, data):
    kind, a, b, ao, bo = _matmul_operands(data, sa, sb)
    r = ao @ bo
    assert r.shape == np.matmul(a.lo, b.lo).shape
    lo, hi = range_matmul(exact_bounds(a), exact_bounds(b))
    assert_encloses(r, lo, hi)
    assert_encloses(matmul(ao, bo), lo, hi)
    rnd = data.draw(RANDOMS)
    for _ in range(2):
        assert_encloses(r, np.matmul(points(a, rnd), points(b, rnd)))


@pytest.mark.parametrize("sa,sb", [((2, 3), (3, 2)), ((3,), (3, 2)), ((2, 3), (3,))])
@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_matmul_with_infinite_bounds_is_sound(sa, sb, data):
    kind, a, b, ao, bo = _matmul_operands(data, sa, sb, allow_inf=True)
    r = ao @ bo
    assert_no_nan(r)
    lo, hi = range_matmul(exact_bounds(a), exact_bounds(b))
    assert_encloses(r, lo, hi)
    rnd = data.draw(RANDOMS)
    assert_encloses(r, np.matmul(points(a, rnd), points(b, rnd)))


def test_matmul_zero_times_entire():
    r = np.zeros((2, 2)) @ Interval.entire((2, 2))
    assert_encloses(r, np.full((2, 2), Fraction(0), dtype=object))
    assert (np.abs(r.lo) <= NORMAL_MIN).all() and (np.abs(r.hi) <= NORMAL_MIN).all()


def _batched_exact_matvec(a_pts, b_pts):
    return np.stack([np.matmul(a_pts[k], b_pts[k]) for k in range(len(a_pts))])


def rng_intervals(rng: np.random.Generator, shape, thin: bool = False, scale: float = 10.0) -> Interval:
    """Well-scaled random intervals for large arrays (drawn from a seed that
    hypothesis chooses): midpoints in [-scale, scale], some exact zeros,
    negative zeros and tiny entries, radii up to 1 (0 if ``thin``)."""
    m = rng.uniform(-scale, scale, shape)
    special = rng.choice([0.0, -0.0, 1e-300, 3 * SUB, 1.0, -1.0], shape)
    m = np.where(rng.random(shape) < 0.1, special, m)
    r = np.zeros(shape) if thin else np.where(rng.random(shape) < 0.2, 0.0, rng.uniform(0, 1, shape))
    return Interval(m - r, m + r)


def _rng_operands(seed, kind, sa, sb):
    rng = np.random.default_rng(seed)
    a = rng_intervals(rng, sa, thin=kind in ("pi", "PI"))
    b = rng_intervals(rng, sb, thin=kind == "ip")
    ao = a.lo.copy() if kind == "pi" else a
    bo = b.lo.copy() if kind == "ip" else b
    return a, b, ao, bo


@pytest.mark.parametrize("n", [1, 3])
@settings(max_examples=10, **SETTINGS)
@given(seed=st.integers(0, 2**32), kind=st.sampled_from(KINDS), rnd=RANDOMS)
def test_batched_matmul_n99_n99(n, seed, kind, rnd):
    a, b, ao, bo = _rng_operands(seed, kind, (n, 9, 9), (n, 9, 9))
    r = ao @ bo
    assert r.shape == (n, 9, 9)
    assert_encloses(r, np.matmul(points(a, rnd), points(b, rnd)))
    lo, hi = range_matmul(exact_bounds(a), exact_bounds(b))
    assert_encloses(r, lo, hi)


@pytest.mark.parametrize("n", [1, 2, 9])
@settings(max_examples=10, **SETTINGS)
@given(seed=st.integers(0, 2**32), kind=st.sampled_from(KINDS), rnd=RANDOMS)
def test_matvec_batched_n99_n9(n, seed, kind, rnd):
    """(N, 9, 9) times (N, 9) -> (N, 9), one product per batch element."""
    a, b, ao, bo = _rng_operands(seed, kind, (n, 9, 9), (n, 9))
    r = matvec(ao, bo)
    assert r.shape == (n, 9)
    ea, eb = exact_bounds(a), exact_bounds(b)
    lo, hi = np.empty((n, 9), object), np.empty((n, 9), object)
    for k in range(n):
        lo[k], hi[k] = range_matmul((ea[0][k], ea[1][k]), (eb[0][k], eb[1][k]))
    assert_encloses(r, lo, hi)
    assert_encloses(r, _batched_exact_matvec(points(a, rnd), points(b, rnd)))
    mag = np.stack([np.matmul(exact_mag(ea)[k], exact_mag(eb)[k]) for k in range(n)])
    assert_tight(r, lo, hi, mag, Fraction(3, 2) if kind == "ii" else 1)


@pytest.mark.parametrize("n", [2, 5])
def test_matmul_n99_n9_follows_numpy(n):
    """``@`` treats a 2-D right operand as a matrix, as numpy does: the
    batched matrix-vector product is :func:`matvec`."""
    c, f = np.ones((n, 9, 9)), np.ones((n, 9))
    with pytest.raises(ValueError):
        np.matmul(c, f)
    with pytest.raises(ValueError):
        c @ Interval(f)


@pytest.mark.parametrize("sa,sb", [((3, 4), (1, 5)), ((3, 1), (4, 5)), ((4,), (1, 5)), ((1, 9, 9), (1, 9))])
def test_matmul_rejects_mismatched_inner_dimension(sa, sb):
    with pytest.raises(ValueError):
        np.matmul(np.ones(sa), np.ones(sb))  # numpy's verdict
    with pytest.raises(ValueError):
        Interval(np.ones(sa)) @ Interval(np.ones(sb))


# -- tightness (so that a trivially wide implementation fails) ---------------


@pytest.mark.parametrize("op", ["+", "-", "*", "/"])
@settings(max_examples=70, **SETTINGS)
@given(data=st.data())
def test_binary_is_tight(op, data):
    x, y, z = _binary_case(data, op, allow_inf=False, elements=moderate())
    lo, hi = RANGES[op](exact_bounds(x), exact_bounds(y))
    assert_tight(z, lo, hi, _omax(np.abs(lo), np.abs(hi)))


@settings(max_examples=70, **SETTINGS)
@given(x=SHAPES.flatmap(lambda s: interval_arrays(s, elements=moderate())))
def test_sqr_sqrt_are_tight(x):
    lo, hi = range_sqr(exact_bounds(x))
    assert_tight(x.sqr(), lo, hi, _omax(np.abs(lo), np.abs(hi)))
    a = Interval(x.mig(), x.mag())
    r = a.sqrt()
    # np.sqrt is correctly rounded: the bounds may differ from it by ulps only
    tol = 1e-12 * np.sqrt(a.hi) + 1e-300
    assert np.all(r.lo >= np.sqrt(a.lo) - tol) and np.all(r.hi <= np.sqrt(a.hi) + tol)


@pytest.mark.parametrize("sa,sb", [((9, 9), (9, 9)), ((9, 9), (9,)), ((9,), (9, 9)), ((3, 9, 9), (3, 9, 9))])
@settings(max_examples=10, **SETTINGS)
@given(seed=st.integers(0, 2**32), kind=st.sampled_from(KINDS))
def test_matmul_is_tight(sa, sb, seed, kind):
    a, b, ao, bo = _rng_operands(seed, kind, sa, sb)
    r = ao @ bo
    ea, eb = exact_bounds(a), exact_bounds(b)
    lo, hi = range_matmul(ea, eb)
    mag = np.asarray(np.matmul(exact_mag(ea), exact_mag(eb)), dtype=object)
    # midpoint-radius forms may overestimate an interval-times-interval
    # product's radius by a factor up to 1.5 (Rump 1999); point operands: none.
    factor = Fraction(3, 2) if kind == "ii" else 1
    assert_encloses(r, lo, hi)
    assert_tight(r, lo, hi, mag, factor)


def test_sum_is_tight():
    x = Interval([1e16, 1.0, -1e16], [1e16, 1.0, -1e16])
    s = x.sum()
    assert s.lo <= 1.0 <= s.hi
    assert s.hi - s.lo <= 1e-12 * 2e16


# -- dependency awareness -------------------------------------------------


def test_sqr_of_interval_straddling_zero():
    s = Interval(-1.0, 2.0).sqr()
    assert s.lo == 0.0
    assert 4.0 <= s.hi <= 4.0 * (1 + 1e-15)
    assert Interval(-3.0, -2.0).sqr().lo <= 4.0 <= Interval(-3.0, -2.0).sqr().lo * (1 + 1e-15)


@settings(max_examples=70, **SETTINGS)
@given(x=SHAPES.flatmap(lambda s: interval_arrays(s, allow_inf=True)))
def test_sqr_never_wider_than_product(x):
    s, p = x.sqr(), x * x
    assert (s.lo >= 0).all()
    sl, sh = exact_bounds(s)
    pl, ph = exact_bounds(p)
    for idx in np.ndindex(x.shape):
        assert sh[idx] <= ph[idx] and sl[idx] >= pl[idx], (idx, s[idx], p[idx])


# -- stack --------------------------------------------------------------------


@settings(max_examples=60, **SETTINGS)
@given(data=st.data(), shape=st.sampled_from([(), (3,), (2, 2)]), k=st.integers(1, 4))
def test_stack_keeps_bounds(data, shape, k):
    items = [data.draw(interval_arrays(shape, allow_inf=True)) for _ in range(k)]
    for axis in range(len(shape) + 1):
        s = stack(items, axis=axis)
        assert s.shape == np.stack([i.lo for i in items], axis).shape
        for j, it in enumerate(items):
            part = s[(slice(None),) * axis + (j,)]
            assert np.array_equal(part.lo, it.lo) and np.array_equal(part.hi, it.hi)
    mixed = stack([1.5, Interval(0.0, 2.0), np.float64(-3.0)])
    assert np.array_equal(mixed.lo, [1.5, 0.0, -3.0]) and np.array_equal(mixed.hi, [1.5, 2.0, -3.0])


# -- edge cases of the docstring table ------------------------------------


EMPTY_OPS = {
    "+": lambda e, x: e + x,
    "r+": lambda e, x: x + e,
    "-": lambda e, x: e - x,
    "r-": lambda e, x: x - e,
    "*": lambda e, x: e * x,
    "r*": lambda e, x: x * e,
    "/": lambda e, x: e / x,
    "r/": lambda e, x: x / e,
    "neg": lambda e, x: -e,
    "sqr": lambda e, x: e.sqr(),
    "sqrt": lambda e, x: e.sqrt(),
    "intersect": lambda e, x: e.intersect(x),
    "rintersect": lambda e, x: x.intersect(e),
}


@pytest.mark.parametrize("name", list(EMPTY_OPS))
@pytest.mark.parametrize("other", [Interval(1.0, 2.0), Interval(-INF, -1.0), Interval(1.0, INF)])
def test_empty_propagates(name, other):
    r = EMPTY_OPS[name](Interval.empty(), other)
    assert r.is_empty().all(), r


def _partly_empty_constructor():
    return Interval([1.0, INF, 3.0], [1.5, -INF, 3.5])


def _partly_empty_intersect():
    return Interval([1.0, 2.0, 3.0], [1.5, 2.5, 3.5]).intersect(Interval([0.0, 5.0, 0.0], [9.0, 6.0, 9.0]))


def _partly_empty_stack():
    return stack([Interval(1.0, 1.5), Interval.empty(), Interval(3.0, 3.5)])


def _partly_empty_setitem():
    x = Interval([1.0, 2.0, 3.0], [1.5, 2.5, 3.5])
    x[1] = Interval.empty()
    return x


STALE_FLAG = pytest.mark.xfail(
    strict=True,
    reason="__setitem__ writes an empty element into an Interval whose cached "
    "'ne' (no empty element) flag stays True, so empties stop propagating: "
    "x * y and x.sqr() give non-empty elements, matmul no longer raises",
)
PARTLY_EMPTY = [
    _partly_empty_constructor,
    _partly_empty_intersect,
    _partly_empty_stack,
]


def test_intervals_are_immutable():
    x = Interval([1.0, 2.0, 3.0], [1.5, 2.5, 3.5])
    with pytest.raises(TypeError, match="immutable"):
        x[1] = Interval.empty()


@pytest.mark.parametrize("build", PARTLY_EMPTY)
def test_empty_propagates_elementwise_and_through_sums(build):
    x = build()
    assert x.is_empty().tolist() == [False, True, False]
    y = Interval(-1.0, 4.0)
    for r in (x + y, y - x, x * y, y * x, x / Interval(1.0, 2.0), Interval(1.0, 2.0) / x, x.sqr(), x.sqrt(), -x):
        assert r.is_empty().tolist() == [False, True, False], r
    assert x.sum().is_empty()
    assert x.dot(x).is_empty()
    assert x.norm().is_empty()
    assert stack([x, x]).sum(axis=0).is_empty().tolist() == [False, True, False]
    with pytest.raises(DomainError, match="empty"):
        x.mid()


@pytest.mark.parametrize("build", PARTLY_EMPTY)
def test_matmul_with_empty_element_is_empty_or_raises(build):
    a = stack([build()[:2], Interval([1.0, 1.0])])  # (2, 2), a[0, 1] empty
    assert a.is_empty().tolist() == [[False, True], [False, False]]
    try:
        r = a @ np.ones(2)
    except DomainError:
        return
    assert r.is_empty().tolist() == [True, False]


def test_empty_marker_and_predicates():
    e = Interval.empty((2,))
    assert e.is_empty().all()
    assert e.subset(Interval(0.0, 1.0)).all()
    assert not e.contains(0.0).any()
    assert Interval(np.inf, -np.inf).is_empty()  # the marker is accepted by the constructor


@settings(max_examples=70, **SETTINGS)
@given(x=interval_arrays((), allow_inf=True), y=interval_arrays((), allow_inf=True))
def test_intersect_and_hull(x, y):
    i, h = x.intersect(y), x.hull(y)
    if x.hi < y.lo or y.hi < x.lo:
        assert i.is_empty()
    else:
        assert i.lo == max(x.lo, y.lo) and i.hi == min(x.hi, y.hi)
    assert h.lo == min(x.lo, y.lo) and h.hi == max(x.hi, y.hi)
    assert x.subset(h) and y.subset(h) and i.subset(x) and i.subset(y)
    assert x.hull(Interval.empty()).lo == x.lo and x.hull(Interval.empty()).hi == x.hi
    assert x.intersect(Interval.empty()).is_empty()


def test_intersect_of_disjoint_is_empty():
    assert Interval(0.0, 1.0).intersect(Interval(2.0, 3.0)).is_empty()
    assert Interval(0.0, 1.0).intersect(Interval(np.nextafter(1.0, 2.0), INF)).is_empty()
    touch = Interval(0.0, 1.0).intersect(Interval(1.0, 3.0))
    assert touch.lo == 1.0 and touch.hi == 1.0


@settings(max_examples=100, **SETTINGS)
@given(x=hnp.array_shapes(min_dims=0, max_dims=2, max_side=3).flatmap(lambda s: interval_arrays(s, allow_inf=True)))
def test_mid_and_rad(x):
    m, r = x.mid(), x.rad()
    assert np.isfinite(m).all(), "mid must be a double inside the interval"
    assert ((x.lo <= m) & (m <= x.hi)).all(), (x, m)
    assert (r >= 0).all() and not np.isnan(r).any()
    lo, hi = exact_bounds(x)
    for idx in np.ndindex(x.shape):
        mm, rr = Fraction(float(m[idx])), ext(r[idx])
        assert _add(mm, -rr) <= lo[idx] and hi[idx] <= _add(mm, rr), (idx, x[idx], m[idx], r[idx])
        if isinstance(lo[idx], Fraction) and isinstance(hi[idx], Fraction):
            # near the centre: within half the width plus rounding
            w = hi[idx] - lo[idx]
            assert abs(mm - (lo[idx] + hi[idx]) / 2) <= w / 2 + Fraction(SUB)
            assert rr <= w * (1 + Fraction(1, 10**12)) + Fraction(SUB) or w > Fraction(MAX)


def test_mid_table_rows():
    assert Interval.entire().mid() == 0.0
    assert Interval(1.0, INF).mid() == MAX
    assert Interval(-INF, 1.0).mid() == -MAX
    assert Interval(-MAX, MAX).mid() == 0.0
    assert Interval(SUB, SUB).mid() == SUB
    assert Interval.entire().rad() == INF


def test_mid_and_rad_raise_on_empty():
    with pytest.raises(DomainError, match="empty"):
        Interval.empty().mid()
    with pytest.raises(DomainError, match="empty"):
        Interval.empty().rad()
    x = Interval([np.inf, 1.0], [-np.inf, 1.0])  # element 0 empty
    with pytest.raises(DomainError, match="empty"):
        x.mid()


@pytest.mark.parametrize(
    "build",
    [
        lambda: Interval(np.nan),
        lambda: Interval(0.0, np.nan),
        lambda: Interval(np.nan, 1.0),
        lambda: Interval(np.array([1.0, np.nan]), 2.0),
        lambda: Interval(0.0, 1.0) + np.nan,
        lambda: np.nan * Interval(0.0, 1.0),
        lambda: Interval(0.0, 1.0) - np.array([0.0, np.nan]),
        lambda: np.array([0.0, np.nan]) + Interval(0.0, 1.0),
        lambda: Interval(1.0, 2.0) / np.nan,
        lambda: Interval(np.ones((2, 2))) @ np.array([1.0, np.nan]),
        lambda: np.array([[1.0, np.nan]]) @ Interval(np.ones(2)),
        lambda: Interval(0.0, 1.0).intersect(np.nan),
        lambda: Interval(0.0, 1.0).hull(np.nan),
    ],
)
def test_nan_input_raises(build):
    with pytest.raises(InputError, match="NaN"):
        build()


@pytest.mark.parametrize("lo,hi", [(1.0, 0.0), (0.0, -SUB), (INF, 0.0), (0.0, -INF), ([0.0, 2.0], [1.0, 1.0])])
def test_lo_above_hi_raises(lo, hi):
    with pytest.raises(InputError, match="lo > hi"):
        Interval(lo, hi)


@pytest.mark.parametrize(
    "den",
    [
        Interval(0.0),
        Interval(-0.0),
        Interval(0.0, 1.0),
        Interval(-1.0, 0.0),
        Interval(-0.0, 0.0),
        Interval(-1.0, 1.0),
        Interval(-SUB, SUB),
        Interval.entire(),
        Interval([1.0, -1.0], [2.0, 1.0]),
        0.0,
        np.array([1.0, 0.0]),
    ],
)
def test_division_by_interval_containing_zero_raises(den):
    with pytest.raises(ZeroDivisionError, match="0"):
        Interval(1.0, 2.0) / den


def test_division_by_zero_raises_for_reflected_operand():
    with pytest.raises(ZeroDivisionError, match="0"):
        1.0 / Interval(-1.0, 1.0)


@pytest.mark.parametrize("x", [Interval(-1.0, 4.0), Interval(-SUB, 0.0), Interval(-INF, 1.0), Interval([1.0, -2.0], [2.0, 3.0])])
def test_sqrt_below_zero_raises(x):
    with pytest.raises(DomainError, match="below 0"):
        x.sqrt()


def test_sqrt_of_zero_and_negative_zero():
    for z in (Interval(0.0), Interval(-0.0), Interval(-0.0, 0.0)):
        r = z.sqrt()
        assert r.lo == 0.0 and 0.0 <= r.hi <= SUB


@pytest.mark.parametrize(
    "x,y",
    [
        (Interval(0.0), Interval(1.0, INF)),
        (Interval(0.0), Interval(-INF, -1.0)),
        (Interval(0.0), Interval.entire()),
        (Interval(-0.0), Interval(1.0, INF)),
        (0.0, Interval.entire()),
        (Interval(0.0), INF),
    ],
)
def test_zero_times_infinity_is_zero(x, y):
    for r in (x * y, y * x):
        assert_no_nan(r)
        assert r.lo <= 0.0 <= r.hi
        assert abs(r.lo) <= NORMAL_MIN and abs(r.hi) <= NORMAL_MIN, r


def test_unbounded_operands_keep_finite_points():
    r = Interval(1.0, INF) + Interval(-5.0, 2.0)
    assert r.hi == INF and -4.0 >= r.lo >= -4.0 - 1e-12
    assert_encloses(r, np.array(Fraction(-4)), np.array(Fraction(10) ** 400))
    r = Interval(1.0, INF) * Interval(-2.0, 3.0)
    assert r.lo == -INF and r.hi == INF
    r = Interval(2.0, 3.0) / Interval(1.0, INF)
    assert_no_nan(r)
    assert r.lo <= 0.0 and r.hi >= 3.0
    r = Interval(1.0, INF) - Interval(1.0, INF)
    assert r.lo == -INF and r.hi == INF
    r = Interval.entire().sqr()
    assert r.lo == 0.0 and r.hi == INF


def test_overflow_goes_to_infinity_soundly():
    r = Interval(MAX) + Interval(MAX)
    assert r.hi == INF and r.lo >= MAX  # exact 2 MAX is above every double
    r = Interval(MAX) * Interval(2.0)
    assert r.hi == INF and r.lo == MAX
    r = Interval(-MAX) - Interval(MAX)
    assert r.lo == -INF and r.hi == -MAX
    r = Interval(1e300).sqr()
    assert r.hi == INF and r.lo == MAX
    r = Interval(1.0) / Interval(SUB)
    assert r.hi == INF and r.lo == MAX  # 2**1074


def test_underflow_keeps_zero_and_sign_information_sound():
    r = Interval(SUB) * Interval(0.5)  # exact 2**-1075 rounds to 0 or SUB
    assert r.lo <= 0.0 and r.hi >= SUB and r.lo > -NORMAL_MIN
    assert_encloses(r, np.array(Fraction(SUB) / 2))
    r = Interval(SUB).sqr()
    assert r.lo == 0.0 and 0.0 < r.hi <= NORMAL_MIN


@pytest.mark.parametrize(
    "build",
    [
        lambda: Interval(INF) - Interval(INF),
        lambda: Interval(INF) + Interval(-INF),
        lambda: Interval(-INF) + Interval(1.0, INF),
        lambda: Interval.around(INF, INF),
    ],
    ids=["inf-inf", "inf+(-inf)", "(-inf)+[1,inf]", "around(inf,inf)"],
)
def test_infinite_point_intervals_are_rejected_or_sound(build):
    try:
        r = build()
    except InputError:
        return
    assert_no_nan(r)
