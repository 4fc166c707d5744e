"""The node in-process: one rclpy Context per test, a test node
publishing leg lengths and listening to every output, spin_once loops with
deadlines."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker

import msg_adapters as ad
from conftest import spin_until
from gough_dk_ros import default_robot, inverse_kinematics, make_pose
from gough_dk_ros.kinematics import rotation_angle
from gough_dk_ros.ros.node import STOP_QOS, DKNode, ParameterError
from gough_dk_ros.robot import to_dict

DOMAIN = 87  # this file's own DDS domain
REPO = Path(__file__).resolve().parents[1]
ROBOT = default_robot()
NAMES = list(ad.DEFAULT_LEG_NAMES)
TRUTH = make_pose((0.01, 0.01, 0.56), Rotation.from_euler("xyz", np.radians([10.0, -5.0, 15.0])).as_quat())
TRUTH_PARAM = [*map(float, TRUTH.position), *map(float, TRUTH.orientation)]


class Rig:
    """The node under test and a test node wired to all of its topics."""

    count = 0

    def __init__(self, ctx, ex, params=()):
        self.ex = ex
        # a unique namespace and node name per rig: nothing published by
        # another test (or another process in this domain) can be mistaken
        # for this node's output
        Rig.count += 1
        tag = f"t{os.getpid()}_{Rig.count}"
        overrides = [Parameter(k, value=v) for k, v in dict(params).items()]
        self.dk = DKNode(f"gough_dk_{tag}", namespace=f"/{tag}", context=ctx, parameter_overrides=overrides)
        self.t = Node("dk_test", namespace=f"/{tag}", context=ctx)
        ex.add_node(self.dk)
        ex.add_node(self.t)
        self.legs = self.t.create_publisher(JointState, "legs", qos_profile_sensor_data)
        self.errors = self.t.create_publisher(Float64MultiArray, "leg_errors", 10)
        self.poses, self.bounds, self.stops, self.diags, self.markers = [], [], [], [], []
        self.t.create_subscription(PoseStamped, "pose", self.poses.append, 10)
        self.t.create_subscription(PoseWithCovarianceStamped, "pose_with_bounds", self.bounds.append, 10)
        self.t.create_subscription(Bool, "stop", lambda m: self.stops.append(m.data), STOP_QOS)
        prefix = f"{self.dk.get_name()}: "
        self.t.create_subscription(
            DiagnosticArray, "/diagnostics", lambda m: self.diags.extend(st for st in m.status if st.name.startswith(prefix)), 10
        )
        self.t.create_subscription(Marker, "enclosure_marker", self.markers.append, 10)
        self.reset_client = self.t.create_client(Trigger, f"{self.dk.get_fully_qualified_name()}/reset")
        per_leg = dict(params).get("input_mode", "joint_state") != "joint_state"
        assert spin_until(
            ex,
            lambda: (per_leg or self.legs.get_subscription_count() >= 1)
            and bool(self.stops)
            and self.errors.get_subscription_count() >= 1,
            5.0,
        )

    def now(self) -> int:
        return self.t.get_clock().now().nanoseconds

    def send(self, lengths, names=NAMES, stamp=None) -> int:
        msg = JointState()
        stamp = self.now() if stamp is None else stamp
        msg.header.stamp = ad.ns_to_stamp(stamp)
        msg.name = list(names)
        msg.position = [float(x) for x in lengths]
        self.legs.publish(msg)
        return stamp

    def send_pose(self, pose, noise=None) -> int:
        L = inverse_kinematics(ROBOT, pose)
        return self.send(L if noise is None else L + noise)

    def wait_pose(self, n: int, timeout=10.0) -> bool:
        return spin_until(self.ex, lambda: len(self.bounds) >= n and len(self.poses) >= n, timeout)

    def wait_stop(self, value: bool, timeout=10.0) -> bool:
        return spin_until(self.ex, lambda: bool(self.stops) and self.stops[-1] is value, timeout)

    def last_status(self, timeout=5.0) -> DiagnosticStatus:
        """The first status published after the tracker's present state: a
        status published just before a change can arrive after the stop topic
        (topics arrive in no common order), so the counters must match."""
        n = len(self.diags)

        def current(d: DiagnosticStatus) -> bool:
            st = self.dk.tracker.stats
            want = {"samples": st.samples, "stop": st.stopped, "stops": st.stops,
                    "relocalisations": st.relocalisations, "relocalisation_failures": st.relocalisation_failures}
            return all(kv(d)[k] == str(v) for k, v in want.items())

        assert spin_until(self.ex, lambda: any(map(current, self.diags[n:])), timeout), self.diags[n:]
        return next(d for d in self.diags[n:] if current(d))

    def reset(self, timeout=30.0) -> Trigger.Response:
        assert self.reset_client.wait_for_service(timeout_sec=5.0)
        fut = self.reset_client.call_async(Trigger.Request())
        assert spin_until(self.ex, fut.done, timeout)
        return fut.result()


def kv(status: DiagnosticStatus) -> dict[str, str]:
    return {k.key: k.value for k in status.values}


def assert_truth_in_bounds(truth, msg: PoseWithCovarianceStamped) -> None:
    cov = np.array(msg.pose.covariance).reshape(6, 6)
    p = msg.pose.pose.position
    o = msg.pose.pose.orientation
    h = np.sqrt(np.diag(cov)[:3])
    assert (np.abs(np.array([p.x, p.y, p.z]) - truth.position) <= h * (1 + 1e-9)).all()
    assert rotation_angle(truth.orientation, [o.x, o.y, o.z, o.w]) <= math.sqrt(cov[3, 3]) * (1 + 1e-9)


def moving(k: int):
    """Pose k of a slow path: 50 um and 0.01 deg per sample."""
    return make_pose(
        np.array(TRUTH.position) + 5e-5 * k * np.array([1.0, -0.5, 0.3]),
        (Rotation.from_euler("z", 1e-4 * k * 1.7) * Rotation.from_quat(TRUTH.orientation)).as_quat(),
    )


# Generous budgets: these tests check behaviour, not real-time performance,
# and the stamps come from the wall clock of a possibly loaded machine.
BASE = {"initial_pose": TRUTH_PARAM, "max_uncertified_s": 1.0, "time_budget_s": 1.0, "diagnostics_period_s": 0.05}


# -- tests -------------------------------------------------------------------------------------


def test_poses_with_bounds_contain_the_truth(ros) -> None:
    rig = Rig(*ros, BASE)
    assert rig.stops[-1] is True  # stopped until localised
    rng = np.random.default_rng(7)
    e = ROBOT.sensor_error
    n = 60
    stamps = []
    for k in range(n):
        stamps.append(rig.send_pose(moving(k), rng.uniform(-e, e)))
        assert rig.wait_pose(k + 1), f"no pose for sample {k}: {rig.dk.tracker.stats.last_message}"
    assert rig.wait_stop(False)
    for k, (ps, pb) in enumerate(zip(rig.poses, rig.bounds)):
        got = (ad.stamp_to_ns(pb.header.stamp), ad.stamp_to_ns(ps.header.stamp))
        assert got == (stamps[k], stamps[k]), (k, got, stamps[: k + 2], [ad.stamp_to_ns(b.header.stamp) for b in rig.bounds[: k + 2]])
        assert pb.header.frame_id == "base" and ps.header.frame_id == "base"
        assert_truth_in_bounds(moving(k), pb)
    assert spin_until(rig.ex, lambda: len(rig.markers) >= 1)  # at most every marker_period_s (0.1 s)
    m = rig.markers[-1]
    assert m.type == Marker.CUBE and m.header.frame_id == "base" and m.color.a > 0 and m.scale.x > 0
    st = rig.last_status()
    assert st.name == f"{rig.dk.get_name()}: tracker" and st.level == DiagnosticStatus.OK
    d = kv(st)
    # the first pose is the relocalisation's, the rest are tracking verdicts
    assert d["unique"] == str(n - 1) and d["relocalisations"] == "1" and d["stop"] == "False" and float(d["solve_time_p99_ms"]) > 0


def test_bad_messages_are_dropped_and_impossible_readings_latch(ros) -> None:
    """A malformed sample is dropped (no stop for it alone), a stream of
    them publishes a soft stop after the grace time, and a reading no pose
    can produce latches a hard stop, with the reason in /diagnostics."""
    # slow velocity bounds: the recovery ball grows with the time the stop lasted, and on a
    # busy machine a 0.5 m/s ball reached another assembly mode (undecided, latched)
    rig = Rig(*ros, {**BASE, "max_uncertified_s": 0.2, "max_linear_velocity": 0.02, "max_angular_velocity": 0.05})
    rig.send_pose(TRUTH)
    assert rig.wait_pose(1) and rig.wait_stop(False)
    L = inverse_kinematics(ROBOT, moving(1)).copy()
    L[2] = math.nan
    rig.send(L)
    sends = [
        lambda: rig.send(inverse_kinematics(ROBOT, moving(2)), names=NAMES[:5] + ["other"]),
        lambda: rig.send(inverse_kinematics(ROBOT, moving(3))[:5], names=NAMES[:5]),
        lambda: rig.send(inverse_kinematics(ROBOT, moving(4)), stamp=1),  # time went backwards
    ]
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stats.samples == 2)
    for k, send in enumerate(sends):  # the legs subscription keeps only the newest sample: one at a time
        send()
        assert spin_until(rig.ex, lambda k=k: rig.dk.tracker.stats.samples == 3 + k)
    assert rig.stops[-1] is False and len(rig.poses) == 1  # dropped, within the grace time
    d = kv(rig.last_status())
    assert d["rejected"] == "4" and d["rejected_by_reason"] == "invalid_input=3, time_backwards=1"
    assert rig.wait_stop(True)  # 0.2 s without a certified sample: the soft stop
    st = rig.last_status()
    assert st.level == DiagnosticStatus.WARN and "recovering" in st.message and "NaN" in st.message
    rig.send_pose(moving(5))  # a valid sample: back by itself, with a proof
    assert rig.wait_stop(False) and rig.wait_pose(2), rig.dk.tracker.stats.last_message
    assert_truth_in_bounds(moving(5), rig.bounds[-1])
    L = inverse_kinematics(ROBOT, moving(6)).copy()
    L[0] = 0.7  # outside the stroke [0.45, 0.6]
    rig.send(L)
    assert rig.wait_stop(True)
    st = rig.last_status()
    assert st.level == DiagnosticStatus.ERROR and isinstance(st.level, bytes)
    assert kv(st)["stop_reason"] == "out_of_range" and "latched until ~/reset" in st.message
    rig.send_pose(moving(7))  # remembered, not certified
    assert spin_until(rig.ex, lambda: "kept for reset" in rig.dk.tracker.stats.last_message)
    assert len(rig.poses) == 2 and rig.stops[-1] is True


def test_reset_service_relocalises(ros, tmp_path) -> None:
    """Start-up and ~/reset by solve_all on the default robot, whose joint
    cones leave one assembly mode."""
    rig = Rig(*ros, {"max_uncertified_s": 1.0, "time_budget_s": 1.0})
    s0 = rig.send_pose(TRUTH)  # start-up: solve_all on the first valid sample
    assert rig.wait_pose(1) and rig.wait_stop(False)
    assert_truth_in_bounds(TRUTH, rig.bounds[-1])
    # a 2 cm jump of one leg, stamped 2 ms later (explicit stamps: the ball
    # must not depend on how long the start-up took)
    rig.send(inverse_kinematics(ROBOT, TRUTH) + [0.02, 0, 0, 0, 0, 0], stamp=s0 + 2_000_000)
    assert rig.wait_stop(True)
    assert rig.dk.tracker.stop_reason.value == "no_solution", rig.dk.tracker.stats
    rig.send_pose(moving(1))
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stats.samples == 3)
    assert len(rig.poses) == 1  # latched: remembered, not certified
    r = rig.reset()
    assert r.success, r.message
    assert "exactly one solution" in r.message
    assert rig.wait_stop(False)
    assert rig.wait_pose(2)  # the relocalised pose is published
    assert_truth_in_bounds(moving(1), rig.bounds[-1])
    rig.send_pose(moving(2))
    assert rig.wait_pose(3)


def test_reset_refuses_and_answers_the_reason(ros, tmp_path) -> None:
    """With wide (0.9 rad) joint cones solve_all finds two assembly modes, so
    start-up stays stopped; a wrong initial pose is refused; the right one
    resumes."""
    f = tmp_path / "wide.yaml"
    f.write_text(yaml.safe_dump(to_dict(dataclasses.replace(ROBOT, base_joint_max_angle=0.9))))
    rig = Rig(*ros, {"robot_file": str(f), "max_uncertified_s": 1.0, "diagnostics_period_s": 0.05})
    rig.send_pose(TRUTH)
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stats.relocalisation_failures == 1, 30.0)
    st = rig.last_status()
    assert st.level == DiagnosticStatus.WARN and "2 certified solutions" in st.message
    assert rig.stops[-1] is True and not rig.poses
    far = [TRUTH_PARAM[0] + 0.03, *TRUTH_PARAM[1:]]
    assert rig.dk.set_parameters([Parameter("initial_pose", value=far)])[0].successful
    rig.send_pose(TRUTH)  # a fresh sample (remembered while stopped): reset uses it
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stats.samples == 2)
    r = rig.reset()
    assert not r.success and "none" in r.message
    assert rig.dk.set_parameters([Parameter("initial_pose", value=TRUTH_PARAM)])[0].successful
    rig.send_pose(TRUTH)
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stats.samples == 3)
    r = rig.reset()
    assert r.success, r.message
    assert rig.wait_stop(False) and rig.wait_pose(1)


def test_reset_on_a_stale_measurement_is_refused(ros) -> None:
    rig = Rig(*ros, {**BASE, "max_uncertified_s": 0.05, "legs_queue_depth": 5})
    rig.send(inverse_kinematics(ROBOT, TRUTH)[:5], names=NAMES[:5])  # rejected: no localisation attempt
    stamp = rig.now() - 500_000_000  # a valid sample, but 0.5 s old
    rig.send(inverse_kinematics(ROBOT, TRUTH), stamp=stamp)
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stats.samples == 2)
    # start-up localised it, and the stale check caught it before any publish
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stop_reason.value == "stale_input")
    spin_until(rig.ex, lambda: False, 0.1)
    assert False not in rig.stops and not rig.poses
    r = rig.reset()
    assert not r.success and "stale" in r.message


def test_reset_without_any_measurement(ros) -> None:
    rig = Rig(*ros, BASE)
    r = rig.reset()
    assert not r.success and r.message == "no measurement received yet"


def test_stale_input_publishes_the_stop_and_recovers(ros) -> None:
    rig = Rig(*ros, {**BASE, "max_uncertified_s": 0.05})
    rig.send_pose(TRUTH)
    assert rig.wait_pose(1) and rig.wait_stop(False)
    t0 = time.monotonic()
    assert rig.wait_stop(True, timeout=5.0)  # nothing more is sent
    assert time.monotonic() - t0 >= 0.03
    assert rig.dk.tracker.stop_reason.value == "stale_input" and not rig.dk.tracker.latched
    assert "stale" in kv(rig.last_status())["stop_message"]
    # a long grace time from here: with no sample after the recovery, a busy machine could read the
    # status more than 50 ms later, after a second (legitimate) stale stop
    assert rig.dk.set_parameters([Parameter("max_uncertified_s", value=5.0)])[0].successful
    rig.send_pose(moving(1))
    assert rig.wait_stop(False) and rig.wait_pose(2), rig.dk.tracker.stats.last_message
    d = kv(rig.last_status())
    assert d["soft_stops"] == "1" and d["recoveries"] == "1" and "came back by" in d["last_episode"]


def test_late_subscriber_receives_the_latched_stop(ros) -> None:
    ctx, ex = ros
    rig = Rig(ctx, ex, BASE)
    rig.send_pose(TRUTH)
    assert rig.wait_stop(False)
    L = inverse_kinematics(ROBOT, TRUTH).copy()
    L[0] = -1.0
    rig.send(L)
    assert rig.wait_stop(True)
    late = Node("late_listener", namespace=rig.t.get_namespace(), context=ctx)
    ex.add_node(late)
    got = []
    late.create_subscription(Bool, "stop", lambda m: got.append(m.data), STOP_QOS)
    assert spin_until(ex, lambda: bool(got), 5.0)
    assert got[0] is True


def test_leg_errors_topic(ros) -> None:
    rig = Rig(*ros, BASE)
    rig.errors.publish(Float64MultiArray(data=[2e-5] * 6))
    assert spin_until(rig.ex, lambda: rig.dk.errors[0] == 2e-5)
    rig.send_pose(TRUTH)
    assert rig.wait_pose(1)
    assert kv(rig.last_status())["errors_m"] == "[" + ", ".join(["2e-05"] * 6) + "]"
    rig.errors.publish(Float64MultiArray(data=[2e-5] * 5))  # invalid: stop, keep the old ones
    assert rig.wait_stop(True)
    assert "leg_errors" in rig.dk.tracker.stats.last_message and rig.dk.errors[0] == 2e-5


def test_parameters_are_validated_at_run_time(ros) -> None:
    rig = Rig(*ros, BASE)
    dk = rig.dk
    cases = [
        ("max_linear_velocity", -1.0),  # range of the descriptor
        ("time_budget_s", 0.0),
        ("initial_pose", [0.0, 0.0, 0.5]),
        ("initial_pose", [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]),  # zero quaternion
        ("sensor_error", [math.nan] * 6),
        ("sensor_error", [1e-6] * 4),
        ("robot_file", "other.yaml"),  # read-only
        ("input_mode", "per_leg_float64"),
        ("max_linear_velocity", 1),  # an integer for a double
    ]
    for name, value in cases:
        before = dk.get_parameter(name).value if name not in ("initial_pose", "sensor_error") else None
        res = dk.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful, (name, value)
        if before is not None:
            assert dk.get_parameter(name).value == before
    assert dk.tracker.config.max_linear_velocity == 0.5
    assert dk.set_parameters([Parameter("max_linear_velocity", value=0.8)])[0].successful
    assert dk.tracker.config.max_linear_velocity == 0.8
    assert dk.set_parameters([Parameter("sensor_error", value=[1e-5])])[0].successful
    assert (dk.errors == 1e-5).all()
    # an empty array must be typed (an untyped [] is a byte array in rclpy)
    assert dk.set_parameters([Parameter("initial_pose", Parameter.Type.DOUBLE_ARRAY, [])])[0].successful
    assert dk.initial_pose is None
    desc = dk.describe_parameter("max_linear_velocity")
    assert desc.description and desc.floating_point_range[0].from_value > 0
    assert dk.describe_parameter("robot_file").read_only


@pytest.mark.parametrize(
    "params, match",
    [
        ({"input_mode": "bogus"}, "input_mode"),
        ({"max_linear_velocity": -1.0}, "max_linear_velocity"),
        ({"robot_file": "/nonexistent/robot.yaml"}, "robot_file"),
        ({"leg_names": ["a", "b"]}, "leg_names"),
        ({"initial_pose": [1.0, 2.0]}, "initial_pose"),
        ({"frame_id": ""}, "frame_id"),
        ({"child_frame_id": "\ud800"}, "child_frame_id: .*surrogate"),
        ({"sync_tolerance_s": 5.0}, "sync_tolerance_s"),
        ({"input_mode": "per_leg_float64", "per_leg_topics": ["a", "b"]}, "per_leg_topics"),
    ],
)
def test_invalid_parameters_fail_at_start_up(ros, params, match) -> None:
    ctx, _ = ros
    with pytest.raises(ParameterError, match=match):
        DKNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_params_file_loads() -> None:
    path = REPO / "config" / "dk_node.yaml"
    ctx = rclpy.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=ctx, domain_id=DOMAIN)
    try:
        node = DKNode(context=ctx)
        data = yaml.safe_load(path.read_text())["gough_dk"]["ros__parameters"]
        for k, v in data.items():
            assert node.get_parameter(k).value == v, k
        assert node.initial_pose is None and (node.errors == ROBOT.sensor_error).all()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_per_leg_float64_input(ros) -> None:
    """Six Float64 topics, stamped on receipt and synchronised; slow velocity
    limits keep the skew widening small."""
    ctx, ex = ros
    topics = [f"len{i}" for i in range(6)]
    rig = Rig(ctx, ex, {**BASE, "input_mode": "per_leg_float64", "per_leg_topics": topics, "sync_tolerance_s": 0.02,
                        "max_linear_velocity": 0.001, "max_angular_velocity": 0.002})
    pubs = [rig.t.create_publisher(Float64, t, qos_profile_sensor_data) for t in topics]
    assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1 for p in pubs), 5.0)
    for k in range(3):
        for i, v in enumerate(inverse_kinematics(ROBOT, TRUTH)):
            pubs[i].publish(Float64(data=float(v)))
        assert rig.wait_pose(k + 1), rig.dk.tracker.stats.last_message
    assert_truth_in_bounds(TRUTH, rig.bounds[-1])
    d = kv(rig.last_status())
    assert d["sync_matched"] == "3" and d["input_mode"] == "per_leg_float64"


def test_per_leg_joint_state_input(ros) -> None:
    ctx, ex = ros
    topics = [f"motor_{i}/joint_states" for i in range(6)]
    rig = Rig(ctx, ex, {**BASE, "input_mode": "per_leg_joint_state", "per_leg_topics": topics})
    pubs = [rig.t.create_publisher(JointState, t, qos_profile_sensor_data) for t in topics]
    assert spin_until(ex, lambda: all(p.get_subscription_count() >= 1 for p in pubs), 5.0)
    for k in range(3):
        stamp = ad.ns_to_stamp(rig.now())
        for i, v in enumerate(inverse_kinematics(ROBOT, moving(k))):
            msg = JointState(name=[f"motor_{i}_joint"], position=[float(v)])
            msg.header.stamp = stamp
            pubs[i].publish(msg)
        assert rig.wait_pose(k + 1), rig.dk.tracker.stats.last_message
        assert_truth_in_bounds(moving(k), rig.bounds[-1])


def _node_process(*ros_args: str) -> subprocess.Popen:
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "RCUTILS_LOGGING_BUFFERED_STREAM": "0", "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "gough_dk_ros.ros.node", "--ros-args", *ros_args],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )


def _wait_line(proc: subprocess.Popen, needle: str, timeout: float = 30.0) -> str:
    """The first line of ``proc``'s output that holds ``needle``. Reads the
    pipe's bytes itself: a buffered readline after select() left a second
    line that arrived with the first in the file's buffer, where select()
    does not see it (a busy machine delivers lines together). What it read
    is kept as ``proc.seen``, so that the output checks still see it."""
    import selectors

    fd = proc.stdout.fileno()
    sel = selectors.DefaultSelector()
    sel.register(fd, selectors.EVENT_READ)
    text = ""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        proc.seen = text
        for line in text.splitlines(keepends=True):
            if needle in line:
                return line
        if sel.select(timeout=0.2):
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            text += chunk.decode("utf-8", "replace")
    proc.seen = text
    for line in text.splitlines(keepends=True):
        if needle in line:
            return line
    raise AssertionError(f"{needle!r} not printed; got {text!r}")


def test_main_shuts_down_cleanly_on_sigint_and_sigterm() -> None:
    procs = {sig: _node_process("-r", f"__node:=gough_dk_{int(sig)}") for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for sig, p in procs.items():
            _wait_line(p, "stopped until the first valid sample")
            p.send_signal(sig)
        for sig, p in procs.items():
            out, _ = p.communicate(timeout=20)
            out = getattr(p, "seen", "") + out
            assert p.returncode == 0, (sig, out)
            assert "Traceback" not in out, out
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()


def test_main_reports_an_invalid_parameter() -> None:
    p = _node_process("-p", "input_mode:=bogus")
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 2, out
    assert "input_mode" in out and "Traceback" not in out


def test_optional_outputs_can_be_switched_off(ros) -> None:
    rig = Rig(*ros, {**BASE, "publish_marker": False, "publish_pose_with_bounds": False})
    for k in range(5):
        rig.send_pose(moving(k))
        assert spin_until(rig.ex, lambda: len(rig.poses) >= k + 1), rig.dk.tracker.stats.last_message
    spin_until(rig.ex, lambda: False, 0.3)
    assert len(rig.poses) == 5 and rig.bounds == [] and rig.markers == []
    rig2 = Rig(*ros, {**BASE, "publish_pose": False})
    for k in range(3):
        rig2.send_pose(moving(k))
        assert spin_until(rig2.ex, lambda: len(rig2.bounds) >= k + 1), rig2.dk.tracker.stats.last_message
    assert rig2.poses == []


def test_main_uses_the_events_executor() -> None:
    from gough_dk_ros.ros.node import make_executor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        ex = make_executor(context=ctx)
        assert type(ex).__name__ == "EventsExecutor"
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)


def test_an_exception_in_a_callback_stops_the_node() -> None:
    """The executor must not hide it: the node logs it, publishes the stop
    and exits with status 1, without hanging."""
    code = (
        "import sys\n"
        "from gough_dk_ros.ros import node\n"
        "def boom(self): raise RuntimeError('injected failure')\n"
        "node.DKNode._on_stale_timer = boom\n"
        "sys.exit(node.main(['--ros-args', '-r', '__node:=gough_dk_boom']))\n"
    )
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "RCUTILS_LOGGING_BUFFERED_STREAM": "0", "PYTHONUNBUFFERED": "1"}
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    out = p.stdout + p.stderr
    assert p.returncode == 1, out
    assert "a callback raised" in out and "injected failure" in out, out


def test_a_future_stamp_does_not_disable_the_node(ros) -> None:
    """One sample stamped an hour (or 2038) ahead: rejected as invalid
    input and dropped; the next real sample is certified, not refused as
    time going backwards."""
    rig = Rig(*ros, BASE)
    rig.send_pose(TRUTH)
    assert rig.wait_pose(1) and rig.wait_stop(False)
    for k, future in enumerate((rig.now() + 3600 * 10**9, (2**31 - 1) * 10**9)):
        rig.send(inverse_kinematics(ROBOT, moving(1)), stamp=future)
        assert spin_until(rig.ex, lambda: "ahead of the clock" in rig.dk.tracker.stats.last_message)
        n = len(rig.poses)
        rig.send_pose(moving(2 + k))
        assert spin_until(rig.ex, lambda: len(rig.poses) >= n + 1), rig.dk.tracker.stats.last_message
        assert rig.stops[-1] is False
    assert kv(rig.last_status())["rejected_by_reason"] == "invalid_input=2"
    assert all(ad.stamp_to_ns(p.header.stamp) < rig.now() + 10**9 for p in rig.poses)  # nothing stamped in the future


def test_parameter_services_answer_every_declared_parameter(ros) -> None:
    """What `ros2 param dump` does: ListParameters, then GetParameters and
    DescribeParameters for every name. A parameter declared with a type but
    no value made GetParameters answer nothing at all (an empty dump)."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters

    rig = Rig(*ros, BASE)
    fq = rig.dk.get_fully_qualified_name()

    def call(srv, name, request):
        client = rig.t.create_client(srv, f"{fq}/{name}")
        assert client.wait_for_service(timeout_sec=5.0)
        fut = client.call_async(request)
        assert spin_until(rig.ex, fut.done)
        return fut.result()

    names = list(call(ListParameters, "list_parameters", ListParameters.Request()).result.names)
    assert {"sensor_error", "initial_pose", "time_budget_s", "max_future_s"} <= set(names)
    values = call(GetParameters, "get_parameters", GetParameters.Request(names=names)).values
    assert len(values) == len(names) and all(v.type != ParameterType.PARAMETER_NOT_SET for v in values)
    got = dict(zip(names, values))
    assert list(got["initial_pose"].double_array_value) == TRUTH_PARAM
    assert got["time_budget_s"].double_value == 1.0
    descriptors = call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=names)).descriptors
    assert len(descriptors) == len(names) and all(d.description for d, n in zip(descriptors, names) if n in ("sensor_error", "initial_pose"))


