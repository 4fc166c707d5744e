"""Certify with a calibrated robot: the leg geometry as affine sets.

A calibration (:mod:`gough_dk_ros.calibration.leg_sets`) proves that leg
``e``'s parameters ``(A_e, b_e, l_e)`` are ``x0_e + T_e c`` with ``c`` in a
box ``𝐂_e``. Read as boxes, a base height and an offset that the data fix
only together widen every length by both; read as the set, they widen it by
their combined effect only. :meth:`~gough_dk_ros.solver.DKSolver.certify`
uses the set in three steps.

**1. The nominal robot and the widening.** The *centre robot* has the
centres ``x0_e`` as exact geometry (their platform points lie in one plane
by construction). Write ``ψ_c(x) = |B_e(x, c) - A_e(c)| - l_e(c)`` for leg
``e``'s length minus offset at the pose whose centre-robot reference points
are ``x``, with the true platform point ``B_e = p + R b_e(c)``. By the mean
value theorem in ``c``,

    ψ_c(x) - ψ_0(x) = ∇_c ψ(x, ξ) c,   ∇_c ψ = u·(R T_b - T_a) - T_l,

``u`` the unit leg vector, ``ξ`` between 0 and ``c``. Over a box ``𝐗`` of
poses (:func:`widening`), ``|ψ_c - ψ_0| <= W_e = mag(∇_c ψ(𝐗, hull(0, 𝐂)) ·
𝐂)``. The true lengths solve ``ψ_c = L``, so the centre robot's lengths lie
within ``W_e`` of them: every true solution in ``𝐗`` is a solution of the
centre robot with each sensor error widened by ``W_e`` (the centre robot's
own model residual, for the planar platform, is in its right-hand sides).
That is an exact-geometry problem: the compiled path decides it, and its
``none`` and its enclosures hold for the true robot.

**2. One pose of the true robot** (:func:`prove_true_solution`). In pose
coordinates ``y = (p, ω)``, the pose ``(p, exp([ω]×) R0)``, the true system
is ``f_e(y) = |p + R b_e(c) - A_e(c)|² - (r_e + l_e(c))² = 0`` for fixed
geometry ``c`` and readings ``r``. Its Jacobian ``[2 v_e, -2 J_lᵀ((p - A_e)
× R b_e)]`` (``J_l`` the left Jacobian of ``exp``), enclosed over the box
``𝐘`` and over every geometry in the sets, holds the Jacobian of every such
system; its value at the midpoint is the centred form in ``c``. So when
Krawczyk's operator ``K`` lies in the interior of ``𝐘``, each geometry and
each length vector has exactly one pose in ``𝐘`` (Neumaier, Th. 5.1.8), and
it lies in ``K``. ``exp`` and ``J_l`` are enclosed by the alternating
series of their coefficients (``θ < 0.5``). ``𝐘`` holds the centre robot's
enclosure with room to spare, and every true pose in the ball is in that
enclosure (step 1), so the ball has exactly one; ``K`` must then lie in the
ball, or the answer is undecided. :data:`TIGHTEN_STEPS` more steps, each on
the last operator's box (which holds the pose), narrow the enclosure.

**3. When the centre robot does not decide** (:func:`prove_in_ball`): the
same test on a small box around a Newton estimate, grown by ε-inflation,
and a Jacobian over the ball's own box proved regular (a Perron vector of
``|I - C J|``), which makes ``f`` one-to-one on it. Every step is rounded
outward.

When the extension runs, :func:`widening`, :func:`_true_system` and the
Krawczyk step run compiled (``native/csrc/calibrated.c``); the numpy
functions here are their reference (``test/test_kernel.py`` compares them).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from . import native
from . import rounding as rd
from .interval import Interval, matmul, matvec, stack
from .kinematics import _cross, rotation_enclosure
from .robot.leg_sets import LegSet
from .robot.model import _plane_distances


class Deadline(Exception):
    """The budget cannot hold the next step of a proof: nothing was proved
    for lack of time (a timed-out undecided, not a structural one)."""


_STEP_S = [1e-3]
"""A running estimate (s) of one Krawczyk step of the true system, so that
a step that would end past the deadline is not started."""


def _before_step(deadline: float) -> None:
    """Raise :class:`Deadline` when one more step would end past ``deadline``."""
    if time.perf_counter() + _STEP_S[0] > deadline:
        raise Deadline


def _timed(fn, *args):
    """``fn(*args)``, and the step-time estimate updated with its duration."""
    t = time.perf_counter()
    out = fn(*args)
    _STEP_S[0] = 0.7 * _STEP_S[0] + 0.3 * (time.perf_counter() - t)
    return out


TIGHTEN_STEPS = 1
"""Krawczyk steps after the proof, each on the last operator's box (which
holds the pose): with one, the enclosures come down from 1.9-2.7 to 1.4-2.1
times the linearised worst case of the sets and the sensor errors, at about
1 ms more; three give 1.2-1.75 (module docstring, step 2)."""

__all__ = ["Deadline", "ball_widening", "centre_robot", "widening", "prove_in_ball", "prove_true_solution",
           "tolerance_sets", "true_pose_unique"]


def centre_robot(robot):
    """The robot with each leg set's centre as exact geometry (no
    tolerances, no sets); its platform points lie in their plane."""
    sets = robot.leg_sets
    x0 = np.array([s.centre for s in sets])
    plat = x0[:, 3:6]
    planarity = max(robot.planarity_tolerance, rd.up1(float(np.max(_plane_distances(plat))) * 2.0 + 1e-15))
    return replace(robot, name=f"{robot.name}_centre", base_points=x0[:, 0:3], platform_points=plat,
                   leg_offsets=x0[:, 6], base_tolerance=np.zeros((6, 3)), platform_tolerance=np.zeros((6, 3)),
                   leg_offset_tolerance=np.zeros(6), planarity_tolerance=planarity, leg_sets=None)


class _Sets:
    """Leg sets outside a robot file: what :func:`_sets` reads (``leg_sets``)
    and where it caches."""

    def __init__(self, leg_sets: tuple):
        self.leg_sets = leg_sets


def tolerance_sets(robot) -> _Sets | None:
    """The robot's tolerance boxes as leg sets (identity basis, coefficients
    ``±`` the base, platform and offset tolerances), in the form
    :func:`true_pose_unique` reads. A 3-2-1 robot's shared platform points
    get one set per leg, a superset of its geometries, so what is proved
    over it holds for them. None for a platform given by interval
    distances: its legs attach to the unknown true points, and nothing
    pose-dependent is moved into the lengths."""
    if getattr(robot, "platform_distances", None) is not None:
        return None
    tol = np.column_stack([robot.base_tolerance, robot.platform_tolerance, robot.leg_offset_tolerance])
    return _Sets(tuple(LegSet(np.concatenate([robot.base_points[e], robot.platform_points[e], [robot.leg_offsets[e]]]),
                              np.eye(7), np.column_stack([-tol[e], tol[e]])) for e in range(6)))


def true_pose_unique(robot, readings: np.ndarray, errors: np.ndarray, solution, constants=None) -> bool:
    """The true robot has at most one pose in ``solution``'s enclosure, for
    every geometry in ``robot``'s leg sets and every length in the error box:
    the Jacobian of the true system (:func:`_true_system`) over the pose box
    (the position bounds; rotations within the orientation bound of the
    estimate, ``exp([ω]×) R(q)`` with ``ω ∈ [-θ, θ]³``) is regular
    (:func:`_regular`), so the system is one-to-one there.

    What this adds to a verdict proved in reference-point coordinates: there
    the platform tolerances and the model residual (a pose-dependent
    difference between the true platform point and its affine model) are
    moved into the leg lengths, which proves exactly one solution for each
    length vector in the widened box, and so at least one true pose (a
    fixed point), but not that two true poses cannot answer two such length
    vectors. Every true pose of that region lies in the solution's
    enclosure, so this test on the enclosure closes the argument.
    Compiled (``ls_unique``) when ``constants`` (the kernel's, of the robot's
    formulation) are given and the extension runs."""
    ext = native.extension()
    pb = solution.position_bounds
    theta = float(solution.orientation_bound)
    q = solution.pose.orientation
    if ext is not None and constants is not None:
        inputs = np.empty(23)
        inputs[0:4], inputs[4:7], inputs[7:10], inputs[10] = q, pb[:, 0], pb[:, 1], theta
        inputs[11:17], inputs[17:23] = readings, errors
        return ext.leg_sets_unique(constants, _packed_sets(robot), inputs)
    e = np.asarray(errors, float)
    w = Interval._raw(np.full(3, -theta), np.full(3, theta))
    if not (theta >= 0.0 and float(w.sqr().sum().hi) < 0.25):
        return False
    with np.errstate(all="ignore"):
        _, jac = _true_system_numpy(robot, rotation_enclosure(q), Interval._raw(pb[:, 0].copy(), pb[:, 1].copy()), w,
                                    readings, e, point=False)
        return np.isfinite(jac.lo).all() and np.isfinite(jac.hi).all() and _regular(jac)


def _swap(a: Interval) -> Interval:
    """The transpose of the last two axes."""
    return Interval._raw(a.lo.swapaxes(-1, -2), a.hi.swapaxes(-1, -2), a.ne)


def _sets(robot):
    """The six leg sets as stacked intervals: ``(x0, T_a, T_b, T_l, 𝐂, x)``
    with ``x0`` (6, 7) the centres, ``T_*`` (6, 3, 7), (6, 3, 7), (6, 7),
    ``𝐂`` (6, 7) and ``x`` (6, 7) the parameters over ``hull(0, 𝐂)``.
    Cached on the robot (read-only; hashing it for a cache key would cost
    more than the lookup saves on the per-sample path)."""
    cached = robot.__dict__.get("_leg_set_terms")
    if cached is not None:
        return cached
    x0 = Interval(np.array([s.centre for s in robot.leg_sets]))
    t = Interval(np.array([s.basis for s in robot.leg_sets]))
    c = Interval(np.array([s.coefficients[:, 0] for s in robot.leg_sets]), np.array([s.coefficients[:, 1] for s in robot.leg_sets]))
    xi = Interval._raw(np.minimum(c.lo, 0.0), np.maximum(c.hi, 0.0))
    return robot.__dict__.setdefault("_leg_set_terms", (x0, t[:, 0:3], t[:, 3:6], t[:, 6], c, x0 + matvec(t, xi)))


def _packed_sets(robot) -> np.ndarray:
    """:func:`_sets` as the compiled twin reads them (``native/csrc/calibrated.h``,
    ``LS_*``): per leg the centre, the basis rows of A, b and l, the
    coefficient box and the parameters' box. Cached on the robot."""
    cached = robot.__dict__.get("_leg_set_packed")
    if cached is not None:
        return cached
    x0, ta, tb, tl, c, x = _sets(robot)
    packed = np.ascontiguousarray(np.concatenate([a.ravel() for a in (
        x0.lo, ta.lo, tb.lo, tl.lo, c.lo, c.hi, x.lo, x.hi)]), dtype=float)
    return robot.__dict__.setdefault("_leg_set_packed", packed)


def _flat(*arrays) -> np.ndarray:
    return np.ascontiguousarray(np.concatenate([np.ravel(a) for a in arrays]), dtype=float)


def widening(robot, rot: Interval, base: Interval) -> np.ndarray:
    """``W`` (6,): a bound of ``|ψ_c - ψ_0|`` over a set of poses and every
    geometry in the sets (module docstring, step 1), where the true platform
    point of leg ``e`` is ``base[e] + R b_e(c)`` with ``R`` in ``rot`` (3, 3)
    and ``base`` (6, 3) (the position, for a ball of rigid poses). inf where
    it cannot be bounded. Compiled when the extension runs
    (``native/csrc/calibrated.c``, ``ls_widening``)."""
    ext = native.extension()
    if ext is not None:
        w = np.empty(6)
        ext.leg_sets_widening(_packed_sets(robot), _flat(rot.lo, rot.hi, base.lo, base.hi), w)
        return w
    return _widening_numpy(robot, rot, base)


def _widening_numpy(robot, rot: Interval, base: Interval) -> np.ndarray:
    """:func:`widening`, the numpy reference."""
    _, ta, tb, tl, c, x = _sets(robot)
    v = base + matvec(rot, x[:, 3:6]) - x[:, 0:3]  # (6, 3)
    m = matmul(rot, tb) - ta  # (6, 3, 7): ∂(B - A)/∂c
    g = _unit_dot(v, m) - tl  # (6, 7) ∇_c ψ
    out = rd.up((g * c).sum(-1).mag())
    return np.where(np.isfinite(out), out, np.inf)


def _unit_dot(v: Interval, m: Interval) -> Interval:
    """``(v / |v|) · m_j`` (6, 7) over the boxes ``v`` (6, 3) and ``m`` (6,
    3, 7), without the loss of ``v / |v|`` on a box: with a float ``n`` near
    ``v``'s direction and ``m_j = μ_j n + m⊥_j`` (any float ``μ_j``),

        (v · m_j) / |v| = μ_j (|n| - |v × n|² / (|v| (|v| |n| + v · n))) + (v · m⊥_j) / |v|

    (Lagrange's identity ``|v|²|n|² - (v·n)² = |v × n|²``): the first term's
    width is second order in the spread of directions. Intersected with the
    plain evaluation; both hold every value."""
    norm_v = v.norm()  # (6,)
    plain = matvec(_swap(m), v / norm_v[:, None])
    n = v.mid()
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    if not np.isfinite(n).all():
        return plain
    ni = Interval(n)
    norm_n = ni.norm()
    den = norm_v * (norm_v * norm_n + (v * ni).sum())
    if not (den.lo > 0).all():
        return plain
    cos_term = norm_n - _cross(v, ni).sqr().sum() / den  # (6,)
    mu = np.einsum("eij,ei->ej", m.mid(), n)  # (6, 7) floats
    perp = m - ni[:, :, None] * Interval(mu)[:, None, :]
    return (Interval(mu) * cos_term[:, None] + matvec(_swap(perp), v) / norm_v[:, None]).intersect(plain)


def ball_widening(robot, center, lin: float, ang: float) -> np.ndarray:
    """:func:`widening` over the ball: positions within ``lin`` of the
    centre's (a box), rotations within ``ang`` of its (``|R - R_c|`` entries
    at most ``2 sin(ang / 2) <= ang``)."""
    rc = rotation_enclosure(center.orientation)
    rot = Interval._raw(rd.down(rc.lo - ang), rd.up(rc.hi + ang))
    pos = Interval._raw(rd.down(center.position - lin), rd.up(center.position + lin))
    return widening(robot, rot, stack([pos] * 6))


def _skew(w: Interval) -> Interval:
    """``[w]×`` (3, 3) of a box ``w`` (3,)."""
    z = w[0] * 0.0
    return stack([stack([z, -w[2], w[1]]), stack([w[2], z, -w[0]]), stack([-w[1], w[0], z])])


def _series(theta2: float, lead: float, second: float) -> Interval:
    """``[lead - second θ², lead]`` enclosed: an alternating series with
    decreasing terms (θ² <= 1), as ``sin θ / θ = 1 - θ²/6 + …``. ``lead`` and
    ``second`` are the float nearest to a rational (``1/6``): each bound is
    taken one rounding outward."""
    lo = rd.down1(rd.down1(lead) - rd.mul_up(rd.up1(second), theta2))
    return Interval._raw(np.array(lo), np.array(rd.up1(lead)))


def _rotation_terms(w: Interval) -> tuple[Interval, Interval]:
    """Enclosures of ``exp([ω]×)`` and of its left Jacobian ``J_l(ω)`` (with
    ``d(exp([ω]×) z)/dω = -[exp([ω]×) z]× J_l(ω)``) over the box ``w``:
    ``exp = I + (sin θ/θ) S + ((1 - cos θ)/θ²) S²``, ``J_l = I + ((1 - cos
    θ)/θ²) S + ((θ - sin θ)/θ³) S²``, ``S = [ω]×``, ``θ = |ω|``."""
    t2 = float(rd.up1(float(w.sqr().sum().hi)))
    s = _skew(w)
    s2 = matmul(s, s)
    eye = Interval(np.eye(3))
    a1, a2, b2 = _series(t2, 1.0, 1.0 / 6.0), _series(t2, 0.5, 1.0 / 24.0), _series(t2, 1.0 / 6.0, 1.0 / 120.0)
    return eye + s * a1 + s2 * a2, eye + s * a2 + s2 * b2


def _system_inputs(rot0: Interval, y: Interval, readings, errors) -> np.ndarray:
    """The compiled calls' inputs (``native/csrc/module.c``, ``LS_*``)."""
    return _flat(rot0.lo, rot0.hi, y.lo, y.hi, readings, errors)


def _true_system(robot, rot0: Interval, p: Interval, w: Interval, readings: np.ndarray, errors: np.ndarray,
                 point: bool) -> tuple[Interval, Interval]:
    """``f`` (6,) and its Jacobian (6, 6) in ``y = (p, ω)`` for the pose
    ``(p, exp([ω]×) R0)``, over every geometry in the sets and every length
    in the error box: ``f_e = |v_e|² - (r_e + l_e(c))²``, ``v_e = p + R b_e(c)
    - A_e(c)``, ``∂f_e/∂p = 2 v_e``, ``∂f_e/∂ω = -2 ((p - A_e) × R b_e)ᵀ J_l``.
    ``point``: ``(p, ω)`` is a point; ``f`` is then the centred form in ``c``
    (``∇_c f = 2 v·(R T_b - T_a) - 2 (r + l) T_l``). Compiled when the
    extension runs (``native/csrc/calibrated.c``, ``ls_true_system``)."""
    ext = native.extension()
    if ext is None:
        return _true_system_numpy(robot, rot0, p, w, readings, errors, point)
    y = Interval._raw(np.concatenate([p.lo, w.lo]), np.concatenate([p.hi, w.hi]))
    out = np.empty(84)
    ext.leg_sets_system(_packed_sets(robot), _system_inputs(rot0, y, readings, errors), bool(point), out)
    return Interval._raw(out[0:6], out[6:12]), Interval._raw(out[12:48].reshape(6, 6), out[48:84].reshape(6, 6))


def _true_system_numpy(robot, rot0: Interval, p: Interval, w: Interval, readings: np.ndarray, errors: np.ndarray,
                       point: bool) -> tuple[Interval, Interval]:
    """:func:`_true_system`, the numpy reference."""
    x0, ta, tb, tl, c, x = _sets(robot)
    ex, jl = _rotation_terms(w)
    rot = matmul(ex, rot0)
    length = Interval._raw(rd.down(readings - errors), rd.up(readings + errors))
    rb = matvec(rot, x[:, 3:6])  # (6, 3)
    v = p + rb - x[:, 0:3]
    rho = length + x[:, 6]
    dw = matvec(jl.T, _cross(p - x[:, 0:3], rb)) * -2.0
    jac = Interval._raw(np.concatenate([(v * 2.0).lo, dw.lo], -1), np.concatenate([(v * 2.0).hi, dw.hi], -1))
    if point:
        v0 = p + matvec(rot, x0[:, 3:6]) - x0[:, 0:3]
        grad = matvec(_swap(matmul(rot, tb) - ta), v) * 2.0 - tl * (rho * 2.0)[:, None]
        f = v0.sqr().sum() - (length + x0[:, 6]).sqr() + (grad * c).sum()
    else:
        f = v.sqr().sum() - rho.sqr()
    return f, jac


