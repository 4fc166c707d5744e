"""Known geometric truths for certify and solve_all (the second layer of tests, after the exact-arithmetic oracles).

- IK -> certify round trips on random planar robots: the true pose lies in
  the certified bounds, for lengths anywhere in the error box;
- a near-singular case with two assembly modes in the ball: "multiple";
- a ball away from the true pose: "none";
- solve_all against many random Newton restarts, and the mirror symmetry of
  a planar base.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gough_dk_ros import InputError, Proof, Verdict, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.existence import analyse, newton
from gough_dk_ros.kinematics import quat_to_matrix, rotation_angle
from gough_dk_ros.robot import PLANAR_66_POSE, planar_66_instance, random_planar_robot
from gough_dk_ros.interval import Interval
from gough_dk_ros.search import SearchSettings, Unproved, _carve
from gough_dk_ros.solver import DKSolver

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too


def rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()


def mirror_z(pose):
    """The reflection of a planar-platform pose through the base plane z = 0,
    as a proper pose (the platform's own plane absorbs the reflection)."""
    r = quat_to_matrix(pose.orientation)
    s = np.diag([1.0, 1.0, -1.0])
    rm = s @ r @ s  # reflect, then flip the platform normal (z_p = 0 plane)
    return make_pose(s @ pose.position, Rotation.from_matrix(rm).as_quat())


def assert_pose_in_solution(pose, sol, *, slack: float = 1e-12) -> None:
    b = sol.position_bounds
    assert (b[:, 0] - slack <= pose.position).all() and (pose.position <= b[:, 1] + slack).all(), (pose.position, b)
    assert rotation_angle(pose.orientation, sol.pose.orientation) <= sol.orientation_bound + 1e-12


@pytest.fixture(scope="module")
def default_solver() -> DKSolver:
    return DKSolver(default_robot())


# -- round trips ---------------------------------------------------------------


def test_round_trips_random_planar_robots() -> None:
    """Random robots, random poses, lengths perturbed anywhere in the error
    box (vertices and interior): the truth is always inside the bounds, and
    a ball containing the truth is never called "none"."""
    rng = np.random.default_rng(2024)
    unique = 0
    trials = 0
    for _ in range(6):
        robot = random_planar_robot(rng)
        solver = DKSolver(robot)
        for _ in range(5):
            pos = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.5, 0.8)])
            truth = make_pose(pos, rpy(*rng.uniform(-0.15, 0.15, 3)))
            exact = inverse_kinematics(robot, truth)
            err = robot.sensor_error
            # the true lengths are anywhere within the error of the readings
            shift = err * (rng.choice([-1.0, 1.0], 6) if rng.random() < 0.5 else rng.uniform(-1, 1, 6))
            readings = exact + shift
            center = make_pose(pos + rng.uniform(-2e-3, 2e-3, 3), truth.orientation)
            res = solver.certify(readings, center=center, linear_radius=5e-3, angular_radius=0.02, budget_s=10)
            trials += 1
            assert res.status is not Verdict.NONE, res.reason
            if res.status is Verdict.UNIQUE:
                unique += 1
                assert len(res.solutions) == 1
                assert_pose_in_solution(truth, res.solutions[0])
                assert res.complete
                assert {Proof.KANTOROVICH, Proof.KRAWCZYK} & set(res.proofs)
            elif res.status is Verdict.MULTIPLE:
                assert any(_contains(s, truth) for s in res.solutions)
    assert unique >= 0.9 * trials


def _contains(sol, pose) -> bool:
    b = sol.position_bounds
    return bool(((b[:, 0] <= pose.position) & (pose.position <= b[:, 1])).all())


def test_enclosure_contains_every_vertex_solution(default_solver: DKSolver) -> None:
    """The B-point enclosure holds the exact solution of all 64 length
    vectors at the vertices of the error box (point solves by Newton)."""
    robot = default_solver.robot
    form = default_solver.form
    truth = make_pose([0.01, 0.02, 0.52], rpy(0.05, -0.03, 0.1))
    readings = inverse_kinematics(robot, truth)
    res = default_solver.certify(readings, center=truth, linear_radius=1e-3, angular_radius=1e-3)
    assert res.status is Verdict.UNIQUE
    box = res.solutions[0].bpoints.reshape(9)
    x0 = form.pose_to_x(truth)
    pts = []
    for k in range(64):
        signs = np.array([1.0 if k >> i & 1 else -1.0 for i in range(6)])
        lengths = readings + signs * robot.sensor_error
        x, ok = newton(form, form.rhs(lengths, np.zeros(6)).mid(), x0)
        assert ok
        assert box.contains(x).all()
        pts.append(x)
    # and the enclosure is tight: within 5% of the vertex hull (measured ~0.5%)
    pts = np.array(pts)
    hull = pts.max(axis=0) - pts.min(axis=0)
    assert ((box.hi - box.lo) <= 1.05 * hull + 1e-9).all()