def test_list_parameters_refuse_other_types(ros) -> None:
    rig = Rig(*ros, BASE)
    for name, bad in (("sensor_error", "abc"), ("initial_pose", [1.0, 2.0]), ("sensor_error", [True] * 6)):
        r = rig.dk.set_parameters([Parameter(name, value=bad)])[0]
        assert not r.successful and name in r.reason, (name, bad, r.reason)
    assert rig.dk.set_parameters([Parameter("sensor_error", value=[1e-5] * 6)])[0].successful
    assert (rig.dk.errors == 1e-5).all()


def test_the_node_tracks_with_a_calibrated_robot_file(ros, tmp_path) -> None:
    """Certified end to end: `calibrate` writes interval geometry from the
    example measurements, the node loads it as `robot_file`, and the poses of
    the true robot that produced the measurements stay inside the bounds.
    It localises on the first sample by solve_all, as the README's recipe
    does: the 5 mm ball around an initial_pose does not hold this file's
    solution region (about ±3.4 mm around its estimate), so a relocalisation
    there is undecided, for some geometries the pose lies outside it."""
    from gough_dk_ros.calibration import calibrate, load_measurements
    from gough_dk_ros.robot import load_robot

    repo = Path(__file__).resolve().parents[1]
    result = calibrate(ROBOT, load_measurements(repo / "config" / "calibration_example.yaml"), radius=1e-4)
    f = tmp_path / "calibrated.yaml"
    f.write_text(yaml.safe_dump(result.to_yaml_dict(), sort_keys=False))
    truth = load_robot(repo / "config" / "calibration_example_truth.yaml")
    rig = Rig(*ros, {**{k: v for k, v in BASE.items() if k != "initial_pose"}, "robot_file": str(f)})
    for k in range(4):
        rig.send(inverse_kinematics(truth, moving(k)))
        assert rig.wait_pose(k + 1), rig.dk.tracker.stats.last_message
        assert_truth_in_bounds(moving(k), rig.bounds[-1])
    assert rig.wait_stop(False)


