"""Poses, quaternions, inverse kinematics and pose ⇄ B-point conversion.

SI units. Quaternions are in ROS order ``(x, y, z, w)``. A pose maps platform
coordinates to base coordinates: ``B_i = position + R(orientation) b_i``
(Merlet §4.1, eq. 1–2).

The float functions serve estimates and tests; :func:`rotation_enclosure`
and :func:`pose_enclosure` are the rigorous ones, used to report certified
bounds.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from . import rounding as rd
from .errors import InputError
from .interval import Interval, stack

__all__ = [
    "Pose",
    "make_pose",
    "quat_to_matrix",
    "matrix_to_quat",
    "rotation_angle",
    "platform_points_in_base",
    "inverse_kinematics",
    "frame_from_points",
    "rotation_enclosure",
    "orientation_bound",
    "cos_enclosure",
    "sin_cos_enclosure",
    "rpy_rotation_enclosure",
    "quaternion_from_rpy",
]


class Pose(NamedTuple):
    """A platform pose: ``position`` (3,) in metres, ``orientation`` (4,) a
    unit quaternion ``(x, y, z, w)``."""

    position: np.ndarray
    orientation: np.ndarray

    def to_dict(self) -> dict:
        return {"position": [float(v) for v in self.position], "orientation": [float(v) for v in self.orientation]}


def make_pose(position: Sequence[float], orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> Pose:
    """Validate and normalise a pose (``w >= 0``); raises :class:`InputError`.

    The quaternion's norm is taken with ``math.hypot``, which neither
    overflows nor underflows, so any finite non-zero quaternion is accepted
    (its norm must be at least 1e-6)."""
    try:
        p = np.asarray(position, dtype=float)
        q = np.asarray(orientation, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"pose components must be numbers ({exc})") from None
    if p.shape != (3,):
        raise InputError(f"position must have 3 components, got shape {p.shape}")
    if q.shape != (4,):
        raise InputError(f"orientation must be a quaternion (x, y, z, w), got shape {q.shape}")
    pl, ql = p.tolist(), q.tolist()
    if not all(map(math.isfinite, pl + ql)):
        raise InputError("pose components must be finite")
    n = math.hypot(*ql)
    if n < 1e-6:
        raise InputError(f"orientation quaternion has (near) zero norm ({n:g})")
    if ql[3] < 0:
        n = -n
    return Pose(np.array(pl), np.array([v / n for v in ql]))


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a (normalised) quaternion ``(x, y, z, w)``."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix
    (Shepperd's method: the largest diagonal term picks the stable branch)."""
    r = np.asarray(r, dtype=float)
    t = np.trace(r)
    d = np.array([t, r[0, 0], r[1, 1], r[2, 2]])
    k = int(np.argmax(d))
    if k == 0:
        s = math.sqrt(1.0 + t) * 2
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif k == 2:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def rotation_angle(q1: Sequence[float], q2: Sequence[float]) -> float:
    """Angle (rad) of the rotation between two orientations (float; accurate
    for small angles: ``2 atan2(|v|, |w|)`` of ``q1^-1 q2``)."""
    a = np.asarray(q1, float) / np.linalg.norm(q1)
    b = np.asarray(q2, float) / np.linalg.norm(q2)
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    w = aw * bw + av @ bv  # conj(a) * b
    v = aw * bv - bw * av - np.cross(av, bv)
    return 2.0 * math.atan2(float(np.linalg.norm(v)), abs(float(w)))


def platform_points_in_base(platform_points: np.ndarray, pose: Pose) -> np.ndarray:
    """``B_i = p + R b_i`` for every row ``b_i`` (float)."""
    return pose.position + platform_points @ quat_to_matrix(pose.orientation).T


def inverse_kinematics(robot, pose: Pose) -> np.ndarray:
    """Sensor readings ``|A_i B_i| - offset_i`` (m) at ``pose`` (Merlet eq. 2)."""
    b = platform_points_in_base(robot.platform_points, pose)
    return np.linalg.norm(b - robot.base_points, axis=1) - robot.leg_offsets


def frame_from_points(p1, p2, p3):
    """Orthonormal frame (columns e1, e2, e3) of three non-collinear points:
    ``e1`` along ``p2 - p1``, ``e3`` normal to the plane. Works on floats or
    on :class:`Interval` rows (then the result encloses the exact frame of
    every point triple in the boxes)."""
    if isinstance(p1, Interval):
        u = p2 - p1
        v = p3 - p1
        e1 = u / u.norm()
        n = _cross(u, v)
        e3 = n / n.norm()
        e2 = _cross(e3, e1)
        return _stack_cols(e1, e2, e3)
    u = np.asarray(p2, float) - p1
    v = np.asarray(p3, float) - p1
    e1 = u / np.linalg.norm(u)
    n = np.cross(u, v)
    e3 = n / np.linalg.norm(n)
    return np.column_stack([e1, np.cross(e3, e1), e3])


