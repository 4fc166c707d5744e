"""The inverse Jacobian of a Gough platform over a box of poses and
geometries, symbolically pre-conditioned; and the leg vectors for the
reachability test.

Merlet, *Interval analysis for certified numerical solution of problems in
robotics*, §5.1.1 eq. (13): row ``i`` of ``J⁻¹`` is the Plücker vector of leg
``i``, ``(A_iB_i, CB_i × A_iB_i) / ρ_i``. The rows are used un-normalised
(``ρ_i > 0`` leaves the sign of the determinant unchanged):

    M_i = (p + u_i,  (R b_i) × (p - a_i)),   u_i = R b_i - a_i,

with ``p`` the platform position (the point C), ``R`` the orientation
(roll-pitch-yaw, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, the package's
convention) and ``a_i``, ``b_i`` the base and platform points.

**Symbolic pre-conditioning** (§5.1.2). With a point matrix ``K`` (the float
inverse of ``M`` at the box's midpoint), ``K M`` is evaluated in the form
where each position coordinate appears once per entry:

    (K M)[k, j]     = (Σ_i K_ki) p_j + Σ_i K_ki u_ij                 (j < 3)
    (K M)[k, 3 + j] = (w_k × p)_j - Σ_i K_ki (R b_i × a_i)_j,  w_k = Σ_i K_ki R b_i,

(the cross product is bilinear, so this equals ``Σ_i K_ki M_ij`` exactly);
the sums ``Σ_i K_ki`` are bounded by Lemma 2, the products ``K ·`` by
Lemma 3 (:func:`~gough_dk_ros.interval.matmul`).

A box is a row of ``6`` pose coordinates (x, y, z in m; roll, pitch, yaw in
rad) followed, in the "variables" geometry mode (§5.1.3 "V"), by the 36
coordinates of ``a_1..a_6, b_1..b_6``; in the "intervals" mode ("D") the
geometry is the robot's fixed tolerance box.
"""

from __future__ import annotations

import numpy as np

from .. import rounding as rd
from ..interval import Interval, matmul, stack
from ..kinematics import _cross, rpy_matrices, rpy_rotation_enclosure

__all__ = ["POSE_DIMS", "GEOMETRY_DIMS", "PRECONDITIONING", "geometry", "leg_vectors", "natural", "pose", "preconditioned"]

POSE_DIMS = 6
GEOMETRY_DIMS = 36


def pose(lo: np.ndarray, hi: np.ndarray) -> tuple[Interval, Interval]:
    """Positions (n, 3) and rotation matrices (n, 3, 3) of the boxes."""
    p = Interval(lo[:, 0:3], hi[:, 0:3])
    r = rpy_rotation_enclosure(*(Interval(lo[:, k], hi[:, k]) for k in (3, 4, 5)))
    return p, r


def geometry(lo: np.ndarray, hi: np.ndarray, fixed: tuple[Interval, Interval] | None) -> tuple[Interval, Interval]:
    """Base and platform points (n or 1, 6, 3) of the boxes: their own
    coordinates in the V mode, the fixed tolerance boxes ``fixed`` in the D mode."""
    if fixed is not None:
        return fixed
    n = lo.shape[0]
    a = Interval(lo[:, 6:24].reshape(n, 6, 3), hi[:, 6:24].reshape(n, 6, 3))
    b = Interval(lo[:, 24:42].reshape(n, 6, 3), hi[:, 24:42].reshape(n, 6, 3))
    return a, b