def test_an_initial_pose_ball_that_holds_the_region_localises_a_calibrated_robot(ros, tmp_path) -> None:
    """A calibrated file with its leg sets localises with the default 5 mm
    ball (the sets' effect on the lengths is small). The same geometry as
    boxes alone (no leg_sets) gives a wider region: the default ball does
    not hold it (undecided, and the stop says why), and the parameters that
    widen the ball let the relocalisation prove the pose."""
    from gough_dk_ros.calibration import calibrate, load_measurements
    from gough_dk_ros.robot import load_robot

    repo = Path(__file__).resolve().parents[1]
    result = calibrate(ROBOT, load_measurements(repo / "config" / "calibration_example.yaml"), radius=1e-4)
    truth = load_robot(repo / "config" / "calibration_example_truth.yaml")
    with_sets, boxes = tmp_path / "calibrated.yaml", tmp_path / "boxes.yaml"
    data = result.to_yaml_dict()
    with_sets.write_text(yaml.safe_dump(data, sort_keys=False))
    boxes.write_text(yaml.safe_dump({k: v for k, v in data.items() if k != "leg_sets"}, sort_keys=False))
    rig = Rig(*ros, {**BASE, "robot_file": str(with_sets)})
    for k in range(3):
        rig.send(inverse_kinematics(truth, moving(k)))
        assert rig.wait_pose(k + 1), rig.dk.tracker.stats.last_message
        assert_truth_in_bounds(moving(k), rig.bounds[-1])
    rig = Rig(*ros, {**BASE, "robot_file": str(boxes)})
    rig.send(inverse_kinematics(truth, moving(0)))
    assert spin_until(rig.ex, lambda: rig.dk.tracker.stats.samples >= 1)
    assert not rig.dk.tracker.localised and "boundary of the ball" in rig.dk.tracker.stats.last_message
    rig = Rig(*ros, {**BASE, "robot_file": str(boxes), "initial_pose_linear_radius": 0.01, "initial_pose_angular_radius": 0.06})
    for k in range(3):
        rig.send(inverse_kinematics(truth, moving(k)))
        assert rig.wait_pose(k + 1), rig.dk.tracker.stats.last_message
        assert_truth_in_bounds(moving(k), rig.bounds[-1])


