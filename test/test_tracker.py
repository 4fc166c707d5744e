"""The tracker: the node's per-sample logic, without ROS.

- tracking along a smooth IK trajectory with noise inside the error bounds
  keeps the truth inside the certified bounds;
- every fault latches the stop with the right reason, and the stop stays
  latched until a successful reset;
- relocalisation by solve_all and around an initial pose, resuming only on a
  proof of one pose;
- configuration validation and pinned defaults.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gough_dk_ros import InputError, Verdict, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.kinematics import rotation_angle
from gough_dk_ros.results import CertifyResult
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.tracker import (
    RESET_ANGULAR_RADIUS_RAD,
    RESET_LINEAR_RADIUS_M,
    Measurement,
    SampleOutcome,
    StopReason,
    Tracker,
    TrackerConfig,
    leg_speed_bounds,
)

T0 = 1_700_000_000_000_000_000  # a realistic ROS stamp, ns
PERIOD = 2_000_000  # 500 Hz


def rpy_pose(pos, rpy_deg):
    return make_pose(pos, Rotation.from_euler("xyz", np.radians(rpy_deg)).as_quat())


# A generic pose: solve_all completes there in a few seconds (the exact home
# pose of the symmetric default robot does not).
TRUTH = rpy_pose((0.01, 0.01, 0.56), (10.0, -5.0, 15.0))


@pytest.fixture(scope="module")
def robot():
    return default_robot()


@pytest.fixture(scope="module")
def solver(robot):
    return DKSolver(robot)


@pytest.fixture(scope="module")
def tight_solver(robot):
    """The default geometry with base joints limited to 0.25 rad: the second
    assembly mode above the base (legs about 20 deg from vertical) is then
    outside the limits, so solve_all proves one pose."""
    return DKSolver(dataclasses.replace(robot, base_joint_max_angle=0.25))


def meas(robot, pose, stamp, *, noise=None, errors=None) -> Measurement:
    lengths = inverse_kinematics(robot, pose)
    if noise is not None:
        lengths = lengths + noise
    e = robot.sensor_error if errors is None else errors
    return Measurement(lengths, e, stamp)


def running(solver, config=TrackerConfig(), pose=TRUTH, stamp=T0) -> Tracker:
    tr = Tracker(solver, config)
    ok, why = tr.reset(meas(solver.robot, pose, stamp), initial_pose=pose)
    assert ok, why
    # a real-time sample ends the acquisition phase (a loaded machine may need a few)
    for k in range(1, 51):
        o = tr.process(meas(solver.robot, pose, stamp + k * PERIOD))
        assert not o.stop, o.message
        if not tr.acquiring:
            return tr
    raise AssertionError("acquisition did not end within 50 samples")


def assert_truth_inside(pose, result: CertifyResult) -> None:
    sol = result.solutions[0]
    b = sol.position_bounds
    assert (b[:, 0] <= pose.position).all() and (pose.position <= b[:, 1]).all(), (pose.position, b)
    assert rotation_angle(pose.orientation, sol.pose.orientation) <= sol.orientation_bound


# -- plain types ---------------------------------------------------------------------


def test_tracker_module_does_not_import_rclpy() -> None:
    code = "import sys, gough_dk_ros.tracker; assert 'rclpy' not in sys.modules, 'rclpy imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_config_defaults_are_pinned() -> None:
    """The documented defaults (STYLE lesson 8)."""
    c = TrackerConfig()
    assert (c.max_linear_velocity, c.max_angular_velocity) == (0.5, 1.0)
    assert (c.linear_margin, c.angular_margin) == (1e-3, 2e-3)
    assert (c.time_budget_s, c.max_sample_gap_s, c.relocalise_budget_s) == (0.004, 0.05, 10.0)
    assert c.above_base is True and c.joint_limits is True
    assert (RESET_LINEAR_RADIUS_M, RESET_ANGULAR_RADIUS_RAD) == (5e-3, 0.05)
    assert [r.value for r in StopReason] == [
        "none", "not_localised", "multiple", "no_solution", "undecided", "invalid_input", "stale_input", "time_backwards",
    ]


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_linear_velocity", 0.0),
        ("max_linear_velocity", -1.0),
        ("max_angular_velocity", math.nan),
        ("linear_margin", -1e-3),
        ("angular_margin", math.inf),
        ("angular_margin", 4.0),
        ("time_budget_s", 0.0),
        ("max_sample_gap_s", -0.1),
        ("relocalise_budget_s", math.nan),
        ("time_budget_s", True),
        ("max_linear_velocity", "0.5"),
        ("above_base", 1),
        ("joint_limits", "yes"),
    ],
)
def test_config_validation_names_the_field(field, value) -> None:
    with pytest.raises(InputError, match=field):
        TrackerConfig(**{field: value})


def test_leg_speed_bounds(robot) -> None:
    c = TrackerConfig(max_linear_velocity=0.2, max_angular_velocity=2.0)
    s = leg_speed_bounds(robot, c)
    np.testing.assert_allclose(s, 0.2 + 2.0 * np.linalg.norm(robot.platform_points, axis=1))


# -- tracking ----------------------------------------------------------------------------


def test_starts_not_localised(solver, robot) -> None:
    tr = Tracker(solver)
    assert tr.stopped and tr.stop_reason is StopReason.NOT_LOCALISED
    assert tr.last_pose is None and tr.last_stamp_ns is None
    o = tr.process(meas(robot, TRUTH, T0))
    assert o.accepted and o.stop and o.result is None and o.pose is None
    assert tr.last_measurement is not None and tr.last_measurement.stamp_ns == T0


def test_tracks_a_smooth_trajectory_with_noise(solver, robot) -> None:
    """400 samples at 500 Hz of a 1 cm circle with a wobble, readings
    perturbed uniformly inside their half-widths: every sample is unique and
    the truth is always inside the certified bounds."""
    rng = np.random.default_rng(3)
    tr = running(solver)
    t_last = tr.last_stamp_ns
    n = 400
    for k in range(1, n + 1):
        s = k / n  # 0.8 s, one turn
        pos = np.array(TRUTH.position) + 0.01 * np.array([math.cos(2 * math.pi * s) - 1, math.sin(2 * math.pi * s), 0.2 * s])
        truth = rpy_pose(pos, (10.0 + 3 * math.sin(2 * math.pi * s), -5.0, 15.0 + 5 * s))
        e = robot.sensor_error
        o = tr.process(meas(robot, truth, t_last + k * PERIOD, noise=rng.uniform(-e, e)))
        assert o.accepted and not o.stop, o.message
        assert o.result.status is Verdict.UNIQUE and o.pose is not None
        assert_truth_inside(truth, o.result)
    st = tr.stats
    assert st.unique >= n + 1 and st.multiple == st.none == st.undecided == 0 and st.rejected == 0
    assert st.solve_time_p50_s is not None and st.solve_time_p50_s <= st.solve_time_p99_s <= st.solve_time_max_s
    assert 0 < st.last_position_half_width_m < 1e-3 and 0 < st.last_orientation_bound_rad < 0.01
    assert st.errors == tuple(robot.sensor_error) and st.last_verdict is Verdict.UNIQUE


def test_ball_uses_velocity_limits_and_margins(solver, robot) -> None:
    """The certify call gets exactly the documented ball."""
    calls = []

    class Spy(DKSolver):
        def certify(self, *a, **kw):
            calls.append(kw)
            return super().certify(*a, **kw)

    cfg = TrackerConfig(max_linear_velocity=0.3, max_angular_velocity=0.7, linear_margin=2e-3, angular_margin=3e-3)
    tr = running(Spy(robot), cfg)
    calls.clear()
    centre = tr.last_pose
    st = tr.stats  # plus the spread of the last certified enclosure (documented)
    hw, ob = st.last_position_half_width_m, st.last_orientation_bound_rad
    t = tr.last_stamp_ns + 5_000_000
    tr.process(meas(robot, TRUTH, t))
    (kw,) = calls
    assert hw > 0 and ob > 0
    assert kw["linear_radius"] == pytest.approx(0.3 * 0.005 + 2e-3 + math.sqrt(3) * hw)
    assert kw["angular_radius"] == pytest.approx(0.7 * 0.005 + 3e-3 + ob)
    assert kw["budget_s"] == cfg.time_budget_s
    np.testing.assert_array_equal(kw["center"].position, centre.position)  # the last certified pose


# -- faults ---------------------------------------------------------------------------------


def _bad(robot, kind, stamp):
    L = inverse_kinematics(robot, TRUTH)
    e = robot.sensor_error
    if kind == "nan":
        L = L.copy(); L[2] = math.nan
    elif kind == "inf":
        L = L.copy(); L[0] = math.inf
    elif kind == "wrong_size":
        L = L[:5]
    elif kind == "negative":
        L = L.copy(); L[1] = -0.2
    elif kind == "nan_error":
        e = e.copy(); e[3] = math.nan
    elif kind == "negative_error":
        e = -e
    elif kind == "beyond_range":
        L = L.copy(); L[4] = 0.6 + 1e-3  # leg range is [0.45, 0.6]
    elif kind == "not_numbers":
        L = ["a"] * 6
    elif kind == "zero_stamp":
        stamp = 0
    elif kind == "float_stamp":
        stamp = float(stamp)
    return Measurement(L, e, stamp)


@pytest.mark.parametrize(
    "kind, match",
    [
        ("nan", "NaN"),
        ("inf", "infinite"),
        ("wrong_size", "6 values"),
        ("negative", "non-positive length"),
        ("nan_error", "errors"),
        ("negative_error", "negative"),
        ("beyond_range", "outside its range"),
        ("not_numbers", "not numbers"),
        ("zero_stamp", "not positive"),
        ("float_stamp", "integer nanoseconds"),
    ],
)
def test_invalid_sample_latches_invalid_input(solver, robot, kind, match) -> None:
    tr = running(solver)
    o = tr.process(_bad(robot, kind, tr.last_stamp_ns + PERIOD))
    assert isinstance(o, SampleOutcome)
    assert not o.accepted and o.stop and o.result is None and o.pose is None
    assert o.stop_reason is StopReason.INVALID_INPUT and tr.stop_reason is StopReason.INVALID_INPUT
    assert match in o.message
    assert tr.stats.rejected == 1 and tr.stats.rejected_by_reason == {"invalid_input": 1}


@pytest.mark.parametrize("delta, match", [(-PERIOD, "before the last valid"), (0, "duplicate")])
def test_time_backwards_and_duplicates(solver, robot, delta, match) -> None:
    tr = running(solver)
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + delta))
    assert not o.accepted and o.stop and o.stop_reason is StopReason.TIME_BACKWARDS
    assert match in o.message
    assert tr.stats.rejected_by_reason == {"time_backwards": 1}


def test_bias_moving_the_solution_out_of_the_ball_is_no_solution(solver, robot) -> None:
    """A 2 cm bias on one leg: the readings' solution is far outside the
    2 mm ball. (A bias small enough to keep the solution in the ball cannot be
    told from motion: six legs, six unknowns.)"""
    tr = running(solver)
    L = inverse_kinematics(robot, TRUTH).copy()
    L[0] += 0.02
    o = tr.process(Measurement(L, robot.sensor_error, tr.last_stamp_ns + PERIOD))
    assert o.accepted and o.stop and o.stop_reason is StopReason.NO_SOLUTION
    assert o.result.status is Verdict.NONE and o.pose is None


def test_jump_faster_than_the_velocity_limit_is_no_solution(solver, robot) -> None:
    """5 cm in 2 ms is 25 m/s, fifty times the limit."""
    tr = running(solver)
    jumped = make_pose(np.array(TRUTH.position) + [0.05, 0.0, 0.0], TRUTH.orientation)
    o = tr.process(meas(robot, jumped, tr.last_stamp_ns + PERIOD))
    assert o.stop and o.stop_reason is StopReason.NO_SOLUTION and o.pose is None
    assert tr.stats.none == 1


def test_undecided_when_the_budget_is_too_small(solver, robot) -> None:
    """A 40 ms gap needs branch-and-prune; with a microsecond budget the core
    cannot decide, and the tracker stops."""
    tr = running(solver, TrackerConfig(time_budget_s=1e-6))
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + 40_000_000))
    assert o.stop and o.stop_reason is StopReason.UNDECIDED and o.result.status is Verdict.UNDECIDED
    assert "budget" in o.message


def test_multiple_latches_multiple(robot) -> None:
    """Mapping of a "multiple" verdict (stubbed core: a real one needs a
    singular configuration)."""

    class Two(DKSolver):
        armed = False

        def certify(self, *a, **kw):
            res = super().certify(*a, **kw)
            if not self.armed:
                return res
            return CertifyResult(Verdict.MULTIPLE, res.solutions * 2, "2 disjoint certified solutions in the ball", (), 0.0, 0, True)

    s = Two(robot)
    tr = running(s)
    s.armed = True
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + PERIOD))
    assert o.stop and o.stop_reason is StopReason.MULTIPLE and o.pose is None
    assert "multiple" in o.message


def test_stale_input(solver, robot) -> None:
    tr = running(solver)
    last = tr.last_stamp_ns
    assert tr.check_stale(last + 10_000_000) is None  # 10 ms: fine
    o = tr.check_stale(last + 1_000_000_000)  # 1 s without a sample
    assert o is not None and o.stop and o.stop_reason is StopReason.STALE_INPUT and not o.accepted
    assert "stale" in o.message
    assert tr.check_stale(last + 2_000_000_000) is None  # already stopped: nothing changed
    assert tr.stats.stops_by_reason == {"stale_input": 1}


def test_stop_stays_latched_until_reset(solver, robot) -> None:
    tr = running(solver)
    t = tr.last_stamp_ns
    tr.process(_bad(robot, "nan", t + PERIOD))
    for k in range(2, 6):  # good samples: remembered, not certified
        o = tr.process(meas(robot, TRUTH, t + k * PERIOD))
        assert o.accepted and o.stop and o.result is None and o.stop_reason is StopReason.INVALID_INPUT
    assert tr.last_measurement.stamp_ns == t + 5 * PERIOD
    assert tr.check_stale(t + 10**10) is None  # stopped: nothing to latch
    ok, why = tr.reset(initial_pose=TRUTH)  # m=None: the last valid sample
    assert ok, why
    assert not tr.stopped and tr.stop_reason is StopReason.NONE and tr.last_stamp_ns == t + 5 * PERIOD
    o = tr.process(meas(robot, TRUTH, t + 6 * PERIOD))
    assert not o.stop and o.pose is not None


def test_never_raises_on_garbage(solver) -> None:
    tr = Tracker(solver)
    for m in (
        Measurement(None, None, None),
        Measurement("abc", [1, 2], "x"),
        Measurement([[0.5] * 6], [0.0] * 6, 5),
        Measurement([0.5] * 6, [0.0] * 6, True),
    ):
        o = tr.process(m)
        assert not o.accepted and o.stop and o.stop_reason is StopReason.NOT_LOCALISED
    assert tr.stats.rejected == 4
    with pytest.raises(TypeError):
        tr.process((1, 2, 3))  # not a Measurement: a programming error


# -- relocalisation -----------------------------------------------------------------------


def test_reset_without_measurement(solver) -> None:
    tr = Tracker(solver)
    assert tr.reset() == (False, "no measurement received yet")
    assert tr.stopped and tr.stop_reason is StopReason.NOT_LOCALISED


def test_reset_by_solve_all(tight_solver) -> None:
    robot = tight_solver.robot
    tr = Tracker(tight_solver)
    tr.process(meas(robot, TRUTH, T0))
    ok, why = tr.reset()
    assert ok, why
    assert "exactly one solution" in why
    assert rotation_angle(tr.last_pose.orientation, TRUTH.orientation) < 1e-6
    np.testing.assert_allclose(tr.last_pose.position, TRUTH.position, atol=1e-6)
    assert tr.last_stamp_ns == T0 and tr.acquiring
    o = tr.process(meas(robot, TRUTH, T0 + PERIOD))
    assert not o.stop and o.pose is not None
    assert tr.stats.relocalisations == 1


def test_reset_by_solve_all_refuses_two_assembly_modes(robot) -> None:
    """With wide 0.9 rad joint cones the default geometry has a second
    assembly mode (rotated by about 165 deg, legs about 20 deg from vertical)
    above the base and inside the limits: relocalisation must refuse, naming
    the ambiguity."""
    import dataclasses

    tr = Tracker(DKSolver(dataclasses.replace(robot, base_joint_max_angle=0.9)))
    ok, why = tr.reset(meas(robot, TRUTH, T0))
    assert not ok and "2 certified solutions" in why
    assert tr.stopped and tr.stop_reason is StopReason.NOT_LOCALISED
    assert tr.stats.relocalisation_failures == 1


def test_reset_by_solve_all_on_the_default_robot(solver, robot) -> None:
    """The default robot's 0.27 rad cones leave one assembly mode."""
    tr = Tracker(solver)
    ok, why = tr.reset(meas(robot, TRUTH, T0))
    assert ok, why
    assert not tr.stopped and tr.last_pose is not None