def inverse_jacobian_float(centre: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``M`` (n, 6, 6) at point poses ``centre`` (n, 6) and point geometries
    ``a``, ``b`` (n or 1, 6, 3), in floats (pre-conditioners and plots only)."""
    r = rpy_matrices(centre[:, 3:6])
    rb = np.einsum("nij,nkj->nki", r, np.broadcast_to(b, (len(centre), 6, 3)))
    p = centre[:, None, 0:3]
    return np.concatenate([p + rb - a, np.cross(rb, p - a)], axis=-1)


PRECONDITIONING = ("symbolic", "numeric", "none")
"""How :func:`preconditioned` evaluates ``K M`` (Merlet §5.1.4's variants):
``"symbolic"`` (the module docstring's form), ``"numeric"`` (``K`` times the
natural evaluation of ``M``: each position coordinate six times per entry)
and ``"none"`` (``K = I``: the plain interval ``M``)."""


def natural(lo: np.ndarray, hi: np.ndarray, fixed) -> Interval:
    """``M`` (n, 6, 6) by natural interval evaluation of its rows (eq. 13)."""
    p, r = pose(lo, hi)
    a, b = geometry(lo, hi, fixed)
    rb = matmul(r[:, None], b[..., None])[..., 0]
    pa = p[:, None, :] - a
    left, right = pa + rb, _cross(rb, pa)
    return Interval(np.concatenate([left.lo, right.lo], -1), np.concatenate([left.hi, right.hi], -1))


def preconditioned(lo: np.ndarray, hi: np.ndarray, fixed, nominal: tuple[np.ndarray, np.ndarray],
                   how: str = "symbolic") -> tuple[Interval, np.ndarray, np.ndarray]:
    """``(K M, K, det_mid)`` over the boxes: ``K M`` (n, 6, 6) in the symbolic
    form of the module docstring (or as :data:`PRECONDITIONING` says), the
    pre-conditioner ``K`` (n, 6, 6) and the float ``det M`` at the box
    midpoints (an ordering key only, never a proof). ``K`` is the float
    inverse of ``M`` at the midpoints (nominal geometry in the D mode); a
    singular midpoint gets ``K = I`` (still sound, only wide)."""
    n = lo.shape[0]
    mid = 0.5 * (lo + hi)
    a_mid, b_mid = nominal
    if fixed is None:
        a_mid, b_mid = mid[:, 6:24].reshape(n, 6, 3), mid[:, 24:42].reshape(n, 6, 3)
    m = inverse_jacobian_float(mid, a_mid, b_mid)
    k = np.broadcast_to(np.eye(6), (n, 6, 6)).copy()
    finite = np.isfinite(m).all(axis=(1, 2))
    det_mid = np.where(finite, np.linalg.det(np.where(finite[:, None, None], m, 0.0)), 0.0)
    ok = finite & (np.abs(det_mid) > 1e-300)
    if ok.any():
        k[ok] = np.linalg.inv(m[ok])
    k[~np.isfinite(k).all(axis=(1, 2))] = np.eye(6)
    if how != "symbolic":
        if how == "none":
            k = np.broadcast_to(np.eye(6), (n, 6, 6)).copy()
            return natural(lo, hi, fixed), k, det_mid
        return matmul(k, natural(lo, hi, fixed)), k, det_mid
    p, r = pose(lo, hi)
    a, b = geometry(lo, hi, fixed)
    beta = matmul(k, b)  # β_k = Σ_i K_ki b_i: R enters once per entry, as R β_k
    rbeta = matmul(r[:, None], beta[..., None])[..., 0]  # (n, 6, 3)
    s_lo, s_hi = _row_sums(k)
    left = Interval(s_lo, s_hi)[:, :, None] * p[:, None, :] + rbeta - matmul(k, a)
    # Σ_i K_ki (R b_i × a_i)_j = Σ_{l,m} R_lm G[k, j, l, m] with G = Σ_i K_ki T_i,
    # T_i[j, l, m] = Σ_c ε_jlc b_im a_ic: a linear form in the entries of R
    t = _cross_tensor(a, b)  # (n or 1, 6, 27)
    g = matmul(k, t).reshape(k.shape[0], 6, 3, 3, 3)
    kc = (g * r[:, None, None, :, :]).reshape(k.shape[0], 6, 3, 9).sum(-1)
    right = _cross(rbeta, p[:, None, :]) - kc
    km = Interval(np.concatenate([left.lo, right.lo], -1), np.concatenate([left.hi, right.hi], -1))
    return km, k, det_mid


_LEVI = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI[_i, _j, _k], _LEVI[_i, _k, _j] = 1.0, -1.0


def _cross_tensor(a: Interval, b: Interval) -> Interval:
    """``T_i[j, l, m] = Σ_c ε_jlc b_im a_ic`` (…, 6, 27): ``(R b_i × a_i)_j =
    Σ_{l,m} R_lm T_i[j, l, m]``; for ``j != l`` one ``c`` has ``ε_jlc != 0``."""
    zero = a[..., 0] * 0.0
    terms = []
    for j in range(3):
        for l in range(3):
            c = 3 - j - l if j != l else None
            for m in range(3):
                terms.append(zero if c is None else (b[..., m] * a[..., c]) * _LEVI[j, l, c])
    return stack(terms, -1)


def _row_sums(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return rd.sum_bounds(k, k, axis=-1)


def leg_vectors(lo: np.ndarray, hi: np.ndarray, fixed) -> Interval:
    """``A_iB_i = p + R b_i - a_i`` (n, 6, 3) over the boxes (reachability)."""
    p, r = pose(lo, hi)
    a, b = geometry(lo, hi, fixed)
    return p[:, None, :] + matmul(r[:, None], b[..., None])[..., 0] - a
