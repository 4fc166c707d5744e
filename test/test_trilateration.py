"""The float 3-2-1 trilateration (Grandon, Daney, Papegay §3.1) and the box
sampler behind the inner estimates.

- known geometric truths: B-points -> lengths -> solve_321 round trips, all
  equations on every branch, mirror images, frame independence (rotations
  keep the branch labels, reflections flip all three signs);
- the paper's Table 1 example at the midpoints of its intervals, and the
  sampled inner hull of its box against the published precision vector
  (Table 2);
- sample_box: vertex counts, chunking, degenerate coordinates; hull merging.
"""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gough_dk_ros.errors import InputError
from gough_dk_ros.trilateration import (
    COLLINEAR_RTOL,
    DEFAULT_CHUNK,
    branch_hulls,
    sample_box,
    solve_321,
    three_spheres,
    update_hulls,
)

pytestmark = pytest.mark.filterwarnings("error")  # NaN branches must be quiet

LEGS = ((0, 0), (1, 0), (2, 0), (3, 1), (4, 1), (5, 2))  # (A_i, B_j), eq. 1
PAIRS = ((0, 1), (0, 2), (1, 2))  # (δ12, δ13, δ23), eq. 2

# Table 1 (mm): midpoints of the intervals; A1, y_A2, z_A2, z_A3 are exact 0.
PAPER_BASE = np.array(
    [
        [0.0, 0.0, 0.0],
        [1000.5, 0.0, 0.0],
        [799.5, 1199.5, 0.0],
        [1800.5, 400.5, 199.5],
        [2099.5, 900.5, 99.5],
        [1300.5, 2199.5, 200.5],
    ]
)
PAPER_LENGTHS = np.array([1105.0, 905.0, 1208.0, 860.0, 806.0, 877.0])
PAPER_DISTS = np.array([1489.5, 1256.5, 1799.5])  # (δ12, δ13, δ23) as printed
PAPER_DISTS_SWAPPED = PAPER_DISTS[[0, 2, 1]]  # δ13 <-> δ23
# Table 2, algorithm 4: half-widths of the enclosure of the selected solution
PAPER_PRECISION = np.array([10.3, 9.57, 6.74, 23.5, 32.8, 7.22, 56.6, 23.1, 25.4])
PAPER_HALF = np.concatenate([np.where(PAPER_BASE.ravel() == 0.0, 0.0, 0.5), np.full(6, 5.0), np.full(3, 0.5)])


