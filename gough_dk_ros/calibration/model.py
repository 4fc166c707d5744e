"""The calibration equations of one leg and their enclosures.

Daney, Papegay and Neumaier, *Interval methods for certification of the
kinematic calibration of parallel robots*, §III–IV. One leg has the seven
unknowns ``x = (a, b, l)``: the base joint ``a`` (base frame), the platform
joint ``b`` (platform frame) and the offset ``l`` between the sensor reading
and the geometric length. A measurement ``M_k = (P_k, q_k, L_k)`` is the
platform position, its orientation as Rodrigues parameters (§III: ``(1 +
|q|²) R = (1 - |q|²) I + 2 q qᵀ + 2 [q]×``) and the leg reading, and the
equation of record ``k`` is

    f(x, M_k) = |P_k + R(q_k) b - a|² - (L_k + l)² = 0.        (§III, eq. 4)

Two enclosures feed the interval Newton step of :mod:`.newton`:

- :func:`residual`: ``f(x~, M)`` for a point ``x~`` over the measurement box,
  by the centred form in ``M`` (eq. 6, second line), intersected with the
  natural evaluation;
- :func:`slope`: an interval matrix ``S`` with ``f(x, M) - f(x~, M) = S(x - x~)``
  for every ``x`` in the box and every ``M`` in the measurement box. ``f`` is
  quadratic in ``x``, so the slope is exact:
  ``f(x) - f(x~) = w·(R(b - b~) - (a - a~)) - (2L + l + l~)(l - l~)`` with
  ``w = 2P + R(b + b~) - (a + a~)``; the paper's ``A(x, M)`` (eq. 6, first line)
  is this slope matrix ``f[x~, x]``.

Everything is evaluated in the outward interval arithmetic of
:class:`~gough_dk_ros.interval.Interval`; the point values are Interval points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..interval import Interval, matvec, stack

__all__ = ["MeasurementBoxes", "residual", "rotation", "slope", "N_PARAMS"]

N_PARAMS = 7
"""Unknowns of one leg: ``a`` (3), ``b`` (3), ``l`` (1)."""


@dataclass(frozen=True)
class MeasurementBoxes:
    """The measurements of one leg as boxes known to hold the true values
    (§IV: ``M_k ∈ 𝐌_k``). ``position`` (p, 3) in metres, ``rodrigues`` (p, 3),
    ``reading`` (p,) in metres."""

    position: Interval
    rodrigues: Interval
    reading: Interval

    def __len__(self) -> int:
        return self.reading.shape[0]

    def mid(self) -> "MeasurementBoxes":
        """The midpoint measurements ``M~`` as point boxes."""
        return MeasurementBoxes(*(Interval(v.mid()) for v in (self.position, self.rodrigues, self.reading)))


def _point(x) -> Interval:
    return x if isinstance(x, Interval) else Interval(np.asarray(x, float))


def rotation(q: Interval) -> Interval:
    """``R(q)`` (…, 3, 3) of Rodrigues parameters ``q`` (…, 3): the matrix of
    §III, entries written so that each diagonal one uses ``q_i²`` (tighter
    than ``q_i q_i``)."""
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    s1, s2, s3 = q1.sqr(), q2.sqr(), q3.sqr()
    p12, p13, p23 = q1 * q2, q1 * q3, q2 * q3
    n = [
        [1.0 + s1 - s2 - s3, 2.0 * p12 - 2.0 * q3, 2.0 * p13 + 2.0 * q2],
        [2.0 * p12 + 2.0 * q3, 1.0 - s1 + s2 - s3, 2.0 * p23 - 2.0 * q1],
        [2.0 * p13 - 2.0 * q2, 2.0 * p23 + 2.0 * q1, 1.0 - s1 - s2 + s3],
    ]
    s = 1.0 + s1 + s2 + s3
    return stack([stack([e / s for e in row], -1) for row in n], -2)


def _cross_matrix(v: Interval) -> Interval:
    """``[v]×`` (…, 3, 3), with ``[v]× w = v × w``."""
    z = v[..., 0] * 0.0
    return stack([
        stack([z, -v[..., 2], v[..., 1]], -1),
        stack([v[..., 2], z, -v[..., 0]], -1),
        stack([-v[..., 1], v[..., 0], z], -1),
    ], -2)


def _rotation_derivative_times(q: Interval, r: Interval, b: Interval) -> Interval:
    """``∂(R(q) b)/∂q`` (…, 3, 3) over the box ``q``, with ``r = R(q)``.

    ``R = N/s`` with ``s = 1 + |q|²`` and ``N b = (1 - |q|²) b + 2 q (q·b) + 2 q × b``,
    so ``∂(N b)/∂q = -2 b qᵀ + 2 (q·b) I + 2 q bᵀ - 2 [b]×`` and
    ``∂(R b)/∂q = (∂(N b)/∂q - 2 (R b) qᵀ) / s``."""
    qb = (q * b).sum(-1)
    eye = Interval(np.eye(3))
    outer = lambda u, v: u[..., :, None] * v[..., None, :]  # noqa: E731
    dn = outer(b, q) * -2.0 + eye * (2.0 * qb)[..., None, None] + outer(q, b) * 2.0 - _cross_matrix(b) * 2.0
    rb = matvec(r, b)
    s = 1.0 + q.sqr().sum(-1)
    return (dn - outer(rb, q) * 2.0) / s[..., None, None]


def _split(x: Interval) -> tuple[Interval, Interval, Interval]:
    return x[0:3], x[3:6], x[6]


def residual(x: np.ndarray, m: MeasurementBoxes) -> Interval:
    """Enclosure (p,) of ``f(x, M_k)`` for the point ``x`` over every ``M_k``
    in its box: the centred form ``f(x, M~) + B(x, 𝐌)(𝐌 - M~)`` (eq. 6, with
    ``B = ∂f/∂M``: ``2v`` for ``P``, ``2 vᵀ ∂(R b)/∂q`` for ``q``,
    ``-2(L + l)`` for ``L``, mean value theorem on the box), intersected
    with the natural evaluation ``f(x, 𝐌)``; both contain every value."""
    a, b, l = _split(_point(x))
    natural = _f(a, b, l, m)
    c = m.mid()
    r = rotation(m.rodrigues)
    v = m.position + matvec(r, b) - a
    d_q = (v[..., :, None] * _rotation_derivative_times(m.rodrigues, r, b)).sum(-2)  # vᵀ ∂(Rb)/∂q
    centred = (
        _f(a, b, l, c)
        + ((v * 2.0) * (m.position - c.position)).sum(-1)
        + ((d_q * 2.0) * (m.rodrigues - c.rodrigues)).sum(-1)
        - (m.reading + l) * 2.0 * (m.reading - c.reading)
    )
    return centred.intersect(natural)


def _f(a: Interval, b: Interval, l: Interval, m: MeasurementBoxes) -> Interval:
    v = m.position + matvec(rotation(m.rodrigues), b) - a
    return v.sqr().sum(-1) - (m.reading + l).sqr()


def slope(box: Interval, centre: np.ndarray, m: MeasurementBoxes) -> Interval:
    """Slope matrix (p, 7): ``f(x, M_k) - f(x~, M_k) ∈ S[k] · (x - x~)`` for
    every ``x`` in ``box``, ``x~ = centre`` and every ``M_k`` in its box.
    Rows ``[-w, Rᵀ w, -(2L + l + l~)]`` with ``w = 2P + R(b + b~) - (a + a~)``
    (exact for the quadratic ``f``; the module docstring derives it)."""
    a, b, l = _split(box)
    ac, bc, lc = _split(_point(centre))
    r = rotation(m.rodrigues)
    w = m.position * 2.0 + matvec(r, b + bc) - (a + ac)
    rt_w = (r * w[..., :, None]).sum(-2)  # Rᵀ w
    dl = -(m.reading * 2.0 + l + lc)
    return stack([-w[..., 0], -w[..., 1], -w[..., 2], rt_w[..., 0], rt_w[..., 1], rt_w[..., 2], dl], -1)