# -- dependability: freezes, gaps, a slow start, real-time settings ------------------------------

HOME_PARAM = [0.0, 0.0, 0.512414, 0.0, 0.0, 0.0, 1.0]
"""sim_legs' start (the default robot's home)."""


class Watcher:
    """The test side of a run with separate dk_node and sim_legs processes:
    stop, pose_with_bounds (serialized), ground_truth (serialized),
    /diagnostics of the node, all in namespace ``ns``."""

    def __init__(self, ctx, ex, ns: str):
        self.ex = ex
        self.node = Node("watch", namespace=ns, context=ctx)
        ex.add_node(self.node)
        self.stops: list[tuple[float, bool]] = []
        self.bounds: dict[int, bytes] = {}
        self.truth: dict[int, bytes] = {}
        self.diag: dict[str, str] = {}
        self.node.create_subscription(Bool, "stop", lambda m: self.stops.append((time.monotonic(), m.data)), STOP_QOS)
        self.node.create_subscription(PoseWithCovarianceStamped, "pose_with_bounds", self._on_bounds, 1000, raw=True)
        self.node.create_subscription(PoseStamped, "ground_truth", self._on_truth, qos_profile_sensor_data, raw=True)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.prefix = None

    @staticmethod
    def _stamp(raw: bytes) -> int:
        import struct

        sec, nsec = struct.unpack_from("<iI", raw, 4)
        return sec * 10**9 + nsec

    def _on_bounds(self, raw: bytes) -> None:
        self.bounds[self._stamp(raw)] = raw

    def _on_truth(self, raw: bytes) -> None:
        self.truth[self._stamp(raw)] = raw

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if self.prefix and st.name.startswith(self.prefix):
                self.diag = {**kv(st), "_message": st.message}

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def truth_inside(self) -> int:
        """Poses checked against the truth at the same stamp (each must hold it)."""
        from rclpy.serialization import deserialize_message

        n = 0
        for stamp, raw in self.bounds.items():
            t = self.truth.get(stamp)
            if t is None:
                continue
            truth = deserialize_message(t, PoseStamped).pose
            msg = deserialize_message(raw, PoseWithCovarianceStamped)
            assert_truth_in_bounds(make_pose([truth.position.x, truth.position.y, truth.position.z],
                                             [truth.orientation.x, truth.orientation.y, truth.orientation.z, truth.orientation.w]), msg)
            n += 1
        return n