def test_center_far_from_truth_is_none(default_solver: DKSolver) -> None:
    robot = default_solver.robot
    truth = make_pose([0.0, 0.0, 0.52])
    readings = inverse_kinematics(robot, truth)
    center = make_pose([0.1, 0.0, 0.52])
    res = default_solver.certify(readings, center=center, linear_radius=5e-3, angular_radius=0.01)
    assert res.status is Verdict.NONE
    assert res.solutions == ()
    assert res.pose is None and res.position_bounds is None


def test_lengths_out_of_range_is_none(default_solver: DKSolver) -> None:
    readings = np.full(6, 0.52)
    readings[2] = 0.70  # stroke is [0.45, 0.60]
    res = default_solver.certify(readings, center=make_pose([0, 0, 0.5]), linear_radius=0.01, angular_radius=0.01)
    assert res.status is Verdict.NONE
    assert "leg 3 length" in res.reason  # readings[2]: the third leg, named leg3


# -- several solutions in the ball ------------------------------------------------


@pytest.mark.parametrize("h", [0.002, 0.01])
def test_two_assembly_modes_near_flat_singularity_is_multiple(h: float) -> None:
    """A platform a few millimetres above a planar base is near the flat
    singularity; its mirror image through the base plane has the same leg
    lengths. With both in the ball the verdict is "multiple", and both modes
    are among the certified solutions."""
    robot = random_planar_robot(np.random.default_rng(7), leg_range=(0.05, 1.2))
    solver = DKSolver(robot)
    truth = make_pose([0.01, 0.02, h], rpy(0.02, -0.01, 0.17))
    readings = inverse_kinematics(robot, truth)
    center = make_pose([0.01, 0.02, 0.0], rpy(0.0, 0.0, 0.17))
    res = solver.certify(readings, np.full(6, 1e-9), center=center, linear_radius=2 * h, angular_radius=0.05, budget_s=20)
    assert res.status is Verdict.MULTIPLE, res.reason
    assert len(res.solutions) >= 2
    assert any(_contains(s, truth) for s in res.solutions)
    assert any(_contains(s, mirror_z(truth)) for s in res.solutions)
    # With the realistic 5 um error the answer may be undecided, never unique.
    res5 = solver.certify(readings, center=center, linear_radius=2 * h, angular_radius=0.05, budget_s=2)
    assert res5.status in (Verdict.MULTIPLE, Verdict.UNDECIDED)


def test_tiny_budget_is_undecided_not_a_guess() -> None:
    robot = random_planar_robot(np.random.default_rng(7), leg_range=(0.05, 1.2))
    solver = DKSolver(robot)
    truth = make_pose([0.01, 0.02, 0.005], rpy(0.02, -0.01, 0.17))
    readings = inverse_kinematics(robot, truth)
    center = make_pose([0.01, 0.02, 0.0], rpy(0.0, 0.0, 0.17))
    res = solver.certify(readings, center=center, linear_radius=0.01, angular_radius=0.05, budget_s=1e-3)
    assert res.status is Verdict.UNDECIDED
    assert res.solutions == () and res.pose is None
    assert not res.complete


# -- solve_all ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def planar66():
    robot = planar_66_instance()
    solver = DKSolver(robot)
    truth = make_pose(*PLANAR_66_POSE)
    readings = inverse_kinematics(robot, truth)
    return solver, truth, readings


def test_solve_all_above_base_planar_66(planar66) -> None:
    """The reference instance (IBEX finds 4 solutions above the base)."""
    solver, truth, readings = planar66
    out = solver.solve_all(readings, above_base=True, budget_s=60)
    assert out.complete, out.reason
    assert len(out.solutions) == 4
    assert sum(_contains(s, truth) for s in out.solutions) == 1
    for s in out.solutions:
        assert s.certificate.existence_proof is not None
        assert s.certificate.existence.subset(s.certificate.uniqueness).all()
        assert (s.position_bounds[:, 0] > 0.0).any() or s.pose.position[2] > 0
        assert s.pose.position[2] > 0