def measure(bpts: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact-model lengths (..., 6) and distances (..., 3) of B-points (..., 3, 3)."""
    lengths = np.stack([np.linalg.norm(bpts[..., j, :] - base[..., i, :], axis=-1) for i, j in LEGS], axis=-1)
    dists = np.stack([np.linalg.norm(bpts[..., p, :] - bpts[..., q, :], axis=-1) for p, q in PAIRS], axis=-1)
    return lengths, dists


def residuals(sol: np.ndarray, base: np.ndarray, lengths: np.ndarray, dists: np.ndarray) -> np.ndarray:
    """Relative residuals |‖PQ‖ - L| / L of the 9 equations, (..., 8, 9)."""
    b = sol.reshape(sol.shape[:-1] + (3, 3))
    got_l, got_d = measure(b, base[..., None, :, :])
    want = np.concatenate([lengths, dists], axis=-1)[..., None, :]
    return np.abs(np.concatenate([got_l, got_d], axis=-1) - want) / want


def random_instances(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random base points and B-points in a 1 m cube, general position."""
    return rng.uniform(-1, 1, (n, 6, 3)), rng.uniform(-1, 1, (n, 3, 3))


def step_heights(base: np.ndarray, bpts: np.ndarray) -> np.ndarray:
    """Relative height |n̂·(p - c1)| / |p - c1| of each step's point over its
    plane of centres, (..., 3): the conditioning of the three steps."""
    b1, b2, b3 = bpts[..., 0, :], bpts[..., 1, :], bpts[..., 2, :]
    steps = ((base[..., 0, :], base[..., 1, :], base[..., 2, :], b1), (base[..., 3, :], base[..., 4, :], b1, b2),
             (base[..., 5, :], b1, b2, b3))  # fmt: skip
    out = []
    for c1, c2, c3, p in steps:
        n = np.cross(c2 - c1, c3 - c1)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        v = p - c1
        out.append(np.abs(np.sum(n * v, axis=-1)) / np.linalg.norm(v, axis=-1))
    return np.stack(out, axis=-1)


# -- three_spheres ----------------------------------------------------------------


def test_three_spheres_mirror_images_through_the_plane_of_centres() -> None:
    rng = np.random.default_rng(1)
    c1, c2, c3, p = (rng.uniform(-1, 1, (500, 3)) for _ in range(4))
    r1, r2, r3 = (np.linalg.norm(p - c, axis=-1) for c in (c1, c2, c3))
    plus = three_spheres(c1, c2, c3, r1, r2, r3, np.ones(500))
    minus = three_spheres(c1, c2, c3, r1, r2, r3, -1)
    n = np.cross(c2 - c1, c3 - c1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.isfinite(plus).all() and np.isfinite(minus).all()
    # sign +1 is the positive side of n
    h_plus, h_minus = np.sum(n * (plus - c1), -1), np.sum(n * (minus - c1), -1)
    assert (h_plus >= 0).all() and (h_minus <= 0).all()
    assert np.allclose(h_plus, -h_minus, atol=1e-12)
    # mirror image: the midpoint is in the plane, the difference along n
    assert np.abs(np.sum(n * ((plus + minus) / 2 - c1), -1)).max() < 1e-12
    diff = plus - minus
    assert np.abs(np.cross(diff, n)).max() < 1e-12
    # and the true point is the one on its side
    truth = np.where((np.sum(n * (p - c1), -1) >= 0)[:, None], plus, minus)
    assert np.abs(truth - p).max() < 1e-9
    for pts in (plus, minus):
        for c, r in ((c1, r1), (c2, r2), (c3, r3)):
            assert np.abs(np.linalg.norm(pts - c, axis=-1) - r).max() < 1e-12


def test_three_spheres_nan_where_the_spheres_do_not_meet() -> None:
    c1, c2, c3 = np.zeros(3), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    # too far apart, one inside another, a tangent-free miss above the plane
    for radii in ((0.4, 0.4, 0.9), (3.0, 0.1, 3.0), (0.6, 0.6, 0.6)):
        for s in (1, -1):
            assert np.isnan(three_spheres(c1, c2, c3, *radii, s)).all(), radii
    # batch: only the entry that misses is NaN
    r1 = np.array([1.0, 0.4])
    out = three_spheres(c1, c2, c3, r1, np.array([1.0, 0.4]), np.array([1.0, 0.9]), np.array([1, -1]))
    assert np.isfinite(out[0]).all() and np.isnan(out[1]).all()
    assert np.allclose(out[0], [0.5, 0.5, np.sqrt(0.5)])


def test_three_spheres_nan_for_collinear_or_coincident_centres() -> None:
    c1, c2 = np.zeros(3), np.array([1.0, 1.0, 1.0])
    assert np.isnan(three_spheres(c1, c2, 2 * c2, 1.0, 1.0, 2.0, 1)).all()
    assert np.isnan(three_spheres(c1, c1, np.array([0.0, 1, 0]), 1.0, 1.0, 1.0, 1)).all()
    # nearly collinear: below the threshold NaN, well above it solved
    c1, c2, p = np.zeros(3), np.array([1.0, 0, 0]), np.array([0.5, 0.3, 0.4])
    for off, solved in ((0.5 * COLLINEAR_RTOL, False), (1e-6, True)):
        c3 = np.array([2.0, off, 0.0])
        r = [np.linalg.norm(p - c) for c in (c1, c2, c3)]
        q = three_spheres(c1, c2, c3, *r, np.array([1, -1]))
        assert np.isfinite(q).all() == solved and np.isnan(q).all() != solved
        if solved:
            assert min(np.abs(q - p).max(-1)) < 1e-9


def test_three_spheres_tangent_gives_one_point() -> None:
    c1, c2, c3 = np.zeros(3), np.array([2.0, 0, 0]), np.array([1.0, 1, 0])
    p = three_spheres(c1, c2, c3, 1.0, 1.0, 1.0, np.array([1, -1]))
    assert np.allclose(p, [[1.0, 0, 0], [1.0, 0, 0]])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"c1": np.zeros(2)}, "c1 must have shape"),
        ({"c2": [np.nan, 0, 0]}, "c2 must be finite"),
        ({"r3": -1.0}, "r3 must be non-negative"),
        ({"sign": 0}, "sign must be"),
        ({"sign": [1, 2]}, "sign must be"),
    ],
)
def test_three_spheres_rejects_bad_input(kwargs, message) -> None:
    args = {"c1": np.zeros(3), "c2": [1.0, 0, 0], "c3": [0.0, 1, 0], "r1": 1.0, "r2": 1.0, "r3": 1.0, "sign": 1}
    args.update(kwargs)
    with pytest.raises(InputError, match=re.escape(message)):
        three_spheres(**args)


