"""Calibrated leg sets: the affine sets hold the truth and narrow what the
data determine, certify with them decides the tracker's balls with the truth
inside, and every bound holds against exact arithmetic or sampled members."""

from __future__ import annotations

import dataclasses
import sys
from fractions import Fraction as Fr
from pathlib import Path

import numpy as np
import pytest

from gough_dk_ros.calibrated import ball_widening, centre_robot, prove_true_solution
from gough_dk_ros.calibration.calibrate import leg_truth
from gough_dk_ros.calibration.leg_sets import _quadratic, coefficients_of_box, parameter_box
from gough_dk_ros.calibration.model import MeasurementBoxes
from gough_dk_ros.errors import ModelError
from gough_dk_ros.interval import Interval
from gough_dk_ros.kinematics import inverse_kinematics, make_pose, matrix_to_quat, quat_to_matrix
from gough_dk_ros.results import Verdict
from gough_dk_ros.robot import grandon_321, robot_from_dict, to_dict
from gough_dk_ros.robot.leg_sets import LegSet
from gough_dk_ros.solver import DKSolver

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
from make_calibration_example import poses  # noqa: E402  (the README example's pose generator, one home)
from reproduce_calibration import TRACK_BALL as BALL, scenario as _scenario  # noqa: E402  (the issue's setting, one home)
from reproduce_calibration import feasible_extremes  # noqa: E402  (an inner estimate of the exact set)



pytestmark = pytest.mark.numerics  # certify runs the compiled path or its numpy reference: both passes run these


@pytest.fixture(scope="module")
def scenarios():
    return {radius: _scenario(seed, radius) for seed, radius in ((1, 1e-4), (2, 1e-3), (3, 2e-3))}


def test_leg_sets_hold_the_truth_and_narrow_the_determined_directions(scenarios) -> None:
    for radius, (truth, res, _) in scenarios.items():
        assert res.consistent
        for o in res.legs:
            s = o.leg_set
            c_true = coefficients_of_box(Interval(leg_truth(truth, o.leg)), s.centre, s.basis)
            assert bool(s.coefficient_box().intersect(c_true).is_empty().any()) is False, (radius, o.leg)
            assert parameter_box(s).contains(leg_truth(truth, o.leg)).all()
            assert o.box.contains(leg_truth(truth, o.leg)).all()
            shares = res.direction_shares(o)
            assert shares[0] < 0.1, (radius, o.leg, shares)  # the best-determined direction, to the data's precision
        robot = res.robot()
        assert robot.leg_sets is not None and len(robot.leg_sets) == 6


def test_certify_with_leg_sets_is_unique_with_the_truth_inside(scenarios) -> None:
    """The issue's downstream check: certify with the calibrated file in a
    10 mm, 0.03 rad ball at poses of the measured workspace."""
    for radius, (truth, res, rng) in scenarios.items():
        solver = DKSolver(res.robot())
        for p, axis, angle in poses(truth, np.random.default_rng(int(radius * 1e6)), 4):
            pose = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
            lengths = inverse_kinematics(truth, pose) + np.random.default_rng(7).uniform(-4e-6, 4e-6, 6)
            r = solver.certify(lengths, np.full(6, 5e-6), center=pose, linear_radius=BALL[0], angular_radius=BALL[1],
                               budget_s=5.0)
            assert r.status is Verdict.UNIQUE, (radius, r.reason)
            pb = r.position_bounds
            assert np.all((pb[:, 0] <= p) & (p <= pb[:, 1])), radius
            rel = quat_to_matrix(r.pose.orientation).T @ quat_to_matrix(pose.orientation)
            angle_off = np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))
            assert angle_off <= r.orientation_bound + 1e-12, radius


def test_the_certified_boxes_hold_an_inner_estimate_of_the_exact_set_and_barely_exceed_it(scenarios) -> None:
    """Parameter vectors that fit every measurement box (the extremes of the
    records' linearisation with the pose and reading errors in, pulled back
    until they fit the nonlinear model: ``feasible_extremes``) all lie in the
    certified boxes, and the boxes are at most 1.3 times as wide as what
    those points span, on every parameter (measured: 1.01-1.05 at the
    median, at most 1.22): the certified result is close to the exact set,
    the tightest any sound answer can be."""
    for radius in (1e-3, 2e-3):
        truth, res, _ = scenarios[radius]
        for o in res.legs:
            pts = feasible_extremes(res, o.leg, leg_truth(truth, o.leg))
            assert len(pts) == 14, (radius, o.leg)
            assert o.box.contains(pts).all(), (radius, o.leg)
            ratio = o.box.rad() / ((pts.max(axis=0) - pts.min(axis=0)) / 2)
            assert np.all(ratio <= 1.3), (radius, o.leg, ratio)


