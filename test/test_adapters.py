"""Message adapters: name matching, per-leg synchronisation, bounds as
covariance, the marker and the diagnostics (no DDS needed)."""

from __future__ import annotations

import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from visualization_msgs.msg import Marker

import msg_adapters as ad
from gough_dk_ros import default_robot, inverse_kinematics, make_pose
from gough_dk_ros.kinematics import rotation_angle
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.tracker import Measurement, StopReason, Tracker, TrackerConfig, leg_speed_bounds

NAMES = ad.DEFAULT_LEG_NAMES
ERR = np.full(6, 5e-6)
TRUTH = make_pose((0.01, 0.01, 0.56), Rotation.from_euler("xyz", np.radians([10.0, -5.0, 15.0])).as_quat())


def js(names, positions, sec=12, nanosec=345):
    m = JointState()
    m.header.stamp = Time(sec=sec, nanosec=nanosec)
    m.name = list(names)
    m.position = [float(p) for p in positions]
    return m


@pytest.fixture(scope="module")
def robot():
    return default_robot()


@pytest.fixture(scope="module")
def unique_result(robot):
    L = inverse_kinematics(robot, TRUTH)
    res = DKSolver(robot).certify(L, robot.sensor_error, center=TRUTH, linear_radius=2e-3, angular_radius=4e-3)
    assert res.status.value == "unique"
    return res


# -- imports ----------------------------------------------------------------------


def test_input_side_does_not_import_rclpy() -> None:
    code = (
        "import sys, msg_adapters, msg_adapters.inputs, msg_adapters.sync; "
        "assert 'rclpy' not in sys.modules and 'geometry_msgs' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# -- JointState -> Measurement ----------------------------------------------------------


def test_joint_state_in_robot_order() -> None:
    m = ad.joint_state_to_measurement(js(NAMES, [0.5, 0.51, 0.52, 0.53, 0.54, 0.55]), NAMES, ERR)
    assert isinstance(m, Measurement)
    np.testing.assert_array_equal(m.lengths, [0.5, 0.51, 0.52, 0.53, 0.54, 0.55])
    np.testing.assert_array_equal(m.errors, ERR)
    assert m.stamp_ns == 12 * 10**9 + 345


def test_joint_state_names_are_reordered() -> None:
    order = [3, 0, 5, 1, 4, 2]
    msg = js([NAMES[i] for i in order], [0.5 + 0.01 * i for i in order])
    m = ad.joint_state_to_measurement(msg, NAMES, ERR)
    np.testing.assert_allclose(m.lengths, [0.5 + 0.01 * i for i in range(6)])


def test_custom_leg_names() -> None:
    names = [f"motor_{i}" for i in range(6)]
    m = ad.joint_state_to_measurement(js(names[::-1], range(6, 0, -1)), names, ERR)
    np.testing.assert_array_equal(m.lengths, [1, 2, 3, 4, 5, 6])


def test_empty_names_with_six_positions_are_robot_order() -> None:
    m = ad.joint_state_to_measurement(js([], [0.5] * 6), NAMES, ERR)
    np.testing.assert_array_equal(m.lengths, [0.5] * 6)


@pytest.mark.parametrize(
    "names, positions, match",
    [
        (NAMES[:5], [0.5] * 5, r"missing legs \['leg6'\]"),
        (list(NAMES) + ["gripper"], [0.5] * 7, r"unexpected joints \['gripper'\]"),
        (["leg1", "leg1", "leg2", "leg3", "leg4", "leg5"], [0.5] * 6, "duplicate joint names"),
        (NAMES[:5] + ("legX",), [0.5] * 6, r"missing legs \['leg6'\]; unexpected joints \['legX'\]"),
        (NAMES, [0.5] * 5, "6 joint names but 5 positions"),
        ([], [0.5] * 5, "no joint names and 5 positions"),
    ],
)
def test_joint_state_rejections(names, positions, match) -> None:
    with pytest.raises(ad.AdapterError, match=match) as info:
        ad.joint_state_to_measurement(js(names, positions), NAMES, ERR)
    assert info.value.stamp_ns == 12 * 10**9 + 345


def test_values_are_left_to_the_tracker() -> None:
    """NaN passes the adapter; the tracker rejects it with its own reason."""
    m = ad.joint_state_to_measurement(js(NAMES, [math.nan] + [0.5] * 5), NAMES, ERR)
    assert math.isnan(m.lengths[0])


def test_duck_typed_messages_like_rosbags() -> None:
    msg = SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=2)),
        name=list(NAMES),
        position=np.arange(6, dtype=float),
    )
    m = ad.joint_state_to_measurement(msg, NAMES, ERR)
    assert m.stamp_ns == 1_000_000_002 and m.lengths[5] == 5.0