def test_solve_all_matches_random_newton_restarts(planar66) -> None:
    """Every solution that Newton finds from 400 random starts lies in a
    certified solution, and without the filter the planar base doubles the
    count by mirror symmetry."""
    solver, truth, readings = planar66
    out = solver.solve_all(readings, budget_s=120)
    assert out.complete, out.reason
    assert len(out.solutions) == 8
    form = solver.form
    target = form.rhs(readings, np.zeros(6)).mid()
    rng = np.random.default_rng(5)
    domain = form.search_domain(form.rhs(readings, solver.robot.sensor_error))
    hits = 0
    for _ in range(400):
        x0 = rng.uniform(domain.lo, domain.hi)
        x, ok = newton(form, target, x0, max_iter=40)
        if not ok or np.abs(form.g(x) - target).max() > 1e-9:
            continue
        hits += 1
        assert any(s.bpoints.reshape(9).contains(x).all() for s in out.solutions), x
    assert hits > 20
    for s in out.solutions:  # mirror pairs
        m = mirror_z(s.pose)
        assert any(_contains(t, m) for t in out.solutions)


# -- inputs ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("lengths", "match"),
    [
        ([0.5] * 5, "6 values"),
        ([0.5] * 7, "6 values"),
        ([0.5] * 5 + [float("nan")], "finite"),
        ([0.5] * 5 + [float("inf")], "finite"),
        ([0.5] * 5 + [-0.6], "non-positive"),
        ([[0.5] * 6], "6 values"),
    ],
)
def test_bad_lengths_raise(default_solver: DKSolver, lengths, match: str) -> None:
    with pytest.raises(InputError, match=match):
        default_solver.certify(lengths, center=make_pose([0, 0, 0.5]), linear_radius=0.01, angular_radius=0.01)
    with pytest.raises(InputError, match=match):
        default_solver.solve_all(lengths)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"linear_radius": -1.0}, "linear_radius"),
        ({"linear_radius": float("nan")}, "linear_radius"),
        ({"angular_radius": 4.0}, "angular_radius"),
        ({"angular_radius": -0.1}, "angular_radius"),
        ({"budget_s": 0.0}, "budget_s"),
        ({"budget_s": float("inf")}, "budget_s"),
        ({"budget_s": "1"}, "budget_s must be a number of seconds, got '1'"),
        ({"budget_s": True}, "budget_s must be a number of seconds"),
        ({"center": None}, "center must be a Pose"),
        ({"center": [0, 0, 0.5]}, "center must be a Pose"),
    ],
)
def test_bad_certify_arguments_raise(default_solver: DKSolver, kwargs, match: str) -> None:
    args = {"center": make_pose([0, 0, 0.5]), "linear_radius": 0.01, "angular_radius": 0.01}
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        default_solver.certify([0.52] * 6, **args)


def test_bad_errors_raise(default_solver: DKSolver) -> None:
    with pytest.raises(InputError, match="errors"):
        default_solver.certify([0.52] * 6, [-1e-6] * 6, center=make_pose([0, 0, 0.5]), linear_radius=0.01, angular_radius=0.01)
    with pytest.raises(InputError, match="errors"):
        default_solver.certify([0.52] * 6, [1e-6] * 3, center=make_pose([0, 0, 0.5]), linear_radius=0.01, angular_radius=0.01)


def test_bad_center_raises(default_solver: DKSolver) -> None:
    with pytest.raises(InputError, match="quaternion"):
        make_pose([0, 0, 0.5], [0, 0, 0, 0])
    with pytest.raises(InputError, match="finite"):
        make_pose([0, float("nan"), 0.5])