def test_readings_of_a_pose_outside_the_ball_are_never_unique(scenarios) -> None:
    truth, res, _ = scenarios[1e-3]
    solver = DKSolver(res.robot())
    for p, axis, angle in poses(truth, np.random.default_rng(5), 3):
        pose = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
        far = make_pose(p + [0.03, 0.0, 0.0], pose.orientation)
        r = solver.certify(inverse_kinematics(truth, far), center=pose, linear_radius=BALL[0], angular_radius=BALL[1])
        assert r.status in (Verdict.NONE, Verdict.UNDECIDED), r.reason


def _psi(robot_x: np.ndarray, pose) -> float:
    """|p + R b - a| - l for the parameters (a, b, l) (float)."""
    r = quat_to_matrix(pose.orientation)
    return float(np.linalg.norm(pose.position + r @ robot_x[3:6] - robot_x[0:3]) - robot_x[6])


def test_the_widening_bounds_every_sampled_geometry_and_pose(scenarios) -> None:
    """|ψ_c - ψ_0| <= W at members of the sets (corners of the coefficient
    box and inside) and poses of the ball (on its boundary and inside)."""
    rng = np.random.default_rng(9)
    for radius, (truth, res, _) in scenarios.items():
        robot = res.robot()
        for p, axis, angle in poses(truth, rng, 3):
            centre = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
            w = ball_widening(robot, centre, *BALL)
            worst = np.zeros(6)
            for _ in range(60):
                d = rng.normal(size=3)
                t = rng.normal(size=3)
                lin, ang = BALL[0] * rng.uniform(0.5, 1.0) ** 0.3, BALL[1] * rng.uniform(0.5, 1.0) ** 0.3
                dq = np.concatenate([np.sin(ang / 2) * t / np.linalg.norm(t), [np.cos(ang / 2)]])
                q = quat_to_matrix(dq) @ quat_to_matrix(centre.orientation)
                pose = make_pose(centre.position + lin * d / np.linalg.norm(d), matrix_to_quat(q))
                for e, s in enumerate(robot.leg_sets):
                    cb = s.coefficient_box()
                    c = np.where(rng.integers(0, 2, 7) == 1, cb.hi, cb.lo) if rng.uniform() < 0.5 else rng.uniform(cb.lo, cb.hi)
                    gap = abs(_psi(s.centre + s.basis @ c, pose) - _psi(s.centre, pose))
                    worst[e] = max(worst[e], gap)
            assert (worst <= w * (1 + 1e-9) + 1e-15).all(), (radius, worst, w)
            assert (w < 1e-3).all(), (radius, w)  # and tight enough to use: the sets' effect, not the box's


