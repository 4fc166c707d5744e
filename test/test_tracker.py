"""The tracker: the node's per-sample logic, without ROS.

- tracking along a smooth IK trajectory with noise inside the error bounds
  keeps the truth inside the certified bounds;
- every hard fault latches the stop with the right reason, and the stop
  stays latched until a successful reset;
- soft causes (a missed deadline, a dropped sample, an input gap) publish
  the stop only after the grace time, and the tracker comes back by itself
  with a proof (certify in the velocity ball, or solve_all);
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
    MAX_EXCUSED_STALL_S,
    RESET_ANGULAR_RADIUS_RAD,
    RESET_LINEAR_RADIUS_M,
    Measurement,
    SampleOutcome,
    StopReason,
    Tracker,
    TrackerConfig,
    leg_speed_bounds,
)

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too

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


CALM = TrackerConfig(time_budget_s=1.0)
"""The default settings but a 1 s budget: where the verdict is under test,
not the time, a busy machine must not turn it into a missed deadline."""


def running(solver, config=CALM, pose=TRUTH, stamp=T0) -> Tracker:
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


class Stubbed(DKSolver):
    """A solver whose certify verdicts are replaced while ``answer`` is set
    (a function of the real result); ``once`` clears it after one."""

    answer = None
    once = False

    def certify(self, *a, **kw):
        res = super().certify(*a, **kw)
        if self.answer is None:
            return res
        answer = self.answer
        if self.once:
            self.answer = None
        return answer(res)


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
    """The documented defaults, pinned so that the docs and the code cannot drift."""
    c = TrackerConfig()
    assert (c.max_linear_velocity, c.max_angular_velocity) == (0.5, 1.0)
    assert (c.linear_margin, c.angular_margin) == (1e-3, 2e-3)
    assert (c.time_budget_s, c.max_uncertified_s, c.relocalise_budget_s) == (0.004, 0.02, 10.0)
    assert c.auto_recover is True and c.recovery_radius_m == 0.1
    assert c.above_base is True and c.joint_limits is True
    assert (RESET_LINEAR_RADIUS_M, RESET_ANGULAR_RADIUS_RAD) == (5e-3, 0.05)
    assert MAX_EXCUSED_STALL_S == 0.1
    assert [r.value for r in StopReason] == [
        "none", "not_localised", "multiple", "no_solution", "undecided", "out_of_range", "invalid_errors",
        "deadline", "invalid_input", "stale_input", "time_backwards",
    ]
    assert {r.value for r in StopReason if r.soft} == {"deadline", "invalid_input", "stale_input", "time_backwards"}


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
        ("max_uncertified_s", -0.1),
        ("recovery_radius_m", 0.0),
        ("auto_recover", 1),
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
        ("nan_error", "errors"),
        ("negative_error", "negative"),
        ("not_numbers", "not numbers"),
        ("zero_stamp", "not positive"),
        ("float_stamp", "integer nanoseconds"),
    ],
)
def test_a_malformed_sample_is_dropped_within_the_grace_time(solver, robot, kind, match) -> None:
    """A malformed sample carries no information about the pose: it is
    rejected and counted, and the stop is not published for it alone."""
    tr = running(solver)
    o = tr.process(_bad(robot, kind, tr.last_stamp_ns + PERIOD))
    assert isinstance(o, SampleOutcome)
    assert not o.accepted and not o.stop and o.result is None and o.pose is None
    assert match in o.message
    assert tr.stats.rejected == 1 and tr.stats.rejected_by_reason == {"invalid_input": 1}
    assert tr.stats.missed_by_reason == {"invalid_input": 1} and tr.stats.stops == 0
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + 2 * PERIOD))
    assert not o.stop and o.pose is not None
    assert tr.stats.rides == 1


@pytest.mark.parametrize("kind, match", [("negative", "non-positive length"), ("beyond_range", "outside its range")])
def test_an_impossible_reading_is_a_hard_stop(solver, robot, kind, match) -> None:
    """A reading no pose of the robot can produce proves a sensor or model
    fault: latched at once, until a reset."""
    tr = running(solver)
    o = tr.process(_bad(robot, kind, tr.last_stamp_ns + PERIOD))
    assert not o.accepted and o.stop and o.latched and o.stop_reason is StopReason.OUT_OF_RANGE
    assert match in o.message
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + 2 * PERIOD))
    assert o.stop and o.result is None and "kept for reset" in o.message
    assert tr.stats.hard_stops == 1 and tr.stats.episodes[-1].hard


@pytest.mark.parametrize("delta, match", [(-PERIOD, "before the last valid"), (0, "duplicate")])
def test_time_backwards_and_duplicates(solver, robot, delta, match) -> None:
    tr = running(solver)
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + delta))
    assert not o.accepted and not o.stop  # dropped: soft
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
    assert o.accepted and o.stop and o.latched and o.stop_reason is StopReason.NO_SOLUTION
    assert o.result.status is Verdict.NONE and o.pose is None


def test_jump_faster_than_the_velocity_limit_is_no_solution(solver, robot) -> None:
    """5 cm in 2 ms is 25 m/s, fifty times the limit."""
    tr = running(solver)
    jumped = make_pose(np.array(TRUTH.position) + [0.05, 0.0, 0.0], TRUTH.orientation)
    o = tr.process(meas(robot, jumped, tr.last_stamp_ns + PERIOD))
    assert o.stop and o.stop_reason is StopReason.NO_SOLUTION and o.pose is None
    assert tr.stats.none == 1


def test_a_missed_deadline_is_soft_and_publishes_nothing_alone(solver, robot) -> None:
    """A 40 ms gap needs branch-and-prune; with a microsecond budget the core
    cannot decide: the sample is dropped (a soft cause); the stop is
    published once no sample has been certified for max_uncertified_s, and
    the tracker comes back by itself."""
    tr = running(solver, TrackerConfig(time_budget_s=1e-6, max_uncertified_s=0.05))
    t = tr.last_stamp_ns + 40_000_000
    o = tr.process(meas(robot, TRUTH, t))
    assert not o.stop and o.result.status is Verdict.UNDECIDED and o.result.timed_out
    assert "budget" in o.message and tr.stats.missed_by_reason == {"deadline": 1}
    assert tr.check_stale(t + 9_000_000) is None  # 49 ms: still within the grace time
    o = tr.check_stale(t + 11_000_000)  # 51 ms without a certified sample: the stop
    assert o.stop and not o.latched and o.stop_reason is StopReason.DEADLINE and "grace time" in o.message
    o = tr.process(meas(robot, TRUTH, t + 20_000_000))  # recovery ignores time_budget_s (relocalise_budget_s)
    assert not o.stop and o.pose is not None and "recovered by" in o.message, o.message
    (e,) = tr.stats.episodes
    assert e.cause is StopReason.DEADLINE and not e.hard and e.recovered_by in ("certify", "solve_all")
    assert e.duration_s == pytest.approx(0.060)


def test_undecided_for_a_structural_reason_is_hard(robot) -> None:
    """An undecided verdict that more time would not change (stubbed core:
    a real one needs a singular configuration) latches."""

    s = Stubbed(robot)
    tr = running(s)
    s.answer = lambda res: CertifyResult(Verdict.UNDECIDED, (), "3 boxes unresolved at the minimum width (near a singularity)",
                                         (), 0.0, 3, False)
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + PERIOD))
    assert o.stop and o.latched and o.stop_reason is StopReason.UNDECIDED and "singularity" in o.message


def test_multiple_latches_multiple(robot) -> None:
    """Mapping of a "multiple" verdict (stubbed core: a real one needs a
    singular configuration)."""

    s = Stubbed(robot)
    tr = running(s)
    s.answer = lambda res: CertifyResult(Verdict.MULTIPLE, res.solutions * 2, "2 disjoint certified solutions in the ball",
                                         (), 0.0, 0, True)
    o = tr.process(meas(robot, TRUTH, tr.last_stamp_ns + PERIOD))
    assert o.stop and o.latched and o.stop_reason is StopReason.MULTIPLE and o.pose is None
    assert "multiple" in o.message


def test_stale_input_is_soft_and_recovers(solver, robot) -> None:
    tr = running(solver)
    last = tr.last_stamp_ns
    assert tr.check_stale(last + 10_000_000) is None  # 10 ms: within the grace time
    o = tr.check_stale(last + 1_000_000_000)  # 1 s without a sample
    assert o is not None and o.stop and not o.latched and o.stop_reason is StopReason.STALE_INPUT and not o.accepted
    assert "stale" in o.message
    assert tr.check_stale(last + 2_000_000_000) is None  # already stopped: nothing changed
    assert tr.stats.stops_by_reason == {"stale_input": 1} and tr.stats.soft_stops == 1 and tr.recovering
    # 1.5 s later the ball is 0.75 m: beyond recovery_radius_m, so solve_all relocalises
    t = last + 1_500_000_000
    o = tr.process(meas(robot, TRUTH, t), now_ns=t + 100_000)
    assert not o.stop and o.pose is not None and "recovered by solve_all" in o.message, o.message
    assert_truth_inside(TRUTH, o.result)
    assert tr.stats.recoveries_by == {"solve_all": 1} and tr.acquiring
    o = tr.process(meas(robot, TRUTH, t + PERIOD))
    assert not o.stop and o.pose is not None


def test_a_200_ms_gap_recovers_by_certify_in_the_velocity_ball(solver, robot) -> None:
    """The platform moved during the gap, within the velocity bounds: the
    ball of 0.5 m/s x 0.2 s (about 0.1 m) holds it, and certify in it proves
    the one pose."""
    tr = running(solver, TrackerConfig(recovery_radius_m=0.12))
    t = tr.last_stamp_ns
    assert tr.check_stale(t + 30_000_000).stop
    moved = rpy_pose(np.array(TRUTH.position) + [0.03, -0.02, 0.01], (11.0, -6.0, 17.0))  # 0.037 m, 0.04 rad
    o = tr.process(meas(robot, moved, t + 200_000_000), now_ns=t + 200_500_000)
    assert not o.stop and "recovered by certify" in o.message, o.message
    assert_truth_inside(moved, o.result)
    (e,) = tr.stats.episodes
    assert e.recovered_by == "certify" and e.duration_s == pytest.approx(0.2)
    assert tr.stats.longest_uncertified_s == pytest.approx(0.2)


def test_a_jump_beyond_the_velocity_bounds_during_a_gap_is_a_hard_stop(solver, robot) -> None:
    """After 20 ms the platform cannot be 5 cm away: certify in the recovery
    ball proves no pose there (none), which latches."""
    tr = running(solver)
    t = tr.last_stamp_ns
    assert tr.check_stale(t + 30_000_000).stop
    jumped = make_pose(np.array(TRUTH.position) + [0.05, 0.0, 0.0], TRUTH.orientation)
    o = tr.process(meas(robot, jumped, t + 40_000_000))
    assert o.stop and o.latched and o.stop_reason is StopReason.NO_SOLUTION, o.message
    (e,) = tr.stats.episodes
    assert e.hard and e.cause is StopReason.NO_SOLUTION and e.end_ns is None


def test_without_auto_recover_a_soft_stop_latches(solver, robot) -> None:
    tr = running(solver, TrackerConfig(auto_recover=False))
    t = tr.last_stamp_ns
    o = tr.check_stale(t + 30_000_000)
    assert o.stop and o.latched and o.stop_reason is StopReason.STALE_INPUT
    o = tr.process(meas(robot, TRUTH, t + 31_000_000))
    assert o.stop and o.result is None and "kept for reset" in o.message
    ok, why = tr.reset(initial_pose=TRUTH)
    assert ok, why


def test_grace_time_zero_stops_on_the_first_soft_cause(solver, robot) -> None:
    tr = running(solver, TrackerConfig(max_uncertified_s=0.0))
    o = tr.process(_bad(robot, "nan", tr.last_stamp_ns + PERIOD), now_ns=tr.last_stamp_ns + PERIOD)
    assert o.stop and not o.latched and o.stop_reason is StopReason.INVALID_INPUT


def test_a_stall_of_the_caller_is_excused_up_to_its_limit(solver, robot) -> None:
    """A 30 ms freeze of the caller (reported by excuse_stall) does not
    publish the stop; the same gap without the report does; an excuse is
    capped at MAX_EXCUSED_STALL_S."""
    for excused, stops in ((0.03, False), (0.0, True)):
        tr = running(solver)
        t = tr.last_stamp_ns
        tr.excuse_stall(excused)
        o = tr.check_stale(t + 32_000_000)
        assert (o is not None and o.stop) is stops, (excused, o)
    tr = running(solver)
    tr.excuse_stall(10.0)
    o = tr.check_stale(tr.last_stamp_ns + round((MAX_EXCUSED_STALL_S + 0.021) * 1e9))
    assert o is not None and o.stop
    assert tr.stats.excused_stall_s == 10.0


def test_a_single_missed_deadline_is_ridden_out(solver, robot) -> None:
    """One certify that runs out of time, then tracking as usual: no stop
    is ever published, and the stretch is counted as a ride."""

    s = Stubbed(robot)
    tr = running(s)
    t = tr.last_stamp_ns
    s.once = True
    s.answer = lambda res: CertifyResult(Verdict.UNDECIDED, (), "time budget of 0.004 s exhausted (0 boxes)", (), 0.004, 0,
                                         False, True)
    outs = [tr.step(meas(robot, TRUTH, t + k * PERIOD), now_ns=t + k * PERIOD) for k in range(1, 6)]
    assert not any(o.stop for o in outs)
    assert outs[0].pose is None and all(o.pose is not None for o in outs[1:])
    assert tr.stats.rides == 1 and tr.stats.stops == 0 and tr.stats.missed_by_reason == {"deadline": 1}


def test_stop_stays_latched_until_reset(solver, robot) -> None:
    tr = running(solver)
    t = tr.last_stamp_ns
    tr.process(_bad(robot, "beyond_range", t + PERIOD))
    for k in range(2, 6):  # good samples: remembered, not certified
        o = tr.process(meas(robot, TRUTH, t + k * PERIOD))
        assert o.accepted and o.stop and o.result is None and o.stop_reason is StopReason.OUT_OF_RANGE
    assert tr.last_measurement.stamp_ns == t + 5 * PERIOD
    assert tr.check_stale(t + 10**10) is None  # stopped: nothing to latch
    ok, why = tr.reset(initial_pose=TRUTH)  # m=None: the last valid sample
    assert ok, why
    assert not tr.stopped and tr.stop_reason is StopReason.NONE and tr.last_stamp_ns == t + 5 * PERIOD
    o = tr.process(meas(robot, TRUTH, t + 6 * PERIOD))
    assert not o.stop and o.pose is not None
    (e,) = tr.stats.episodes
    assert e.hard and e.recovered_by == "reset" and e.cause is StopReason.OUT_OF_RANGE


def test_never_raises_on_garbage(solver) -> None:
    tr = Tracker(solver)
    for m in (
        Measurement(None, None, None),
        Measurement("abc", [1, 2], "x"),
        Measurement([[0.5] * 6], [0.0] * 6, 5),
        Measurement([0.5] * 6, [0.0] * 6, True),
    ):
        o = tr.process(m)
        assert not o.accepted and o.stop and o.stop_reason is StopReason.NOT_LOCALISED and not o.latched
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


def test_a_startup_that_proved_no_pose_is_not_retried(solver, robot) -> None:
    tr = Tracker(solver)
    far = make_pose(np.array(TRUTH.position) + [0.03, 0.0, 0.0], TRUTH.orientation)
    o = tr.step(meas(robot, TRUTH, T0), initial_pose=far)
    assert o.stop and o.latched and "failed" in o.message
    o = tr.step(meas(robot, TRUTH, T0 + PERIOD), initial_pose=TRUTH)
    assert o.stop and o.result is None  # only a reset relocalises now
    assert tr.reset(initial_pose=TRUTH)[0]


def test_a_startup_cut_short_by_its_budget_is_retried(solver, robot) -> None:
    tr = Tracker(solver, TrackerConfig(relocalise_budget_s=1e-6))
    o = tr.step(meas(robot, TRUTH, T0))  # solve_all cannot finish in a microsecond
    assert o.stop and not o.latched and "failed" in o.message
    tr.config = TrackerConfig()
    o = tr.step(meas(robot, TRUTH, T0 + PERIOD), now_ns=T0 + PERIOD)
    assert not o.stop and o.pose is not None, o.message


def test_a_slow_start_recovers_by_itself(solver, robot) -> None:
    """The field report: localised on the first sample, the second 0.27 s
    later. Stale input then, and back by itself on the second sample."""
    tr = Tracker(solver)
    assert not tr.step(meas(robot, TRUTH, T0), initial_pose=TRUTH, now_ns=T0).stop
    assert tr.check_stale(T0 + 30_000_000).stop
    t = T0 + 270_000_000
    o = tr.step(meas(robot, TRUTH, t), initial_pose=TRUTH, now_ns=t + 200_000)
    assert not o.stop and o.pose is not None and "recovered" in o.message, o.message
    o = tr.step(meas(robot, TRUTH, t + PERIOD), initial_pose=TRUTH, now_ns=t + PERIOD)
    assert not o.stop and o.pose is not None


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
    assert o.stop and not o.latched and o.pose is None, o.message
    assert o.stop_reason in (StopReason.STALE_INPUT, StopReason.DEADLINE)


# -- stamps from the future, and what latched the stop (field report) -----------------


@pytest.mark.parametrize("ahead_ns", [3600 * 10**9, (2**31 - 1) * 10**9 - T0])
def test_a_future_stamp_is_rejected_and_does_not_disable_the_tracker(solver, ahead_ns) -> None:
    tr = running(solver)
    now = tr.last_stamp_ns + PERIOD
    o = tr.step(meas(solver.robot, TRUTH, now + ahead_ns), now_ns=now)
    assert not o.accepted and not o.stop  # dropped: soft
    assert "ahead of the clock" in o.message and "max_future_s" in o.message
    assert tr.stats.rejected_by_reason == {"invalid_input": 1}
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
    tr.step(meas(solver.robot, TRUTH, t + PERIOD, noise=np.array([0.1, 0, 0, 0, 0, 0])))  # out of range: latched
    assert tr.stopped and tr.latched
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
    tr.step(meas(solver.robot, TRUTH, bad, noise=np.array([0, 0, 0, -0.2, 0, 0])))  # the fourth leg, named leg4
    for k in range(2, 5):  # later valid samples do not overwrite it
        tr.step(meas(solver.robot, TRUTH, t + k * PERIOD))
    st = tr.stats
    assert st.stopped and st.stop_reason is StopReason.OUT_OF_RANGE
    assert "leg 4 length" in st.stop_message and st.stop_stamp_ns == bad
    assert "sample kept for reset" in st.last_message
    ok, why = tr.reset()
    assert ok, why
    assert tr.stats.stop_message == "" and tr.stats.stop_stamp_ns == 0