# -- solve_321: round trips and equations --------------------------------------------


def test_round_trip_random_instances() -> None:
    """B-points -> exact lengths -> solve_321: one branch is the truth, and
    every branch that exists satisfies all 9 equations."""
    rng = np.random.default_rng(321)
    base, bpts = random_instances(rng, 4000)
    lengths, dists = measure(bpts, base)
    sol = solve_321(base, lengths, dists)
    assert sol.shape == (4000, 8, 9)
    exists = np.isfinite(sol).all(-1)
    assert (exists == np.isfinite(sol).any(-1)).all()  # whole rows, never partial
    # all equations, on every existing branch of every instance
    res = residuals(sol, base, lengths, dists)
    assert np.nanmax(res[exists]) < 1e-9
    # the truth is among the branches; the check is meaningful where no step
    # is near its singularity (the point far from its plane of centres)
    good = (step_heights(base, bpts) > 0.05).all(-1)
    assert good.mean() > 0.5
    err = np.abs(sol - bpts.reshape(-1, 1, 9)).max(-1) / np.abs(bpts).reshape(-1, 9).max(-1)[:, None]
    best = np.nanmin(np.where(exists, err, np.inf), axis=-1)
    assert best[good].max() < 1e-9
    # and even near singularities the truth is found to a loose tolerance
    assert np.median(best) < 1e-12 and best.max() < 1e-4


def test_branch_labels_are_the_sides_of_the_three_planes() -> None:
    rng = np.random.default_rng(5)
    base, bpts = random_instances(rng, 2000)
    lengths, dists = measure(bpts, base)
    sol = solve_321(base, lengths, dists)
    for b in range(8):
        s = [(b >> 2) & 1, (b >> 1) & 1, b & 1]
        rows = sol[:, b]
        ok = np.isfinite(rows).all(-1)
        pts = rows[ok].reshape(-1, 3, 3)
        h = [
            np.cross(base[ok, 1] - base[ok, 0], base[ok, 2] - base[ok, 0]),
            np.cross(base[ok, 4] - base[ok, 3], pts[:, 0] - base[ok, 3]),
            np.cross(pts[:, 0] - base[ok, 5], pts[:, 1] - base[ok, 5]),
        ]
        c1 = (base[ok, 0], base[ok, 3], base[ok, 5])
        for k in range(3):
            side = np.sum(h[k] * (pts[:, k] - c1[k]), -1)
            assert (side >= 0).all() if s[k] == 0 else (side <= 0).all(), (b, k)


def test_vectorised_equals_one_by_one_and_broadcasts() -> None:
    rng = np.random.default_rng(7)
    base, bpts = random_instances(rng, 20)
    lengths, dists = measure(bpts, base)
    batch = solve_321(base, lengths, dists)
    for n in range(20):
        np.testing.assert_array_equal(batch[n], solve_321(base[n], lengths[n], dists[n]))
    # one base, many length vectors; leading dims (4, 5)
    many = solve_321(base[0], np.broadcast_to(lengths[0], (4, 5, 6)), dists[0])
    assert many.shape == (4, 5, 8, 9)
    np.testing.assert_array_equal(many[3, 2], batch[0])
    # more samples than one inner block, and none at all
    big = [np.concatenate([x] * 250) for x in (base, lengths, dists)]  # 5000 > one block
    np.testing.assert_array_equal(solve_321(*big)[-20:], batch)
    assert solve_321(np.zeros((0, 6, 3)), np.ones(6), np.ones(3)).shape == (0, 8, 9)


