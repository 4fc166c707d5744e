"""The simulated legs (:mod:`gough_dk_ros.ros.sim_legs`): the plain generator
(paths, noise, pose files, each fault mode, and what the tracker makes of
each fault), then the ROS node in-process (one Context per test, this
file's own DDS domain)."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from gough_dk_ros import InputError, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.kinematics import rotation_angle
from gough_dk_ros.ros.simulator import (
    DEFAULT_LEG_NAMES,
    HOME_POSE,
    Fault,
    FaultConfig,
    LegSimulator,
    SimConfig,
    TrajectoryConfig,
    TrajectoryKind,
    _quat_mul,
    load_pose_file,
)
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.tracker import Measurement, StopReason, Tracker, TrackerConfig

DOMAIN = 61  # this file's own DDS domain
ROBOT = default_robot()
PATHS = [k for k in TrajectoryKind if k is not TrajectoryKind.FILE]


def sim(faults: FaultConfig = FaultConfig(), rate_hz: float = 500.0, **traj) -> LegSimulator:
    return LegSimulator(ROBOT, SimConfig(rate_hz=rate_hz, faults=faults, trajectory=TrajectoryConfig(**traj)), start_ns=10**18)


# --------------------------------------------------------------------------- #
# Paths and noise
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("kind", PATHS, ids=lambda k: k.value)
def test_default_paths_stay_inside_the_leg_range_and_the_amplitudes(kind):
    s = sim(kind=kind, rate_hz=50.0)
    samples = list(s.samples(3 * s.config.trajectory.period_s))
    lengths = np.array([x.true_lengths for x in samples])
    assert (lengths >= ROBOT.leg_range[:, 0]).all() and (lengths <= ROBOT.leg_range[:, 1]).all()
    offsets = np.array([x.truth.position - HOME_POSE.position for x in samples])
    angles = [rotation_angle(x.truth.orientation, HOME_POSE.orientation) for x in samples]
    cfg = s.config.trajectory
    assert np.abs(offsets).max() <= cfg.amplitude_m + 1e-12
    assert max(angles) <= cfg.amplitude_rad + 1e-9
    assert np.abs(offsets).max() > 0.3 * cfg.amplitude_m  # it does move


@pytest.mark.parametrize("kind", PATHS, ids=lambda k: k.value)
def test_paths_start_at_the_centre(kind):
    first = sim(kind=kind).sample_at(0.0)
    assert np.allclose(first.truth.position, HOME_POSE.position, atol=1e-15)
    assert rotation_angle(first.truth.orientation, HOME_POSE.orientation) < 1e-7


def test_noise_is_uniform_within_the_sensor_error():
    samples = list(sim().samples(1.0))
    noise = np.array([x.lengths - x.true_lengths for x in samples])
    e = ROBOT.sensor_error
    assert (np.abs(noise) <= e).all()
    assert (np.abs(noise).max(axis=0) > 0.95 * e).all()  # the whole box is used
    assert abs(float(noise.mean())) < 0.05 * float(e.max())
    assert all(not x.faults for x in samples)
    scaled = list(LegSimulator(ROBOT, SimConfig(noise_scale=0.1)).samples(0.2))
    assert max(np.abs(x.lengths - x.true_lengths).max() for x in scaled) <= 0.1 * e.max()


def test_true_lengths_are_the_inverse_kinematics_and_stamps_follow_the_rate():
    samples = list(sim(rate_hz=250.0).samples(0.1))
    assert len(samples) == 25
    assert all(np.array_equal(x.true_lengths, inverse_kinematics(ROBOT, x.truth)) for x in samples)
    assert [x.stamp_ns - 10**18 for x in samples[:3]] == [0, 4_000_000, 8_000_000]


def test_same_seed_same_samples_other_seed_other_noise():
    a = [x.lengths for x in sim(kind=TrajectoryKind.RANDOM).samples(0.05)]
    b = [x.lengths for x in sim(kind=TrajectoryKind.RANDOM).samples(0.05)]
    assert all(np.array_equal(u, v) for u, v in zip(a, b))
    c = LegSimulator(ROBOT, SimConfig(seed=1, trajectory=TrajectoryConfig(kind=TrajectoryKind.RANDOM)))
    assert not np.array_equal(a[3], c.sample_at(3 / 500).lengths)


# --------------------------------------------------------------------------- #
# Pose files
# --------------------------------------------------------------------------- #
def test_pose_files_csv_and_yaml_interpolate_and_hold(tmp_path):
    q90 = [0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8)]  # 45 deg about z
    rows = [[0.0, 0.0, 0.0, 0.51, 0, 0, 0, 1], [1.0, 0.01, 0.0, 0.52, *q90]]
    csv = tmp_path / "p.csv"
    csv.write_text("t,x,y,z,qx,qy,qz,qw\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    yml = tmp_path / "p.yaml"
    yml.write_text("poses:\n" + "".join(f"  - {dict(zip('t x y z qx qy qz qw'.split(), r))}\n" for r in rows))
    assert np.allclose(load_pose_file(csv), load_pose_file(yml))
    for path in (csv, yml):
        s = sim(kind=TrajectoryKind.FILE, file=str(path))
        mid = s.pose_at(0.5)
        assert np.allclose(mid.position, [0.005, 0.0, 0.515])
        assert rotation_angle(mid.orientation, [0, 0, math.sin(math.pi / 16), math.cos(math.pi / 16)]) < 1e-12
        assert np.allclose(s.pose_at(-1.0).position, [0, 0, 0.51]) and np.allclose(s.pose_at(5.0).position, [0.01, 0, 0.52])


@pytest.mark.parametrize(
    "text, message",
    [
        ("t,x,y,z\n0,0,0,0.5\n", "header"),
        ("0,0,0,0.5,0,0,0,1\n0,0,0,0.5,0,0,0,1\n", "row 2: times must increase"),
        ("0,0,0,0.5,0,0,0,1\n1,0,0,nan,0,0,0,1\n", "row 2: every value must be finite"),
        ("0,0,0,0.5,0,0,0,0\n", "row 1: the quaternion"),
        ("", "no poses"),
    ],
    ids=["header", "time", "nan", "quaternion", "empty"],
)
def test_bad_pose_files_name_the_row(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_pose_file(path)


def test_file_trajectory_needs_a_file_and_known_extension(tmp_path):
    with pytest.raises(InputError, match="needs a pose file"):
        sim(kind=TrajectoryKind.FILE)
    with pytest.raises(InputError, match="unknown pose file type"):
        load_pose_file(tmp_path / "poses.txt")


# --------------------------------------------------------------------------- #
# Faults: what each one does to the samples
# --------------------------------------------------------------------------- #
def test_bias_offsets_one_leg_beyond_its_bound_from_the_start_time():
    f = FaultConfig(bias_leg=2, bias_m=0.004, bias_start_s=0.1)
    samples = list(sim(f).samples(0.2))
    e = ROBOT.sensor_error
    for x in samples:
        err = x.lengths - x.true_lengths
        if x.t_s < 0.1:
            assert Fault.BIAS not in x.faults and (np.abs(err) <= e).all()
        else:
            assert x.faults == {Fault.BIAS}
            assert abs(err[2] - 0.004) <= e[2] and np.abs(err[2]) > 100 * e[2]
            assert (np.abs(np.delete(err, 2)) <= np.delete(e, 2)).all()


def test_dropouts_by_interval_and_by_probability():
    # times off the 2 ms grid, so that no sample sits on an edge
    samples = list(sim(FaultConfig(dropout_start_s=0.101, dropout_duration_s=0.2)).samples(0.5))
    t = np.array([x.t_s for x in samples])
    assert not ((t >= 0.101) & (t < 0.301)).any()
    assert len(samples) == 250 - 100
    assert np.diff(t).max() == pytest.approx(0.2 + 0.002)
    n = 5000
    kept = len(list(sim(FaultConfig(dropout_probability=0.2)).samples(count=n)))
    assert abs((n - kept) / n - 0.2) < 0.03  # binomial: 5 sigma is 0.028


def test_nan_readings_on_one_leg_for_the_given_number_of_samples():
    samples = list(sim(FaultConfig(nan_leg=4, nan_start_s=0.05, nan_samples=3)).samples(0.2))
    hit = [x for x in samples if Fault.NAN in x.faults]
    assert [round(x.t_s, 3) for x in hit] == [0.05, 0.052, 0.054]
    assert all(math.isnan(x.lengths[4]) and np.isfinite(np.delete(x.lengths, 4)).all() for x in hit)
    assert all(np.isfinite(x.lengths).all() for x in samples if x not in hit)


def test_jump_is_faster_than_the_velocity_limit():
    f = FaultConfig(jump_start_s=0.1, jump_m=0.01)
    samples = list(sim(f).samples(0.2))
    p = np.array([x.truth.position for x in samples])
    t = np.array([x.t_s for x in samples])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    k = int(np.argmax(speed))
    assert t[k + 1] == pytest.approx(0.1)
    assert speed[k] > 10 * TrackerConfig().max_linear_velocity
    assert np.delete(speed, k).max() < 0.1  # the path itself is slow
    assert all((Fault.JUMP in x.faults) == (x.t_s >= 0.1) for x in samples)


def _jacobian_sigma_min(pose) -> float:
    """Smallest singular value of d(lengths)/d(position, rotation vector)."""
    h = 1e-7
    cols = []
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        out = []
        for sgn in (1, -1):
            v = sgn * d
            ang = np.linalg.norm(v[3:])
            dq = np.array([0, 0, 0, 1.0]) if ang == 0 else np.concatenate([v[3:] / ang * math.sin(ang / 2), [math.cos(ang / 2)]])
            out.append(inverse_kinematics(ROBOT, make_pose(pose.position + v[:3], _quat_mul(dq, pose.orientation))))
        cols.append((out[0] - out[1]) / (2 * h))
    return float(np.linalg.svd(np.array(cols).T, compute_uv=False).min())


def test_singularity_sweep_crosses_the_singular_orientation():
    f = FaultConfig(singularity_start_s=0.5, singularity_duration_s=4.0)
    s = sim(f, rate_hz=100.0, amplitude_m=0.0, amplitude_rad=0.0)
    samples = list(s.samples(5.0))
    yaw = np.array([2 * math.atan2(x.truth.orientation[2], x.truth.orientation[3]) for x in samples])
    assert yaw[0] == 0 and math.degrees(yaw[-1]) == pytest.approx(100.0)
    assert (np.diff(yaw) >= -1e-12).all()
    assert all((Fault.SINGULARITY in x.faults) == (x.t_s >= 0.5) for x in samples)
    # the Jacobian is singular at 90 degrees and not at home
    at90 = make_pose(HOME_POSE.position, [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    assert _jacobian_sigma_min(at90) < 1e-6 * _jacobian_sigma_min(HOME_POSE)
    sigma = [_jacobian_sigma_min(x.truth) for x in samples[::10]]
    assert min(sigma) < 0.05 * sigma[0]
    rate = np.abs(np.diff(yaw)).max() * 100.0
    assert rate < TrackerConfig().max_angular_velocity  # a slow sweep: only the singularity can stop it
    lengths = np.array([x.true_lengths for x in samples])
    assert (lengths >= ROBOT.leg_range[:, 0]).all() and (lengths <= ROBOT.leg_range[:, 1]).all()


def test_bad_fault_settings_are_refused():
    with pytest.raises(InputError, match="bias_leg"):
        FaultConfig(bias_leg=6)
    with pytest.raises(InputError, match="dropout_probability"):
        FaultConfig(dropout_probability=1.5)
    with pytest.raises(InputError, match="rate_hz"):
        SimConfig(rate_hz=0.0)


# --------------------------------------------------------------------------- #
# Faults: what the tracker makes of each one
# --------------------------------------------------------------------------- #
def run_tracker(s: LegSimulator, duration_s: float, config: TrackerConfig):
    """The node's order of calls on the generator's samples, until a stop
    latches (a soft stop is run through: it recovers by itself)."""
    tracker = Tracker(DKSolver(ROBOT), config)
    outcomes = []
    for x in s.samples(duration_s):
        stale = tracker.check_stale(x.stamp_ns)
        if stale is not None:
            outcomes.append((x, stale))
        outcomes.append((x, tracker.step(Measurement(x.lengths, ROBOT.sensor_error, x.stamp_ns), HOME_POSE, now_ns=x.stamp_ns)))
        if tracker.latched:
            break
    return tracker, outcomes


REAL_TIME_FREE = TrackerConfig(time_budget_s=1.0)
"""Budget far above the solve time, so that no verdict depends on the
machine's load (the singularity case keeps the real-time default)."""


