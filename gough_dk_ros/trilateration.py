"""Closed-form float direct kinematics of the 3-2-1 robot by trilateration.

Grandon, Daney, Papegay §3.1 ("Formal Solution"): legs attach ``A1, A2, A3``
to ``B1``, ``A4, A5`` to ``B2`` and ``A6`` to ``B3`` (eq. 1), and the platform
is rigid with ``|B1B2| = δ12``, ``|B1B3| = δ13``, ``|B2B3| = δ23`` (eq. 2). The
nine coordinates follow in three steps, each an intersection of three spheres
(the paper's systems of §3.1, items 1–3):

1. ``B1`` on the spheres ``(A1, d1)``, ``(A2, d2)``, ``(A3, d3)``;
2. ``B2`` on ``(A4, d4)``, ``(A5, d5)``, ``(B1, δ12)``;
3. ``B3`` on ``(A6, d6)``, ``(B1, δ13)``, ``(B2, δ23)``.

Each step has two mirror solutions, so there are at most 8 branches. The
sphere intersection is the classical trilateration (Manolakis 1996, the
paper's ref. [4]) in a frame built on the centres, so the base points may be
any 3D points: the paper's frame (``A1`` at the origin, ``A2`` on the x axis,
``A3`` in z = 0) is not assumed.

**This is an estimate, not a proof.** Everything is plain float arithmetic
with no rounding control; nothing here may be reported as certified. The
project uses it for

- the *inner* estimate of the solution regions under uncertain geometry:
  sample the geometry and the lengths (:func:`sample_box`), solve each point
  problem (:func:`solve_321`) and take per-branch hulls
  (:func:`branch_hulls`, :func:`update_hulls`); every sampled solution is
  (up to rounding) a true solution, so the hull is contained in the exact
  solution set's hull of that branch, never the other way round;
- a test oracle for the certified solver.

A branch is labelled by its three sides (see :func:`solve_321`). The label
follows a solution continuously only while no step crosses its plane of
centres (a singularity, where the two mirror solutions meet); a box of
parameters that contains such a crossing mixes two solutions under one label.

Everything is vectorised over leading dimensions (it runs on millions of
samples) and quiet under ``np.errstate``: branches that do not exist are NaN,
not warnings.
"""

from __future__ import annotations

import math
from typing import Iterator, Tuple

import numpy as np

from .errors import InputError

__all__ = [
    "COLLINEAR_RTOL",
    "DEFAULT_CHUNK",
    "three_spheres",
    "solve_321",
    "sample_box",
    "branch_hulls",
    "update_hulls",
]

COLLINEAR_RTOL = 64 * float(np.finfo(float).eps)
"""Centres count as collinear when the distance of ``c3`` to the line
``c1c2`` is at most ``COLLINEAR_RTOL * |c3 - c1|``. Reason: that distance is
computed as ``|w - (e_x·w) e_x|`` with ``w = c3 - c1``, whose rounding error is
a few ulps of ``|w|``; below ~64 ulps it is noise, so the plane of the
centres, and with it the side ``sign``, is undefined."""

DEFAULT_CHUNK = 65536
"""Points per array yielded by :func:`sample_box` when ``chunk`` is None.
Reason: :func:`solve_321` on one such chunk returns 65536 × 8 × 9 floats
(≈ 38 MB), small enough to keep a few temporaries in memory, large enough
that numpy's per-call overhead is negligible."""

_SIGNS = np.array([1.0, -1.0])  # side index s = 0 ↔ sign +1, s = 1 ↔ sign -1

Vec = Tuple[np.ndarray, np.ndarray, np.ndarray]


# --------------------------------------------------------------------------
# sphere intersection (component-first internals: contiguous arrays per axis)


