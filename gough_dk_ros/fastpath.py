"""The small-ball path of :meth:`~gough_dk_ros.solver.DKSolver.certify`, as
one function: the numpy reference of the compiled kernel.

Most samples of a tracker are decided without a search (Merlet §4.1, the
tracking use of the certified solver): Newton from the last pose, the
existence and uniqueness tests around the estimate (Kantorovich §3.3,
inflation §4.2.2 eq. 6–7, Krawczyk), and the uniqueness region covers the
ball. :func:`certify_fast_path` is that path, step by step:

1. the right-hand sides (:meth:`Formulation.rhs`) and the leg-range test;
2. the ball's box (:meth:`Formulation.x_box_of_pose`);
3. Newton from the centre, then :func:`~gough_dk_ros.existence.analyse`;
4. the uniqueness-region test: the ball's box inside the uniqueness cube
   leaves one candidate, and :func:`ball_relation` of its enclosures
   decides ``unique`` (inside the ball), ``none`` (outside it) or
   ``undecided`` (straddling its boundary); anything else needs the
   search;
5. for ``unique``, the solution's enclosures (:func:`solution_of`).

This module is the executable specification. ``gough_dk_ros/native/csrc/fastpath.c``
holds its compiled twin (one C function per Python function, same names,
same rounding lemmas), built as the extension ``gough_dk_ros.native._kernel``;
:mod:`gough_dk_ros.native.fastpath` binds it, and a cross-check test keeps the two
equal on thousands of random cases.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

import numpy as np

from . import native
from . import rounding as rd
from .existence import analyse, newton
from .formulation import Formulation
from .interval import Interval, matvec, stack
from .kinematics import Pose, cos_enclosure, orientation_bound, rotation_enclosure
from .results import Solution
from .search import Found, found_from_analysis

__all__ = ["Ball", "Decision", "FastPath", "ball_relation", "certify_fast_path", "leg_out_of_range", "solution_of"]


class Decision(enum.IntEnum):
    """What the fast path decided (the kernel returns the same codes)."""

    UNIQUE = 0  #: one certified solution; its uniqueness cube covers the ball and it lies inside
    OUTSIDE = 1  #: the only solution near the ball lies outside it: none
    BOUNDARY = 2  #: the only solution near the ball straddles its boundary: undecided
    SEARCH = 3  #: not decided here: branch-and-prune over the ball (with ``found``, if any)
    LEG_RANGE = 4  #: a reading outside its leg's stroke beyond its error: none


class FastPath(NamedTuple):
    """Outcome of :func:`certify_fast_path`.

    Attributes
    ----------
    decision: see :class:`Decision`.
    rhs: (9,) the right-hand sides (the compiled path leaves it None for
        UNIQUE: no search follows).
    box: (9,) the ball's box of reference-point coordinates (None for
        LEG_RANGE, and from the compiled path for UNIQUE).
    found: the solution certified around the Newton estimate, or None.
    solution: for UNIQUE, the solution with its enclosures.
    leg: for LEG_RANGE, the leg out of range.
    """

    decision: Decision
    rhs: Interval | None
    box: Interval | None
    found: Found | None
    solution: Solution | None = None
    leg: int = -1


def leg_out_of_range(robot, readings: np.ndarray, errors: np.ndarray) -> int:
    """The first leg whose length (reading + offset) lies outside its stroke
    by more than its half-width, or -1. Rounded outward (Lemma 1), so that a
    leg reported is out of range for the exact reals too: such a reading
    has no pose of this robot."""
    up, down = rd.up1, rd.down1
    legs = zip(readings.tolist(), errors.tolist(), robot.leg_offsets.tolist(), robot.leg_range.tolist())
    for i, (r, e, off, (lo, hi)) in enumerate(legs):
        if up(up(r + off) + e) < lo or down(down(r + off) - e) > hi:
            return i
    return -1


def solution_of(form: Formulation, f: Found, rhs: Interval) -> Solution:
    """A :class:`Solution` of a certified :class:`Found` for the right-hand
    sides ``rhs``: the pose estimate (at the Newton point when it lies in
    the existence box, else at the box's midpoint), the position and
    rotation enclosures of every pose in the existence box
    (:meth:`Formulation.pose_enclosure`) and the orientation bound around
    the estimate: the smaller of the one from the rotation enclosure
    (:func:`~gough_dk_ros.kinematics.orientation_bound`) and
    :func:`mean_value_pose` (whose position enclosure is intersected with the
    box's). Compiled when the extension is built
    (``native/csrc/fastpath.c``, ``solution_of``, which hands the cases its
    pose enclosure cannot take back to :func:`_solution_numpy`)."""
    ext = native.extension()
    if ext is not None:
        out = np.empty(14)
        e = f.existence
        if ext.solution_of(native.constants(form), np.ascontiguousarray(e.lo, dtype=float),
                           np.ascontiguousarray(e.hi, dtype=float), np.ascontiguousarray(f.x, dtype=float),
                           np.ascontiguousarray(rhs.lo, dtype=float), np.ascontiguousarray(rhs.hi, dtype=float), out):
            return Solution(Pose(out[:3], out[3:7]), e.reshape(3, 3), np.column_stack([out[7:10], out[10:13]]),
                            float(out[13]), f.certificate())
    return _solution_numpy(form, f, rhs)


def _solution_numpy(form: Formulation, f: Found, rhs: Interval) -> Solution:
    """:func:`solution_of` in numpy."""
    e = f.existence
    x = f.x if e.contains(f.x).all() else e.mid()
    pose = form.x_to_pose(x)
    pos, rot = form.pose_enclosure(e)
    frobenius = orientation_bound(pose.orientation, rot)
    mv_pos, mv_bound = mean_value_pose(form, rhs, x, e, pose.orientation, frobenius)
    if mv_pos is not None:  # both enclose every solution: keep their intersection
        pos = Interval._raw(np.maximum(pos.lo, mv_pos.lo), np.minimum(pos.hi, mv_pos.hi))
    bounds = np.column_stack([pos.lo, pos.hi])
    return Solution(pose, e.reshape(3, 3), bounds, min(frobenius, mv_bound), f.certificate())


_LEGS = 6  # the right-hand sides that carry the readings' error; the other three are the rigid distances
_SIGNS = np.array([[1.0 if k >> i & 1 else -1.0 for i in range(_LEGS)] for k in range(1 << _LEGS)])
_SUM7 = (2 * 7 + 2) * rd.U  # Lemma 2's factor for a float sum of 7 terms (exact: an integer times a power of two)
_EDGES = np.zeros((6, 9))  # (u, v) = (B2 - B1, B3 - B1) of the reference points x = (B1, B2, B3)
for _i in range(3):
    _EDGES[_i, 3 + _i] = _EDGES[3 + _i, 6 + _i] = 1.0
    _EDGES[_i, _i] = _EDGES[3 + _i, _i] = -1.0
_FIRST = np.hstack([np.eye(3), np.zeros((3, 6))])  # (x* - x)_1 = B_1 - x_1
_CROSS = ((0, 1, 2, 1.0), (0, 2, 1, -1.0), (1, 0, 2, -1.0), (1, 2, 0, 1.0), (2, 0, 1, 1.0), (2, 1, 0, -1.0))
"""The entries ``(row, column, k, sign)`` of ``-[u]_x``, the matrix of ``w -> w x u``: ``sign * u_k``."""


def _cross_matrix(u: Interval) -> Interval:
    """``-[u]_x`` (3, 3) of an interval 3-vector: each entry is ``+-u_k`` exactly."""
    lo, hi = np.zeros((3, 3)), np.zeros((3, 3))
    for r, col, k, sign in _CROSS:
        lo[r, col], hi[r, col] = (u.lo[k], u.hi[k]) if sign > 0 else (-u.hi[k], -u.lo[k])
    return Interval._raw(lo, hi, True)


def _point(a: np.ndarray) -> Interval:
    return Interval._raw(a, a, True)


def _right_point(a: Interval, c: np.ndarray) -> Interval:
    """``a @ c`` for an interval ``a`` (m, 9) and a point ``c`` (9, 9), as
    ``(c^T a^T)^T``: the point-times-interval product of Lemma 3."""
    return (_point(np.ascontiguousarray(c.T)) @ a.T).T


def _norm_up(mag: np.ndarray, axis=None) -> np.ndarray:
    """Upper bound of the Euclidean norm of vectors with these magnitudes (Lemma 2)."""
    m = np.asarray(mag, dtype=float)
    if axis is None:
        m = m.ravel()
        axis = -1
    return rd.up(np.sqrt(rd.upper_bound(rd.mul_up(m, m), axis=axis)))


def mean_value_pose(form: Formulation, rhs: Interval, x: np.ndarray, existence: Interval, q: np.ndarray,
                    prior: float) -> tuple[Interval | None, float]:
    """Position enclosure and orientation bound (around ``R(q)``) of every
    solution in ``existence`` for right-hand sides in ``rhs``, from a
    mean-value form of the solution in the readings and the geometry:
    ``(None, pi)`` where it does not apply (a 3-2-1 platform given by
    distances, a ``prior`` orientation bound above 1 rad, a singular
    Jacobian).

    **The solution.** ``g`` is quadratic: ``g(x + d) = g(x) + J(x) d +
    q(d)`` with ``q_e(d) = |sum_k c_ek d_k|^2 >= 0``. So with ``C`` a float
    inverse of ``J(x)``, every solution is ``x* = x + C s + e``, ``s = r -
    g(x) - q(x* - x)`` in ``[rhs - g(x) - q(X - x), rhs - g(x)]`` and ``|e|
    <= |I - C J(x)| |x* - x|`` (tiny: ``C`` is almost ``J(x)^-1``); ``g``
    and ``J`` enclosed over the anchors' boxes under uncertain base geometry.

    **The rotation.** ``Q = R(x*) R(q)^T`` maps the reference edges ``u~ =
    R(q) f_2``, ``v~ = R(q) f_3`` (``f`` the true reference points' edges:
    nominal within their platform tolerances) onto the solution's ``u, v``;
    ``Q - I = [a]_x + (1 - cos t) [n]_x^2``, ``a = sin t n``. With ``P`` a
    float left inverse of ``A: w -> (w x u~, w x v~)``, ``Delta = P A - I``
    and ``K = ||P||_F (|u~|^2 + |v~|^2)^(1/2)``, ``a = P (u - u~, v - v~) +
    eps`` with ``|eps| <= |Delta| sin t + K (1 - cos t)``, and ``1 - cos t
    <= prior^2 / 2`` (the prior is lowered by iterating). ``P (u - u~, v -
    v~)`` is affine in ``s``: its norm is largest at a vertex of the six
    readings' box (64 vertices; the rigid distances' widths enter whole).

    **The position.** ``p = B_1 - R(x*) b_1 = B_1 - Q u1~`` with ``u1~ =
    R(q) b_1``, exactly ``p = x_1 - u1~ + (x* - x)_1 + u1~ x a - (1 - cos t)
    n x (n x u1~)``: affine in ``s`` through ``a``, so its range on each
    axis is that of a linear function on the box of ``s``, plus the small
    terms.

    Every step is rounded outward (Lemmas 1-3); ``t <= asin(sigma) <= sigma
    / (1 - sigma^2)^(1/2)``. First-order tight: the bounds exceed the
    members' spread by second-order terms only, where the box's own
    enclosures are about 4 times it in rotation and 1.1-1.3 times in
    position. Compiled twin: ``native/csrc/fastpath.c``, ``mean_value_pose``."""
    fail = (None, math.pi)
    if form.distance_form or not prior <= 1.0:
        return fail
    try:
        c = np.linalg.inv(form.jacobian(x))
    except np.linalg.LinAlgError:
        return fail
    if not np.isfinite(c).all():
        return fail
    xp, cp = _point(x), _point(c)
    delta = Interval._raw(rd.down(existence.lo - x), rd.up(existence.hi - x))  # x* - x
    dm_, dr_ = delta.reshape(3, 3).midrad()
    q_lo, q_hi = rd.matmul_bounds(form.coef, dm_, dr_)
    quad = Interval._raw(q_lo, q_hi).sqr().sum(axis=-1)  # q(x* - x), each in [0, quad.hi]
    d = rhs - form.offsets_enclosure(xp).sqr().sum(axis=-1)
    s = Interval._raw(rd.down(d.lo - quad.hi), d.hi)  # (9,)
    spread = (_point(np.eye(9)) - cp @ form.jacobian_enclosure(xp)).mag()
    e_mag = rd.upper_bound(rd.mul_up(spread, delta.mag()[None, :]), axis=-1)  # |e| (9,)
    rq = rotation_enclosure(q)
    tol = np.asarray(form.robot.platform_tolerance, dtype=float)[list(form.refs)]
    ref = Interval._raw(rd.down(form.ref_points - tol), rd.up(form.ref_points + tol))  # the true reference points
    u, v, u1 = matvec(rq, ref[1] - ref[0]), matvec(rq, ref[2] - ref[0]), matvec(rq, ref[0])
    a = stack([_cross_matrix(u), _cross_matrix(v)]).reshape(6, 3)
    pinv = np.linalg.pinv(a.mid())
    pp = _point(pinv)
    dn = float(_norm_up((pp @ a - _point(np.eye(3))).mag()))
    uv = stack([u, v]).reshape(6)
    kterm = rd.up1(float(_norm_up(np.abs(pinv))) * float(_norm_up(uv.mag())))
    if not dn < 1.0:
        return fail
    pl = pp @ _point(_EDGES)  # (3, 9)
    lx = stack([xp[3:6] - xp[0:3], xp[6:9] - xp[0:3]]).reshape(6)  # L x, each difference rounded outward
    c0 = matvec(pp, lx - uv)
    m = _right_point(pl, c)  # P L C (3, 9)
    pe = rd.upper_bound(rd.mul_up(pl.mag(), e_mag[None, :]), axis=-1)  # |P L e| (3,)
    sm, sr = s.midrad()
    fixed = c0 + matvec(m[:, :_LEGS], _point(sm[:_LEGS])) + matvec(m[:, _LEGS:], s[_LEGS:])
    col = m[:, :_LEGS] * _point(sr[:_LEGS])  # (3, 6): each reading's column times its radius
    # P (u - u~, v - v~) at vertex v is fm + sum_j sign_vj cm_j within rad: the midpoints' float sum of 7
    # terms is within (2n + 2) u of their absolute sum (Lemma 2), one bound for all 64 vertices
    fm, fr = Interval._raw(rd.down(fixed.lo - pe), rd.up(fixed.hi + pe)).midrad()
    cm, cr = col.midrad()
    terms = np.column_stack([np.abs(fm), np.abs(cm)])  # (3, 7)
    rad = rd.up(rd.upper_bound(np.column_stack([fr, cr]), axis=-1) + rd.up(rd.upper_bound(terms, axis=-1) * _SUM7))
    ym = fm[None, :] + _SIGNS @ cm.T  # (64, 3)
    a_up = rd.up(np.abs(ym) + rad[None, :])
    z = float(rd.up(np.sqrt(np.max(rd.upper_bound(rd.mul_up(a_up, a_up), axis=-1)))))
    bound, sin_t = prior, math.inf
    for _ in range(3):  # each bound is a prior for the next
        sig = rd.up1(rd.up1(z + rd.up1(kterm * rd.up1(bound * bound / 2.0))) / rd.down1(1.0 - dn))
        if not sig < 0.5:
            return fail
        sin_t = min(sin_t, sig)
        bound = min(bound, float(rd.up1(sig / rd.down1(math.sqrt(rd.down1(1.0 - rd.up1(sig * sig)))))))
    # the position: p = (x_1 - u1~) + [u1~]_x c0 + G (C s + e) + [u1~]_x eps - h,  G = E_1 + [u1~]_x P L
    ux = Interval._raw(-_cross_matrix(u1).hi, -_cross_matrix(u1).lo, True)  # [u1~]_x
    g = _point(_FIRST) + ux @ pl  # (3, 9)
    base = (xp[0:3] - u1) + matvec(ux, c0)
    lin = matvec(_right_point(g, c), s)
    u1n = float(_norm_up(u1.mag()))
    half = rd.up1(bound * bound / 2.0)  # 1 - cos t
    eps = rd.up1(rd.up1(dn * sin_t) + rd.up1(kterm * half))
    small = rd.up(rd.upper_bound(rd.mul_up(g.mag(), e_mag[None, :]), axis=-1) + rd.up1(u1n * rd.up1(eps + half)))
    pos = base + lin
    return Interval._raw(rd.down(pos.lo - small), rd.up(pos.hi + small)), float(min(bound, math.pi))


class Ball(enum.IntEnum):
    """Where a box of poses lies against the ball (:func:`ball_relation`)."""

    INSIDE = 0  #: every pose of the box is in the ball
    OUTSIDE = 1  #: no pose of the box is in the ball
    BOUNDARY = 2  #: not decided: the box may straddle the ball's boundary


def ball_relation(form: Formulation, solution: Solution, center: Pose, linear_radius: float,
                  angular_radius: float) -> Ball:
    """Where a certified solution's poses lie against the ball of certify:
    position within ``linear_radius`` of the centre's (Euclidean), rotation
    within ``angular_radius`` of its (the angle of ``R_c^T R``). The ball's
    box (:meth:`Formulation.x_box_of_pose`), where the search runs, holds
    more than the ball: a verdict about the ball needs this test on each
    solution.

    The solution's poses are those its published enclosures allow: the
    position in ``position_bounds``, the rotation within
    ``orientation_bound`` of the estimate ``q``. So, with ``theta_c`` the
    angle between the centre and ``q`` (the triangle inequality of the
    rotation angle), every pose is in the ball when the box's farthest point
    is within ``linear_radius`` and ``theta_c <= angular_radius -
    orientation_bound``, and none is when the box's nearest point is beyond
    it or ``theta_c > angular_radius + orientation_bound``. ``theta_c`` is
    compared through ``||R_c - R_q||_F^2 / 8 = sin^2(theta_c / 2)``
    (increasing on ``[0, pi]``; ``sin^2(a / 2) = (1 - cos a) / 2`` by the
    rigorous :func:`~gough_dk_ros.kinematics.cos_enclosure`), every bound
    rounded outward (Lemmas 1, 2). Compiled when the extension is built
    (``native/csrc/fastpath.c``, ``ball_relation``)."""
    ext = native.extension()
    b = np.asarray(solution.position_bounds, dtype=float)
    if ext is not None:
        return Ball(ext.ball_relation(
            native.constants(form), np.ascontiguousarray(b[:, 0]), np.ascontiguousarray(b[:, 1]),
            np.ascontiguousarray(solution.pose.orientation, dtype=float), float(solution.orientation_bound),
            np.ascontiguousarray(center.position, dtype=float), np.ascontiguousarray(center.orientation, dtype=float),
            float(linear_radius), float(angular_radius)))
    return _ball_relation_numpy(b, solution.pose.orientation, float(solution.orientation_bound), center,
                                float(linear_radius), float(angular_radius))


def _half_angle_sin2(x: float) -> tuple[float, float]:
    """``sin^2(x / 2) = (1 - cos x) / 2`` enclosed, for ``0 <= x <= pi``."""
    c = cos_enclosure(x)
    return rd.down1(rd.down1(1.0 - float(c.hi)) / 2.0), rd.up1(rd.up1(1.0 - float(c.lo)) / 2.0)


def _ball_relation_numpy(bounds: np.ndarray, q: np.ndarray, ob: float, center: Pose, lin: float, ang: float) -> Ball:
    """:func:`ball_relation` in numpy, on the position bounds (3, 2), the
    estimate's quaternion and the orientation bound."""
    c = np.asarray(center.position, dtype=float)
    d = Interval._raw(rd.down(bounds[:, 0] - c), rd.up(bounds[:, 1] - c))  # {p - c} (Lemma 1)
    far, near = d.mag(), d.mig()
    far2 = float(rd.upper_bound(rd.mul_up(far, far)))
    near2 = float(rd.sum_bounds(rd.mul_down(near, near), rd.mul_down(near, near))[0])
    r = (rotation_enclosure(center.orientation) - rotation_enclosure(q)).reshape(9)  # R_c - R_q
    mig, mag = r.mig(), r.mag()
    s2_lo = rd.down1(float(rd.sum_bounds(rd.mul_down(mig, mig), rd.mul_down(mig, mig))[0]) / 8.0)
    s2_hi = rd.up1(float(rd.upper_bound(rd.mul_up(mag, mag))) / 8.0)  # sin^2(theta_c / 2)
    within, beyond = rd.down1(ang - ob), rd.up1(ang + ob)
    # inside first (the tracker's usual case, one cosine); inside and outside exclude each other
    if far2 <= rd.mul_down(lin, lin) and within >= 0.0 and s2_hi <= _half_angle_sin2(within)[0]:
        return Ball.INSIDE
    if near2 > rd.mul_up(lin, lin) or (beyond < math.pi and s2_lo > _half_angle_sin2(beyond)[1]):
        return Ball.OUTSIDE
    return Ball.BOUNDARY


def certify_fast_path(
    form: Formulation,
    readings: np.ndarray,
    errors: np.ndarray,
    center: Pose,
    linear_radius: float,
    angular_radius: float,
    krawczyk_steps: int,
) -> FastPath:
    """Steps 1–5 of the module docstring on validated inputs (6 finite
    readings with ``reading + offset > 0``, 6 finite half-widths >= 0, a
    normalised centre, finite radii >= 0). Raises :class:`InputError` when a
    length exceeds the model's bound (:meth:`Formulation.rhs`)."""
    rhs = form.rhs(readings, errors)
    leg = leg_out_of_range(form.robot, readings, errors)
    if leg >= 0:
        return FastPath(Decision.LEG_RANGE, rhs, None, None, leg=leg)
    box = form.x_box_of_pose(center, linear_radius, angular_radius)
    x, ok = newton(form, rhs.mid(), form.pose_to_x(center))
    f = None
    if ok:
        f = found_from_analysis(analyse(form, rhs, x, krawczyk_steps=krawczyk_steps))
        if f is not None and f.regions and box.subset(f.regions[0]).all():
            # the ball's box lies in the uniqueness cube: f is the ball's only candidate
            if f.existence.intersect(box).is_empty().any():
                return FastPath(Decision.OUTSIDE, rhs, box, f)
            sol = solution_of(form, f, rhs)
            where = ball_relation(form, sol, center, linear_radius, angular_radius)
            if where is Ball.INSIDE:
                return FastPath(Decision.UNIQUE, rhs, box, f, sol)
            return FastPath(Decision.OUTSIDE if where is Ball.OUTSIDE else Decision.BOUNDARY, rhs, box, f)
    return FastPath(Decision.SEARCH, rhs, box, f)
