"""certify's verdicts are about the ball, not the box that encloses it.

The ball: position within ``linear_radius`` of the centre's (Euclidean) and
rotation within ``angular_radius`` of its. Its box gives each reference
point ``lin + ang |b|`` on every axis, so it holds poses outside the ball; a
solution there is not in the ball (``none``), whichever path decides.
"""

from __future__ import annotations

import math
from fractions import Fraction as F

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gough_dk_ros import Verdict, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.fastpath import Ball, _ball_relation_numpy, ball_relation
from gough_dk_ros.solver import DKSolver

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too

ROBOT = default_robot()
SOLVER = DKSolver(ROBOT)
TRUTH = make_pose([0.01, -0.02, 0.52], Rotation.from_euler("xyz", [0.02, -0.01, 0.03]).as_quat())
READINGS = inverse_kinematics(ROBOT, TRUTH)
ERRORS = np.full(6, 1e-12)  # the float readings' exact pose is within 1e-11 m of TRUTH
MARGIN = 1e-4  # relative distance to the ball's boundary: 1e-7 m at 1 mm, far above the enclosures' width


def exact_distance2(a, b) -> F:
    return sum((F(x) - F(y)) ** 2 for x, y in zip(a, b))


def certify(center, lin, ang, **kw):
    return SOLVER.certify(READINGS, ERRORS, center=center, linear_radius=lin, angular_radius=ang, **kw)


@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (1 / math.sqrt(3),) * 3, (0.0, -0.6, 0.8)])
@pytest.mark.parametrize("d", [1e-3, 2e-2])  # the fast path decides 1 mm; 20 mm needs the search
def test_a_solution_just_outside_the_ball_in_position_is_none(direction, d) -> None:
    center = make_pose(TRUTH.position + d * np.asarray(direction), TRUTH.orientation)
    d2 = exact_distance2(TRUTH.position, center.position)
    inside, outside = d * (1 + MARGIN), d * (1 - MARGIN)
    assert F(inside) ** 2 > d2 > F(outside) ** 2  # the truth: just inside the one ball, just outside the other
    res = certify(center, inside, 1e-3)
    assert res.status is Verdict.UNIQUE, res.reason
    assert np.allclose(res.solutions[0].pose.position, TRUTH.position, atol=1e-9)
    res = certify(center, outside, 1e-3)
    assert res.status is Verdict.NONE, res.reason  # inside the ball's box (each axis gets lin + ang |b|): unique before
    assert (res.boxes > 0) == (d > 1e-2)


@pytest.mark.parametrize("axis", ["z", "x", "y"])
def test_a_solution_just_outside_the_ball_in_angle_is_none(axis) -> None:
    phi = 2e-3
    center = make_pose(TRUTH.position, (Rotation.from_euler(axis, phi) * Rotation.from_quat(TRUTH.orientation)).as_quat())
    assert certify(center, 1e-4, phi * (1 + MARGIN)).status is Verdict.UNIQUE
    res = certify(center, 1e-4, phi * (1 - MARGIN))
    assert res.status is Verdict.NONE, res.reason


def test_a_jump_of_six_angular_radii_is_none() -> None:
    """The home readings with the centre turned 0.012 rad about z: 6 times
    the angular radius of 2 mrad. It was unique (the box is about 8 times as
    wide in angle as the ball)."""
    home = make_pose([0.0, 0.0, 0.512414])
    center = make_pose(home.position, Rotation.from_euler("z", 0.012).as_quat())
    res = SOLVER.certify(inverse_kinematics(ROBOT, home), np.full(6, 5e-6), center=center, linear_radius=1e-3,
                         angular_radius=2e-3)
    assert res.status is Verdict.NONE, res.reason


def test_another_assembly_mode_outside_the_ball_is_not_unique() -> None:
    """A large ball whose box reaches a flipped assembly mode 2.14 rad from
    the centre, while no real solution lies in the ball (16 real solutions
    by a multistart Newton; the nearest 0.53 rad from the centre). It was
    unique, with the flipped mode."""
    lengths = [0.559314327471017, 0.5640479282492893, 0.5681386525034081, 0.5596959736994717, 0.5648613556899874,
               0.5677714621785146]
    center = make_pose([-0.051025321887141664, 0.16331612282338615, 0.7146852765786228],
                       [0.26470118222643907, -0.002027651282942437, -0.05918986108867809, 0.9625101210389964])
    res = SOLVER.certify(lengths, np.full(6, 1e-15), center=center, linear_radius=0.1537242, angular_radius=0.5,
                         budget_s=10.0)
    assert res.status is Verdict.NONE, res.reason
    assert "outside" in res.reason


def test_ball_relation_is_sound_on_sampled_members_and_the_twins_agree() -> None:
    """On random certified-looking solutions (position bounds, an estimate,
    an orientation bound) near random balls: when the relation says INSIDE
    (OUTSIDE), every sampled pose the solution allows is in (out of) the
    ball; the compiled twin gives the numpy reference's relation."""
    from gough_dk_ros import native
    from gough_dk_ros.results import Solution

    rng = np.random.default_rng(7)
    form = SOLVER.form
    agree = inside = outside = 0
    for _ in range(600):
        q = Rotation.from_rotvec(rng.uniform(-0.3, 0.3, 3))
        p = np.array([*rng.uniform(-0.03, 0.03, 2), 0.5])
        half = 10.0 ** rng.uniform(-7, -3, 3)
        bounds = np.column_stack([p - half, p + half])
        ob = float(10.0 ** rng.uniform(-7, -2))
        lin = float(10.0 ** rng.uniform(-4, -2))
        ang = float(rng.uniform(0.0, 0.05))
        shift = rng.normal(size=3)
        center = make_pose(p + lin * rng.uniform(0.0, 1.6) * shift / np.linalg.norm(shift),
                           (Rotation.from_rotvec(rng.normal(size=3) * ang * rng.uniform(0.0, 1.6) / math.sqrt(3)) * q).as_quat())
        sol = Solution(make_pose(p, q.as_quat()), None, bounds, ob, None)
        ref = _ball_relation_numpy(bounds, sol.pose.orientation, ob, center, lin, ang)
        got = ball_relation(form, sol, center, lin, ang)
        agree += got is ref
        if ref is Ball.BOUNDARY:
            continue
        inside += ref is Ball.INSIDE
        outside += ref is Ball.OUTSIDE
        rc = Rotation.from_quat(center.orientation)
        for k in range(16):  # members: the box's corners and inner points, rotations up to ob from the estimate
            pos = p + half * (rng.choice([-1.0, 1.0], 3) if k < 8 else rng.uniform(-1, 1, 3))
            axis = rng.normal(size=3)
            member = Rotation.from_rotvec(axis / np.linalg.norm(axis) * ob * rng.uniform(0.0, 1.0)) * q
            dist = np.linalg.norm(pos - center.position)
            theta = (rc.inv() * member).magnitude()
            assert (dist <= lin and theta <= ang) == (ref is Ball.INSIDE), (ref, dist, lin, theta, ang)
    assert agree == 600 or not native.available(), agree
    assert inside >= 60 and outside >= 60, (inside, outside)