def test_check_leg_names() -> None:
    assert ad.check_leg_names(list(NAMES)) == NAMES
    with pytest.raises(ad.AdapterError, match="leg_names: expected 6"):
        ad.check_leg_names(NAMES[:5])
    with pytest.raises(ad.AdapterError, match="duplicate"):
        ad.check_leg_names(["a", "a", "b", "c", "d", "e"])
    with pytest.raises(ad.AdapterError, match="non-empty"):
        ad.check_leg_names(["", "a", "b", "c", "d", "e"])


def test_stamp_round_trip() -> None:
    t = 1_700_000_000_123_456_789
    assert ad.stamp_to_ns(ad.ns_to_stamp(t)) == t


# -- per-leg inputs ------------------------------------------------------------------------


def test_per_leg_joint_state() -> None:
    assert ad.per_leg_joint_state(js(["leg3"], [0.51]), "leg3") == (0.51, 12 * 10**9 + 345)
    assert ad.per_leg_joint_state(js(["motor_3_joint"], [0.52]), "leg3")[0] == 0.52  # the topic names the leg
    assert ad.per_leg_joint_state(js([], [0.53]), "leg3")[0] == 0.53
    assert ad.per_leg_joint_state(js(["a", "leg3"], [0.1, 0.54]), "leg3")[0] == 0.54
    with pytest.raises(ad.AdapterError, match="no joint 'leg3'"):
        ad.per_leg_joint_state(js(["a", "b"], [0.1, 0.2]), "leg3")
    with pytest.raises(ad.AdapterError, match="appears 2 times"):
        ad.per_leg_joint_state(js(["leg3", "leg3"], [0.1, 0.2]), "leg3")


def test_float64_uses_the_receive_time() -> None:
    assert ad.float64_reading(Float64(data=0.5), 123) == (0.5, 123)


def test_leg_errors() -> None:
    np.testing.assert_array_equal(ad.errors_from_multiarray(Float64MultiArray(data=[1e-5] * 6)), [1e-5] * 6)
    for data, match in (([1e-5] * 5, "expected 6"), ([math.nan] + [0.0] * 5, "finite"), ([-1e-6] + [0.0] * 5, ">= 0")):
        with pytest.raises(ad.AdapterError, match=match):
            ad.errors_from_multiarray(Float64MultiArray(data=data))


# -- synchroniser ------------------------------------------------------------------------------


def test_sync_emits_when_six_legs_are_within_tolerance() -> None:
    s = ad.LegSynchroniser(tolerance_s=1e-3)
    t = 10**12
    offs = [0, 300_000, 100_000, 800_000, 500_000, 200_000]  # ns, spread 0.8 ms
    out = None
    for leg in (3, 0, 5, 1, 4, 2):
        r = s.add(leg, 0.5 + leg * 0.01, t + offs[leg])
        assert (r is None) == (leg != 2)
        out = r or out
    np.testing.assert_allclose(out.lengths, [0.5 + 0.01 * i for i in range(6)])
    assert out.stamp_ns == t + 400_000  # midpoint of the stamps
    np.testing.assert_allclose(out.skew_s, [abs(o - 400_000) * 1e-9 for o in offs])
    assert s.stats.matched == 1 and s.stats.unmatched == 0 and s.stats.pending == 0


def test_sync_spread_beyond_tolerance_is_not_emitted_and_counted() -> None:
    s = ad.LegSynchroniser(tolerance_s=1e-3)
    t = 10**12
    for leg in range(5):
        assert s.add(leg, 0.5, t) is None
    assert s.add(5, 0.5, t + 3_000_000) is None  # 3 ms late: no set
    # the next cycle matches leg 5's reading; the five old ones are unmatched
    out = None
    for leg in range(5):
        out = s.add(leg, 0.6, t + 3_000_000)
    assert out is not None and out.stamp_ns == t + 3_000_000
    assert s.stats.matched == 1 and s.stats.unmatched == 5 and s.stats.unmatched_by_leg == (1, 1, 1, 1, 1, 0)


def test_sync_dropped_message_on_one_leg() -> None:
    s = ad.LegSynchroniser(tolerance_s=5e-4)
    period = 2_000_000
    sets = []
    for k in range(10):
        for leg in range(6):
            if k == 4 and leg == 2:
                continue  # leg 2's message of cycle 4 is lost
            r = s.add(leg, float(k), 10**12 + k * period + leg * 10_000)
            if r is not None:
                sets.append(r)
    assert len(sets) == 9
    assert all(r.lengths[0] == r.lengths[5] for r in sets)  # never mixes cycles
    assert s.stats.unmatched == 5  # the five readings of cycle 4 without leg 2