@pytest.mark.numerics
@pytest.mark.parametrize(
    "faults, reason, hard",
    [
        (FaultConfig(), None, False),
        (FaultConfig(bias_start_s=0.1), StopReason.NO_SOLUTION, True),
        (FaultConfig(jump_start_s=0.1), StopReason.NO_SOLUTION, True),
        (FaultConfig(nan_start_s=0.1), None, False),  # one NaN sample: dropped, ridden out
        (FaultConfig(nan_start_s=0.1, nan_samples=20), StopReason.INVALID_INPUT, False),
        (FaultConfig(dropout_start_s=0.1), StopReason.STALE_INPUT, False),
    ],
    ids=["no fault", "bias", "jump", "nan", "nan for 0.1 s", "dropout"],
)
def test_each_fault_gives_its_stop(faults, reason, hard):
    """Hard faults latch; soft causes publish the stop after the grace time
    and come back by themselves, with the truth inside every pose."""
    tracker, outcomes = run_tracker(sim(faults, rate_hz=200.0), 0.7, REAL_TIME_FREE)
    first_stop = next((o for _, o in outcomes if o.stop and o.stop_reason is not StopReason.NOT_LOCALISED), None)
    for x, o in outcomes:
        if o.pose is not None:
            b = o.result.position_bounds
            assert (b[:, 0] <= x.truth.position).all() and (x.truth.position <= b[:, 1]).all()
    if reason is None:
        assert first_stop is None and not tracker.stopped
        assert all(o.pose is not None for x, o in outcomes if Fault.NAN not in x.faults)
        return
    assert first_stop is not None and first_stop.stop_reason is reason and first_stop.latched is hard
    x = next(x for x, o in outcomes if o is first_stop)
    assert x.t_s >= 0.1 - 1e-9 and x.t_s <= 0.1 + 0.5 + 1e-9
    assert all(o.pose is not None for x, o in outcomes if x.t_s < 0.1)  # running until the fault
    if not hard:  # back by itself, with a proof
        assert not tracker.stopped and outcomes[-1][1].pose is not None
        (e,) = tracker.stats.episodes
        assert e.cause is reason and e.recovered_by in ("certify", "solve_all") and e.end_ns is not None