def test_reset_around_initial_pose(solver, robot) -> None:
    tr = Tracker(solver)
    guess = make_pose(np.array(TRUTH.position) + [0.002, -0.001, 0.001], TRUTH.orientation)
    o = tr.localise(meas(robot, TRUTH, T0), initial_pose=guess)
    assert not o.stop and o.result.status is Verdict.UNIQUE and o.pose is not None
    assert_truth_inside(TRUTH, o.result)
    assert "initial pose" in o.message


def test_reset_around_a_wrong_initial_pose_refuses(solver, robot) -> None:
    tr = Tracker(solver)
    far = make_pose(np.array(TRUTH.position) + [0.03, 0.0, 0.0], TRUTH.orientation)
    ok, why = tr.reset(meas(robot, TRUTH, T0), initial_pose=far)
    assert not ok and "none" in why
    assert tr.stopped and tr.last_pose is None


def test_reset_refuses_an_invalid_measurement(solver, robot) -> None:
    tr = Tracker(solver)
    ok, why = tr.reset(_bad(robot, "nan", T0), initial_pose=TRUTH)
    assert not ok and "NaN" in why and tr.stopped


def test_reset_while_running_drops_localisation_first(solver, robot) -> None:
    tr = running(solver)
    far = make_pose(np.array(TRUTH.position) + [0.03, 0.0, 0.0], TRUTH.orientation)
    ok, _ = tr.reset(initial_pose=far)
    assert not ok and tr.stopped and tr.stop_reason is StopReason.NOT_LOCALISED