def test_carving_a_known_solution_keeps_every_point_outside_its_region() -> None:
    """search._carve: the slabs and the region cover each box that holds the
    solution's point (points sampled on a grid that includes every bound),
    no slab reaches into the region's interior, and boxes without the point
    pass unchanged with their per-box data."""
    rng = np.random.default_rng(41)
    for _ in range(200):
        x = rng.uniform(-1, 1, 9)
        r = rng.uniform(0.01, 0.5)
        reg = Interval._raw(x - r * rng.uniform(0.2, 1, 9), x + r * rng.uniform(0.2, 1, 9))
        found = [Unproved([Interval._raw(x - 1e-3, x + 1e-3), reg], x)]
        w = rng.uniform(0.01, 1.0, (4, 9))
        lo = x - w * rng.uniform(0, 1, (4, 9))
        hi = lo + w
        lo[3] = x + 0.1  # a box beside the point
        tag = np.arange(4.0)
        n, clo, chi, ctag = _carve(found, lo, hi, tag)
        assert n == 1  # the box beside the point, then the slabs
        assert list(ctag[: (ctag == 3).sum()]) == [3.0] and np.array_equal(clo[0], lo[3])
        slabs = ctag != 3
        assert 1 <= slabs.sum() <= 3 * 18
        strict = (clo[slabs] > reg.lo) & (chi[slabs] < reg.hi)
        assert not strict.all(axis=1).any()  # no slab reaches inside the region on every axis
        for b in range(3):
            grid = np.array([rng.choice([lo[b, i], hi[b, i], reg.lo[i], reg.hi[i], rng.uniform(lo[b, i], hi[b, i])], 64)
                             for i in range(9)]).T
            grid = grid[((grid >= lo[b]) & (grid <= hi[b])).all(axis=1)]
            mine = ctag == b
            in_slab = ((grid[:, None] >= clo[mine]) & (grid[:, None] <= chi[mine])).all(axis=2).any(axis=1)
            in_reg = ((grid >= reg.lo) & (grid <= reg.hi)).all(axis=1)
            assert (in_slab | in_reg).all()


# -- settings and layering ----------------------------------------------------------


def test_search_defaults_are_pinned() -> None:
    """Docstrings give each default a reason; this keeps code and docs in step."""
    s = SearchSettings()
    assert (s.batch, s.hc4_passes, s.hc4_tol, s.krawczyk_width, s.min_width, s.smear_rounds) == (2048, 2, 0.03, 0.02, 1e-9, 4)
    assert (s.newton_width, s.newton_ratio, s.max_boxes, s.min_width_error_ratio, s.gauss_seidel_width) == (0.1, 8.0, 2_000_000, 0.1, 0.3)
    import inspect

    assert inspect.signature(analyse).parameters["krawczyk_steps"].default == 1
    assert inspect.signature(newton).parameters["max_iter"].default == 12


def test_core_never_imports_rclpy() -> None:
    code = "import sys, gough_dk_ros, gough_dk_ros.solver, gough_dk_ros.cli; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_kantorovich_is_used_on_a_regular_pose(default_solver: DKSolver) -> None:
    form = default_solver.form
    truth = make_pose([0.0, 0.01, 0.52], rpy(0.02, 0.0, 0.05))
    readings = inverse_kinematics(default_solver.robot, truth)
    rhs = form.rhs(readings, default_solver.robot.sensor_error)
    x, ok = newton(form, rhs.mid(), form.pose_to_x(truth))
    a = analyse(form, rhs, x)
    assert a.existence_proof.value == "kantorovich"
    assert a.uniqueness_proof.value == "inflation"
    assert a.uniqueness_radius > 1e-3  # Merlet: inflation beats Kantorovich's ball
    assert a.existence.contains(form.pose_to_x(truth)).all()
    assert math.isfinite(a.uniqueness_radius)


def test_solve_all_symmetric_home_is_honestly_incomplete(default_solver: DKSolver) -> None:
    """At the symmetric home pose of the default robot some assembly modes
    are too ill-conditioned to prove with ±5 µm sensors: the search must say
    so (incomplete, with the reason) rather than run out its budget, and the
    true pose is still among the certified solutions."""
    truth = make_pose([0.0, 0.0, 0.512414])
    readings = inverse_kinematics(default_solver.robot, truth)
    out = default_solver.solve_all(readings, above_base=True, budget_s=60)
    assert not out.complete
    assert "could not be proved" in out.reason
    assert out.time_s < 60
    assert any(_contains(s, truth) for s in out.solutions)


def test_absurd_error_bound_is_refused(default_solver: DKSolver) -> None:
    """The model's rigorous constants assume lengths below twice the stroke's
    maximum; a half-width that reaches beyond is refused, not mis-certified."""
    with pytest.raises(InputError, match="beyond the model's bounds"):
        default_solver.certify([0.52] * 6, [1.0] * 6, center=make_pose([0, 0, 0.5]), linear_radius=0.01, angular_radius=0.01)