def test_frame_independence_rotations_keep_labels_reflections_flip_them() -> None:
    """Base points in a general frame: a rigid motion moves every branch with
    it; a reflection maps branch b to 7 - b (every side flips)."""
    rng = np.random.default_rng(11)
    base, bpts = random_instances(rng, 200)
    lengths, dists = measure(bpts, base)
    sol = solve_321(base, lengths, dists).reshape(200, 8, 3, 3)
    rot = Rotation.random(200, random_state=3).as_matrix()
    shift = rng.uniform(-5, 5, (200, 3))
    for m, perm in ((rot, np.arange(8)), (rot @ np.diag([1.0, 1.0, -1.0]), 7 - np.arange(8))):
        moved = np.einsum("nij,nkj->nki", m, base) + shift[:, None]
        got = solve_321(moved, lengths, dists).reshape(200, 8, 3, 3)
        want = np.einsum("nij,nbkj->nbki", m, sol) + shift[:, None, None]
        want = want[:, perm]
        same = np.isfinite(got).all((-1, -2)) == np.isfinite(want).all((-1, -2))
        heights = step_heights(base, bpts)
        assert same[(heights > 0.05).all(-1)].all()
        both = np.isfinite(got) & np.isfinite(want)
        assert np.abs(got - want)[both].max() < 1e-8


def test_generic_instance_has_8_pairwise_distinct_branches() -> None:
    sol = solve_321(PAPER_BASE, PAPER_LENGTHS, PAPER_DISTS_SWAPPED)
    assert np.isfinite(sol).all()
    gaps = [np.abs(sol[a] - sol[b]).max() for a, b in itertools.combinations(range(8), 2)]
    assert min(gaps) > 10.0  # mm
    assert residuals(sol, PAPER_BASE, PAPER_LENGTHS, PAPER_DISTS_SWAPPED).max() < 1e-12


def test_degenerate_steps_are_quiet_nan_rows() -> None:
    """A4 == A5 (step 2 undefined) or A1, A2, A3 collinear (step 1): NaN
    rows, no warning (the module runs under pytest's warnings-as-errors)."""
    rng = np.random.default_rng(13)
    base, bpts = random_instances(rng, 3)
    lengths, dists = measure(bpts, base)
    base[0, 4] = base[0, 3]
    base[1, 2] = 2 * base[1, 1] - base[1, 0]
    sol = solve_321(base, lengths, dists)
    assert np.isnan(sol[:2]).all()
    assert np.isfinite(sol[2]).all(-1).any()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((np.zeros((5, 3)), np.ones(6), np.ones(3)), "base must have shape (..., 6, 3)"),
        ((np.zeros((6, 3)), np.ones(5), np.ones(3)), "lengths must have shape (..., 6)"),
        ((np.zeros((6, 3)), np.ones(6), np.ones(2)), "dists must have shape (..., 3)"),
        ((np.full((6, 3), np.inf), np.ones(6), np.ones(3)), "base must be finite"),
        ((np.zeros((6, 3)), -np.ones(6), np.ones(3)), "lengths must be non-negative"),
        ((np.zeros((6, 3)), np.ones(6), [1.0, np.nan, 1.0]), "dists must be finite"),
    ],
)
def test_solve_321_rejects_bad_input(args, message) -> None:
    with pytest.raises(InputError, match=re.escape(message)):
        solve_321(*args)


# -- the paper's example (Table 1, Table 2) -------------------------------------------


def test_table1_midpoint_instance(capsys) -> None:
    """Table 1 at the midpoints of all intervals, δ as printed: no real
    branch: the third step misses by more than 139 mm on each of the four
    (B1, B2), and no branch was found anywhere in the box either (all 2^21
    vertices and 10^6 interior samples, checked once, not repeated here). With δ13 and δ23
    exchanged all 8 branches are real; that reading is the one that
    reproduces the paper's Table 2 (next test)."""
    sol = solve_321(PAPER_BASE, PAPER_LENGTHS, PAPER_DISTS)
    real = np.isfinite(sol).all(-1)
    swapped = solve_321(PAPER_BASE, PAPER_LENGTHS, PAPER_DISTS_SWAPPED)
    real_swapped = np.isfinite(swapped).all(-1)
    with capsys.disabled():
        print(f"\nTable 1 midpoints, δ as printed: {real.sum()} real branches")
        print(f"Table 1 midpoints, δ13 <-> δ23:  {real_swapped.sum()} real branches")
        for b in np.flatnonzero(real_swapped):
            pts = swapped[b].reshape(3, 3)
            coords = ("(" + ", ".join(f"{v:.3f}" for v in p) + ")" for p in pts)
            print(f"  branch {b}: " + "  ".join(f"B{k + 1}={c}" for k, c in enumerate(coords)))
    assert real.sum() == 0
    assert np.isnan(sol).all()
    # B1 and B2 do exist: only the B3 spheres miss
    b1 = three_spheres(PAPER_BASE[0], PAPER_BASE[1], PAPER_BASE[2], *PAPER_LENGTHS[:3], np.array([1, -1]))
    assert np.isfinite(b1).all()
    assert np.allclose(b1[:, :2], swapped[[0, 4], :2]) and np.allclose(b1[:, 2], [799.802, -799.802], atol=1e-3)
    assert real_swapped.sum() == 8
    assert residuals(swapped, PAPER_BASE, PAPER_LENGTHS, PAPER_DISTS_SWAPPED).max() < 1e-12