def test_startup_rule_localises_the_first_valid_sample_once(solver, robot) -> None:
    tr = Tracker(solver)
    o = tr.step(_bad(robot, "nan", T0), initial_pose=TRUTH)  # invalid: rejected, no attempt
    assert not o.accepted and not tr.start_attempted
    o = tr.step(meas(robot, TRUTH, T0 + PERIOD), initial_pose=TRUTH)
    assert not o.stop and o.pose is not None and tr.start_attempted
    o = tr.step(meas(robot, TRUTH, T0 + 2 * PERIOD), initial_pose=TRUTH)
    assert not o.stop and o.pose is not None


def test_failed_startup_is_not_retried(solver, robot) -> None:
    tr = Tracker(solver)
    far = make_pose(np.array(TRUTH.position) + [0.03, 0.0, 0.0], TRUTH.orientation)
    o = tr.step(meas(robot, TRUTH, T0), initial_pose=far)
    assert o.stop and "failed" in o.message
    o = tr.step(meas(robot, TRUTH, T0 + PERIOD), initial_pose=TRUTH)
    assert o.stop and o.result is None  # only a reset relocalises now
    assert tr.reset(initial_pose=TRUTH)[0]


def test_acquisition_after_a_slow_relocalisation(solver, robot) -> None:
    """The first sample 60 ms after the relocalisation needs more than the
    real-time budget: it gets the relocalisation budget and is certified;
    the next, real-time one ends the acquisition."""
    tr = Tracker(solver)
    assert tr.reset(meas(robot, TRUTH, T0), initial_pose=TRUTH)[0]
    assert tr.acquiring
    o = tr.process(meas(robot, TRUTH, T0 + 60_000_000))
    assert not o.stop and o.pose is not None, o.message
    for k in range(1, 51):  # a loaded machine may need a few
        o = tr.process(meas(robot, TRUTH, T0 + 60_000_000 + k * PERIOD))
        assert not o.stop, o.message
        if not tr.acquiring:
            break
    assert not tr.acquiring