def _cross(a: Interval, b: Interval) -> Interval:
    """Interval cross product over the last axis (…, 3), broadcast over the others."""
    i, j = [1, 2, 0], [2, 0, 1]
    return a[..., i] * b[..., j] - a[..., j] * b[..., i]


def _stack_cols(*cols: Interval) -> Interval:
    from .interval import stack

    return stack(cols, axis=1)


def _rotation_rows() -> np.ndarray:
    """``M`` (9, 16) with ``vec(R) |q|^2 = M vec(q q^T)`` (q = x, y, z, w)."""
    m = np.zeros((9, 4, 4))
    x, y, z, w = range(4)
    diag = {0: (x, y, z), 4: (y, x, z), 8: (z, x, y)}
    for e, (a, b, c) in diag.items():  # w^2 + a^2 - b^2 - c^2
        m[e, w, w], m[e, a, a], m[e, b, b], m[e, c, c] = 1, 1, -1, -1
    off = {1: (x, y, z, w, -1), 3: (x, y, z, w, 1), 2: (x, z, y, w, 1), 6: (x, z, y, w, -1),
           5: (y, z, x, w, -1), 7: (y, z, x, w, 1)}
    for e, (a, b, c, d, sg) in off.items():  # 2 (ab ± cd)
        m[e, a, b], m[e, c, d] = 2, 2 * sg
    return m.reshape(9, 16)


_ROT_ROWS = _rotation_rows()


def rotation_enclosure(q: Sequence[float]) -> Interval:
    """Interval matrix enclosing ``R(q / |q|)`` exactly (``q`` a float
    quaternion): ``R |q|^2 = M vec(q q^T)``; the 16 products and the norm
    are bounded by Lemma 1, the integer combination by Lemma 3, and the
    division by the positive ``|q|^2`` endpoint-wise."""
    qa = np.asarray(q, dtype=float)
    qq = np.multiply.outer(qa, qa).ravel()
    lo, hi = rd.down(qq), rd.up(qq)
    n2lo, n2hi = rd.sum_bounds(lo[::5], hi[::5])  # the diagonal: squares
    m = 0.5 * lo + 0.5 * hi
    r = np.maximum(rd.up(hi - m), rd.up(m - lo))
    nlo, nhi = rd.matmul_bounds(_ROT_ROWS, m, r)
    # n2 > 0: the extreme quotients are at the endpoints
    rlo = np.minimum(rd.div_down(nlo, n2lo), rd.div_down(nlo, n2hi))
    rhi = np.maximum(rd.div_up(nhi, n2lo), rd.div_up(nhi, n2hi))
    return Interval._raw(rlo.reshape(3, 3), rhi.reshape(3, 3), True)


def cos_enclosure(x: float) -> Interval:
    """Interval enclosing ``cos(x)`` exactly for a double ``0 <= x <= pi``.

    The Taylor series in interval arithmetic, up to the first term below
    ``COS_TERM_FLOOR`` (at most degree 32), plus the Lagrange remainder
    ``|x|^(2k+2) / (2k+2)!`` of the series stopped after term ``k`` (below
    1e-20): no libm accuracy is assumed. A small angle needs a few terms
    (5 at 0.05 rad)."""
    if not (0.0 <= x <= math.pi):
        raise InputError(f"cos_enclosure: {x!r} is outside [0, pi]")
    x2 = Interval(x).sqr()
    term = Interval(1.0)
    total = Interval(1.0)
    k = 0
    while k < 16 and not float(term.hi) < COS_TERM_FLOOR:  # terms (-1)^k x^(2k) / (2k)!, k <= 16
        k += 1
        term = term * x2 / float((2 * k - 1) * (2 * k))
        total = total - term if k % 2 else total + term
    rem = term * x2 / float((2 * k + 1) * (2 * k + 2))  # |x|^(2k+2) / (2k+2)! bounds the rest
    return total + Interval._raw(-rem.hi, rem.hi)


COS_TERM_FLOOR = 2.0**-70
"""cos_enclosure stops after the first term below this (about 8.5e-22): the
remainder is then below it too, far under the rounding of the sum."""


def orientation_bound(q: Sequence[float], rotations: Interval) -> float:
    """Upper bound (rad) of the angle between ``R(q)`` and every rotation
    matrix in the interval matrix ``rotations``.

    For rotations ``||R1 - R2||_F = 2 sqrt(2) sin(theta/2)`` and
    ``asin(s) <= s / sqrt(1 - s^2)``, so ``theta <= 2 s / sqrt(1 - s^2)`` with
    ``s`` an upper bound of ``||R1 - R2||_F / (2 sqrt 2)``; all rounded up.
    Returns ``pi`` when ``s`` is not small enough to use the bound.
    """
    d = rotation_enclosure(q) - rotations
    m = d.mag().ravel()
    f2 = rd.upper_bound(rd.mul_up(m, m))
    s2 = rd.up(f2 / 8.0)  # s^2 = ||D||_F^2 / 8
    if not s2 < 0.25:
        return math.pi
    bound = rd.up(2.0 * rd.up(math.sqrt(s2)) / rd.down(math.sqrt(rd.down(1.0 - s2))))
    return float(min(bound, math.pi))