def _ros_process(module: str, ns: str, *ros_args: str) -> subprocess.Popen:
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN), "RCUTILS_LOGGING_BUFFERED_STREAM": "0", "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", module, "--ros-args", "-r", f"__ns:={ns}", *ros_args],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )


def _stop(*procs: subprocess.Popen) -> list[str]:
    outs = []
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        try:
            out, _ = p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
        outs.append(getattr(p, "seen", "") + out)
    return outs


def test_sim_legs_stops_quietly_on_sigint_while_publishing() -> None:
    """Ctrl-C while the publisher thread runs: exit 0, the summary line, and
    no error (the failed publish after the context went down is the
    shutdown itself)."""
    for k in range(3):
        p = _ros_process("gough_dk_ros.ros.sim_legs", f"/quiet{os.getpid()}_{k}", "-p", "wait_for_subscribers:=0")
        try:
            time.sleep(1.5 + 0.2 * k)  # the thread is publishing
            (out,) = _stop(p)
        finally:
            if p.poll() is None:
                p.kill()
        assert p.returncode == 0, out
        assert "published" in out and "[ERROR]" not in out and "Traceback" not in out, out


def test_freezes_of_the_node_publish_no_stop(ros) -> None:
    """The node's process frozen (SIGSTOP, 20 ms, SIGCONT) ten times while it
    tracks sim_legs at 500 Hz: no stop=true is published, poses resume
    after each freeze, and the truth is inside every published bound.

    The grace time is the default 20 ms: a freeze and the 2 ms since the
    last sample exceed it, so only the node's own stall detection (the
    silence of its loop is not an input gap) keeps the stop down. Velocity
    limits just above the trajectory's keep the post-freeze ball where the
    fast path decides, on either path."""
    ctx, ex = ros
    ns = f"/freeze{os.getpid()}"
    w = Watcher(ctx, ex, ns)
    w.prefix = "gough_dk: "
    node = _ros_process("gough_dk_ros.ros.node", ns, "-p", f"initial_pose:={HOME_PARAM}", "-p", "max_linear_velocity:=0.05",
                        "-p", "max_angular_velocity:=0.2", "-p", "time_budget_s:=0.05",
                        "-p", "diagnostics_period_s:=0.1")
    sim = None
    try:
        assert spin_until(ex, lambda: bool(w.stops), 30.0), "dk_node did not come up"
        sim = _ros_process("gough_dk_ros.ros.sim_legs", ns, "-p", "rate_hz:=500.0", "-p", "duration_s:=30.0",
                           "-p", "wait_for_subscribers:=1", "-p", "rt_priority:=20")
        assert spin_until(ex, lambda: w.stops[-1][1] is False, 30.0), "never localised"
        w.spin_for(0.5)
        first_freeze = time.monotonic()
        for _ in range(10):
            n = len(w.bounds)
            os.kill(node.pid, signal.SIGSTOP)
            t = time.perf_counter()
            while time.perf_counter() - t < 0.020:
                pass
            os.kill(node.pid, signal.SIGCONT)
            w.spin_for(0.3)
            assert len(w.bounds) > n + 50, "poses did not resume after a freeze"
        assert spin_until(ex, lambda: int(w.diag.get("stalls", 0)) >= 10, 5.0), {k: w.diag.get(k) for k in ("stalls", "stall_total_ms", "loop_longest_gap_ms", "excused_stall_ms", "stops", "rides", "missed_by_reason", "sample_interval_max_ms")}  # the node saw each freeze
        assert w.stops[-1][1] is False and not any(v for t, v in w.stops if t >= first_freeze), (
            [(round(t - first_freeze, 3), v) for t, v in w.stops if v], {k: w.diag.get(k) for k in (
                "stops_by_reason", "last_episode", "missed_by_reason", "excused_stall_ms", "stall_total_ms", "stalls")})
        stops_before = int(w.diag["stops"])
        w.spin_for(0.3)
        assert int(w.diag["stops"]) == stops_before and w.diag["stop"] == "False", w.diag
        assert w.truth_inside() > 1000
    finally:
        outs = _stop(*(p for p in (sim, node) if p is not None))
    assert "Traceback" not in "".join(outs)


