"""gough-dk calibration-plan: poses in a proved workspace, spread for
identifiability, and figures that say what they give against random poses."""

from __future__ import annotations

import json
import io

import numpy as np
import yaml

from gough_dk_ros import cli
from gough_dk_ros.calibration.measurements import MeasurementErrors
from gough_dk_ros.calibration.plan import choose, length_error, plan_calibration, sensitivities
from gough_dk_ros.kinematics import inverse_kinematics, make_pose, quat_to_matrix
from gough_dk_ros.robot import default_robot

ERRORS = MeasurementErrors(position=5e-6, reading=5e-6, axis=5e-6, angle=float(np.radians(1e-3)))
LO = np.array([-0.005, -0.005, 0.505, *np.radians([-2, -2, -2])])
HI = np.array([0.005, 0.005, 0.52, *np.radians([2, 2, 2])])
WORKSPACE = {"workspace": {"x": [-0.005, 0.005], "y": [-0.005, 0.005], "z": [0.505, 0.52], "roll": [-2, 2],
                           "pitch": [-2, 2], "yaw": [-2, 2]}, "angle_unit": "deg"}


def run_cli(*argv) -> tuple[int, dict]:
    out = io.StringIO()
    code = cli.main(list(argv), stdout=out)
    return code, json.loads(out.getvalue().strip().splitlines()[-1])


def _pool(rng, n=400):
    return LO + rng.uniform(size=(n, 6)) * (HI - LO)


def test_a_record_at_a_pose_bounds_the_length_error_there() -> None:
    """The prediction's lemma: |s_t·δ| <= ε_t once pose t is measured, and
    more records never widen the polytope."""
    rng = np.random.default_rng(1)
    robot = default_robot()
    pool = _pool(rng)
    s, eps = sensitivities(robot, pool, ERRORS)
    few = list(range(12))
    test = np.arange(12, 20)
    before = length_error(s[:, few], eps[:, few], 1e-3, s[:, test])
    after = length_error(s[:, few + list(test)], eps[:, few + list(test)], 1e-3, s[:, test])
    assert (after <= before + 1e-15).all()
    assert (after <= eps[:, test].max(1) * (1 + 1e-6)).all()


def test_the_sensitivities_are_the_derivatives_of_the_readings() -> None:
    rng = np.random.default_rng(2)
    robot = default_robot()
    pose6 = _pool(rng, 1)
    s, _ = sensitivities(robot, pose6, ERRORS)
    from gough_dk_ros.kinematics import quaternion_from_rpy

    rot = quat_to_matrix(quaternion_from_rpy(*pose6[0, 3:6]))
    for leg in range(6):
        x = np.concatenate([robot.base_points[leg], robot.platform_points[leg], [robot.leg_offsets[leg]]])

        def reading(v):
            return np.linalg.norm(pose6[0, :3] + rot @ v[3:6] - v[0:3]) - v[6]

        num = np.array([(reading(x + 1e-7 * e) - reading(x - 1e-7 * e)) / 2e-7 for e in np.eye(7)])
        assert np.allclose(s[leg, 0], num, atol=1e-6)


def test_the_choice_covers_the_workspace_better_than_random_poses() -> None:
    """Distinct picks, and each worst-covered pick lowers the largest length
    error over the candidates at least as much as a random design does."""
    rng = np.random.default_rng(3)
    s, eps = sensitivities(default_robot(), _pool(rng, 300), ERRORS)
    picks = choose(s, eps, 20, 1e-3, rng, probes=20)
    assert len(set(picks)) == 20
    test = rng.choice(300, 30, replace=False)
    planned = length_error(s[:, picks], eps[:, picks], 1e-3, s[:, test])
    random = length_error(s[:, test[:20]], eps[:, test[:20]], 1e-3, s[:, test])
    assert np.median(random / planned) > 1.0