def test_step_with_receive_time_catches_an_old_sample(solver, robot) -> None:
    tr = running(solver)
    t = tr.last_stamp_ns + PERIOD
    o = tr.step(meas(robot, TRUTH, t), now_ns=t + 1_000_000)  # 1 ms transport: fine
    assert not o.stop and o.pose is not None
    t += PERIOD
    o = tr.step(meas(robot, TRUTH, t), now_ns=t + 500_000_000)  # received 0.5 s late
    assert o.stop and o.stop_reason is StopReason.STALE_INPUT and o.pose is None


# -- stamps from the future, and what latched the stop (field report) -----------------


@pytest.mark.parametrize("ahead_ns", [3600 * 10**9, (2**31 - 1) * 10**9 - T0])
def test_a_future_stamp_is_rejected_and_does_not_disable_the_tracker(solver, ahead_ns) -> None:
    tr = running(solver)
    now = tr.last_stamp_ns + PERIOD
    o = tr.step(meas(solver.robot, TRUTH, now + ahead_ns), now_ns=now)
    assert not o.accepted and o.stop and o.stop_reason is StopReason.INVALID_INPUT
    assert "ahead of the clock" in o.message and "max_future_s" in o.message
    ok, why = tr.reset(now_ns=now)
    assert ok, why
    # the next real sample is accepted, not "time going backwards"
    o = tr.step(meas(solver.robot, TRUTH, now + PERIOD), now_ns=now + PERIOD)
    assert o.accepted and not o.stop and o.result.status is Verdict.UNIQUE, o.message
    assert tr.last_stamp_ns == now + PERIOD


