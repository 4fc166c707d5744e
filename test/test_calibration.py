"""Certified calibration (Daney, Papegay, Neumaier): the enclosures against
exact arithmetic, the rigorous LP bounds against exact LP optima, coverage
of the true parameters, inconsistent data, malformed inputs, bags, and the
round trip calibrate -> certify with the output file."""

from __future__ import annotations

import dataclasses
import io
import itertools
import json
import sys
import types
from fractions import Fraction as Fr
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st

from gough_dk_ros import cli
from gough_dk_ros.calibration import (
    CalibrationDataError, MeasurementErrors, NewtonSettings, calibrate, calibrate_leg, load_measurements, simulate,
)
from gough_dk_ros.calibration.measurements import measurements_to_dict, rodrigues_boxes
from gough_dk_ros.calibration.model import MeasurementBoxes, _rotation_derivative_times, residual, rotation, slope
from gough_dk_ros.calibration.safe_lp import box_bounds, dual_bound
from gough_dk_ros.errors import ModelError
from gough_dk_ros.interval import Interval
from gough_dk_ros.kinematics import inverse_kinematics, make_pose
from gough_dk_ros.robot import default_robot, load_robot, to_dict
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.results import Verdict

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
from reproduce_calibration import TABLE_I, consistent_extremes, table_i_robot as _table_i_robot  # noqa: E402  (§V's setup, one home)
from reproduce_calibration import configurations as _configurations  # noqa: E402
EXAMPLE = REPO / "config" / "calibration_example.yaml"
EXAMPLE_TRUTH = REPO / "config" / "calibration_example_truth.yaml"
PAPER_ERRORS = MeasurementErrors(position=5e-6, reading=5e-6, axis=5e-6, angle=float(np.radians(1e-3)))


# --------------------------------------------------------------------------- #
# Exact arithmetic helpers
# --------------------------------------------------------------------------- #
def _exact_f(x, p, q, reading):
    """f(x, M) of §III in Fractions (x, p, q, reading exact rationals)."""
    a, b, l = x[0:3], x[3:6], x[6]
    s = 1 + sum(v * v for v in q)
    q1, q2, q3 = q
    n = [[1 + q1 * q1 - q2 * q2 - q3 * q3, 2 * q1 * q2 - 2 * q3, 2 * q1 * q3 + 2 * q2],
         [2 * q1 * q2 + 2 * q3, 1 - q1 * q1 + q2 * q2 - q3 * q3, 2 * q2 * q3 - 2 * q1],
         [2 * q1 * q3 - 2 * q2, 2 * q2 * q3 + 2 * q1, 1 - q1 * q1 - q2 * q2 + q3 * q3]]
    v = [p[i] + sum(n[i][j] * b[j] for j in range(3)) / s - a[i] for i in range(3)]
    return sum(c * c for c in v) - (reading + l) ** 2


def _frac(arr):
    return [Fr(float(v)) for v in np.ravel(arr)]


def _inside(iv_lo, iv_hi, value) -> bool:
    return Fr(float(iv_lo)) <= value <= Fr(float(iv_hi))


def _random_boxes(rng, p, wide):
    """Measurement boxes of ``p`` records; ``wide`` boxes make the centred
    form's first-order term dominate, so a wrong derivative shows."""
    rp, rq, rl = (1e-3, 2e-2, 1e-3) if wide else (5e-6, 1e-5, 5e-6)
    return MeasurementBoxes(
        Interval.around(rng.normal(size=(p, 3)) * 0.05 + [0, 0, 0.5], rp),
        Interval.around(rng.normal(size=(p, 3)) * 0.2, rq),
        Interval.around(rng.normal(size=p) * 0.02, rl),
    )


def _point_in(rng, iv: Interval, corner: bool):
    t = rng.integers(0, 2, iv.shape) if corner else rng.uniform(0, 1, iv.shape)
    return np.where(t == 1, iv.hi, iv.lo) if corner else np.clip(iv.lo + t * (iv.hi - iv.lo), iv.lo, iv.hi)


# --------------------------------------------------------------------------- #
# The leg model (eq. 4, 6)
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("wide", [False, True])
def test_residual_encloses_exact_values_over_the_measurement_boxes(wide) -> None:
    rng = np.random.default_rng(11 if wide else 12)
    for trial in range(40):
        m = _random_boxes(rng, 4, wide)
        x = np.array([-0.097, 0.091, 0.0, -0.03, 0.073, 0.0, 0.5]) + rng.normal(size=7) * 0.01
        enc = residual(x, m)
        for k in range(4):
            for corner in (True, False, True):
                p, q, r = (_point_in(rng, v[k], corner) for v in (m.position, m.rodrigues, m.reading))
                exact = _exact_f(_frac(x), _frac(p), _frac(q), Fr(float(r)))
                assert _inside(enc.lo[k], enc.hi[k], exact), (trial, k, corner)