def _dot(a: Vec, b: Vec) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _trilaterate(c1: Vec, c2: Vec, c3: Vec, r1, r2, r3, sign) -> Vec:
    """Manolakis' trilateration on component tuples; no validation.

    Frame: ``e_x`` along ``c2 - c1``; ``e_y`` the unit part of ``c3 - c1``
    orthogonal to ``e_x``; ``e_z = e_x × e_y``, which is
    ``(c2 - c1) × (c3 - c1)`` normalised. With ``d = |c2 - c1|``,
    ``i = e_x·(c3 - c1)``, ``j = e_y·(c3 - c1)``::

        x = (r1² - r2² + d²) / (2d)
        y = (r1² - r3² + i² + j²) / (2j) - (i/j) x
        z = sign · sqrt(r1² - x² - y²)

    (``i² + j²`` is evaluated as ``|c3 - c1|²``, the same number with one
    rounding less). NaN where ``r1² - x² - y² < 0`` or the centres are
    collinear (see :data:`COLLINEAR_RTOL`).
    """
    u = (c2[0] - c1[0], c2[1] - c1[1], c2[2] - c1[2])
    w = (c3[0] - c1[0], c3[1] - c1[1], c3[2] - c1[2])
    d2 = _dot(u, u)
    d = np.sqrt(d2)
    ex = (u[0] / d, u[1] / d, u[2] / d)
    i = _dot(ex, w)
    t = (w[0] - i * ex[0], w[1] - i * ex[1], w[2] - i * ex[2])
    j = np.sqrt(_dot(t, t))
    w2 = _dot(w, w)
    # d == 0 makes ex, hence j, NaN, and NaN > x is False: collinear too.
    ok = j > COLLINEAR_RTOL * np.sqrt(w2)
    ey = (t[0] / j, t[1] / j, t[2] / j)
    ez = (
        ex[1] * ey[2] - ex[2] * ey[1],
        ex[2] * ey[0] - ex[0] * ey[2],
        ex[0] * ey[1] - ex[1] * ey[0],
    )
    rr1 = r1 * r1
    x = (rr1 - r2 * r2 + d2) / (2.0 * d)
    y = (rr1 - r3 * r3 + w2 - 2.0 * i * x) / (2.0 * j)
    z2 = rr1 - x * x - y * y
    ok = ok & (z2 >= 0.0)
    z = sign * np.sqrt(np.where(ok, z2, np.nan))
    return tuple(c1[k] + x * ex[k] + y * ey[k] + z * ez[k] for k in range(3))  # type: ignore[return-value]