def test_a_200_ms_input_gap_stops_then_recovers_with_a_proof(ros) -> None:
    """sim_legs drops every sample for 0.2 s: the node publishes the stop
    (soft), and is back with certified poses within 50 ms of the samples
    resuming; the truth is inside every bound, before and after."""
    ctx, ex = ros
    ns = f"/gap{os.getpid()}"
    w = Watcher(ctx, ex, ns)
    w.prefix = "gough_dk: "
    node = _ros_process("gough_dk_ros.ros.node", ns, "-p", f"initial_pose:={HOME_PARAM}", "-p", "time_budget_s:=0.05",
                        "-p", "diagnostics_period_s:=0.1")
    sim = None
    try:
        assert spin_until(ex, lambda: bool(w.stops), 30.0), "dk_node did not come up"
        sim = _ros_process("gough_dk_ros.ros.sim_legs", ns, "-p", "rate_hz:=200.0", "-p", "duration_s:=30.0",
                           "-p", "wait_for_subscribers:=1", "-p", "dropout_start_s:=1.0", "-p", "dropout_duration_s:=0.2")
        assert spin_until(ex, lambda: bool(w.truth) and w.stops[-1][1] is False, 30.0), "never localised"
        t0 = min(w.truth)
        assert spin_until(ex, lambda: max(w.truth) - t0 > 1_800_000_000, 30.0)  # 0.6 s after the gap
        changes = [v for i, (_, v) in enumerate(w.stops) if i == 0 or v != w.stops[i - 1][1]]
        assert changes == [True, False, True, False], w.stops
        stamps = sorted(w.truth)
        resumed = next(b for a, b in zip(stamps, stamps[1:]) if b - a > 150_000_000)  # first sample after the gap
        first_pose = min(s for s in w.bounds if s >= resumed)
        assert first_pose - resumed <= 50_000_000, (first_pose - resumed) * 1e-9
        assert w.truth_inside() > 200
        assert spin_until(ex, lambda: int(w.diag.get("recoveries", 0)) >= 1, 5.0), w.diag
        d = w.diag
        assert "stale_input" in d["stops_by_reason"] and "stale_input (soft): came back by" in d["last_episode"], d
    finally:
        outs = _stop(*(p for p in (sim, node) if p is not None))
    assert "Traceback" not in "".join(outs)