def test_the_quadratic_remainder_holds_the_exact_one() -> None:
    """f(x~ + T δ) - f(x~) - g T δ ∈ q(𝛅) (exact rationals), the lemma of
    the coefficients' Newton step, for a basis with a leg-direction column
    (where the remainder nearly vanishes) and δ at corners and inside."""
    rng = np.random.default_rng(21)
    from test_calibration import _exact_f, _frac

    for trial in range(25):
        q_r = rng.normal(size=3) * 0.2
        m = MeasurementBoxes(Interval(np.array([[0.01, -0.02, 0.5]]) + rng.normal(size=(1, 3)) * 0.02),
                             Interval(q_r[None, :]), Interval(np.array([0.45 + rng.normal() * 0.01])))
        x = np.array([-0.097, 0.091, 0.0, -0.03, 0.073, 0.0, 0.05]) + rng.normal(size=7) * 0.01
        t, _ = np.linalg.qr(rng.normal(size=(7, 7)))
        t[:, -1] = np.array([0.1, 0.05, -0.7, 0.0, 0.0, -0.02, 0.7]) / np.linalg.norm([0.1, 0.05, -0.7, 0, 0, -0.02, 0.7])
        t, _ = np.linalg.qr(t[:, ::-1])
        ti = Interval(t)
        d = Interval.around(np.zeros(7), 10 ** rng.uniform(-5, -2.5, 7))
        q = _quadratic(ti, m, d)
        for corner in (True, False):
            dv = np.where(rng.integers(0, 2, 7) == 1, d.hi, d.lo) if corner else rng.uniform(d.lo, d.hi)
            dx = [sum(Fr(float(t[i, j])) * Fr(float(dv[j])) for j in range(7)) for i in range(7)]
            xs = [Fr(float(v)) + dxi for v, dxi in zip(x, dx)]
            args = (_frac(m.position.mid()[0]), _frac(q_r), Fr(float(m.reading.mid()[0])))
            rem = _exact_f(xs, *args) - _exact_f(_frac(x), *args)
            # the exact linear term g T δ
            a, b, l = _frac(x[0:3]), _frac(x[3:6]), Fr(float(x[6]))
            s_ = 1 + sum(v * v for v in _frac(q_r))
            q1, q2, q3 = _frac(q_r)
            n = [[1 + q1 * q1 - q2 * q2 - q3 * q3, 2 * q1 * q2 - 2 * q3, 2 * q1 * q3 + 2 * q2],
                 [2 * q1 * q2 + 2 * q3, 1 - q1 * q1 + q2 * q2 - q3 * q3, 2 * q2 * q3 - 2 * q1],
                 [2 * q1 * q3 - 2 * q2, 2 * q2 * q3 + 2 * q1, 1 - q1 * q1 - q2 * q2 + q3 * q3]]
            rmat = [[n[i][j] / s_ for j in range(3)] for i in range(3)]
            pos = args[0]
            v = [pos[i] + sum(rmat[i][j] * b[j] for j in range(3)) - a[i] for i in range(3)]
            rb_d = [sum(rmat[i][j] * dx[3 + j] for j in range(3)) - dx[i] for i in range(3)]
            linear = 2 * sum(v[i] * rb_d[i] for i in range(3)) - 2 * (args[2] + l) * dx[6]
            assert Fr(float(q.lo[0])) <= rem - linear <= Fr(float(q.hi[0])), (trial, corner)
        assert float(q.rad()[0]) < 1e-3


def test_prove_true_solution_refuses_a_box_without_the_pose(scenarios) -> None:
    truth, res, _ = scenarios[1e-3]
    robot = res.robot()
    p, axis, angle = poses(truth, np.random.default_rng(3), 1)[0]
    pose = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
    lengths = inverse_kinematics(truth, pose)
    far = Interval.around(p + [0.02, 0.0, 0.0], 0.002)
    w = Interval.around(np.zeros(3), 0.002)
    assert prove_true_solution(robot, lengths, np.full(6, 5e-6), pose, far, w) is None
    near = prove_true_solution(robot, lengths, np.full(6, 5e-6), pose, Interval.around(p, 0.005), Interval.around(np.zeros(3), 0.01))
    assert near is not None and near[0].contains(p).all()


def test_the_centre_robot_is_planar_and_exact(scenarios) -> None:
    _, res, _ = scenarios[2e-3]
    c = centre_robot(res.robot())
    assert c.leg_sets is None and not c.base_tolerance.any() and not c.platform_tolerance.any()
    assert np.allclose(c.platform_points[:, 2], c.platform_points[0, 2], atol=1e-12)


def test_robot_files_keep_leg_sets_and_refuse_bad_ones(scenarios) -> None:
    robot = scenarios[1e-4][1].robot()
    back = robot_from_dict(to_dict(robot))
    assert back == robot and back.leg_sets is not None
    assert all(np.array_equal(a.basis, b.basis) and np.array_equal(a.coefficients, b.coefficients)
               for a, b in zip(robot.leg_sets, back.leg_sets))
    data = to_dict(robot)
    bad = [
        ({**data, "leg_sets": data["leg_sets"][:5]}, "list of 6"),
        ({**data, "leg_sets": [{**data["leg_sets"][0], "basis": np.eye(7)[:6].tolist()}] + data["leg_sets"][1:]}, "shape"),
        ({**data, "leg_sets": [{**data["leg_sets"][0], "basis": (2 * np.eye(7)).tolist()}] + data["leg_sets"][1:]}, "orthonormal"),
        ({**data, "leg_sets": [{**data["leg_sets"][0], "coefficients": [[1.0, 0.0]] * 7}] + data["leg_sets"][1:]}, "lo <= hi"),
        ({**data, "leg_sets": [{**data["leg_sets"][0], "centre": [float("nan")] * 7}] + data["leg_sets"][1:]}, "finite"),
        ({**data, "leg_sets": [{"centre": [0.0] * 7}] + data["leg_sets"][1:]}, "exactly the keys"),
    ]
    for d, words in bad:
        with pytest.raises(ModelError, match=words):
            robot_from_dict(d)
    with pytest.raises(ModelError, match="Gough-Stewart"):
        dataclasses.replace(grandon_321(), leg_sets=robot.leg_sets)
    with pytest.raises(ModelError, match="leg_sets"):
        dataclasses.replace(robot, leg_sets=(LegSet(np.zeros(7), np.eye(7), np.zeros((7, 2))),) * 5)