def test_table2_inner_hull_within_the_published_enclosure() -> None:
    """Sample the Table 1 box (δ13 <-> δ23): the inner hull of branch 0 (all
    sides +1) must fit the published certified half-widths (Table 2,
    algorithm 4) and come close to them (at least 75 % in every
    coordinate), so the published enclosure is not far from sharp."""
    mid = np.concatenate([PAPER_BASE.ravel(), PAPER_LENGTHS, PAPER_DISTS_SWAPPED])
    lo, hi = mid - PAPER_HALF, mid + PAPER_HALF
    hulls = None
    for pts in sample_box(lo, hi, 20000, np.random.default_rng(0), vertices=20000, chunk=8192):
        sol = solve_321(pts[:, :18].reshape(-1, 6, 3), pts[:, 18:24], pts[:, 24:])
        assert np.isfinite(sol[:, 0]).all()  # branch 0 exists on the whole box
        hulls = update_hulls(hulls, sol)
    half = (hulls[0, :, 1] - hulls[0, :, 0]) / 2
    assert (half <= PAPER_PRECISION).all(), half
    assert (half >= 0.75 * PAPER_PRECISION).all(), half / PAPER_PRECISION
    # the midpoint solution is inside its branch's hull
    centre = solve_321(PAPER_BASE, PAPER_LENGTHS, PAPER_DISTS_SWAPPED)
    assert ((hulls[..., 0] <= centre) & (centre <= hulls[..., 1])).all()


# -- sample_box -----------------------------------------------------------------------


@pytest.mark.parametrize("k", [0, 1, 2, 5])
def test_sample_box_yields_exactly_the_2k_vertices(k) -> None:
    lo = np.zeros((2, 3))
    hi = lo.copy()
    hi.ravel()[:k] = np.arange(1, k + 1)
    pts = np.concatenate(list(sample_box(lo, hi, 0, 0)))
    assert pts.shape == (2**k, 2, 3)
    assert len({p.tobytes() for p in pts}) == 2**k
    flat = pts.reshape(2**k, 6)
    assert np.isin(flat, [0.0] + list(range(1, k + 1))).all()
    for c in range(6):
        assert set(flat[:, c]) == ({0.0, float(c + 1)} if c < k else {0.0})


def test_sample_box_chunks_cover_every_point_once_and_stay_inside() -> None:
    rng = np.random.default_rng(3)
    lo = rng.uniform(-1, 0, (4,))
    hi = lo + np.array([1.0, 0.0, 2.0, 0.5])  # coordinate 1 degenerate: k = 3
    chunks = list(sample_box(lo, hi, 10, np.random.default_rng(0), chunk=3))
    assert [len(c) for c in chunks] == [3, 3, 2, 3, 3, 3, 1]  # vertices, then random
    pts = np.concatenate(chunks)
    assert pts.shape == (18, 4)
    assert ((lo <= pts) & (pts <= hi)).all()
    assert (pts[:, 1] == lo[1]).all()
    vert = pts[:8]
    assert len({p.tobytes() for p in vert}) == 8
    assert all(((v == lo) | (v == hi)).all() for v in vert)
    whole = np.concatenate(list(sample_box(lo, hi, 10, np.random.default_rng(0))))
    assert {p.tobytes() for p in whole[:8]} == {p.tobytes() for p in vert}
    interior = pts[8:]
    assert not ((interior == lo) | (interior == hi))[:, [0, 2, 3]].any()