@pytest.mark.numerics
def test_singularity_sweep_stops_before_or_at_the_singular_orientation():
    f = FaultConfig(singularity_start_s=0.0, singularity_duration_s=4.0)
    tracker, outcomes = run_tracker(sim(f, rate_hz=100.0), 4.0, TrackerConfig())
    assert tracker.stopped and tracker.stop_reason in (StopReason.UNDECIDED, StopReason.MULTIPLE)
    poses = [x for x, o in outcomes if o.pose is not None]
    assert len(poses) > 100  # tracked the first part of the sweep
    last_yaw = math.degrees(2 * math.atan2(poses[-1].truth.orientation[2], poses[-1].truth.orientation[3]))
    # the enclosures grow near the singularity and the ball grows with them
    # (tracker: the last enclosure's spread), so the stop comes a little early
    assert 50.0 < last_yaw < 90.0


# --------------------------------------------------------------------------- #
# The module and the node
# --------------------------------------------------------------------------- #
def test_the_generator_and_the_node_module_do_not_import_rclpy():
    code = ("import sys, gough_dk_ros.ros.simulator as s, gough_dk_ros.ros.sim_legs; s.LegSimulator().sample_at(0.1); "
            "assert 'rclpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def _listener(ctx):
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    node = Node("sim_test", context=ctx)
    legs, truth = [], []
    node.create_subscription(JointState, "legs", legs.append, qos_profile_sensor_data)
    node.create_subscription(PoseStamped, "ground_truth", truth.append, qos_profile_sensor_data)
    return node, legs, truth


def test_node_publishes_legs_and_truth_at_the_rate(ros, tmp_path):
    from rclpy.parameter import Parameter

    from gough_dk_ros.ros.sim_legs import SimLegsNode

    ctx, ex = ros
    names = ["a", "b", "c", "d", "e", "f"]
    params = {"rate_hz": 200.0, "duration_s": 1.0, "leg_names": names, "trajectory": "lissajous", "bag_path": str(tmp_path / "bag")}
    node = SimLegsNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    lis, legs, truth = _listener(ctx)
    ex.add_node(lis)
    ex.add_node(node)
    t0 = time.monotonic()
    ex.spin_until_future_complete(node.finished, timeout_sec=10.0)
    elapsed = time.monotonic() - t0
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.02)
    node.destroy_node()
    assert node.finished.done() and 0.9 < elapsed < 3.0
    assert 0.7 * 200 <= node.published <= 201
    assert len(legs) >= 0.9 * node.published
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in legs]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert np.median(np.diff(stamps)) == pytest.approx(5e6, rel=0.2)
    assert all(list(m.name) == names and len(m.position) == 6 for m in legs)
    truth_stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in truth}
    assert len(truth_stamps & set(stamps)) >= 0.9 * len(stamps)
    assert all(m.header.frame_id == "base" for m in truth)
    # the readings are those of the published truth, within the error
    by_stamp = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m for m in truth}
    for m, s in zip(legs, stamps):
        if s in by_stamp:
            p, q = by_stamp[s].pose.position, by_stamp[s].pose.orientation
            ik = inverse_kinematics(ROBOT, make_pose([p.x, p.y, p.z], [q.x, q.y, q.z, q.w]))
            assert (np.abs(np.array(m.position) - ik) <= ROBOT.sensor_error + 1e-12).all()
    # everything published is in the bag
    from gough_dk_ros.ros.bagio import open_reader

    reader = open_reader(tmp_path / "bag")
    counts = {c.topic: c.msgcount for c in reader.connections}
    reader.close()
    assert counts == {"/legs": node.published, "/ground_truth": node.published}