def test_slope_is_exact_for_the_quadratic_equations() -> None:
    """f(x, M) - f(x~, M) ∈ S(𝐱, 𝐌)·(x - x~) in exact arithmetic, for x at
    corners and inside the box, and M anywhere in its box."""
    rng = np.random.default_rng(13)
    for trial in range(30):
        m = _random_boxes(rng, 3, wide=trial % 2 == 0)
        centre = np.array([-0.097, 0.091, 0.0, -0.03, 0.073, 0.0, 0.5]) + rng.normal(size=7) * 0.01
        box = Interval.around(centre, 10 ** rng.uniform(-5, -2))
        mid = box.mid()
        s = slope(box, mid, m)
        for k in range(3):
            x = _point_in(rng, box, corner=trial % 3 == 0)
            p, q, r = (_point_in(rng, v[k], False) for v in (m.position, m.rodrigues, m.reading))
            diff = _exact_f(_frac(x), _frac(p), _frac(q), Fr(float(r))) - _exact_f(_frac(mid), _frac(p), _frac(q), Fr(float(r)))
            d = [Fr(float(a)) - Fr(float(c)) for a, c in zip(x, mid)]
            lo = sum(min(Fr(float(s.lo[k, j])) * d[j], Fr(float(s.hi[k, j])) * d[j]) for j in range(7))
            hi = sum(max(Fr(float(s.lo[k, j])) * d[j], Fr(float(s.hi[k, j])) * d[j]) for j in range(7))
            assert lo <= diff <= hi, (trial, k)


def test_rotation_matches_the_quaternion_rotation_and_its_derivative() -> None:
    rng = np.random.default_rng(14)
    from gough_dk_ros.kinematics import quat_to_matrix

    for _ in range(50):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        theta = rng.uniform(0, 2.5)
        q = axis * np.tan(theta / 2)
        r = rotation(Interval(q))
        want = quat_to_matrix([*(np.sin(theta / 2) * axis), np.cos(theta / 2)])
        assert np.all(r.lo - 1e-12 <= want) and np.all(want <= r.hi + 1e-12)
        b = rng.normal(size=3) * 0.1
        d = _rotation_derivative_times(Interval(q), r, Interval(b))
        h = 1e-6
        for i in range(3):
            e = np.eye(3)[i] * h
            fd = (quat_free(q + e) @ b - quat_free(q - e) @ b) / (2 * h)
            assert np.allclose(d.mid()[:, i], fd, atol=1e-7)


def quat_free(q):
    """R(q) of §III in floats."""
    s = 1 + q @ q
    cross = np.array([[0, -q[2], q[1]], [q[2], 0, -q[0]], [-q[1], q[0], 0]])
    return ((1 - q @ q) * np.eye(3) + 2 * np.outer(q, q) + 2 * cross) / s


def test_rodrigues_boxes_hold_every_rotation_within_the_axis_and_angle_errors() -> None:
    """Truth drawn at the edges of the error model: unit axes within ± axis
    of the measured one and angles within ± angle."""
    rng = np.random.default_rng(15)
    ea, eg = 1e-3, 1e-3
    for _ in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        theta = rng.uniform(0, 3.0)
        quat = np.array([*(np.sin(theta / 2) * axis), np.cos(theta / 2)])
        box = rodrigues_boxes(quat[None], ea, eg)[0]
        for _ in range(5):
            u = axis + rng.uniform(-1, 1, 3) * ea
            u /= np.linalg.norm(u)
            if np.any(np.abs(u - axis) > ea):
                continue
            th = theta + rng.choice([-1.0, 1.0]) * eg * rng.uniform(0.9, 1.0)
            true_q = [Fr(float(v)) for v in u * np.tan(th / 2)]
            assert all(_inside(box.lo[i], box.hi[i], true_q[i]) for i in range(3))
    ident = rodrigues_boxes(np.array([[0.0, 0.0, 0.0, 1.0]]), ea, eg)[0]  # no axis at the identity
    assert np.all(ident.lo <= -np.tan(eg / 2)) and np.all(ident.hi >= np.tan(eg / 2))
    flipped = rodrigues_boxes(-quat[None], ea, eg)[0]  # -q is the same rotation
    assert np.allclose(flipped.mid(), box.mid())