def test_the_summary_says_what_the_data_determined(scenarios) -> None:
    _, res, _ = scenarios[1e-3]
    s = res.summary()
    assert s["tracking_check"]["poses"] > 0 and s["tracking_check"]["unique"] == s["tracking_check"]["poses"]
    assert any("a_z" in d and " l" in d for d in s["undetermined_directions"])  # the base height and offset, together
    leg = s["legs"][0]["leg_set"]
    assert len(leg["coefficient_rad"]) == 7 and leg["of_initial_radius"][0] < 0.1


def test_the_rotation_terms_hold_exp_and_its_left_jacobian() -> None:
    """exp([ω]×) and J_l(ω) (with d(exp([ω]×) z)/dω = -[exp([ω]×) z]× J_l)
    at sampled ω in boxes up to 0.4 rad lie in their enclosures."""
    from scipy.spatial.transform import Rotation

    from gough_dk_ros.calibrated import _rotation_terms

    rng = np.random.default_rng(31)
    for _ in range(40):
        c, r = rng.normal(size=3) * 0.05, 10 ** rng.uniform(-4, -0.8, 3)
        box = Interval.around(c, r)
        ex, jl = _rotation_terms(box)
        for _ in range(5):
            w = rng.uniform(box.lo, box.hi)
            e = Rotation.from_rotvec(w).as_matrix()
            assert ((ex.lo - 1e-13 <= e) & (e <= ex.hi + 1e-13)).all()
            z = rng.normal(size=3)
            num = np.column_stack([(Rotation.from_rotvec(w + 1e-7 * d).apply(z) - Rotation.from_rotvec(w - 1e-7 * d).apply(z)) / 2e-7
                                   for d in np.eye(3)])
            ez = e @ z
            skew = np.array([[0, -ez[2], ez[1]], [ez[2], 0, -ez[0]], [-ez[1], ez[0], 0]])
            # -[ez]x J_l for every J_l in the box: an interval product; check the sampled derivative against it
            prod = Interval(-skew) @ jl
            assert ((prod.lo - 1e-6 <= num) & (num <= prod.hi + 1e-6)).all()


def test_every_geometry_of_the_sets_is_certified_with_its_pose_inside(scenarios) -> None:
    """The adversary's check: true robots drawn from the calibrated sets
    (coefficient-box corners and inside, within the tolerance box; their
    platforms need not be planar), readings of a pose of the workspace,
    certify around a centre 3 mm off: never none or multiple, and a unique
    answer's bounds hold the pose."""
    truth, res, _ = scenarios[2e-3]
    cal = res.robot()
    solver = DKSolver(cal)
    lo = np.column_stack([cal.base_points - cal.base_tolerance, cal.platform_points - cal.platform_tolerance,
                          cal.leg_offsets - cal.leg_offset_tolerance])
    hi = np.column_stack([cal.base_points + cal.base_tolerance, cal.platform_points + cal.platform_tolerance,
                          cal.leg_offsets + cal.leg_offset_tolerance])
    rng = np.random.default_rng(41)
    checked = 0
    for _ in range(15):
        geometry = []
        for e, s in enumerate(cal.leg_sets):
            for _ in range(50):
                k = s.coefficients
                c = np.where(rng.integers(0, 2, 7) == 1, k[:, 1], k[:, 0]) if rng.uniform() < 0.5 else rng.uniform(k[:, 0], k[:, 1])
                x = s.centre + s.basis @ c
                if np.all((x >= lo[e]) & (x <= hi[e])):
                    geometry.append(x)
                    break
        if len(geometry) < 6:
            continue
        (p, axis, angle), = poses(truth, rng, 1)
        pose = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
        rot = quat_to_matrix(pose.orientation)
        lengths = np.array([np.linalg.norm(p + rot @ g[3:6] - g[0:3]) - g[6] for g in geometry]) + rng.uniform(-4e-6, 4e-6, 6)
        centre = make_pose(p + rng.uniform(-3e-3, 3e-3, 3), pose.orientation)
        r = solver.certify(lengths, np.full(6, 5e-6), center=centre, linear_radius=BALL[0], angular_radius=BALL[1], budget_s=5.0)
        assert r.status in (Verdict.UNIQUE, Verdict.UNDECIDED), r.reason
        if r.status is Verdict.UNIQUE:
            pb = r.position_bounds
            assert np.all((pb[:, 0] <= p) & (p <= pb[:, 1]))
            rel = quat_to_matrix(r.pose.orientation).T @ rot
            assert np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1)) <= r.orientation_bound + 1e-12
            checked += 1
    assert checked >= 10