def test_without_a_clock_the_wall_clock_bounds_the_stamps(solver) -> None:
    import time

    tr = running(solver)
    o = tr.step(meas(solver.robot, TRUTH, time.time_ns() + 3600 * 10**9))
    assert not o.accepted and "ahead of the clock" in o.message


def test_a_stamp_within_max_future_s_is_accepted(solver) -> None:
    tr = running(solver)
    stamp = tr.last_stamp_ns + PERIOD
    o = tr.step(meas(solver.robot, TRUTH, stamp), now_ns=stamp - 50_000_000)  # 50 ms ahead, limit 0.1 s
    assert o.accepted and not o.stop, o.message


def test_reset_reports_success_only_on_a_current_sample(solver) -> None:
    tr = running(solver)
    t = tr.last_stamp_ns
    tr.step(meas(solver.robot, TRUTH, t + PERIOD, noise=np.array([np.nan, 0, 0, 0, 0, 0])))
    assert tr.stopped
    # the last valid sample is 5 s old by the node's clock: relocalising on it is not "resumed"
    ok, why = tr.reset(now_ns=t + 5 * 10**9)
    assert not ok and "stale" in why and tr.stopped
    assert "stale" in tr.stats.stop_message
    ok, why = tr.reset(now_ns=t + 2 * PERIOD)
    assert ok, why


def test_the_stop_keeps_its_cause_until_reset(solver) -> None:
    tr = running(solver)
    t = tr.last_stamp_ns
    bad = t + PERIOD
    tr.step(meas(solver.robot, TRUTH, bad, noise=np.array([0, 0, 0, np.nan, 0, 0])))
    for k in range(2, 5):  # later valid samples do not overwrite it
        tr.step(meas(solver.robot, TRUTH, t + k * PERIOD))
    st = tr.stats
    assert st.stopped and st.stop_reason is StopReason.INVALID_INPUT
    assert "leg 3 is nan" in st.stop_message and st.stop_stamp_ns == bad
    assert "sample kept for reset" in st.last_message
    ok, why = tr.reset()
    assert ok, why
    assert tr.stats.stop_message == "" and tr.stats.stop_stamp_ns == 0