def _taylor_coefficients(first: int) -> list[tuple[float, float]]:
    """``[lo, hi]`` of ``(-1)^k / (2k + first)!`` for ``k = 14 .. 0`` (Horner
    order): correctly rounded quotients of exact integers, one ulp out."""
    out = []
    for k in range(14, -1, -1):
        c = (1.0 if k % 2 == 0 else -1.0) / math.factorial(2 * k + first)
        out.append((rd.down1(c), rd.up1(c)))
    return out


_TAYLOR = {1: _taylor_coefficients(1), 0: _taylor_coefficients(0)}


def _sin_cos_points(x: np.ndarray) -> tuple[Interval, Interval]:
    """Enclosures of ``sin x`` and ``cos x`` at the doubles ``x`` (``|x| <= pi``):
    Taylor series in Horner form over ``x²`` to degree 29 and 30 in interval
    arithmetic, plus the Lagrange remainders ``|x|^31/31!`` and ``|x|^32/32!``
    (below 1e-18 for ``|x| <= pi``; doubled); the coefficients ``1/n!`` are correctly rounded quotients of
    exact integers, widened by one ulp (Lemma 1). No libm accuracy is assumed."""
    xi = Interval(x)
    x2 = xi.sqr()
    mag = np.abs(x)

    def series(first: int) -> Interval:  # sum_k (-1)^k x^(2k) / (2k + first)!, k = 0..14
        acc = Interval._raw(np.zeros_like(x), np.zeros_like(x), True)
        for lo_k, hi_k in _TAYLOR[first]:
            acc = x2 * acc + Interval._raw(lo_k, hi_k, True)
        return acc

    # twice the remainders: covers any error of the library's pow (a few ulps at most)
    rem_s = 2.0 * rd.up(rd.up(mag ** 31) * rd.up1(1 / math.factorial(31)))
    rem_c = 2.0 * rd.up(rd.up(mag ** 32) * rd.up1(1 / math.factorial(32)))
    return xi * series(1) + Interval(-rem_s, rem_s), series(0) + Interval(-rem_c, rem_c)


def sin_cos_enclosure(angle: Interval) -> tuple[Interval, Interval]:
    """Enclosures of ``sin`` and ``cos`` over every angle in the interval
    array ``angle`` (radians, within ``[-pi, pi]``). There ``sin`` has its
    extremes only at ``±pi/2`` and ``cos`` its maximum only at 0, so the
    ranges come from the endpoints' enclosures (:func:`_sin_cos_points`) and
    those critical points when the interval holds them."""
    lo, hi = np.asarray(angle.lo, float), np.asarray(angle.hi, float)
    if not (np.all(np.abs(lo) <= math.pi) and np.all(np.abs(hi) <= math.pi)):
        raise InputError("sin_cos_enclosure: angles must lie in [-pi, pi]")
    s_both, c_both = _sin_cos_points(np.stack([lo, hi]))  # one series for both ends
    s_lo, s_hi, c_lo, c_hi = s_both[0], s_both[1], c_both[0], c_both[1]
    half = math.pi / 2  # rounded down: the double below pi/2, and -half above -pi/2
    sin_lo = np.where((lo <= -half) & (hi >= -half), -1.0, np.minimum(s_lo.lo, s_hi.lo))
    sin_hi = np.where((lo <= half) & (hi >= half), 1.0, np.maximum(s_lo.hi, s_hi.hi))
    cos_hi = np.where((lo <= 0) & (hi >= 0), 1.0, np.maximum(c_lo.hi, c_hi.hi))
    return (Interval(np.maximum(sin_lo, -1.0), np.minimum(sin_hi, 1.0)),
            Interval(np.maximum(np.minimum(c_lo.lo, c_hi.lo), -1.0), np.minimum(cos_hi, 1.0)))


def rpy_rotation_enclosure(roll: Interval, pitch: Interval, yaw: Interval) -> Interval:
    """Interval matrices (…, 3, 3) enclosing ``R = Rz(yaw) Ry(pitch) Rx(roll)``
    (the package's roll-pitch-yaw convention, radians) for every angle
    triple in the boxes."""
    s, c = sin_cos_enclosure(stack([roll, pitch, yaw], -1))
    sr, sp, sy = s[..., 0], s[..., 1], s[..., 2]
    cr, cp, cy = c[..., 0], c[..., 1], c[..., 2]
    rows = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    return stack([stack(r, -1) for r in rows], -2)


def rpy_matrices(angles: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` in floats (n, 3, 3) of the rows
    (roll, pitch, yaw) of ``angles`` (n, 3), radians: estimates only
    (pre-conditioners, plans, plots), never in a proof."""
    sr, sp, sy = np.sin(np.asarray(angles, float).T)
    cr, cp, cy = np.cos(np.asarray(angles, float).T)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
        np.stack([-sp, cp * sr, cp * cr], -1),
    ], -2)


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``, radians (floats)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )
