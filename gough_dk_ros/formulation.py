"""The 9-variable B-point formulation of the direct kinematics.

Merlet, *Interval analysis for certified numerical solution of problems in
robotics*, §4.2.1, eq. (3)–(5). The unknowns are the base-frame coordinates
of three platform points, the *reference points*:
``x = (B_r1, B_r2, B_r3)`` (9 values, point-major). Every platform point is
an affine combination of them, ``B_i = sum_k alpha_ik B_rk`` (eq. 3, valid
because the platform is planar), so each of the nine equations has one form:

    || sum_k c_ek B_rk - a_e ||^2 = rhs_e,        e = 0 .. 8

- legs ``e = 0..5``: ``c_e = alpha_e``, ``a_e = A_e``, ``rhs_e = rho_e^2``
  (eq. 4);
- rigid distances ``e = 6, 7, 8`` for the pairs (1,2), (1,3), (2,3):
  ``c_e = (1, -1, 0)`` etc., ``a_e = 0``, ``rhs_e = d_jk^2`` (eq. 5).

A 3-2-1 robot, whose legs attach to B1, B1, B1, B2, B2, B3, is the same model
with unit rows ``alpha`` (Grandon, Daney, Papegay §2).

The Jacobian is linear in ``x``: ``J[e, 3k + c] = 2 c_ek P_ec`` with
``P_e = sum_l c_el B_rl - a_e``, and the Hessian is constant:
``d2 G_e / dx_(k,c) dx_(l,c') = 2 c_ek c_el [c = c']``.

**Model residual.** ``alpha`` is computed in floating point and a real
platform is planar only within a tolerance, so ``sum_k alpha_ik B_rk`` can
differ from the true ``B_i = p + R b_i``. The difference is
``(1 - sum_k alpha_ik) p + R (b_i - sum_k alpha_ik b_rk)``; its norm is
bounded rigorously (``p`` is bounded by the leg ranges) and added to the
length error of leg ``i`` (triangle inequality), so a solution of the model
with widened lengths encloses the true robot's solution.

**Uncertain geometry** (Merlet §4.2.4; Grandon, Daney, Papegay §4). The
robot's points are boxes, ``nominal ± tolerance``:

- base points enter as *interval anchors* ``a_e``: every enclosure below
  (``offsets_enclosure``, hence ``F``, ``J`` and the existence operators)
  and the HC4 projections take the anchor box as a parameter, so a
  statement proved holds for every base geometry in it;
- platform tolerances of a point-form platform are moved into the leg
  lengths: the unknowns are the *nominal* reference points
  ``p + R b_rk`` (so ``alpha`` and the distances stay exact and the pose is
  the true one), and the true ``B_i`` is within ``|tol_i|`` of the nominal
  one, which widens leg ``i`` by ``|tol_i|`` (triangle inequality; exact
  worst case for a ball of tolerances);
- a 3-2-1 platform given by interval distances (Grandon et al. eq. 2)
  keeps the true ``B_1, B_2, B_3`` as unknowns: the legs attach to them
  exactly (unit rows of ``alpha``) and ``dist2`` are intervals;
- leg offset tolerances widen the leg lengths.

For each geometry and length vector in the boxes, the existence operators
prove one solution and the uniqueness operators at most one: a solution
*region* (the union over the boxes) is enclosed, never called a point.

What moving a pose-dependent difference into the leg lengths proves (the
platform tolerances and the model residual above): every true pose solves
the widened system, and the widened system's solutions in a uniqueness
region lie in its enclosure, so there is at least one true pose there (a
fixed point of ``x -> g^-1(rho(x))``). That two true poses cannot answer two
different length vectors of the widened box is not proved here: certify's
unique verdicts and solve_all's solutions prove it afterwards, in pose
coordinates (:func:`~gough_dk_ros.calibrated.true_pose_unique`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from . import rounding as rd
from .errors import InputError, ModelError
from .interval import Interval, stack
from .kinematics import Pose, _cross, frame_from_points, matrix_to_quat, platform_points_in_base, quat_to_matrix, rotation_enclosure

__all__ = ["Formulation", "choose_reference_points", "PAIRS"]

PAIRS = ((0, 1), (0, 2), (1, 2))  # reference pairs of the distance equations


def _affine_coefficients(pp: np.ndarray, refs: tuple[int, int, int]) -> np.ndarray:
    """Least-squares ``alpha`` with ``b_i ≈ sum_k alpha_ik b_rk`` and
    ``sum_k alpha_ik = 1`` (eq. 3); exact unit rows for the points equal to
    a reference point (the reference legs, and shared joints as in 3-2-1)."""
    m = np.vstack([pp[list(refs)].T, np.ones(3)])  # 4 x 3
    rhs = np.vstack([pp.T, np.ones(len(pp))])  # 4 x 6
    alpha = np.linalg.lstsq(m, rhs, rcond=None)[0].T
    for i in range(len(pp)):
        for k, r in enumerate(refs):
            if np.array_equal(pp[i], pp[r]):
                alpha[i] = 0.0
                alpha[i, k] = 1.0
    return alpha


def _tolerances(robot):
    """Base, platform and leg-offset tolerances of ``robot`` and its
    interval platform distances (or None)."""
    pd = robot.platform_distances
    return (
        np.asarray(robot.base_tolerance, float),
        np.asarray(robot.platform_tolerance, float),
        np.asarray(robot.leg_offset_tolerance, float),
        None if pd is None else np.asarray(pd, float),
    )


def _triangle_spread(pdist: np.ndarray, ref_pts: np.ndarray) -> np.ndarray:
    """Bound of ``|b_k - b_k^nom|`` for the canonical triangle of a 3-2-1
    platform (``b_1 = 0``, ``b_2`` on the x axis, ``b_3`` in the xy plane)
    when its sides range over the interval distances ``pdist`` (3, 2):
    ``u = (d12^2 + d13^2 - d23^2) / (2 d12)``, ``v = sqrt(d13^2 - u^2)``."""
    d12, d13, d23 = (Interval._raw(pdist[i, :1], pdist[i, 1:]) for i in range(3))
    u = (d12.sqr() + d13.sqr() - d23.sqr()) / (2.0 * d12)
    v2 = d13.sqr() - u.sqr()
    if not (v2.lo > 0).all():
        raise ModelError("platform_distances", "the distances admit a flat triangle")
    v = v2.sqrt()
    dev = [
        Interval(np.zeros(1)),
        stack([d12 - ref_pts[1, 0], Interval(np.zeros(1)), Interval(np.zeros(1))]),
        stack([u - ref_pts[2, 0], v - ref_pts[2, 1], Interval(np.zeros(1))]),
    ]
    return np.array([float(np.max(d.norm(axis=0).hi)) for d in dev])


def choose_reference_points(platform_points: np.ndarray) -> tuple[int, int, int]:
    """Pick the reference triple (Merlet §4.2.1: the choice changes the
    solving time by a factor up to 28).

    Heuristic: minimise ``max_i sum_k |alpha_ik|``. This constant drives the
    Kantorovich Lipschitz constant ``6 (sum_k |c_ek|)^2``, the inflation
    radius (eq. 7) and the 2B projections, and it is small exactly when the
    reference triangle is large and encloses the other points. Triples whose
    triangle area is below 1e-6 of the largest are skipped (near collinear).
    Ties go to the lexicographically first triple, so the choice is
    deterministic.
    """
    pp = np.asarray(platform_points, float)
    triples = list(itertools.combinations(range(len(pp)), 3))
    areas = [0.5 * np.linalg.norm(np.cross(pp[j] - pp[i], pp[k] - pp[i])) for i, j, k in triples]
    amax = max(areas)
    if amax <= 0.0:
        raise ModelError("platform_points", "all platform points are collinear")
    best, best_score = None, np.inf
    for t, a in zip(triples, areas):
        if a < 1e-6 * amax:
            continue
        score = np.abs(_affine_coefficients(pp, t)).sum(axis=1).max()
        if score < best_score - 1e-12:
            best, best_score = t, score
    return best


def _pose_coefficients(rp: Interval, frame: Interval):
    """Constants of :meth:`Formulation.pose_enclosure`, as intervals.

    With ``s_k, t_k, h_k`` the coordinates of ``b_k - b_1`` (k = 2, 3) on the
    frame columns ``f_1, f_2, f_3`` and ``S = [[s_2, s_3], [t_2, t_3]]``:
    ``g_m = sum_k G[m, k] B_k - eta_m g_3`` with
    ``G[m] = (-(Si[0,m] + Si[1,m]), Si[0,m], Si[1,m])``, ``Si = S^-1`` and
    ``eta_m = h_2 Si[0,m] + h_3 Si[1,m]``; then
    ``p = B_1 - sum_m c_m g_m`` with ``c_m = b_1 . f_m`` gives
    ``beta_k = [k = 1] - c_1 G[0,k] - c_2 G[1,k]`` and
    ``kappa = c_1 eta_1 + c_2 eta_2 - c_3``.
    """
    f = [frame[:, m] for m in range(3)]
    d2, d3 = rp[1] - rp[0], rp[2] - rp[0]
    s2, s3 = d2.dot(f[0]), d3.dot(f[0])
    t2, t3 = d2.dot(f[1]), d3.dot(f[1])
    h2, h3 = d2.dot(f[2]), d3.dot(f[2])
    det = s2 * t3 - s3 * t2
    si = [[t3 / det, -s3 / det], [-t2 / det, s2 / det]]
    gm = [stack([-(si[0][m] + si[1][m]), si[0][m], si[1][m]]) for m in range(2)]
    eta = [h2 * si[0][m] + h3 * si[1][m] for m in range(2)]
    c = [rp[0].dot(f[m]) for m in range(3)]
    first = Interval(np.array([1.0, 0.0, 0.0]))
    beta = first - c[0] * gm[0] - c[1] * gm[1]
    kappa = c[0] * eta[0] + c[1] * eta[1] - c[2]
    return stack([gm[0], gm[1], beta]), stack(eta), kappa


def _within_unit(v: Interval) -> Interval:
    """``v`` intersected with [-1, 1] (entries of unit vectors and rotation
    matrices); [-1, 1] where the intersection is empty."""
    lo, hi = np.maximum(v.lo, -1.0), np.minimum(v.hi, 1.0)
    if (lo > hi).any():
        return Interval._raw(-np.ones(v.shape), np.ones(v.shape), True)
    return Interval._raw(lo, hi, True)


def _is_ref_pair(c: np.ndarray) -> bool:
    return any(np.array_equal(np.abs(c), np.abs(np.array(r, float))) for r in ([1, -1, 0], [1, 0, -1], [0, 1, -1]))


@dataclass(frozen=True, eq=False)
class Formulation:
    """The nine equations of one robot, with their constants precomputed.

    Attributes
    ----------
    refs: indices of the reference platform points.
    alpha: (6, 3) affine coefficients of every platform point (eq. 3).
    coef, anchor: (9, 3) the equation rows ``c_e`` and points ``a_e``.
    dist2: (3,) interval ``d_jk^2`` of the reference pairs (eq. 5).
    residual: (6,) rigorous bound (m) of the model residual of each leg.
    lipschitz: ``L`` with ``||J(x) - J(y)||_inf <= L ||x - y||_inf``:
        ``max_e 6 (sum_k |c_ek|)^2`` rounded up. This is Merlet's
        specialisation of Kantorovich (§4.2.2): the ``n = 9`` of the generic
        constant ``n C`` becomes the ambient dimension 3, because the
        Hessian of each equation is ``2 c c^T ⊗ I_3``.
    quad: (9, 3, 3) interval ``2 c_ek c_el``: ``J(x + d) - J(x)`` has entry
        ``(e, 3k + c) = sum_l quad[e, k, l] d_(l, c)``.
    anchor_iv, hc4_anchor_iv: the anchors as boxes (base tolerances).
    offset_tol: (6,) leg-offset tolerances, added to the leg errors.
    ref_spread: (3,) bound of ``|b_k - b_k^nom|`` for a 3-2-1 platform given
        by interval distances (0 otherwise).
    distance_form: the platform is given by interval distances.
    shared_pairs: legs that share a platform point; when there are any,
        2B adds :meth:`shared_rows` (left off for distinct points, so that
        the per-sample certify path of a Gough platform is unchanged; not
        measured there).
    """

    robot: object
    refs: tuple[int, int, int]
    alpha: np.ndarray
    coef: np.ndarray
    anchor: np.ndarray
    dist2: Interval
    residual: np.ndarray
    lipschitz: float
    quad: Interval
    platform_frame: Interval
    platform_frame_float: np.ndarray
    ref_points: np.ndarray
    hc4_coef: np.ndarray
    extra_dist2: Interval
    pose_coef: tuple[Interval, Interval, Interval]
    rho_cap: np.ndarray

    anchor_iv: Interval
    hc4_anchor_iv: Interval
    offset_tol: np.ndarray
    ref_spread: np.ndarray
    distance_form: bool
    shared_pairs: tuple[tuple[int, int], ...]

    # -- construction --------------------------------------------------
    @classmethod
    def build(cls, robot, refs: tuple[int, int, int] | None = None) -> "Formulation":
        pp = np.asarray(robot.platform_points, float)
        bp = np.asarray(robot.base_points, float)
        btol, ptol, otol, pdist = _tolerances(robot)
        distance_form = pdist is not None
        refs = tuple(refs) if refs is not None else choose_reference_points(pp)
        alpha = _affine_coefficients(pp, refs)
        coef = np.vstack([alpha, [[1.0, -1.0, 0.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0]]])
        anchor = np.vstack([bp, np.zeros((3, 3))])
        a_iv = Interval._raw(rd.down(bp - btol), rd.up(bp + btol))
        anchor_iv = Interval._raw(np.vstack([a_iv.lo, np.zeros((3, 3))]), np.vstack([a_iv.hi, np.zeros((3, 3))]))
        ref_pts = pp[list(refs)]
        rp = Interval(ref_pts)
        if distance_form:
            if not (np.abs(alpha) == np.eye(3)[np.argmax(np.abs(alpha), axis=1)]).all():
                raise ModelError("platform_distances", "the distance form needs every leg attached to B1, B2 or B3")
            dist2 = Interval._raw(pdist[:, 0], pdist[:, 1]).sqr()
            ref_spread = _triangle_spread(pdist, ref_pts)
        else:
            dist2 = stack([(rp[j] - rp[k]).sqr().sum() for j, k in PAIRS])
            ref_spread = np.zeros(3)

        # Model residual bound (module docstring).
        lmax = np.asarray(robot.leg_range, float)[:, 1]
        pnorm = rd.up(Interval(pp).norm(axis=1).hi + Interval(ptol).norm(axis=1).hi)
        anorm = a_iv.mag()
        anorm = Interval(anorm).norm(axis=1).hi
        # |p| <= |A_i| + rho_i + |b_i| for any leg i, with rho_i <= 2 lmax_i:
        # readings within their stroke up to the error bound stay below it,
        # and rhs() refuses lengths beyond it.
        rho_cap = rd.mul_up(2.0, lmax)
        p_max = float(np.min(rd.up(rd.up(anorm + rho_cap) + pnorm)))
        if distance_form:
            p_max = float(np.min(rd.up(anorm + rho_cap)))  # p = B_1
        ai = Interval(alpha)
        one_minus = (1.0 - ai.sum(axis=1)).mag()
        r = (Interval(pp) - ai @ rp).norm(axis=1).hi
        residual = rd.up(rd.mul_up(one_minus, p_max) + r)
        residual[[i for i in range(len(pp)) if any(np.array_equal(pp[i], pp[k]) for k in refs)]] = 0.0  # unit rows
        residual = rd.up(residual + Interval(ptol).norm(axis=1).hi)  # platform tolerance

        s = rd.upper_bound(np.abs(coef), axis=1)
        lipschitz = float(np.max(rd.mul_up(6.0, rd.mul_up(s, s))))
        ci = Interval(coef)
        quad = 2.0 * (ci[:, :, None] * ci[:, None, :])
        frame = frame_from_points(rp[0], rp[1], rp[2])
        frame_f = frame_from_points(*ref_pts)

        # Redundant rigid distances between the other platform points, for
        # the 2B filter only: |sum_k (alpha_ik - alpha_jk) B_rk| equals
        # |(sum_k c_k) p + R sum_k c_k b_rk| exactly.
        rows, d2 = [], []
        for i, j in itertools.combinations(range(6), 2):
            c = alpha[i] - alpha[j]
            if np.abs(c).max() < 1e-9 or _is_ref_pair(c):
                continue  # a shared point, or one of the three reference pairs
            cvec = Interval._raw(c, c) @ rp
            d = cvec.norm()
            slack = rd.mul_up(float(np.abs(c.sum())) + 4 * rd.U * float(np.abs(c).sum()), p_max)
            d = Interval._raw(np.maximum(rd.down(d.lo - slack), 0.0), rd.up(d.hi + slack))
            rows.append(c)
            d2.append(d.sqr())
        extra = stack(d2) if d2 else Interval.empty((0,))
        hc4_coef = np.vstack([coef] + ([np.array(rows)] if rows else []))
        zeros = np.zeros((len(rows), 3))
        hc4_anchor_iv = Interval._raw(np.vstack([anchor_iv.lo, zeros]), np.vstack([anchor_iv.hi, zeros]))
        return cls(
            robot, refs, alpha, coef, anchor, dist2, residual, lipschitz, quad, frame, frame_f, ref_pts,
            hc4_coef, extra, _pose_coefficients(rp, frame), rho_cap,
            anchor_iv, hc4_anchor_iv, otol, ref_spread, distance_form,
            tuple((i, j) for i, j in itertools.combinations(range(6), 2) if np.array_equal(pp[i], pp[j])),
        )

    @property
    def uncertain_geometry(self) -> bool:
        """True when some base, platform or offset tolerance is non-zero
        (solutions are then regions, Merlet §4.2.4). Cached."""
        u = self.__dict__.get("_uncertain")
        if u is None:
            btol, ptol, otol, pdist = _tolerances(self.robot)
            u = bool(btol.any() or ptol.any() or otol.any() or (pdist is not None and (pdist[:, 1] > pdist[:, 0]).any()))
            self.__dict__["_uncertain"] = u
        return u

    def shared_rows(self, rhs: Interval):
        """Differences of two equations on the same reference point
        (Grandon, Daney, Papegay §4: "vanishing square terms by
        subtraction"). Equations ``||B_k - P_e||^2 = r_e`` and
        ``||B_k - P_f||^2 = r_f``, where ``P`` is a base point (a leg on
        ``B_k``) or another reference point (a rigid distance), give with
        ``D = P_f - P_e`` and ``S = P_f + P_e``

            sum_c D_c (2 B_kc - S_c) = r_e - r_f,

        linear in ``B_k``, in a form in which ``P`` occurs twice and ``B_k``
        once (the expanded ``2 B_k.D - |P_f|^2 + |P_e|^2`` loses 5 % on
        Grandon et al.'s example).

        Returns ``(k, pe, pf, R)`` or None: the reference point (P,), the
        endpoint indices (P,) into ``[A_0..A_5, B_r1, B_r2, B_r3]`` and the
        interval ``R`` (P,)."""
        cache = self.__dict__.get("_shared_cache")
        if cache is None:
            ends: dict[int, list[tuple[int, int]]] = {0: [], 1: [], 2: []}  # k -> [(endpoint, equation)]
            for e in range(6):
                nz = np.flatnonzero(self.alpha[e])
                if len(nz) == 1 and self.alpha[e, nz[0]] == 1.0:
                    ends[int(nz[0])].append((e, e))
            for q, (j, k) in enumerate(PAIRS):
                ends[j].append((6 + k, 6 + q))
                ends[k].append((6 + j, 6 + q))
            rows = [(k, pe, pf, ee, ef) for k, lst in ends.items() for (pe, ee), (pf, ef) in itertools.combinations(lst, 2)]
            cache = self.__dict__.setdefault("_shared_cache", tuple(np.array(c, int) for c in zip(*rows)) if rows else None)
        if cache is None:
            return None
        k, pe, pf, ee, ef = cache
        return k, pe, pf, rhs[ee] - rhs[ef]

    def hc4_rhs(self, rhs: Interval) -> Interval:
        """Right-hand sides of the 2B system: the nine, then the redundant
        distances."""
        return Interval._raw(np.concatenate([rhs.lo, self.extra_dist2.lo]), np.concatenate([rhs.hi, self.extra_dist2.hi]))

    # -- float evaluation (estimates only, never in a proof) -----------
    def offsets(self, x: np.ndarray) -> np.ndarray:
        """``P_e = sum_k c_ek B_rk - a_e``: (..., 9) -> (..., 9, 3)."""
        x = np.asarray(x, float)
        return self.coef @ x.reshape(x.shape[:-1] + (3, 3)) - self.anchor

    def g(self, x: np.ndarray) -> np.ndarray:
        """``||P_e||^2`` (..., 9)."""
        p = self.offsets(x)
        return (p * p).sum(axis=-1)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """``J[e, 3k + c] = 2 c_ek P_ec`` (..., 9, 9)."""
        p = self.offsets(x)
        j = self._twocoef * p[..., :, None, :]
        return j.reshape(p.shape[:-2] + (9, 9))

    @property
    def ref_norms(self) -> np.ndarray:
        """(3,) upper bounds of ``|b_rk|`` (cached)."""
        bn = self.__dict__.get("_ref_norms")
        if bn is None:
            bn = self.__dict__.setdefault("_ref_norms", Interval(self.ref_points).norm(axis=1).hi)
        return bn

    @property
    def quad_midrad(self) -> tuple[np.ndarray, np.ndarray]:
        """Cached midpoint-radius form of ``quad`` as a (9, 9) matrix."""
        mr = self.__dict__.get("_quad_mr")
        if mr is None:
            mr = self.__dict__.setdefault("_quad_mr", self.quad.reshape(9, 9).midrad())
        return mr

    @property
    def _twocoef(self) -> np.ndarray:
        return self.__dict__.setdefault("_twocoef_cache", 2.0 * self.coef[:, :, None])

    # -- rigorous evaluation ------------------------------------------
    def offsets_enclosure(self, box: Interval) -> Interval:
        """Enclosure of ``P_e`` over a box (..., 9) -> (..., 9, 3).

        Each variable occurs once per equation, so this is the exact range
        up to rounding (Merlet §4.2.1); one point-times-interval product
        (midpoint-radius, Lemma 3 of :mod:`~gough_dk_ros.rounding`). The
        anchors are boxes when the base geometry is uncertain."""
        b = box.reshape(box.shape[:-1] + (3, 3))
        m, r = b.midrad()
        lo, hi = rd.matmul_bounds(self.coef, m, r)
        a = self.anchor_iv
        return Interval._raw(rd.down(lo - a.hi), rd.up(hi - a.lo), True)

    def g_enclosure(self, box: Interval) -> Interval:
        return self.offsets_enclosure(box).sqr().sum(axis=-1)

    def jacobian_enclosure(self, box: Interval) -> Interval:
        """Interval Jacobian over a box (or at a point box)."""
        return self.jacobian_of_offsets(self.offsets_enclosure(box))

    def jacobian_of_offsets(self, p: Interval) -> Interval:
        """``J[e, 3k + c] = 2 c_ek P_ec`` from an enclosure of ``P``
        (..., 9, 3) -> (..., 9, 9). Each entry is one product (Lemma 1), and
        exactly 0 where ``c_ek = 0`` (a product with an exact zero factor is
        exact), which keeps the bounds of structural zeros out of the
        subnormal range."""
        j = Interval._raw(self._twocoef, self._twocoef, True) * p[..., :, None, :]
        zero = self._zero_coef
        j = Interval._raw(np.where(zero, 0.0, j.lo), np.where(zero, 0.0, j.hi), j.ne)
        return j.reshape(p.shape[:-2] + (9, 9))

    @property
    def _zero_coef(self) -> np.ndarray:
        return self.__dict__.setdefault("_zero_coef_cache", self.coef[:, :, None] == 0.0)

    def rhs(self, readings: np.ndarray, errors: np.ndarray) -> Interval:
        """Right-hand sides for sensor ``readings`` with half-widths
        ``errors``: legs ``[rho_lo, rho_hi]^2`` widened by the model residual,
        and by the leg-offset tolerance, then the distances ``d^2``."""
        rd_ = np.asarray(readings, float)
        er = np.asarray(errors, float)
        off = np.asarray(self.robot.leg_offsets, float)
        er = rd.up(er + self.offset_tol)
        lo = rd.down(rd.down(rd.down(rd_ + off) - er) - self.residual)
        hi = rd.up(rd.up(rd.up(rd_ + off) + er) + self.residual)
        if (hi > self.rho_cap).any():
            i = int(np.flatnonzero(hi > self.rho_cap)[0])
            raise InputError(
                f"leg {i + 1}: length up to {float(hi[i]):g} m (reading + offset + error) exceeds twice the "
                f"leg's maximum {float(self.rho_cap[i] / 2):g} m, beyond the model's bounds"
            )
        rho = Interval._raw(np.maximum(lo, 0.0), hi)
        r = rho.sqr()
        return Interval._raw(np.concatenate([r.lo, self.dist2.lo]), np.concatenate([r.hi, self.dist2.hi]))

    # -- poses ---------------------------------------------------------
    def pose_to_x(self, pose: Pose) -> np.ndarray:
        return platform_points_in_base(self.ref_points, pose).ravel()

    def x_box_of_pose(self, pose: Pose, lin: float, ang: float) -> Interval:
        """Box of B-point coordinates enclosing every pose within ``lin``
        metres and ``ang`` radians of ``pose``: a rotation by at most ``ang``
        moves ``R b`` by at most ``2 sin(ang/2)|b| <= ang |b|``."""
        rot = rotation_enclosure(pose.orientation)
        centre = self.ref_points @ rot.T + pose.position  # rows b_k^T R^T
        # ref_spread: a 3-2-1 platform's true triangle differs from the nominal
        h = rd.up(rd.up(lin + rd.mul_up(ang, self.ref_norms)) + self.ref_spread)  # (3,)
        box = Interval._raw(rd.down(centre.lo - h[:, None]), rd.up(centre.hi + h[:, None]))
        return box.reshape(9)

    def x_to_pose(self, x: np.ndarray) -> Pose:
        """Float pose of B-points (the rigid motion of the reference triangle;
        NaN when they are collinear)."""
        b = np.asarray(x, float).reshape(3, 3)
        r = frame_from_points(*b) @ self.platform_frame_float.T
        q = matrix_to_quat(r)
        p = b[0] - quat_to_matrix(q) @ self.ref_points[0]
        return Pose(p, q)

    def pose_enclosure(self, box: Interval) -> tuple[Interval, Interval]:
        """Position (3,) and rotation-matrix (3, 3) enclosures of every pose
        whose reference points lie in ``box`` (9,) and form the platform's
        reference triangle.

        Linear form, so each coordinate of ``box`` occurs once: with ``f_m``
        the platform frame and ``g_m = R f_m``, ``B_k - B_1 = R (b_k - b_1)``
        gives ``g_1, g_2`` as fixed linear combinations of the ``B_k`` (up
        to the out-of-plane part ``eta_m g_3``, ``|g_3| = 1``), then
        ``g_3 = g_1 x g_2``, ``R = [g_1 g_2 g_3] F^T`` and
        ``p = sum_k beta_k B_k + kappa g_3`` (see :func:`_pose_coefficients`).

        Every entry of a rotation matrix lies in [-1, 1], so that is the
        enclosure where a narrower one cannot be formed: a box whose
        triangle can degenerate (a division by an interval holding 0), or
        one that holds no rigid triangle at all (``g_1 x g_2`` outside the
        unit cube, as for a coarse box left by a timed-out search).
        """
        b = box.reshape(3, 3)
        if self.distance_form:
            # 3-2-1 by distances: the platform frame is that of B1, B2, B3
            # (origin B1, x towards B2, z normal), so p = B1 and R is the
            # frame of the three boxes.
            try:
                return b[0], _within_unit(frame_from_points(b[0], b[1], b[2]))
            except ZeroDivisionError:
                return b[0], Interval._raw(-np.ones((3, 3)), np.ones((3, 3)), True)
        lin, eta, kappa = self.pose_coef
        unit = Interval._raw(-np.ones(3), np.ones(3), True)
        rows = lin @ b  # g_1, g_2 without the eta part, and p without kappa g_3
        # g_m = R f_m are unit vectors: each component in [-1, 1]; an empty
        # intersection means no rigid triangle in the box, and [-1, 1] still
        # encloses "none"
        g1 = _within_unit(rows[0] + unit * eta[0].mag())
        g2 = _within_unit(rows[1] + unit * eta[1].mag())
        g3 = _within_unit(_cross(g1, g2))
        g = stack([g1, g2, g3], axis=1)  # columns g_m
        rot = _within_unit(g @ self.platform_frame.T)
        pos = rows[2] + kappa * g3
        return pos, rot

    def search_domain(self, rhs: Interval) -> Interval:
        """Bounds of the reference points from the leg lengths (Merlet
        §4.2.1): ``B_rk`` lies within ``rho_rk`` of ``A_rk``."""
        rho = rd.sqrt_up(rhs.hi[list(self.refs)])
        a = self.anchor_iv[list(self.refs)]
        return Interval._raw(rd.down(a.lo - rho[:, None]), rd.up(a.hi + rho[:, None])).reshape(9)


def check_lengths(readings, errors) -> tuple[np.ndarray, np.ndarray]:
    """Validate sensor readings and half-widths (6 finite values, errors
    >= 0); returns them as float arrays; raises :class:`InputError`."""
    try:
        r = np.asarray(readings, dtype=float)
        e = np.asarray(errors, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"lengths and errors must be numbers ({exc})") from None
    if r.shape != (6,):
        raise InputError(f"lengths must have 6 values, got shape {r.shape}")
    if e.shape != (6,):
        raise InputError(f"errors must have 6 values, got shape {e.shape}")
    rl, el = r.tolist(), e.tolist()
    if not all(map(math.isfinite, rl)):
        raise InputError("lengths must be finite (NaN or inf received)")
    if not (all(map(math.isfinite, el)) and min(el) >= 0):
        raise InputError("errors must be finite and >= 0")
    return r, e