def test_sync_late_reading_is_unmatched() -> None:
    s = ad.LegSynchroniser(tolerance_s=1e-3)
    for leg in range(6):
        s.add(leg, 0.5, 10**12)
    assert s.add(0, 0.5, 10**12 - 1) is None  # older than the emitted set
    assert s.stats.unmatched == 1


def test_sync_max_pending() -> None:
    s = ad.LegSynchroniser(tolerance_s=1e-3, max_pending=4)
    for k in range(10):
        s.add(0, 0.5, 10**12 + k * 2_000_000)  # the other legs are silent
    assert s.stats.pending == 4 and s.stats.unmatched == 6


def test_sync_tolerance_validation() -> None:
    for bad in (0.0, -1.0, math.nan, True):
        with pytest.raises(ad.AdapterError, match="sync_tolerance_s"):
            ad.LegSynchroniser(bad)


@pytest.mark.numerics
def test_skew_widening_contains_the_lengths_at_the_set_stamp(robot) -> None:
    """Legs read at different instants of a platform moving at its velocity
    limits: the widened half-widths contain the lengths at the set's stamp,
    and the tracker certifies the pose there."""
    cfg = TrackerConfig()
    v = np.array([0.3, 0.3, 0.2]) / np.linalg.norm([0.3, 0.3, 0.2]) * cfg.max_linear_velocity * 0.99
    w = np.array([0.0, 0.6, 0.8]) * cfg.max_angular_velocity * 0.99
    r0 = Rotation.from_quat(TRUTH.orientation)

    def pose_at(t):
        return make_pose(TRUTH.position + v * t, (Rotation.from_rotvec(w * t) * r0).as_quat())

    speeds = leg_speed_bounds(robot, cfg)
    tr = Tracker(DKSolver(robot), cfg)
    s = ad.LegSynchroniser(tolerance_s=1e-3)
    t0 = 10**12
    # 18 us spread (hardware-clocked drivers): 9 us skew at ~0.58 m/s widens
    # each half-width by ~5 um. (A 1 ms spread would widen it by ~0.3 mm,
    # more than the core can certify: per-leg inputs need synchronous sampling.)
    offs = np.array([0, 18_000, 6_000, 12_000, 2_000, 9_000])  # ns
    tracked = 0
    for k in range(6):
        base = t0 + k * 2_000_000
        for leg in range(6):
            t = base + int(offs[leg])
            reading = inverse_kinematics(robot, pose_at((t - t0) * 1e-9))[leg]
            out = s.add(leg, reading, t)
        assert out is not None
        errs = ad.skew_inflated_errors(robot.sensor_error, out.skew_s, speeds)
        exact = inverse_kinematics(robot, pose_at((out.stamp_ns - t0) * 1e-9))
        assert (np.abs(out.lengths - exact) <= errs).all()
        m = Measurement(out.lengths, errs, out.stamp_ns)
        if k == 0:
            assert tr.reset(m, initial_pose=pose_at((out.stamp_ns - t0) * 1e-9))[0]
            continue
        o = tr.process(m)
        assert not o.stop, o.message
        truth = pose_at((out.stamp_ns - t0) * 1e-9)
        b = o.result.position_bounds
        assert (b[:, 0] <= truth.position).all() and (truth.position <= b[:, 1]).all()
        assert rotation_angle(truth.orientation, o.pose.orientation) <= o.result.orientation_bound
        tracked += 1
    assert tracked == 5


# -- outputs -----------------------------------------------------------------------------------------


def test_covariance_is_half_widths_squared(unique_result) -> None:
    sol = unique_result.solutions[0]
    p, b = sol.pose.position, sol.position_bounds
    h = np.maximum(p - b[:, 0], b[:, 1] - p)
    cov = np.array(ad.bounds_covariance(unique_result)).reshape(6, 6)
    np.testing.assert_allclose(np.diag(cov)[:3], h**2, rtol=1e-12)
    assert (np.diag(cov)[:3] >= h**2).all()  # rounded up
    np.testing.assert_allclose(np.diag(cov)[3:], sol.orientation_bound**2, rtol=1e-12)
    assert (cov[~np.eye(6, dtype=bool)] == 0).all()
    msg = ad.pose_with_bounds(unique_result, 5_000_000_123, "base")
    assert msg.header.frame_id == "base" and ad.stamp_to_ns(msg.header.stamp) == 5_000_000_123
    np.testing.assert_array_equal(np.array(msg.pose.covariance), cov.ravel())
    assert msg.pose.pose.position.z == pytest.approx(0.56)
    assert "BOUNDS" in ad.bounds_covariance.__doc__.upper() and "not probabilities" in ad.bounds_covariance.__doc__