def prove_true_solution(robot, readings: np.ndarray, errors: np.ndarray, pose0, p: Interval, w: Interval,
                        deadline: float = math.inf, shrink: int = 12, inflate: int = 6,
                        tighten: int = TIGHTEN_STEPS) -> tuple[Interval, Interval] | None:
    """Prove that the pose box ``(p, ω)`` (3,) + (3,) around ``pose0``'s
    rotation (the pose ``(p, exp([ω]×) R0)``) holds exactly one pose of the
    true robot, for every geometry in the leg sets and every length in the
    error box (module docstring, step 2). Returns an enclosure ``(p, ω)`` of
    that pose, or None when not proved; raises :class:`Deadline` when the
    next step would end past ``deadline``.

    Krawczyk's operator ``K = y~ - C f(y~) + (I - C J(𝐘))(𝐘 - y~)``: every
    zero in ``𝐘`` lies in ``K``, and ``K ⊂ int 𝐘`` proves one zero and only
    one in ``𝐘``, for each geometry and lengths (Neumaier, *Interval methods
    for systems of equations*, Th. 5.1.8; ``J(𝐘)`` holds the Jacobians of
    every such system). First ``𝐘 <- K ∩ 𝐘`` (which keeps every zero of the
    given box), then, if that stalls, ε-inflation ``𝐘 <- hull(𝐘, K ± 10 %)``
    (which still holds the given box's zeros)."""
    rot0 = rotation_enclosure(pose0.orientation)
    e = np.asarray(errors, float)
    box = Interval._raw(np.concatenate([p.lo, w.lo]), np.concatenate([p.hi, w.hi]))
    ext = native.extension()
    krawczyk = lambda y: _krawczyk(ext, robot, rot0, y, readings, e)  # noqa: E731

    with np.errstate(all="ignore"):
        for phase, steps in (("shrink", shrink), ("inflate", inflate)):
            for _ in range(steps):
                _before_step(deadline)
                k = _timed(krawczyk, box)
                if k is None:
                    return None
                if bool(k.interior(box).all()):
                    for _ in range(tighten):  # the one zero lies in K, and every zero of K in K(K): narrower
                        if time.perf_counter() + _STEP_S[0] > deadline:
                            break  # a step that would end past the deadline is not started
                        k2 = _timed(krawczyk, k)
                        if k2 is None:
                            break
                        k = k2.intersect(k)
                    return k[0:3], k[3:6]
                if phase == "shrink":
                    new = k.intersect(box)
                    if new.is_empty().any():
                        return None  # no true pose in the box
                    if (new.rad() > 0.98 * box.rad()).all():
                        box = new
                        break  # stalled
                    box = new
                else:
                    grow = rd.up(rd.mul_up(0.1, k.rad()) + 1e-15)
                    box = box.hull(Interval._raw(rd.down(k.lo - grow), rd.up(k.hi + grow)))
    return None


def _krawczyk(ext, robot, rot0: Interval, y: Interval, readings: np.ndarray, errors: np.ndarray) -> Interval | None:
    """Krawczyk's operator of the true system over the box ``y`` (6,)
    (:func:`prove_true_solution`), or None when ``|ω|²`` may reach 0.25,
    on a non-finite intermediate or a singular ``mid(J)``. Compiled when
    ``ext`` is the extension (``native/csrc/calibrated.c``, ``ls_krawczyk``)."""
    if ext is None:
        return _krawczyk_numpy(robot, rot0, y, readings, errors)
    k = np.empty(12)
    if not ext.leg_sets_krawczyk(_packed_sets(robot), _system_inputs(rot0, y, readings, errors), k):
        return None
    return Interval._raw(k[:6], k[6:])


def _krawczyk_numpy(robot, rot0: Interval, y: Interval, readings: np.ndarray, errors: np.ndarray) -> Interval | None:
    """:func:`_krawczyk`, the numpy reference: ``K = y~ - C f(y~) + (I - C
    J(𝐘))(𝐘 - y~)`` with ``C`` a float inverse of ``mid(J(𝐘))``."""
    if not float(y[3:6].sqr().sum().hi) < 0.25:
        return None  # the series bounds need θ <= 1; the balls here are far smaller
    _, jac = _true_system_numpy(robot, rot0, y[0:3], y[3:6], readings, errors, point=False)
    yt = y.mid()
    ft, _ = _true_system_numpy(robot, rot0, Interval(yt[0:3]), Interval(yt[3:6]), readings, errors, point=True)
    if not (np.isfinite(jac.lo).all() and np.isfinite(jac.hi).all() and np.isfinite(ft.lo).all() and np.isfinite(ft.hi).all()):
        return None
    c = _preconditioner(jac)
    if c is None:
        return None
    cp = Interval(c)
    return Interval(yt) - matvec(cp, ft) + matvec(Interval(np.eye(6)) - matmul(cp, jac), y - Interval(yt))