def test_sample_box_random_vertex_subset() -> None:
    lo, hi = np.zeros(5), np.ones(5)
    sub = np.concatenate(list(sample_box(lo, hi, 0, 1, vertices=10, chunk=4)))
    assert sub.shape == (10, 5) and len({p.tobytes() for p in sub}) == 10
    assert np.isin(sub, [0.0, 1.0]).all()
    assert len(np.concatenate(list(sample_box(lo, hi, 0, 1, vertices=100)))) == 32  # all of 2^5
    assert list(sample_box(lo, hi, 0, 1, vertices=False)) == []
    assert list(sample_box(lo, hi, 0, 1, vertices=0)) == []
    # beyond int64 indices: distinct random bit rows
    big_lo, big_hi = np.zeros(80), np.ones(80)
    big = np.concatenate(list(sample_box(big_lo, big_hi, 3, 2, vertices=50)))
    assert big.shape == (53, 80)
    assert len({p.tobytes() for p in big[:50]}) == 50 and np.isin(big[:50], [0.0, 1.0]).all()


def test_sample_box_all_degenerate_is_one_vertex() -> None:
    lo = np.array([[1.0, 2.0], [3.0, 4.0]])
    pts = np.concatenate(list(sample_box(lo, lo, 4, 0)))
    assert pts.shape == (5, 2, 2) and (pts == lo).all()


def test_sample_box_default_chunk_is_pinned() -> None:
    assert DEFAULT_CHUNK == 65536
    lo, hi = np.zeros(17), np.ones(17)  # 2^17 vertices
    assert [len(c) for c in sample_box(lo, hi, 1, 0)] == [65536, 65536, 1]


@pytest.mark.parametrize(
    ("lo", "hi", "kwargs", "message"),
    [
        (np.zeros(2), np.ones(3), {}, "lo and hi must have the same shape"),
        (np.ones(2), np.zeros(2), {}, "box must have lo <= hi"),
        (np.zeros(2), np.array([1.0, np.inf]), {}, "box bounds must be finite"),
        (np.zeros(2), np.ones(2), {"n_random": -1}, "n_random must be a non-negative integer"),
        (np.zeros(2), np.ones(2), {"chunk": 0}, "chunk must be a positive integer"),
        (np.zeros(2), np.ones(2), {"vertices": -3}, "vertices must be a bool or a non-negative integer"),
        (np.zeros(63), np.ones(63), {}, "2^63 vertices cannot be enumerated"),
    ],
)
def test_sample_box_checks_arguments_at_the_call(lo, hi, kwargs, message) -> None:
    n_random = kwargs.pop("n_random", 0)
    with pytest.raises(InputError, match=re.escape(message)):
        sample_box(lo, hi, n_random, 0, **kwargs)  # no next(): eager


# -- hulls ----------------------------------------------------------------------------


def test_branch_hulls_ignore_nan_and_merge_across_chunks() -> None:
    rng = np.random.default_rng(9)
    sol = rng.normal(size=(100, 8, 9))
    sol[rng.random((100, 8)) < 0.3] = np.nan
    sol[:, 5] = np.nan  # branch 5 never exists
    h = branch_hulls(sol)
    assert h.shape == (8, 9, 2)
    assert np.isnan(h[5]).all() and np.isfinite(np.delete(h, 5, axis=0)).all()
    for b in (0, 3, 7):
        rows = sol[:, b][np.isfinite(sol[:, b]).all(-1)]
        np.testing.assert_array_equal(h[b, :, 0], rows.min(0))
        np.testing.assert_array_equal(h[b, :, 1], rows.max(0))
    merged = None
    for part in np.array_split(sol, 7):
        merged = update_hulls(merged, part)
    np.testing.assert_array_equal(merged, h)
    assert np.isnan(branch_hulls(np.empty((0, 8, 9)))).all()
    np.testing.assert_array_equal(update_hulls(h, np.empty((0, 8, 9))), h)
    with pytest.raises(InputError, match=re.escape("solutions must have shape (..., 8, 9)")):
        branch_hulls(np.zeros((3, 8)))
    with pytest.raises(InputError, match=re.escape("hulls must have shape (8, 9, 2)")):
        update_hulls(np.zeros((8, 9)), sol)