# --------------------------------------------------------------------------- #
# Rigorous LP bounds (§IV-B, Neumaier-Shcherbina)
# --------------------------------------------------------------------------- #
def _exact_extremes(u_mat, u_vec, lo, hi):
    """min and max of each coordinate over {U x <= u, lo <= x <= hi} in two
    variables, by enumerating the vertices in Fractions (None: empty)."""
    rows = [([Fr(float(a)) for a in r], Fr(float(c))) for r, c in zip(u_mat, u_vec)]
    for i in range(2):
        e = [Fr(0), Fr(0)]
        e[i] = Fr(1)
        rows.append((list(e), Fr(float(hi[i]))))
        rows.append(([-v for v in e], -Fr(float(lo[i]))))
    verts = []
    for (a1, c1), (a2, c2) in itertools.combinations(rows, 2):
        det = a1[0] * a2[1] - a1[1] * a2[0]
        if det == 0:
            continue
        x = [(c1 * a2[1] - c2 * a1[1]) / det, (a1[0] * c2 - a2[0] * c1) / det]
        if all(r[0] * x[0] + r[1] * x[1] <= c for r, c in rows):
            verts.append(x)
    if not verts:
        return None
    return [(min(v[i] for v in verts), max(v[i] for v in verts)) for i in range(2)]


def test_box_bounds_never_cut_the_exact_lp_optimum() -> None:
    rng = np.random.default_rng(16)
    empty = 0
    for trial in range(150):
        k = int(rng.integers(2, 7))
        u_mat = rng.normal(size=(k, 2)) * 10 ** rng.uniform(-3, 1)
        x0 = rng.uniform(-1, 1, 2)
        u_vec = u_mat @ x0 + rng.uniform(-0.3 if trial % 5 == 0 else 0.0, 0.5, k) * np.abs(u_mat).sum(1)
        lo, hi = -np.ones(2), np.ones(2)
        exact = _exact_extremes(u_mat, u_vec, lo, hi)
        got = box_bounds(u_mat, u_vec, Interval(lo, hi))
        if exact is None:
            empty += got is None
            continue
        assert got is not None, trial  # a feasible set is never called empty
        for i in range(2):
            assert Fr(float(got.lo[i])) <= exact[i][0] and exact[i][1] <= Fr(float(got.hi[i])), (trial, i)
            assert float(got.hi[i] - got.lo[i]) <= float(exact[i][1] - exact[i][0]) + 1e-6  # and tight
    assert empty > 0  # some infeasible instances were proved empty


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0, 10), min_size=4, max_size=4), st.integers(0, 2**32 - 1))
def test_dual_bound_is_below_the_exact_optimum_for_any_multipliers(y, seed) -> None:
    """Weak duality with a box: any y >= 0 (not only HiGHS's) gives a bound
    no higher than min x_0 over the polyhedron, computed exactly."""
    rng = np.random.default_rng(seed)
    u_mat = rng.normal(size=(4, 2))
    u_vec = u_mat @ rng.uniform(-0.5, 0.5, 2) + rng.uniform(0, 1, 4)
    lo, hi = -np.ones(2), np.ones(2)
    exact = _exact_extremes(u_mat, u_vec, lo, hi)
    bound = dual_bound(np.array([1.0, 0.0]), u_mat, u_vec, Interval(lo, hi), np.array(y))
    assert Fr(bound) <= exact[0][0]


# --------------------------------------------------------------------------- #
# The leg calibration (§IV, §V)
# --------------------------------------------------------------------------- #
def test_the_true_parameters_are_always_inside_the_enclosure() -> None:
    """§V's protocol (21 configurations, ±5 µm, ±1e-3 degree, x0 = perturbed
    truth ± 1 mm) on Table I's leg; the benchmark runs 100 trials."""
    robot = _table_i_robot()
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        m = simulate(robot, _configurations(rng, 21), PAPER_ERRORS, rng)
        xr = TABLE_I + rng.uniform(-1e-3, 1e-3, 7)
        out = calibrate_leg(0, Interval.around(xr, 1e-3), m.boxes(0))
        assert out.consistent and out.converged
        assert out.box.contains(TABLE_I).all(), (seed, out.box)
        assert np.all(out.box.rad() <= 1e-3 + 1e-12) and np.sum(out.box.rad()) < 0.8 * 7e-3  # it contracted


def test_exact_measurements_give_a_tight_box_around_the_truth() -> None:
    """§V: without errors the certification converges to x^a ± 1e-8 (here the
    error bounds are 1e-12 m, above the simulation's own rounding)."""
    robot = _table_i_robot()
    rng = np.random.default_rng(7)
    tiny = MeasurementErrors(1e-12, 1e-12, 1e-12, 1e-12)
    m = simulate(robot, _configurations(rng, 21), tiny, rng)
    out = calibrate_leg(0, Interval.around(TABLE_I + rng.uniform(-1e-3, 1e-3, 7), 1e-3), m.boxes(0))
    assert out.box.contains(TABLE_I).all()
    assert np.max(out.box.rad()) < 1e-8