def _preconditioner(jac: Interval) -> np.ndarray | None:
    """A float inverse of ``mid(jac)``, or None when it has none (any float
    matrix serves Krawczyk and the Perron test; only their checks are rigorous)."""
    try:
        c = np.linalg.inv(jac.mid())
    except np.linalg.LinAlgError:
        return None
    return c if np.isfinite(c).all() else None


def _regular(jac: Interval) -> bool:
    """Every matrix in ``jac`` is nonsingular: with ``C = mid(jac)^-1`` and
    ``A >= |I - C jac|``, a vector ``z > 0`` with ``A z < z`` proves
    ``ρ(A) < 1`` (Perron-Frobenius), so ``C M = I - (I - C M)`` is regular
    for every ``M`` in ``jac`` (Neumaier, Th. 4.1.3)."""
    c = _preconditioner(jac)
    if c is None:
        return False
    n = jac.shape[0]
    a = (Interval(np.eye(n)) - matmul(Interval._raw(c, c, True), jac)).mag()  # a point C: Lemma 3
    if not np.isfinite(a).all():
        return False
    z = np.ones(n)
    for _ in range(30):  # towards the Perron vector (a float guess; the test below is rigorous)
        z = a @ z + 1e-6 * z.max()
        z = z / z.max()
    az = rd.upper_bound(rd.mul_up(a, z[None, :]), axis=1)
    return bool((az < z).all())


def _newton(robot, rot0: Interval, readings: np.ndarray, errors: np.ndarray, y: np.ndarray,
            deadline: float = math.inf) -> np.ndarray:
    """Float Newton steps on the true system at its midpoints (an estimate
    only), until the deadline."""
    for _ in range(6):
        if time.perf_counter() > deadline:
            break
        f, j = _true_system(robot, rot0, Interval(y[0:3]), Interval(y[3:6]), readings, errors, point=False)
        try:
            y = y - np.linalg.solve(j.mid(), f.mid())
        except np.linalg.LinAlgError:
            break
    return y


def prove_in_ball(robot, readings: np.ndarray, errors: np.ndarray, center, lin: float, ang: float,
                  deadline: float = math.inf) -> tuple[Interval, Interval] | None:
    """Exactly one true pose in the ball, for every geometry in the sets and
    length in the error box: one zero in a small box around a Newton
    estimate (ε-inflation of :func:`prove_true_solution`), and a regular
    Jacobian over the ball's box ``(p ± lin, ω ∈ [-ang, ang]³)`` (so ``f``
    is one-to-one there: ``f(y1) - f(y2) = J~ (y1 - y2)`` with ``J~`` in the
    box's Jacobian, which is convex). Returns the zero's enclosure ``(p,
    ω)`` around ``center``'s rotation, or None; the caller checks that it
    lies in the ball; raises :class:`Deadline` as :func:`prove_true_solution`."""
    if not ang < 0.5:
        return None
    rot0 = rotation_enclosure(center.orientation)
    e = np.asarray(errors, float)
    with np.errstate(all="ignore"):
        pos = Interval._raw(rd.down(center.position - lin), rd.up(center.position + lin))
        w = Interval._raw(np.full(3, -ang), np.full(3, ang))
        _before_step(deadline)
        _, jac = _true_system(robot, rot0, pos, w, readings, e, point=False)
        if not _regular(jac):
            return None
        _before_step(deadline)
        y = _newton(robot, rot0, readings, e, np.concatenate([center.position, np.zeros(3)]), deadline)
        if not np.isfinite(y).all():
            return None
        r = np.full(6, 1e-9)
        start = Interval._raw(rd.down(y - r), rd.up(y + r))
        got = prove_true_solution(robot, readings, e, center, start[0:3], start[3:6], deadline, shrink=0, inflate=12)
    if got is None or not (got[0].subset(pos).all() and got[1].subset(w).all()):
        return None
    return got