def test_the_plan_leaves_less_length_error_than_random_poses() -> None:
    plan = plan_calibration(default_robot(), LO, HI, 14, ERRORS, 1e-3, candidates=300, test_poses=15, random_designs=1,
                            verify=True, seed=4, probes=15)
    assert plan.poses.shape == (14, 6) and ((plan.poses >= LO) & (plan.poses <= HI)).all()
    assert plan.predicted["median_ratio"] > 1.0, plan.predicted
    # the limit (every candidate measured) is a bound on any choice: more records, a smaller polytope
    limit = plan.predicted["limit"]
    assert limit["poses"] == 300 + 64
    assert (np.array(limit["plan_um"]) <= 1.01 * np.array(plan.predicted["plan_um"]) + 0.5).all(), limit  # LP tolerances
    assert limit["median_ratio"] >= 0.99 * plan.predicted["median_ratio"] - 0.01, limit
    assert limit["radii"]["median_ratio"] >= 0.99 * plan.predicted["radii"]["median_ratio"] - 0.01, limit
    assert plan.certified is not None and plan.certified["median_ratio"] > 1.0, plan.certified
    # certified figures are the leg sets' widening: they include the errors the prediction linearises
    assert min(plan.certified["plan_um"]) > 0
    # each parameter's radius, predicted (the polytope's extent) and certified (the calibrated boxes):
    # within the initial radius, and on every leg some parameter well inside it (14 poses with 5 degrees
    # of tilt leave most single parameters undetermined: the length error above is what they fix)
    for fig in (plan.predicted, plan.certified):
        radii = np.array(fig["radii"]["plan_um"]) * 1e-6
        assert radii.shape == (6, 7) and (radii > 0).all() and (radii <= 1e-3 * 1.001).all(), fig["radii"]
        assert (radii.min(axis=1) < 0.7e-3).all(), fig["radii"]


def test_the_command_writes_poses_inside_the_proved_workspace(tmp_path) -> None:
    ws = tmp_path / "ws.yaml"
    ws.write_text(yaml.safe_dump(WORKSPACE))
    out = tmp_path / "plan.yaml"
    code, answer = run_cli("calibration-plan", str(ws), "--poses", "12", "--candidates", "300", "--no-verify",
                           "--no-progress", "-o", str(out))
    assert code == 0, answer
    assert answer["workspace_check"]["status"] == "SINGULARITY_FREE" and answer["workspace_check"]["reachable"] is True
    assert answer["certified_length_error"] is None and answer["predicted_length_error"]["median_ratio"] > 0
    doc = yaml.safe_load(out.read_text())
    robot = default_robot()
    assert len(doc["poses"]) == 12
    for p in doc["poses"]:
        pose = make_pose(p["position"], p["orientation"])
        assert np.allclose(inverse_kinematics(robot, pose), p["legs"])
        assert (np.array(p["position"]) >= LO[:3] - 1e-12).all() and (np.array(p["position"]) <= HI[:3] + 1e-12).all()


def test_the_command_refuses_a_workspace_it_cannot_prove_and_bad_arguments(tmp_path) -> None:
    far = tmp_path / "far.yaml"
    far.write_text(yaml.safe_dump({**WORKSPACE, "workspace": {**WORKSPACE["workspace"], "z": [0.30, 0.35]}}))
    code, answer = run_cli("calibration-plan", str(far), "--no-progress", "-o", str(tmp_path / "p.yaml"))
    assert code == 1 and "not proved reachable" in answer["error"] and not (tmp_path / "p.yaml").exists()
    ws = tmp_path / "ws.yaml"
    ws.write_text(yaml.safe_dump(WORKSPACE))
    for argv, words in ((["--poses", "3"], "at least 7"), (["--radius", "-1"], "--radius"),
                        (["--reading-error", "nan"], "--reading-error"), (["--candidates", "5"], "--candidates")):
        code, answer = run_cli("calibration-plan", str(ws), *argv, "--no-progress", "-o", str(tmp_path / "q.yaml"))
        assert code == 2 and words in answer["error"], (argv, answer)
    code, answer = run_cli("calibration-plan", str(tmp_path / "missing.yaml"), "--no-progress", "-o", str(tmp_path / "q.yaml"))
    assert code == 2 and "missing.yaml" in answer["error"]