def test_refinement_keeps_the_truth_and_never_grows() -> None:
    robot = _table_i_robot()
    rng = np.random.default_rng(8)
    m = simulate(robot, _configurations(rng, 21), PAPER_ERRORS, rng)
    out = calibrate_leg(0, Interval.around(TABLE_I, 1e-3), m.boxes(0), NewtonSettings(refine_steps=2))
    assert out.box.contains(TABLE_I).all() and out.refined_from.contains(TABLE_I).all()
    assert out.box.subset(out.refined_from).all()
    assert len(out.volumes) == 2 and out.volumes[1] <= out.volumes[0]


def test_a_budget_ends_the_iteration_with_a_certified_box() -> None:
    robot = _table_i_robot()
    rng = np.random.default_rng(9)
    m = simulate(robot, _configurations(rng, 21), PAPER_ERRORS, rng)
    out = calibrate_leg(0, Interval.around(TABLE_I, 1e-3), m.boxes(0), NewtonSettings(budget_s=1e-4))
    assert not out.converged and out.iterations <= 1 and out.box.contains(TABLE_I).all()


def test_inconsistent_data_are_detected_and_the_leg_named() -> None:
    """A leg reading 1 mm off (200 times its error bound) on one record: no
    parameters fit, certified, for that leg only; and an initial box that
    misses the truth is proved to hold no fit either."""
    truth = load_robot(EXAMPLE_TRUTH)
    m = load_measurements(EXAMPLE)
    bad = dataclasses.replace(m, readings=m.readings + np.where(np.arange(6) == 2, 1e-3, 0.0) * (np.arange(len(m)) == 4)[:, None])
    res = calibrate(truth, bad, radius=1e-4, legs=[1, 2])
    assert res.inconsistent_legs() == [2]
    with pytest.raises(CalibrationDataError, match="leg 3: no parameters within the initial box"):
        res.robot()
    moved = dataclasses.replace(truth, base_points=truth.base_points + [5e-3, 0.0, 0.0])  # 5 mm off, radius 1 mm
    assert calibrate(moved, m, radius=1e-3, legs=[0]).inconsistent_legs() == [0]


# --------------------------------------------------------------------------- #
# Files, the command and the round trip
# --------------------------------------------------------------------------- #
def run_cli(*argv):
    out = io.StringIO()
    code = cli.main(list(argv), stdout=out)
    return code, json.loads(out.getvalue())


@pytest.mark.numerics
def test_calibrate_then_certify_with_the_output_file(tmp_path) -> None:
    """The README's recipe: the example's truth is inside the calibrated
    intervals, and poses of the true robot are certified unique with the
    output file, the truth inside the bounds."""
    out = tmp_path / "calibrated.yaml"
    code, summary = run_cli("calibrate", str(EXAMPLE), "--initial", str(REPO / "gough_dk_ros/data/default_robot.yaml"),
                            "--radius", "0.0001", "-o", str(out), "--no-progress")
    assert code == 0 and summary["consistent"] and summary["records"] == 30, summary
    cal, truth = load_robot(out), load_robot(EXAMPLE_TRUTH)
    for nominal, tol, true in ((cal.base_points, cal.base_tolerance, truth.base_points),
                               (cal.platform_points, cal.platform_tolerance, truth.platform_points),
                               (cal.leg_offsets, cal.leg_offset_tolerance, truth.leg_offsets)):
        assert np.all(np.abs(true - nominal) <= tol)
    prov = yaml.safe_load(out.read_text())["provenance"]
    assert prov["records"] == 30 and prov["errors"]["position"] == 5e-6 and "date" in prov
    solver = DKSolver(cal)
    rng = np.random.default_rng(3)
    for _ in range(4):
        p = [rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), 0.512 + rng.uniform(-0.02, 0.02)]
        pose = make_pose(p, [*(rng.uniform(-0.02, 0.02, 3)), 1.0])
        # a ball that holds the calibrated file's solution region (about ±3.4 mm, 0.03 rad): unique for every geometry
        res = solver.certify(inverse_kinematics(truth, pose), center=pose, linear_radius=0.01, angular_radius=0.06, budget_s=2.0)
        assert res.status == Verdict.UNIQUE, res.reason
        pb = np.asarray(res.position_bounds)
        assert np.all((pb[:, 0] <= pose.position) & (pose.position <= pb[:, 1]))


def test_the_calibrated_file_localises_and_tracks_with_default_parameters(tmp_path) -> None:
    """The README's recipe, then what the node does with the file and its
    default parameters: solve_all at the first sample (platform above the
    base, joint limits) proves exactly one pose, by continuation over the
    file's tolerances, and a replay of the true robot's trajectory is unique
    throughout, with the truth inside every bound."""
    from gough_dk_ros.ros.bags import replay, write_sim_bag
    from gough_dk_ros.ros.simulator import LegSimulator, SimConfig
    from gough_dk_ros.tracker import TrackerConfig

    out = tmp_path / "calibrated.yaml"
    code, summary = run_cli("calibrate", str(EXAMPLE), "--initial", str(REPO / "gough_dk_ros/data/default_robot.yaml"),
                            "--radius", "0.0001", "-o", str(out), "--no-progress")
    assert code == 0, summary
    cal, truth = load_robot(out), load_robot(EXAMPLE_TRUTH)
    cfg = TrackerConfig()
    home = make_pose([0.0, 0.0, 0.512414])
    res = DKSolver(cal).solve_all(inverse_kinematics(truth, home), above_base=cfg.above_base, joint_limits=cfg.joint_limits)
    assert res.complete and len(res.solutions) == 1, res.reason
    (sol,) = res.solutions
    assert sol.certificate.existence_proof.value == "continuation"
    assert np.all((sol.position_bounds[:, 0] <= home.position) & (home.position <= sol.position_bounds[:, 1]))
    write_sim_bag(tmp_path / "bag", LegSimulator(truth, SimConfig(rate_hz=200.0), 1_700_000_000_000_000_000), 1.0)
    # the default parameters but the 4 ms budget (about 2 ms a sample here): the verdicts are under
    # test, not the time, which a busy machine stretches (bench_core measures it)
    params = {"time_budget_s": 1.0}
    summary = replay(tmp_path / "bag", robot=cal, params=params, progress=False)
    assert summary.counts == {"unique": 200}, summary.format()
    assert summary.episodes == () and summary.truth_inside is True, summary.format()


def test_yaml_csv_and_bag_inputs_give_the_same_records(tmp_path) -> None:
    from gough_dk_ros.ros.bagio import BagWriter
    from gough_dk_ros.ros.simulator import sample_messages

    m = load_measurements(EXAMPLE)
    csv_path = tmp_path / "m.csv"
    rows = [",".join(["x", "y", "z", "qx", "qy", "qz", "qw"] + [f"leg{i}" for i in range(1, 7)])]
    rows += [",".join(repr(float(v)) for v in [*p, *q, *r]) for p, q, r in zip(m.positions, m.quaternions, m.readings)]
    csv_path.write_text("\n".join(rows) + "\n")
    from_csv = load_measurements(csv_path).with_errors(**m.errors.as_dict())
    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        for k, (p, q, r) in enumerate(zip(m.positions, m.quaternions, m.readings)):
            stamp = 10**9 + k * 10**7
            legs, pose = sample_messages(types.SimpleNamespace(stamp_ns=stamp, lengths=r, truth=(p, q)))
            w.write("/legs", legs, stamp + 200_000)  # 0.2 ms apart: within the default tolerance
            w.write("/measured_pose", pose, stamp)
        w.write("/measured_pose", pose, 5 * 10**9)  # a pose with no legs nearby: skipped
    from gough_dk_ros.calibration.bag import read_bag

    got = read_bag(bag, pose_topic="measured_pose", legs_topic="legs", tolerance_s=1e-3)
    assert got.unmatched_poses == 1 and len(got.measurements) == len(m)
    for other in (from_csv, got.measurements):
        for name in ("positions", "quaternions", "readings"):
            assert np.array_equal(getattr(other, name), getattr(m, name))
    out = tmp_path / "cal.yaml"
    code, summary = run_cli("calibrate", str(bag), "--radius", "0.0001", "-o", str(out), "--no-progress",
                            *itertools.chain.from_iterable((f"--{k}-error", str(v)) for k, v in m.errors.as_dict().items()))
    assert code == 0 and summary["consistent"], summary


BAD_FILES = {
    "not yaml": ("m.yaml", "measurements: [\n", "invalid YAML"),
    "a list": ("m.yaml", "- 1\n", "expected a mapping"),
    "unknown top key": ("m.yaml", "errors: {position: 1.0e-6, reading: 1.0e-6, axis: 1.0e-6, angle: 1.0e-6}\nmeasurement: []\n", "unknown key"),
    "errors missing a key": ("m.yaml", "errors: {position: 1.0e-6}\nmeasurements: RECORDS\n", "missing ['reading', 'axis', 'angle']"),
    "negative error": ("m.yaml", "errors: {position: -1.0, reading: 1.0e-6, axis: 1.0e-6, angle: 1.0e-6}\nmeasurements: RECORDS\n", "errors.position"),
    "record not a mapping": ("m.yaml", "measurements: [1, 2]\n", "record 1: expected a mapping"),
    "short legs": ("m.yaml", "measurements: [{position: [0, 0, 0.5], orientation: [0, 0, 0, 1], legs: [0.5]}]\n", "record 1: legs: expected a list of 6"),
    "string number": ("m.yaml", "measurements: [{position: [0, '0', 0.5], orientation: [0, 0, 0, 1], legs: [1, 1, 1, 1, 1, 1]}]\n", "record 1: position[1]: expected a number"),
    "nan": ("m.yaml", "measurements: [{position: [0, .nan, 0.5], orientation: [0, 0, 0, 1], legs: [1, 1, 1, 1, 1, 1]}]\n", "record 1: position[1]: expected a finite"),
    "huge": ("m.yaml", "measurements: [{position: [0, 1.0e999, 0.5], orientation: [0, 0, 0, 1], legs: [1, 1, 1, 1, 1, 1]}]\n", "1.0e999 is beyond the range of doubles"),
    "1e308": ("m.yaml", "measurements: [{position: [0, 1.0e308, 0.5], orientation: [0, 0, 0, 1], legs: [1, 1, 1, 1, 1, 1]}]\n", "record 1: position[1]: 1e+308 is beyond ±1000"),
    "-1e308 reading": ("m.yaml", "measurements: [{position: [0, 0, 0.5], orientation: [0, 0, 0, 1], legs: [1, -1.0e308, 1, 1, 1, 1]}]\n", "record 1: legs[1]: -1e+308 is beyond ±1000"),
    "missing key": ("m.yaml", "measurements: [{position: [0, 0, 0.5], legs: [1, 1, 1, 1, 1, 1]}]\n", "record 1: missing ['orientation']"),
    "duplicate key": ("m.yaml", "measurements: []\nmeasurements: []\n", "measurements"),
    "bad quaternion": ("m.yaml", "BADQUAT", "record 3: orientation has norm"),
    "half turn": ("m.yaml", "HALFTURN", "record 2: orientation is within"),
    "too few": ("m.yaml", "FEW", "at least 7 are needed"),
    "empty csv": ("m.csv", "", "empty file"),
    "bad header": ("m.csv", "x,y,z\n1,2,3\n", "header must be"),
    "bad cell": ("m.csv", "CSVHEAD\n" + ",".join(["0"] * 6 + ["1"] + ["oops"] + ["1"] * 5) + "\n", "record 1: leg1: not a number"),
    "short row": ("m.csv", "CSVHEAD\n0,0,0\n", "record 1: 3 columns"),
    "1e308 cell": ("m.csv", "CSVHEAD\n" + ",".join(["1e308"] + ["0"] * 5 + ["1"] + ["1"] * 6) + "\n", "record 1: x: 1e+308 is beyond"),
    "a 200,000-character field": ("m.csv", "CSVHEAD\n\"" + "1" * 200_000 + "\"\n", "not a readable CSV file: field larger than field limit"),
    "missing file": ("nothing.yaml", None, "cannot read"),
    "a negative error": ("m.yaml", "NEGERR", "m.yaml: errors.position: expected a finite number >= 0, got -1e-06"),
}


def _bad_text(text: str) -> str:
    m = load_measurements(EXAMPLE)
    d = measurements_to_dict(m)
    if text == "BADQUAT":
        d["measurements"][2]["orientation"] = [0.0, 0.0, 0.0, 2.0]
        return yaml.safe_dump(d)
    if text == "HALFTURN":
        d["measurements"][1]["orientation"] = [1.0, 0.0, 0.0, 0.0]
        return yaml.safe_dump(d)
    if text == "FEW":
        d["measurements"] = d["measurements"][:3]
        return yaml.safe_dump(d)
    if text == "NEGERR":  # the file was not named
        d["errors"]["position"] = -1e-6
        return yaml.safe_dump(d)
    return text.replace("RECORDS", json.dumps(d["measurements"])).replace(
        "CSVHEAD", "x,y,z,qx,qy,qz,qw,leg1,leg2,leg3,leg4,leg5,leg6")


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_malformed_measurement_files_get_a_clear_error(case, tmp_path, capsys) -> None:
    name, text, needle = BAD_FILES[case]
    path = tmp_path / name
    if text is not None:
        path.write_text(_bad_text(text))
    code, answer = run_cli("calibrate", str(path), "-o", str(tmp_path / "out.yaml"), "--no-progress")
    assert code == 2 and needle in answer["error"], answer
    assert "Traceback" not in capsys.readouterr().err and not (tmp_path / "out.yaml").exists()


@pytest.mark.parametrize("argv, needle", [
    (["--radius", "0"], "--radius"), (["--radius", "nan"], "--radius"), (["--radius", "1e308"], "at most 1 m"),
    (["--refine-steps", "-1"], "--refine-steps"),
    (["--budget", "-1"], "--budget"), (["-o", "/no/such/folder/out.yaml"], "does not exist"),
    (["--initial", "/no/such/robot.yaml"], "robot_file"), (["--angle-error", "2.0"], "errors.angle"),
])
def test_bad_arguments_get_a_clear_error(argv, needle, tmp_path) -> None:
    args = ["calibrate", str(EXAMPLE), "-o", str(tmp_path / "out.yaml"), "--no-progress", *argv]
    code, answer = run_cli(*args)
    assert code == 2 and needle in answer["error"], answer


def test_bag_problems_name_the_bag(tmp_path) -> None:
    from gough_dk_ros.ros.bagio import BagWriter
    from gough_dk_ros.ros.simulator import sample_messages

    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        for stamp, topic in ((10**9, "/legs"), (10**9 + 10**8, "/measured_pose")):  # 0.1 s apart
            legs, pose = sample_messages(types.SimpleNamespace(stamp_ns=stamp, lengths=np.full(6, 0.5), truth=([0, 0, 0.5], [0, 0, 0, 1])))
            w.write(topic, legs if topic == "/legs" else pose, stamp)
    base = ["calibrate", str(bag), "-o", str(tmp_path / "o.yaml"), "--no-progress"]
    errs = ["--position-error", "1e-6", "--reading-error", "1e-6", "--axis-error", "1e-6", "--angle-error", "1e-6"]
    code, answer = run_cli(*base, *errs)
    assert code == 2 and "no pose on 'measured_pose' has a legs message" in answer["error"]
    code, answer = run_cli(*base, *errs, "--pose-topic", "legs")
    assert code == 2 and "expected geometry_msgs/msg/PoseStamped" in answer["error"]
    code, answer = run_cli(*base, "--pose-topic", "nothing")
    assert code == 2 and "no topic 'nothing'" in answer["error"]
    code, answer = run_cli(*base, "--sync-tolerance", "1")
    assert code == 2 and "record(s)" in answer["error"]  # one record is not enough


def test_inconsistent_data_exit_1_and_write_nothing(tmp_path) -> None:
    m = load_measurements(EXAMPLE)
    d = measurements_to_dict(m)
    d["measurements"][4]["legs"][2] += 1e-3
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d))
    out = tmp_path / "out.yaml"
    code, answer = run_cli("calibrate", str(path), "--radius", "0.0001", "-o", str(out), "--no-progress")
    assert code == 1 and answer["error"].startswith("leg 3: no parameters") and not out.exists()
    assert [leg["consistent"] for leg in answer["legs"]] == [True, True, False, True, True, True]


def test_robot_files_accept_a_provenance_mapping_only() -> None:
    d = to_dict(default_robot())
    from gough_dk_ros.robot.files import robot_from_dict

    assert robot_from_dict({**d, "provenance": {"date": "today"}}) == default_robot()
    with pytest.raises(ModelError, match="provenance: expected a mapping"):
        robot_from_dict({**d, "provenance": "today"})


def test_a_321_robot_is_refused() -> None:
    from gough_dk_ros.robot import grandon_321

    with pytest.raises(CalibrationDataError, match="Gough-Stewart"):
        calibrate(grandon_321(), load_measurements(EXAMPLE), radius=1e-3)


_JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers(-10**400, 10**400) | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=5),
    lambda children: st.lists(children, max_size=8) | st.dictionaries(st.sampled_from(
        ["errors", "measurements", "position", "orientation", "legs", "reading", "axis", "angle", "x"]), children, max_size=5),
    max_leaves=40,
)


@settings(max_examples=300, deadline=None)
@given(_JSONISH)
def test_any_measurement_structure_gives_measurements_or_a_clear_error(data) -> None:
    """Fuzz: whatever a YAML file holds, the reader returns records or
    raises CalibrationDataError, never another exception."""
    from gough_dk_ros.calibration.measurements import measurements_from_dict

    try:
        measurements_from_dict(data, "fuzz.yaml")
    except CalibrationDataError as exc:
        assert str(exc)