def test_pose_stamped(unique_result) -> None:
    msg = ad.pose_stamped(unique_result, 7, "base")
    q = unique_result.pose.orientation
    assert (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w) == tuple(q)
    assert msg.header.frame_id == "base" and msg.header.stamp.nanosec == 7


def test_marker_spans_the_position_bounds(unique_result) -> None:
    b = unique_result.position_bounds
    m = ad.enclosure_marker(unique_result, 1, "base", "platform")
    assert m.type == Marker.CUBE and m.action == Marker.ADD and m.header.frame_id == "base"
    assert m.color.a > 0 and m.ns == "platform"
    np.testing.assert_allclose([m.scale.x, m.scale.y, m.scale.z], b[:, 1] - b[:, 0])
    np.testing.assert_allclose([m.pose.position.x, m.pose.position.y, m.pose.position.z], b.mean(axis=1))
    assert m.pose.orientation.w == 1.0
    d = ad.delete_marker(2, "base", "platform")
    assert d.action == Marker.DELETE and d.ns == "platform" and d.id == m.id


def test_only_unique_results_are_published(robot) -> None:
    far = make_pose(np.array(TRUTH.position) + [0.03, 0, 0], TRUTH.orientation)
    res = DKSolver(robot).certify(inverse_kinematics(robot, TRUTH), robot.sensor_error, center=far, linear_radius=1e-3, angular_radius=1e-3)
    for f in (ad.pose_stamped, ad.pose_with_bounds, ad.enclosure_marker):
        with pytest.raises(ValueError, match="unique"):
            f(res, 1, "base")


def test_stop_msg() -> None:
    assert ad.stop_msg(True).data is True and ad.stop_msg(False).data is False


def test_diagnostics(robot) -> None:
    tr = Tracker(DKSolver(robot))
    arr = ad.diagnostics(tr.stats, "gough_dk", 10**9, "robot/platform", {"input_mode": "joint_state"})
    (st,) = arr.status
    assert st.name.startswith("gough_dk: ")
    assert st.level == DiagnosticStatus.WARN and isinstance(st.level, bytes)  # not localised yet
    L = inverse_kinematics(robot, TRUTH)
    tr.reset(Measurement(L, robot.sensor_error, 10**9), initial_pose=TRUTH)
    tr.process(Measurement(L, robot.sensor_error, 10**9 + 2_000_000))
    st = ad.diagnostics(tr.stats, "gough_dk", 10**9).status[0]
    kv = {k.key: k.value for k in st.values}
    assert st.level == DiagnosticStatus.OK and kv["stop"] == "False" and kv["unique"] == "1"
    assert float(kv["solve_time_p50_ms"]) > 0 and float(kv["position_half_width_max_m"]) > 0
    assert kv["errors_m"].startswith("[5e-06")
    # NaN samples for longer than the grace time: a soft stop (WARN, recovering)
    tr.process(Measurement([math.nan] * 6, robot.sensor_error, 10**9 + 4_000_000), now_ns=10**9 + 4_000_000)
    assert not tr.stopped
    tr.process(Measurement([math.nan] * 6, robot.sensor_error, 10**9 + 30_000_000), now_ns=10**9 + 30_000_000)
    st = ad.diagnostics(tr.stats, "gough_dk", 10**9).status[0]
    kv = {k.key: k.value for k in st.values}
    assert st.level == DiagnosticStatus.WARN
    assert kv["stop_reason"] == StopReason.INVALID_INPUT.value and kv["rejected_by_reason"] == "invalid_input=2"
    assert kv["latched"] == "False" and kv["soft_stops"] == "1" and kv["missed_by_reason"] == "invalid_input=2"
    assert "NaN" in st.message and st.message.startswith("STOP (invalid_input, recovering)")
    assert kv["last_episode"] == "invalid_input (soft): open"
    # a reading no pose can produce: a hard stop (ERROR, latched)
    tr.process(Measurement(L, robot.sensor_error, 10**9 + 32_000_000), now_ns=10**9 + 32_000_000)  # recovered
    bad = L.copy()
    bad[0] = 0.7
    tr.process(Measurement(bad, robot.sensor_error, 10**9 + 34_000_000), now_ns=10**9 + 34_000_000)
    st = ad.diagnostics(tr.stats, "gough_dk", 10**9).status[0]
    kv = {k.key: k.value for k in st.values}
    assert st.level == DiagnosticStatus.ERROR and kv["latched"] == "True" and kv["hard_stops"] == "1"
    assert st.message.startswith("STOP (out_of_range, latched until ~/reset)")
