"""The managed (lifecycle) node, driven through its lifecycle services as a
lifecycle manager drives it: configure, activate, deactivate, cleanup,
shutdown, and a configure refused on a bad parameter."""

from __future__ import annotations

import os
import time

import numpy as np
import yaml
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from scipy.spatial.transform import Rotation
from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

import msg_adapters as ad
from conftest import spin_until
from gough_dk_ros import default_robot, inverse_kinematics, make_pose
from gough_dk_ros.robot import to_dict
from gough_dk_ros.ros.managed import ManagedDKNode
from gough_dk_ros.ros.node import STOP_QOS

DOMAIN = 64  # this file's own DDS domain
ROBOT = default_robot()
TRUTH = make_pose((0.01, 0.01, 0.56), Rotation.from_euler("xyz", np.radians([10.0, -5.0, 15.0])).as_quat())


class Manager:
    """The managed node, and a test node that calls its lifecycle services
    and listens to its topics."""

    count = 0

    def __init__(self, ctx, ex, params=()):
        Manager.count += 1
        tag = f"m{os.getpid()}_{Manager.count}"
        self.ex = ex
        self.dk = ManagedDKNode(f"gough_dk_{tag}", namespace=f"/{tag}", context=ctx,
                                parameter_overrides=[Parameter(k, value=v) for k, v in dict(params).items()])
        self.t = Node("manager", namespace=f"/{tag}", context=ctx)
        ex.add_node(self.dk)
        ex.add_node(self.t)
        name = self.dk.get_fully_qualified_name()
        self.change = self.t.create_client(ChangeState, f"{name}/change_state")
        self.get = self.t.create_client(GetState, f"{name}/get_state")
        self.legs = self.t.create_publisher(JointState, "legs", qos_profile_sensor_data)
        self.stops, self.bounds = [], []
        self.t.create_subscription(Bool, "stop", lambda m: self.stops.append(m.data), STOP_QOS)
        self.t.create_subscription(PoseWithCovarianceStamped, "pose_with_bounds", self.bounds.append, 10)
        assert self.change.wait_for_service(5.0) and self.get.wait_for_service(5.0)

    def call(self, client, request):
        future = client.call_async(request)
        assert spin_until(self.ex, future.done, 10.0)
        return future.result()

    def transition(self, tid: int) -> bool:
        return self.call(self.change, ChangeState.Request(transition=Transition(id=tid))).success

    def state(self) -> int:
        return self.call(self.get, GetState.Request()).current_state.id

    def send(self, pose) -> None:
        msg = JointState()
        msg.header.stamp = ad.ns_to_stamp(self.t.get_clock().now().nanoseconds)
        msg.name = list(ad.DEFAULT_LEG_NAMES)
        msg.position = [float(x) for x in inverse_kinematics(ROBOT, pose)]
        self.legs.publish(msg)

    def track(self, n: int) -> bool:
        """Send samples until n poses came back (or 5 s)."""
        start = len(self.bounds)
        deadline = time.monotonic() + 5.0
        while len(self.bounds) < start + n and time.monotonic() < deadline:
            self.send(TRUTH)
            spin_until(self.ex, lambda: False, 0.02)
        return len(self.bounds) >= start + n


def test_the_lifecycle_through_its_services(ros) -> None:
    ctx, ex = ros
    m = Manager(ctx, ex)
    assert m.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert m.legs.get_subscription_count() == 0  # nothing is made before configure
    assert m.transition(Transition.TRANSITION_CONFIGURE) and m.state() == State.PRIMARY_STATE_INACTIVE
    assert spin_until(ex, lambda: m.legs.get_subscription_count() >= 1, 5.0)
    m.send(TRUTH)
    spin_until(ex, lambda: False, 0.3)
    assert not m.bounds  # inactive: no pose

    assert m.transition(Transition.TRANSITION_ACTIVATE) and m.state() == State.PRIMARY_STATE_ACTIVE
    assert spin_until(ex, lambda: bool(m.stops) and m.stops[-1] is True, 5.0)  # stopped until it localises
    assert m.track(3) and spin_until(ex, lambda: m.stops[-1] is False, 5.0)
    b = m.bounds[-1].pose.pose.position
    assert np.allclose([b.x, b.y, b.z], TRUTH.position, atol=1e-4)

    assert m.transition(Transition.TRANSITION_DEACTIVATE) and m.state() == State.PRIMARY_STATE_INACTIVE
    assert spin_until(ex, lambda: m.stops[-1] is True, 5.0)  # the stop, published on the way out
    n = len(m.bounds)
    for _ in range(5):
        m.send(TRUTH)
        spin_until(ex, lambda: False, 0.05)
    assert len(m.bounds) == n  # samples are ignored while inactive

    assert m.transition(Transition.TRANSITION_ACTIVATE)  # localises afresh, then tracks again
    assert m.track(2) and spin_until(ex, lambda: m.stops[-1] is False, 5.0)
    assert m.transition(Transition.TRANSITION_DEACTIVATE)

    assert m.transition(Transition.TRANSITION_CLEANUP) and m.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert spin_until(ex, lambda: m.legs.get_subscription_count() == 0, 5.0)  # what configure made is gone
    assert m.transition(Transition.TRANSITION_CONFIGURE) and m.state() == State.PRIMARY_STATE_INACTIVE
    assert m.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN) and m.state() == State.PRIMARY_STATE_FINALIZED


def test_configure_fails_on_a_bad_parameter_and_can_be_retried(ros, tmp_path) -> None:
    ctx, ex = ros
    m = Manager(ctx, ex, {"robot_file": str(tmp_path / "missing.yaml")})
    assert not m.transition(Transition.TRANSITION_CONFIGURE)
    assert m.state() == State.PRIMARY_STATE_UNCONFIGURED
    # robot_file is read-only, as in dk_node: the file itself is fixed, and configure reads it again
    (tmp_path / "missing.yaml").write_text(yaml.safe_dump(to_dict(ROBOT)))
    assert m.transition(Transition.TRANSITION_CONFIGURE) and m.state() == State.PRIMARY_STATE_INACTIVE
    assert m.transition(Transition.TRANSITION_ACTIVATE) and m.track(1)
    assert m.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN) and m.state() == State.PRIMARY_STATE_FINALIZED
    assert m.stops[-1] is True  # a shutdown from active publishes the stop first