def test_node_refuses_bad_parameters(ros):
    from rclpy.parameter import Parameter

    from gough_dk_ros.ros.sim_legs import SimLegsNode

    ctx, _ = ros
    for params, message in (
        ({"trajectory": "spiral"}, "trajectory must be one of"),
        ({"leg_names": ["a", "b"]}, "leg_names must name 6 legs"),
        ({"center": [0.0, 0.0, 0.5]}, "center must be"),
        ({"trajectory": "file"}, "needs a pose file"),
        ({"bag_storage": "rosbag1", "bag_path": "/tmp/unused_gough_dk_bag"}, "bag storage must be one of"),
    ):
        with pytest.raises(InputError, match=message):
            SimLegsNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_default_leg_names_match_the_node_adapter():
    ad = pytest.importorskip("msg_adapters")
    assert DEFAULT_LEG_NAMES == ad.DEFAULT_LEG_NAMES


def test_node_waits_for_subscribers_before_starting_the_path(ros):
    from rclpy.parameter import Parameter

    from gough_dk_ros.ros.sim_legs import SimLegsNode

    ctx, ex = ros
    params = {"rate_hz": 200.0, "duration_s": 0.3, "wait_for_subscribers": 1}
    node = SimLegsNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    ex.add_node(node)
    end = time.monotonic() + 0.4
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.02)
    assert node.published == 0 and not node.finished.done()
    lis, legs, truth = _listener(ctx)
    ex.add_node(lis)
    ex.spin_until_future_complete(node.finished, timeout_sec=10.0)
    node.destroy_node()
    assert node.finished.done() and node.published >= 0.7 * 60
    # the path starts when the subscribers are there: its first sample is at the centre
    first = min(truth, key=lambda m: m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
    assert abs(first.pose.position.x) < 1e-4 and abs(first.pose.position.y) < 1e-4


def test_sim_main_loop_adds_no_done_callbacks(ros):
    """sim_legs grew about 120 KB/s at 500 Hz: spin_until_future_complete on
    node.finished adds a done-callback on every iteration. The loop main()
    runs keeps the future's callbacks at none, and the publisher is paced
    on its own clock, each sample stamped when published."""
    from rclpy.parameter import Parameter

    from gough_dk_ros.ros.sim_legs import SimLegsNode, lateness_summary, spin_until_finished

    ctx, ex = ros
    node = SimLegsNode(context=ctx, parameter_overrides=[Parameter("rate_hz", value=500.0), Parameter("duration_s", value=0.5)])
    ex.add_node(node)
    spin_until_finished(ex, node, context=ctx)
    assert node.finished.done() and node.published >= 0.6 * 250
    assert len(node.finished._callbacks) == 0  # rclpy.task.Future's list: nothing piled up
    assert node.lateness.size >= node.published and "late by p50" in lateness_summary(node)
    node.destroy_node()
