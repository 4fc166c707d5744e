"""The orientation bound: sound on sampled members, and tight.

certify's ``orientation_bound`` is the smaller of the rotation enclosure's
bound (about 4 times the rotation the error box can cause) and the
mean-value bound (:func:`gough_dk_ros.fastpath.mean_value_pose`). The
members are the solutions of the 64 vertex readings of the error box and of
random readings inside it, each solved by Newton to a residual of about
1e-16: their rotations are exact to about 1e-12 rad, six orders below the
margins tested here.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gough_dk_ros import Verdict, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.existence import newton
from gough_dk_ros.kinematics import rotation_angle
from gough_dk_ros.robot import PLANAR_66_POSE, planar_66_instance, random_planar_robot
from gough_dk_ros.solver import DKSolver

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too


def _members(solver: DKSolver, readings: np.ndarray, errors: np.ndarray, start: np.ndarray, rng):
    """Poses of the vertex readings and of random readings of the error box."""
    form = solver.form
    signs = [np.array(s) for s in itertools.product([-1.0, 1.0], repeat=6)]
    signs += [rng.uniform(-1, 1, 6) for _ in range(40)]
    for s in signs:
        target = form.rhs(readings + s * errors, np.zeros(6)).mid()
        x, ok = newton(form, target, start)
        assert ok and np.max(np.abs(form.g(x) - target)) < 1e-13
        yield form.x_to_pose(x)


ROBOTS = [
    ("default", default_robot(), make_pose([0, 0, 0.512414])),
    ("planar_66", planar_66_instance(), make_pose(*PLANAR_66_POSE)),
    ("random", random_planar_robot(np.random.default_rng(5)), make_pose([0, 0, 0.65])),
]


@pytest.mark.parametrize("name,robot,home", ROBOTS, ids=[n for n, *_ in ROBOTS])
def test_the_bounds_hold_every_member_within_1_3_and_1_15_times_their_spread(name, robot, home) -> None:
    """Targets of the tightness work: the orientation bound at most 1.3
    times the largest rotation of the members from the estimate (it was
    about 4 times), the position bounds at most 1.15 times the members'
    reach on every axis; both hold every member."""
    solver = DKSolver(robot)
    rng = np.random.default_rng(11)
    ratios = []
    for _ in range(6):
        pose = make_pose(home.position + rng.uniform(-0.02, 0.02, 3),
                         (Rotation.from_rotvec(rng.uniform(-0.05, 0.05, 3)) * Rotation.from_quat(home.orientation)).as_quat())
        readings = inverse_kinematics(robot, pose)
        errors = np.full(6, 10.0 ** rng.uniform(-6.5, -4.5))
        res = solver.certify(readings, errors, center=pose, linear_radius=0.01, angular_radius=0.1, budget_s=5.0)
        assert res.status is Verdict.UNIQUE, res.reason
        sol = res.solutions[0]
        members = list(_members(solver, readings, errors, solver.form.pose_to_x(pose), rng))
        spread = max(rotation_angle(m.orientation, sol.pose.orientation) for m in members)
        assert spread <= sol.orientation_bound
        ratios.append(sol.orientation_bound / spread)
        lo, hi = sol.position_bounds.T
        at = np.array([m.position for m in members])
        assert ((lo <= at) & (at <= hi)).all()
        est = sol.pose.position
        reach = np.maximum(hi - est, est - lo) / np.max(np.abs(at - est), axis=0)
        assert (reach <= 1.15).all(), reach  # every axis (it was up to 1.34)
    assert max(ratios) <= 1.3, ratios


def _solve_member(base, platform, offsets, readings, start):
    """The pose of one member geometry for one reading vector, by
    Levenberg-Marquardt on the six leg equations from ``start`` (an oracle
    that shares no code with the formulation): residual about 1e-15 m."""
    from scipy.optimize import least_squares

    r0 = Rotation.from_quat(start.orientation)

    def legs(v):
        rot = Rotation.from_rotvec(v[3:]) * r0
        b = v[:3] + rot.apply(platform)
        return np.linalg.norm(b - base, axis=1) - offsets - readings

    out = least_squares(legs, np.concatenate([start.position, np.zeros(3)]), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.max(np.abs(out.fun)) < 1e-12, out.fun
    return out.x[:3], (Rotation.from_rotvec(out.x[3:]) * r0)


def test_the_bounds_hold_members_of_an_uncertain_geometry_and_tighten_its_rotation() -> None:
    """Under uncertain geometry (the README's ±30 µm robot) every member
    (corner and inner geometries of the tolerance boxes, readings anywhere
    in the error box) has its pose inside the position bounds and within the
    orientation bound of the estimate; the bound is under half the rotation
    enclosure's."""
    import dataclasses

    from gough_dk_ros.kinematics import orientation_bound

    nominal = default_robot()
    tol = np.full((6, 3), 3e-5)
    robot = dataclasses.replace(nominal, base_tolerance=tol, platform_tolerance=tol)
    solver = DKSolver(robot)
    rng = np.random.default_rng(4)
    for _ in range(3):
        pose = make_pose([*rng.uniform(-0.01, 0.01, 2), 0.515], Rotation.from_rotvec(rng.uniform(-0.03, 0.03, 3)).as_quat())
        readings = inverse_kinematics(nominal, pose)
        res = solver.certify(readings, center=pose, linear_radius=5e-3, angular_radius=0.05, budget_s=5.0)
        assert res.status is Verdict.UNIQUE, res.reason
        sol = res.solutions[0]
        lo, hi = sol.position_bounds.T
        for k in range(120):
            pick = (lambda t: rng.choice([-1.0, 1.0], t.shape) * t) if k % 2 else (lambda t: rng.uniform(-1, 1, t.shape) * t)
            base, platform = nominal.base_points + pick(tol), nominal.platform_points + pick(tol)
            errs = rng.choice([-1.0, 1.0], 6) * robot.sensor_error * (1.0 if k % 3 else rng.uniform(0, 1))
            p, rot = _solve_member(base, platform, nominal.leg_offsets, readings + errs, sol.pose)
            assert ((lo <= p) & (p <= hi)).all(), (p - lo, hi - p)
            assert (Rotation.from_quat(sol.pose.orientation).inv() * rot).magnitude() <= sol.orientation_bound
        _, rot_box = solver.form.pose_enclosure(sol.bpoints.reshape(9))
        assert sol.orientation_bound < 0.5 * orientation_bound(sol.pose.orientation, rot_box)