def test_consistent_parameter_vectors_are_inside_the_enclosure() -> None:
    """Not only the truth: parameter vectors at the extremes of the exact
    solution set (found by LP, each checked to fit every reading box with the
    true poses) all lie in the certified box."""
    robot = _table_i_robot()
    for seed in range(3):
        rng = np.random.default_rng(200 + seed)
        configs = _configurations(rng, 21)
        m = simulate(robot, configs, PAPER_ERRORS, rng)
        x0 = Interval.around(TABLE_I + rng.uniform(-1e-3, 1e-3, 7), 1e-3)
        box = calibrate_leg(0, x0, m.boxes(0)).box
        points = consistent_extremes(configs, m.boxes(0), x0, TABLE_I)
        assert len(points) == 14
        assert np.all((points >= box.lo) & (points <= box.hi)), seed
        assert np.all(np.max(points, 0) - np.min(points, 0) > 0)  # they span the set in every coordinate


@pytest.mark.parametrize("argv, budget", [([], None), (["--refine-steps", "3"], 60.0),
                                          (["--refine-steps", "3", "--budget", "5"], 5.0)])
def test_refinement_is_bounded_by_default(monkeypatch, tmp_path, capsys, argv, budget) -> None:
    """--refine-steps without --budget ran for minutes a leg without a word:
    it now gets 60 s a leg, and says so."""
    import importlib

    calibrate_module = importlib.import_module("gough_dk_ros.calibration.calibrate")  # the package re-exports the function
    seen = {}

    def stub(robot, m, *, radius, settings, progress):
        seen["budget"] = settings.budget_s
        raise CalibrationDataError("stub: the settings are what is under test")

    monkeypatch.setattr(calibrate_module, "calibrate", stub)
    code, answer = run_cli("calibrate", str(EXAMPLE), "-o", str(tmp_path / "out.yaml"), *argv)
    assert code == 2 and seen["budget"] == budget, (answer, seen)
    said = capsys.readouterr().err
    assert ("at most 60 s a leg" in said) == (argv == ["--refine-steps", "3"]), said


def test_an_inconsistent_calibration_says_what_to_try(tmp_path) -> None:
    """Exit 1 keeps its meaning; the message now names the radius to try when
    a least-squares fit lies beyond the initial box (and that radius works),
    and the error bounds when no geometry fits within them."""
    initial = str(REPO / "gough_dk_ros/data/default_robot.yaml")
    code, out = run_cli("calibrate", str(EXAMPLE), "--initial", initial, "--radius", "1e-5", "-o", str(tmp_path / "a.yaml"),
                        "--no-progress")
    assert code == 1 and "try --radius" in out["error"] and not (tmp_path / "a.yaml").exists()
    tried = max(float(t.split("try --radius ")[1].split(";")[0]) for t in out["error"].split("; leg")[1:])
    code, out = run_cli("calibrate", str(EXAMPLE), "--initial", initial, "--radius", str(tried), "-o", str(tmp_path / "b.yaml"),
                        "--no-progress")
    assert code == 0 and out["consistent"], out
    code, out = run_cli("calibrate", str(EXAMPLE), "--initial", initial, "--reading-error", "1e-9", "--position-error", "1e-9",
                        "-o", str(tmp_path / "c.yaml"), "--no-progress")
    assert code == 1 and "check the measurements and their error bounds" in out["error"] and "try --radius" not in out["error"]


def test_the_summary_says_what_the_data_determined(tmp_path) -> None:
    """Per parameter, the certified radius's share of the initial one; the
    parameters the data leave at their initial width are named, with what
    helps. On the example at a 1 mm radius, a_z and l of every leg move
    together along the near-vertical legs and stay at their full width,
    alone; the leg sets name that direction, and certify with the file is
    unique at every measured pose."""
    code, out = run_cli("calibrate", str(EXAMPLE), "--initial", str(REPO / "gough_dk_ros/data/default_robot.yaml"),
                        "--radius", "0.001", "-o", str(tmp_path / "c.yaml"), "--no-progress")
    assert code == 0
    for leg in out["legs"]:
        share = leg["of_initial_radius"]
        assert all(0.0 < v <= 1.0 for v in share.values()) and share["b_x"] < 0.5
    assert {f"leg {i} {p}" for i in range(1, 7) for p in ("a_z", "l")} <= set(out["undetermined"])
    assert "leg 1 b_x" not in out["undetermined"] and "leg_sets keep the combinations" in out["advice"]
    for i in range(1, 7):
        assert any(d.startswith(f"leg {i}:") and "a_z" in d and " l" in d for d in out["undetermined_directions"]), i
    check = out["tracking_check"]
    assert check["poses"] == 30 and check["unique"] == 30, check
