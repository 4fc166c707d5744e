"""The serialized 1 kHz path (:mod:`msg_adapters.cdr`) against rclpy's own
serialisation: a JointState read from bytes gives what the message adapter
gives on the deserialised message (the same readings, or the same error),
malformed bytes give an AdapterError and nothing else, and the poses written
as bytes deserialise to exactly the fields of the verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

import msg_adapters as ad
from gough_dk_ros import default_robot, inverse_kinematics, make_pose
from gough_dk_ros.solver import DKSolver
from msg_adapters.cdr import JointStateReader, PoseWriter

LEGS = list(ad.DEFAULT_LEG_NAMES)
ROBOT = default_robot()
SOLVER = DKSolver(ROBOT)

names = st.one_of(
    st.permutations(LEGS).map(list),
    st.lists(st.sampled_from(LEGS + ["other", "leg7", ""]), max_size=8),
    st.lists(st.text(max_size=12), max_size=8),
    st.just([]),
)
doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)


def joint_state(stamp, frame, name, pos, vel, eff) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.header.frame_id = frame
    m.name, m.position, m.velocity, m.effort = name, pos, vel, eff
    return m


def adapter(msg):
    """What the message adapter makes of it: (stamp, readings) or the error."""
    try:
        m = ad.joint_state_to_measurement(msg, LEGS, ROBOT.sensor_error)
    except ad.AdapterError as exc:
        return ("error", str(exc), exc.stamp_ns)
    return (m.stamp_ns, m.lengths.tolist())


def reader_of(raw, reader):
    try:
        stamp, lengths = reader.read(raw)
    except ad.AdapterError as exc:
        return ("error", str(exc), exc.stamp_ns)
    return (stamp, [float(x) for x in lengths])


def same(a, b) -> bool:
    if a[0] == "error" or b[0] == "error":
        return a == b
    return a[0] == b[0] and len(a[1]) == len(b[1]) and all(
        (math.isnan(x) and math.isnan(y)) or x == y for x, y in zip(a[1], b[1]))


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    stamp=st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999)),
    frame=st.text(max_size=20),
    name=names,
    n_pos=st.integers(0, 9),
    pos=st.lists(doubles, min_size=9, max_size=9),
    vel=st.lists(doubles, max_size=7),
    eff=st.lists(doubles, max_size=7),
)
def test_the_reader_gives_what_the_adapter_gives(stamp, frame, name, n_pos, pos, vel, eff) -> None:
    msg = joint_state(stamp, frame, name, pos[:n_pos], vel, eff)
    raw = serialize_message(msg)
    reader = JointStateReader(LEGS)
    want = adapter(deserialize_message(raw, JointState))
    assert same(reader_of(raw, reader), want)
    assert same(reader_of(raw, reader), want)  # again, through the cached name order


def test_the_name_order_cache_follows_a_change_of_names() -> None:
    reader = JointStateReader(LEGS)
    L = [0.51, 0.52, 0.53, 0.54, 0.55, 0.56]
    a = serialize_message(joint_state((1, 0), "", LEGS, L, [], []))
    b = serialize_message(joint_state((1, 1), "", LEGS[::-1], L, [], []))
    assert reader.read(a)[1] == L
    assert reader.read(b)[1] == L[::-1]
    assert reader.read(a)[1] == L
    with pytest.raises(ad.AdapterError, match="missing legs"):
        reader.read(serialize_message(joint_state((1, 2), "", LEGS[:5] + ["x"], L, [], [])))


def test_truncated_and_random_bytes_are_adapter_errors() -> None:
    raw = serialize_message(joint_state((5, 6), "base", LEGS[::-1], [0.51, 0.52, 0.53, 0.54, 0.55, 0.56], [0.0] * 6, []))
    reader = JointStateReader(LEGS)
    full = reader.read(raw)
    for n in range(len(raw)):
        try:
            got = reader.read(raw[:n])
        except ad.AdapterError:
            continue
        assert got == full  # a prefix that still holds the positions (velocity and effort are not read)
    rng = np.random.default_rng(1)
    for _ in range(3000):
        junk = bytes(rng.integers(0, 256, rng.integers(0, 200), dtype=np.uint8))
        if rng.random() < 0.5:
            junk = b"\x00\x01\x00\x00" + junk
        try:
            reader.read(junk)
        except ad.AdapterError:
            pass
    with pytest.raises(ad.AdapterError, match="encapsulation"):
        reader.read(b"\x00\x00\x00\x00" + raw[4:])  # big-endian CDR is not read


@settings(max_examples=200, deadline=None)
@given(
    frame=st.text(st.characters(blacklist_characters='\x00', blacklist_categories=("Cs",)), min_size=1, max_size=30),
    stamp=st.integers(0, 2**31 * 10**9 - 1),  # builtin_interfaces/Time holds int32 seconds
    dx=st.floats(-0.02, 0.02),
    dy=st.floats(-0.02, 0.02),
    yaw=st.floats(-0.05, 0.05),
)
def test_the_writer_gives_rclpy_messages_of_the_verdict(frame, stamp, dx, dy, yaw) -> None:
    pose = make_pose([dx, dy, 0.52], [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
    res = SOLVER.certify(inverse_kinematics(ROBOT, pose), center=pose, linear_radius=1e-3, angular_radius=1e-3)
    w = PoseWriter(frame)
    for _ in range(2):  # the buffers are reused
        ps = deserialize_message(w.pose_stamped(res, stamp), PoseStamped)
        pb = deserialize_message(w.pose_with_bounds(res, stamp), PoseWithCovarianceStamped)
        want_ps = ad.pose_stamped(res, stamp, frame)
        want_pb = ad.pose_with_bounds(res, stamp, frame)
        assert ps == want_ps
        assert pb.header == want_pb.header and pb.pose.pose == want_pb.pose.pose
        assert list(pb.pose.covariance) == list(want_pb.pose.covariance)


def test_the_writer_refuses_a_frame_that_is_not_utf8_text() -> None:
    """A ROS string is UTF-8: a NUL or a lone surrogate is refused when the
    writer is built, with the reason (it was a UnicodeEncodeError)."""
    for frame, why in (("a\x00b", "NUL"), ("\ud800", "surrogate")):
        with pytest.raises(ValueError, match=why):
            PoseWriter(frame)