def test_a_slow_start_recovers_by_itself(ros) -> None:
    """The field report: the second sample 0.27 s after the first. The node
    localises on the first, goes stale, and comes back on the second by
    itself (it used to stay stopped until ~/reset)."""
    rig = Rig(*ros, {**BASE, "max_uncertified_s": 0.02})
    rig.send_pose(TRUTH)
    assert rig.wait_pose(1) and rig.wait_stop(False)
    assert rig.wait_stop(True, timeout=5.0)
    spin_until(rig.ex, lambda: False, 0.27)
    for k in range(1, 6):
        rig.send_pose(moving(k))
        assert rig.wait_pose(k + 1), rig.dk.tracker.stats.last_message
        assert_truth_in_bounds(moving(k), rig.bounds[-1])
    assert rig.wait_stop(False)
    assert rig.dk.tracker.stats.recoveries >= 1  # this test's own pacing may add stale stretches of its own
    assert not rig.dk.tracker.latched


def test_the_marker_is_published_at_its_own_rate(ros) -> None:
    rig = Rig(*ros, {**BASE, "marker_period_s": 0.0})
    for k in range(5):
        rig.send_pose(moving(k))
        assert rig.wait_pose(k + 1)
    assert spin_until(rig.ex, lambda: len(rig.markers) >= 5)
    rig2 = Rig(*ros, {**BASE, "marker_period_s": 60.0})
    for k in range(5):
        rig2.send_pose(moving(k))
        assert rig2.wait_pose(k + 1)
    spin_until(rig2.ex, lambda: False, 0.2)
    assert len(rig2.markers) == 1