def _points(name: str, a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise InputError(f"{name} must have shape (..., 3), got {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{name} must be finite")
    return a


def _radii(name: str, a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if not np.isfinite(a).all():
        raise InputError(f"{name} must be finite")
    if (a < 0).any():
        raise InputError(f"{name} must be non-negative")
    return a


def three_spheres(c1, c2, c3, r1, r2, r3, sign) -> np.ndarray:
    """Intersection points of three spheres (Manolakis 1996 trilateration).

    Arrays broadcast over leading dims: ``c1, c2, c3`` are ``(..., 3)``
    centres, ``r1, r2, r3`` are ``(...,)`` radii, ``sign`` is ``(...,)`` in
    ``{+1, -1}`` and chooses the side of the plane through the centres along
    ``n = (c2 - c1) × (c3 - c1)``: the result ``p`` has
    ``sign · n·(p - c1) >= 0``. The two signs give mirror images through that
    plane (they coincide when the spheres are tangent).

    Returns ``(..., 3)``; NaN where the spheres do not meet (negative
    discriminant ``r1² - x² - y²``) or the centres are collinear (see
    :data:`COLLINEAR_RTOL`). Raises :class:`InputError` on a wrong shape,
    a non-finite input, a negative radius or a sign other than ±1.
    """
    c1, c2, c3 = _points("c1", c1), _points("c2", c2), _points("c3", c3)
    r1, r2, r3 = _radii("r1", r1), _radii("r2", r2), _radii("r3", r3)
    sign = np.asarray(sign, dtype=float)
    if not (np.abs(sign) == 1.0).all():
        raise InputError("sign must be +1 or -1")
    with np.errstate(invalid="ignore", divide="ignore"):
        p = _trilaterate(
            (c1[..., 0], c1[..., 1], c1[..., 2]),
            (c2[..., 0], c2[..., 1], c2[..., 2]),
            (c3[..., 0], c3[..., 1], c3[..., 2]),
            r1,
            r2,
            r3,
            sign,
        )
    shape = np.broadcast_shapes(*(q.shape for q in p))
    return np.stack([np.broadcast_to(q, shape) for q in p], axis=-1)


# --------------------------------------------------------------------------
# the 3-2-1 direct kinematics

_BLOCK = 4096
"""Samples per inner block of :func:`solve_321`. Reason: the temporaries of
one block (at most 8 branches × 4096 floats = 256 kB each) stay in cache; on
whole arrays of 10^6 samples every numpy operation streams and page-faults
fresh memory, which measured about 3× slower."""

_S1 = _SIGNS.reshape(2, 1)  # branch axes in front of the sample axis
_S2 = _SIGNS.reshape(1, 2, 1)
_S3 = _SIGNS.reshape(1, 1, 2, 1)


def solve_321(base: np.ndarray, lengths: np.ndarray, dists: np.ndarray) -> np.ndarray:
    """All 8 closed-form branches of the 3-2-1 direct kinematics (§3.1).

    ``base`` is ``(..., 6, 3)``: ``A1 … A6``, any 3D points. ``lengths`` is
    ``(..., 6)``: ``d_{1,1}, d_{2,1}, d_{3,1}, d_{4,2}, d_{5,2}, d_{6,3}``
    (eq. 1). ``dists`` is ``(..., 3)`` ordered ``(δ12, δ13, δ23)`` (eq. 2).
    Leading dims broadcast.

    Returns ``(..., 8, 9)``: branch ``b = 4 s1 + 2 s2 + s3`` with ``s_k = 0``
    for sign +1 and 1 for sign -1 (signs as in :func:`three_spheres`):

    - ``s1``: side of ``B1`` w.r.t. the plane ``(A1, A2, A3)``, normal
      ``(A2 - A1) × (A3 - A1)``;
    - ``s2``: side of ``B2`` w.r.t. the plane ``(A4, A5, B1)``, normal
      ``(A5 - A4) × (B1 - A4)``;
    - ``s3``: side of ``B3`` w.r.t. the plane ``(A6, B1, B2)``, normal
      ``(B1 - A6) × (B2 - A6)``.

    Each row is ``(B1, B2, B3)`` flattened point-major
    ``(x1, y1, z1, x2, …, z3)``. A branch that does not exist (some step's
    spheres do not meet, or its centres are collinear) is a whole row of NaN.
    Raises :class:`InputError` on wrong shapes, non-finite input or negative
    lengths or distances.

    Float estimate, not a certificate (see the module docstring).
    """
    base = np.asarray(base, dtype=float)
    if base.ndim < 2 or base.shape[-2:] != (6, 3):
        raise InputError(f"base must have shape (..., 6, 3), got {base.shape}")
    if not np.isfinite(base).all():
        raise InputError("base must be finite")
    lengths = _radii("lengths", lengths)
    if lengths.ndim < 1 or lengths.shape[-1] != 6:
        raise InputError(f"lengths must have shape (..., 6), got {lengths.shape}")
    dists = _radii("dists", dists)
    if dists.ndim < 1 or dists.shape[-1] != 3:
        raise InputError(f"dists must have shape (..., 3), got {dists.shape}")
    lead = np.broadcast_shapes(base.shape[:-2], lengths.shape[:-1], dists.shape[:-1])
    n = math.prod(lead)
    base_f = np.broadcast_to(base, lead + (6, 3)).reshape(n, 6, 3)
    lengths_f = np.broadcast_to(lengths, lead + (6,)).reshape(n, 6)
    dists_f = np.broadcast_to(dists, lead + (3,)).reshape(n, 3)
    out = np.empty((n, 2, 2, 2, 9))
    with np.errstate(invalid="ignore", divide="ignore"):
        for start in range(0, n, _BLOCK):
            block = slice(start, start + _BLOCK)
            _solve_block(base_f[block], lengths_f[block], dists_f[block], out[block])
    return out.reshape(lead + (8, 9))


def _solve_block(base: np.ndarray, lengths: np.ndarray, dists: np.ndarray, out: np.ndarray) -> None:
    """One block of :func:`solve_321`: ``(m, 6, 3), (m, 6), (m, 3)`` into
    ``out`` ``(m, 2, 2, 2, 9)``. Internally the samples are the last axis
    and the branch axes come first, so numpy's loops run over the samples,
    not over axes of length 2."""
    a = [(base[:, k, 0], base[:, k, 1], base[:, k, 2]) for k in range(6)]
    ln = [lengths[:, k] for k in range(6)]
    # step 1: B1 on (A1, d1), (A2, d2), (A3, d3); shape (s1, m)
    b1 = _trilaterate(a[0], a[1], a[2], ln[0], ln[1], ln[2], _S1)
    # step 2: B2 on (A4, d4), (A5, d5), (B1, δ12); shape (s1, s2, m)
    b1e: Vec = tuple(q[:, None] for q in b1)  # type: ignore[assignment]
    b2 = _trilaterate(a[3], a[4], b1e, ln[3], ln[4], dists[:, 0], _S2)
    # step 3: B3 on (A6, d6), (B1, δ13), (B2, δ23); shape (s1, s2, s3, m)
    b1ee: Vec = tuple(q[:, None, None] for q in b1)  # type: ignore[assignment]
    b2e: Vec = tuple(q[:, :, None] for q in b2)  # type: ignore[assignment]
    b3 = _trilaterate(a[5], b1ee, b2e, ln[5], dists[:, 1], dists[:, 2], _S3)
    for k, q in enumerate(b1ee + b2e + b3):
        out[..., k] = np.moveaxis(q, -1, 0)
    rows = out.reshape(-1, 8, 9)
    rows[np.isnan(rows).any(axis=-1)] = np.nan


# --------------------------------------------------------------------------
# sampling a box of parameters

_MAX_ENUM_BITS = 62  # vertex indices are int64


def sample_box(
    lo: np.ndarray,
    hi: np.ndarray,
    n_random: int,
    rng=None,
    *,
    vertices: bool | int = True,
    chunk: int | None = None,
) -> Iterator[np.ndarray]:
    """Points of the box ``[lo, hi]``, yielded in chunks.

    ``lo`` and ``hi`` have any (equal) shape with ``lo <= hi``; degenerate
    coordinates (``lo == hi``) are not varied. With ``k`` non-degenerate
    coordinates the points are, in this order:

    - the vertices: all ``2^k`` if ``vertices`` is True (default: the
      extreme parameter values are the likeliest to reach the hull of the
      solution set); none if False; if ``vertices`` is an int, a random subset
      of that many distinct vertices when ``2^k`` is larger, else all;
    - ``n_random`` points drawn uniformly in the box.

    ``rng`` is a ``numpy.random.Generator`` or a seed for
    ``numpy.random.default_rng`` (default None: fresh entropy).

    Returns an iterator of arrays of shape ``(m, *lo.shape)`` with
    ``1 <= m <= chunk`` (default None means :data:`DEFAULT_CHUNK`), so that
    ``2^21`` vertices never have to be held at once; every point is yielded
    exactly once. Random draws happen lazily as the iterator advances.

    Arguments are checked at the call, not at the first ``next``:
    :class:`InputError` on mismatched shapes, non-finite bounds, ``lo > hi``,
    negative counts, ``chunk < 1``, or ``vertices=True`` with ``k > 62``
    (``2^k`` vertices cannot be enumerated; pass an int).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if lo.shape != hi.shape:
        raise InputError(f"lo and hi must have the same shape, got {lo.shape} and {hi.shape}")
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise InputError("box bounds must be finite")
    if (lo > hi).any():
        raise InputError("box must have lo <= hi")
    if int(n_random) != n_random or n_random < 0:
        raise InputError(f"n_random must be a non-negative integer, got {n_random!r}")
    if chunk is None:
        chunk = DEFAULT_CHUNK
    if int(chunk) != chunk or chunk < 1:
        raise InputError(f"chunk must be a positive integer, got {chunk!r}")
    free = np.flatnonzero(lo.ravel() < hi.ravel())
    k = free.size
    if isinstance(vertices, (bool, np.bool_)):
        if vertices and k > _MAX_ENUM_BITS:
            raise InputError(f"2^{k} vertices cannot be enumerated; pass vertices=<int> for a random subset")
        n_vert: int | None = (1 << k) if vertices else 0
        subset = False
    else:
        if int(vertices) != vertices or vertices < 0:
            raise InputError(f"vertices must be a bool or a non-negative integer, got {vertices!r}")
        subset = k > _MAX_ENUM_BITS or int(vertices) < (1 << k)
        n_vert = int(vertices) if subset else (1 << k)
    return _sample_box(lo, hi, free, int(n_vert), subset, int(n_random), np.random.default_rng(rng), int(chunk))


def _sample_box(
    lo: np.ndarray,
    hi: np.ndarray,
    free: np.ndarray,
    n_vert: int,
    subset: bool,
    n_random: int,
    rng: np.random.Generator,
    chunk: int,
) -> Iterator[np.ndarray]:
    shape = lo.shape
    lo_f, hi_f = lo.ravel(), hi.ravel()
    k = free.size

    def from_bits(bits: np.ndarray) -> np.ndarray:
        pts = np.broadcast_to(lo_f, (bits.shape[0], lo_f.size)).copy()
        pts[:, free] = np.where(bits, hi_f[free], lo_f[free])
        return pts.reshape((bits.shape[0],) + shape)

    if n_vert and not subset:
        shifts = np.arange(k, dtype=np.int64)
        for start in range(0, n_vert, chunk):
            idx = np.arange(start, min(start + chunk, n_vert), dtype=np.int64)
            yield from_bits(((idx[:, None] >> shifts) & 1).astype(bool))
    elif n_vert and k <= _MAX_ENUM_BITS:
        idx_all = rng.choice(1 << k, size=n_vert, replace=False)
        shifts = np.arange(k, dtype=np.int64)
        for start in range(0, n_vert, chunk):
            idx = idx_all[start : start + chunk].astype(np.int64)
            yield from_bits(((idx[:, None] >> shifts) & 1).astype(bool))
    elif n_vert:
        # 2^k beyond int64: draw bit rows, drop repeats (vanishingly rare).
        bits = np.zeros((0, k), dtype=bool)
        while bits.shape[0] < n_vert:
            more = rng.integers(0, 2, size=(n_vert - bits.shape[0], k), dtype=np.bool_)
            bits = np.concatenate([bits, more])
            _, first = np.unique(bits, axis=0, return_index=True)
            bits = bits[np.sort(first)]
        for start in range(0, n_vert, chunk):
            yield from_bits(bits[start : start + chunk])

    width = hi - lo
    for start in range(0, n_random, chunk):
        m = min(chunk, n_random - start)
        pts = lo + width * rng.random((m,) + shape)
        # lo + width·u may round past hi; clip so every point is in the box
        yield np.minimum(np.maximum(pts, lo), hi)


# --------------------------------------------------------------------------
# per-branch hulls of sampled solutions


def update_hulls(hulls: np.ndarray | None, solutions: np.ndarray) -> np.ndarray:
    """Merge ``solutions`` (``(..., 8, 9)``, e.g. one :func:`solve_321` chunk)
    into ``hulls`` (``(8, 9, 2)`` ``[min, max]``, or None for none yet).

    Returns a new ``(8, 9, 2)`` array; NaN (non-existing branches) is
    ignored, and a branch never seen stays NaN. Merging chunk by chunk gives
    the same hulls as :func:`branch_hulls` on all the solutions at once.
    """
    s = np.asarray(solutions, dtype=float)
    if s.ndim < 2 or s.shape[-2:] != (8, 9):
        raise InputError(f"solutions must have shape (..., 8, 9), got {s.shape}")
    s = s.reshape((-1, 8, 9))
    # fmin/fmax ignore NaN; the NaN initial value makes an empty or all-NaN
    # reduction NaN instead of an error or a warning
    lo = np.fmin.reduce(s, axis=0, initial=np.nan)
    hi = np.fmax.reduce(s, axis=0, initial=np.nan)
    if hulls is not None:
        h = np.asarray(hulls, dtype=float)
        if h.shape != (8, 9, 2):
            raise InputError(f"hulls must have shape (8, 9, 2), got {h.shape}")
        lo = np.fmin(lo, h[..., 0])
        hi = np.fmax(hi, h[..., 1])
    return np.stack([lo, hi], axis=-1)


def branch_hulls(solutions: np.ndarray) -> np.ndarray:
    """``(m, 8, 9) -> (8, 9, 2)``: ``[min, max]`` per branch and coordinate
    over the samples, ignoring NaN; NaN where a branch never exists.
    Same as ``update_hulls(None, solutions)``."""
    return update_hulls(None, solutions)
