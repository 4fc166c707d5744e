"""The contractors never lose a solution: checked against exact solutions
(Fractions) on every robot, through the dispatching functions, so that the
compiled and the numpy paths are each tested by the suite's two passes."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gough_dk_ros import default_robot, make_pose, native
from gough_dk_ros.contractors import LinearFilter, contract, linear_contract, shave
from gough_dk_ros.existence import quadratic_krawczyk
from gough_dk_ros.interval import Interval
from gough_dk_ros.regions import tighten_region
from gough_dk_ros.robot import PLANAR_66_POSE, canonical_triangle, grandon_321, planar_66_instance, random_planar_robot
from gough_dk_ros.robot import Robot
from gough_dk_ros.solver import DKSolver

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too


def _exact_values(coef, anchors, x) -> np.ndarray:
    """sum_c (sum_k coef_ek x_kc - a_ec)^2 for each row, in Fractions, then
    the two doubles around each (an enclosure of the exact value)."""
    xs = [Fraction(v) for v in x]
    out = []
    for c_e, a_e in zip(coef, anchors):
        u = [sum(Fraction(c_e[k]) * xs[3 * k + j] for k in range(3)) - Fraction(a_e[j]) for j in range(3)]
        out.append(float(sum(t * t for t in u)))
    v = np.array(out)
    return np.nextafter(v, -np.inf), np.nextafter(v, np.inf)


def _exact_problem(form, x):
    """A formulation and right-hand sides of which ``x`` is an exact
    solution: anchors at the lower ends of their boxes (inside them), the
    nine right-hand sides and the redundant distances enclosing the exact
    values at ``x``."""
    coef, anchors = form.hc4_coef, form.hc4_anchor_iv.lo
    lo, hi = _exact_values(coef, anchors, x)
    exact = dataclasses.replace(form, extra_dist2=Interval._raw(lo[9:], hi[9:]))
    return exact, Interval._raw(lo[:9], hi[:9])


def _cases():
    d = default_robot()
    tol = np.full((6, 3), 3e-5)
    uncertain = dataclasses.replace(d, base_tolerance=tol, platform_tolerance=tol, name="uncertain")
    rng = np.random.default_rng(4)
    base = [[0, 0, 0], [0.9841, 0, 0], [0.4036, 1.1498, 0], [1.7279, 1.2767, 0.0284], [1.5687, 1.2051, 0.1097], [0.8738, 0.4086, 0.1524]]
    tri = canonical_triangle(1.1017852420638357, 1.2608187346756694, 1.174983375089277)
    r321 = Robot(architecture="3-2-1", base_points=base, platform_points=tri[[0, 0, 0, 1, 1, 2]],
                 leg_range=[[0.05, 4.0]] * 6, sensor_error=[1e-5] * 6, name="321_points")
    return [
        (d, make_pose([0.01, 0, 0.52])), (uncertain, make_pose([0, 0.01, 0.515])),
        (planar_66_instance(), make_pose(*PLANAR_66_POSE)), (random_planar_robot(rng), make_pose([0, 0, 0.65])),
        (r321, make_pose([0.5, 0.5, 1.0])), (grandon_321(), make_pose([0.6, 0.5, 0.9])),
    ]


_COMPILED = native.extension() is not None
SHAVED = 3 if _COMPILED else 1
"""Boxes shaved a trial: 3B's own steps are the same Python on both paths and
HC4 is the same bit for bit (test_kernel.py), so on the numpy path, where
each of 3B's thousands of HC4 calls costs milliseconds, one box once a robot
is enough."""


@pytest.mark.parametrize("robot,pose", _cases(), ids=lambda v: getattr(v, "name", ""))
def test_contract_and_shave_keep_an_exact_solution(robot, pose) -> None:
    """``contract`` (the shared-point equations, HC4, the linear filters) and
    ``shave`` (3B) on random boxes around an exact solution: it stays in
    every contracted box."""
    rng = np.random.default_rng(8)
    solver = DKSolver(robot)
    form = solver.form
    for trial in range(40):
        x = form.pose_to_x(make_pose(pose.position + rng.uniform(-0.02, 0.02, 3), pose.orientation))
        exact, rhs = _exact_problem(form, x)
        filt = solver.filters(rhs, above_base=True, joint_limits=False)
        keep = filt.size == 0 or (filt.a @ x >= filt.b_prune + 1e-9).all()  # the filter's own margin aside
        w = 10 ** rng.uniform(-7, -1, (30, 1)) * rng.uniform(0.1, 1, (30, 9))
        lo = x - w * rng.uniform(0, 1, (30, 9))
        hi = x + w * rng.uniform(0, 1, (30, 9))
        for passes, tol in ((2, 0.0), (20, 1e-3)):
            clo, chi = contract(exact, rhs, lo, hi, filt if keep else None, passes, tol)
            assert ((clo <= x) & (x <= chi)).all(), (robot.name, trial)
        if trial % 10 == 0 and (trial == 0 or _COMPILED):
            slo, shi = shave(exact, rhs, lo[:SHAVED], hi[:SHAVED], filt if keep else None)
            assert ((slo <= x) & (x <= shi)).all(), (robot.name, trial)


def test_linear_contract_keeps_a_point_of_a_cancelling_sum() -> None:
    """a . x summed with cancellation: the float sum of the terms' upper
    bounds (1.0e14 apart) fell below the exact sum and a point on the
    constraint was dropped. Lemma 2 needs the sum of the magnitudes."""
    x = np.array([0.23643249400513433, 0.9009273926518706, -71168077456073.25, 897298894274.4877, -37633709597902.91,
                  -153347102.0548487, 6554051876408.835, -18160.172726167744, 991873.7534611899])
    exact = sum(Fraction(v) for v in x)
    b = float(exact)
    if Fraction(b) > exact:
        b = math.nextafter(b, -math.inf)
    filt = LinearFilter(np.ones((1, 9)), np.array([b]), np.array([b]), ("sum",))
    lo, hi = linear_contract(filt, x[None], x[None])
    assert ((lo <= x) & (x <= hi)).all()


@settings(max_examples=300, deadline=None)
@given(
    x=st.lists(st.floats(-1e15, 1e15, allow_nan=False), min_size=9, max_size=9),
    a=st.lists(st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.3, 1.0, 3.0]), min_size=9, max_size=9),
    w=st.floats(0.0, 10.0),
)
def test_linear_contract_keeps_every_point_that_satisfies_the_constraint(x, a, w) -> None:
    x, a = np.array(x), np.array(a)
    exact = sum(Fraction(p) * Fraction(q) for p, q in zip(a, x))
    b = float(exact)
    if Fraction(b) > exact:
        b = math.nextafter(b, -math.inf)
    filt = LinearFilter(a[None], np.array([b]), np.array([b]), ("c",))
    lo, hi = linear_contract(filt, (x - w)[None], (x + w)[None])
    assert ((lo <= x) & (x <= hi)).all()


# -- the second-order enclosure -----------------------------------------------------------


def _members(form, pose, rng, n):
    """``n`` exact members of the family near ``pose``: poses within 10 µm and
    10 µrad and anchors drawn in their boxes, with the nine right-hand sides
    enclosing the exact values (Fractions) at each; returns the points and
    the hull of those right-hand sides (every member is then a solution of
    it)."""
    a_lo, a_hi = form.anchor_iv.lo, form.anchor_iv.hi
    xs, los, his = [], [], []
    for _ in range(n):
        turn = Rotation.from_rotvec(rng.uniform(-1e-5, 1e-5, 3)) * Rotation.from_quat(pose.orientation)
        x = form.pose_to_x(make_pose(pose.position + rng.uniform(-1e-5, 1e-5, 3), turn.as_quat()))
        a = a_lo + rng.uniform(0, 1, a_lo.shape) * (a_hi - a_lo)
        a = np.minimum(np.maximum(a, a_lo), a_hi)
        lo, hi = _exact_values(form.coef, a, x)
        xs.append(x), los.append(lo), his.append(hi)
    return np.array(xs), Interval._raw(np.min(los, axis=0), np.max(his, axis=0))


@pytest.mark.parametrize("robot,pose", _cases(), ids=lambda v: getattr(v, "name", ""))
def test_quadratic_krawczyk_keeps_exact_members(robot, pose) -> None:
    """existence.quadratic_krawczyk on random boxes around exact members of
    the family (anchors anywhere in their boxes), with C the inverse at the
    midpoint or a perturbed one (any C keeps the enclosure): every member
    stays in ``X ∩ Kq(X)``; and the operator does contract."""
    rng = np.random.default_rng(12)
    form = DKSolver(robot).form
    shrank = 0
    for trial in range(15):
        xs, rhs = _members(form, make_pose(pose.position + rng.uniform(-0.01, 0.01, 3), pose.orientation), rng, 6)
        lo0, hi0 = xs.min(axis=0), xs.max(axis=0)
        w = 10 ** rng.uniform(-6, -2, (20, 1)) * rng.uniform(0.2, 1, (20, 9))
        lo, hi = lo0 - w * rng.uniform(0, 1, (20, 9)), hi0 + w * rng.uniform(0, 1, (20, 9))
        mid = lo + rng.uniform(0, 1, (20, 9)) * (hi - lo)
        c = np.linalg.inv(form.jacobian(mid)) * (1 + rng.uniform(-0.05, 0.05, (20, 9, 9)) * (trial % 2))
        k = quadratic_krawczyk(form, rhs, Interval._raw(lo, hi), mid, c)
        klo, khi = np.maximum(lo, k.lo), np.minimum(hi, k.hi)
        for x in xs:
            assert ((klo <= x) & (x <= khi)).all(), robot.name
        shrank += int(((khi - klo) < 0.9 * (hi - lo)).any(axis=1).sum())
    assert shrank > 50, shrank  # of 300 boxes; Grandon's wide family shrinks fewest (about 80)


def test_tighten_region_keeps_exact_members_of_the_tolerance_family() -> None:
    """regions.tighten_region on the default robot with ±0.1 mm on every
    base and platform coordinate: a cube around exact members shrinks and
    keeps every one of them."""
    rng = np.random.default_rng(5)
    tol = np.full((6, 3), 1e-4)
    robot = dataclasses.replace(default_robot(), base_tolerance=tol, platform_tolerance=tol)
    form = DKSolver(robot).form
    for _ in range(5):
        xs, rhs = _members(form, make_pose([0.0, 0.0, 0.512414]), rng, 12)
        box = Interval._raw(xs.min(axis=0) - 0.02, xs.max(axis=0) + 0.02)
        lo, hi = tighten_region(form, rhs, box)
        assert ((lo[0] <= xs) & (xs <= hi[0])).all()
        assert ((hi - lo) < 0.5 * (box.hi - box.lo)).all()