def test_real_time_settings_are_applied_and_reported() -> None:
    """SCHED_FIFO 10, CPU 0 and locked memory: a log line each and the
    settings in /diagnostics (these machines run as root); a CPU that does
    not exist is a warning, and the node runs on."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    ex = SingleThreadedExecutor(context=ctx)
    ns = f"/rt{os.getpid()}"
    w = Watcher(ctx, ex, ns)
    w.prefix = "gough_dk: "
    procs = []
    try:
        procs.append(_ros_process("gough_dk_ros.ros.node", ns, "-p", "rt_priority:=10", "-p", "cpu_affinity:=[0]",
                                  "-p", "lock_memory:=true", "-p", "diagnostics_period_s:=0.1"))
        if not spin_until(ex, lambda: "rt_scheduler" in w.diag, 60.0):  # a loaded machine: the node starts slowly
            said = _stop(*procs)[0]
            raise AssertionError(f"no diagnostics in 60 s; the node's output:\n{said[-4000:]}")
        d = w.diag
        if os.geteuid() == 0:
            assert d["rt_scheduler"] == "SCHED_FIFO 10" and d["cpu_affinity"] == "[0]" and d["memory_locked"] == "True", d
        assert d["gc"].startswith("frozen after start-up") and int(d["gc_frozen_objects"]) > 1000
        procs.append(_ros_process("gough_dk_ros.ros.node", ns + "b", "-p", "cpu_affinity:=[4095]"))
        warned = _wait_line(procs[1], "not applied")
        out = _stop(*procs)
        assert "SCHED_FIFO priority 10" in out[0] and "memory locked" in out[0] and "CPU affinity [0]" in out[0], out[0]
        assert "Traceback" not in "".join(out), out
        assert "cpu_affinity [4095] not applied" in warned + out[1], out[1]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        ex.shutdown()
        for n in ex.get_nodes():
            n.destroy_node()
        rclpy.shutdown(context=ctx)