def test_a_budget_that_runs_out_in_any_phase_is_a_timed_out_undecided(scenarios) -> None:
    """The budget is a deadline through the widening, the centre robot and
    the true robot's proof: a short one gives a timed-out undecided (a soft
    stop), never an error; bad input is still an InputError."""
    from gough_dk_ros.errors import InputError

    truth, res, _ = scenarios[1e-3]
    solver = DKSolver(res.robot())
    p, axis, angle = poses(truth, np.random.default_rng(8), 1)[0]
    pose = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
    lengths = inverse_kinematics(truth, pose)
    for budget in (1e-9, 1e-6, 1e-4):
        r = solver.certify(lengths, center=pose, linear_radius=BALL[0], angular_radius=BALL[1], budget_s=budget)
        assert r.status is Verdict.UNDECIDED and r.timed_out, (budget, r.reason)
    for budget in (1e-3, 1.5e-3, 2e-3, 3e-3):  # out of time in the true robot's proof, or in time: never a structural stop
        r = solver.certify(lengths, center=pose, linear_radius=BALL[0], angular_radius=BALL[1], budget_s=budget)
        assert r.status is Verdict.UNIQUE or (r.status is Verdict.UNDECIDED and r.timed_out), (budget, r.reason)
    assert solver.certify(lengths, center=pose, linear_radius=BALL[0], angular_radius=BALL[1]).status is Verdict.UNIQUE
    for bad in ([float("nan")] * 6, [0.5] * 5, [1e300] * 6):
        with pytest.raises(InputError):
            solver.certify(bad, center=pose, linear_radius=BALL[0], angular_radius=BALL[1])


def test_the_enclosure_is_close_to_the_worst_case_of_the_sets(scenarios) -> None:
    """Tight, not only sound: the position half-widths and the orientation
    bound hold every sampled member (geometries at coefficient-box corners,
    readings at their error bounds) and stay within 2.5 times the
    linearised worst case ``|J⁻¹| (W + e)`` (W: the sets' widening at the
    pose, e: the sensor error); before the tightening step it was 2.7."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    truth, res, _ = scenarios[1e-3]
    cal = res.robot()
    solver = DKSolver(cal)
    rng = np.random.default_rng(17)
    for p, axis, angle in poses(truth, rng, 2):
        pose = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
        lengths = inverse_kinematics(truth, pose)
        r = solver.certify(lengths, np.full(6, 5e-6), center=pose, linear_radius=BALL[0], angular_radius=BALL[1])
        assert r.status is Verdict.UNIQUE
        r0 = quat_to_matrix(r.pose.orientation)
        hw = (r.position_bounds[:, 1] - r.position_bounds[:, 0]) / 2

        def legs(y, geometry):
            rot = Rotation.from_rotvec(y[3:]).as_matrix() @ r0
            return np.array([np.linalg.norm(y[:3] + rot @ g[3:6] - g[0:3]) - g[6] for g in geometry])

        centres = [s.centre for s in cal.leg_sets]
        y0 = np.concatenate([r.pose.position, np.zeros(3)])
        jac = np.column_stack([(legs(y0 + 1e-7 * e, centres) - legs(y0 - 1e-7 * e, centres)) / 2e-7 for e in np.eye(6)])
        worst = np.abs(np.linalg.inv(jac)) @ (ball_widening(cal, r.pose, 0.0, 0.0) + 5e-6)
        assert (hw <= 2.5 * worst[:3]).all(), hw / worst[:3]
        assert r.orientation_bound <= 2.5 * np.linalg.norm(worst[3:])
        for _ in range(40):
            geometry = [s.centre + s.basis @ np.where(rng.integers(0, 2, 7) == 1, s.coefficients[:, 1], s.coefficients[:, 0])
                        for s in cal.leg_sets]
            target = lengths + rng.choice([-5e-6, 5e-6], 6)
            sol = least_squares(lambda y: legs(y, geometry) - target, y0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
            if np.max(np.abs(sol.fun)) < 1e-10:
                assert np.all((r.position_bounds[:, 0] <= sol.x[:3]) & (sol.x[:3] <= r.position_bounds[:, 1]))
                assert np.linalg.norm(sol.x[3:]) <= r.orientation_bound * (1 + 1e-9)
