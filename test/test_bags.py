"""Bags (:mod:`gough_dk_ros.ros.bags`): writing rclpy messages with rosbags,
``gough-dk replay`` (its verdicts equal the tracker's on the same samples,
and the live node's on the same run), ``gough-dk play``."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from gough_dk_ros import cli, default_robot
from gough_dk_ros.ros.bagio import open_reader
from gough_dk_ros.ros.bags import BagError, BagWriter, load_params, play, replay, write_sim_bag
from gough_dk_ros.ros.simulator import HOME_POSE, FaultConfig, LegSimulator, SimConfig, sample_messages
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.tracker import Measurement, Tracker, TrackerConfig

DOMAIN = 62  # this file's own DDS domain
ROBOT = default_robot()
START_NS = 1_700_000_000_000_000_000
HOME = [*map(float, HOME_POSE.position), *map(float, HOME_POSE.orientation)]
PARAMS = {"initial_pose": HOME, "time_budget_s": 1.0}
"""The node's parameters for these runs: start at home (where the sim
starts), and a budget far above the solve time so that no verdict depends
on the machine's load."""
FAULTY = SimConfig(rate_hz=200.0, faults=FaultConfig(bias_start_s=0.6))


def read_all(path):
    """``{topic: [(t_ns, rosbags message)]}`` of a bag."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    reader = open_reader(path)
    out: dict = {}
    for conn, t, raw in reader.messages():
        out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    reader.close()
    return out


def stamp(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def direct_labels(config: SimConfig, duration_s: float) -> list[str]:
    """The tracker run directly on the generator's samples, as the node
    would: stale check at the sample's time, then step."""
    tracker = Tracker(DKSolver(ROBOT), TrackerConfig(time_budget_s=1.0))
    labels = []
    for s in LegSimulator(ROBOT, config, START_NS).samples(duration_s):
        tracker.check_stale(s.stamp_ns)
        o = tracker.step(Measurement(s.lengths, ROBOT.sensor_error, s.stamp_ns), HOME_POSE, now_ns=s.stamp_ns)
        labels.append(o.result.status.value if o.result else ("stopped" if o.accepted else "rejected"))
    return labels


# --------------------------------------------------------------------------- #
# Writing
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_writer_round_trip_through_rosbags_and_rclpy(tmp_path, storage):
    js = JointState(name=["leg1", "leg2"], position=[0.5, 0.51])
    js.header.stamp = Time(sec=3, nanosec=7)
    pw = PoseWithCovarianceStamped()
    pw.header.frame_id = "base"
    pw.pose.pose.position.z = 0.5
    pw.pose.covariance[0], pw.pose.covariance[35] = 1e-10, 4e-6
    with BagWriter(tmp_path / "b", storage) as bag:
        bag.write("/legs", js, 3_000_000_007)
        bag.write("/pose_with_bounds", pw, 3_000_000_007)
        bag.write("/stop", Bool(data=True), 3_000_000_008, latched=True)
    got = read_all(tmp_path / "b")
    (t, legs), = got["/legs"]
    assert t == 3_000_000_007 and legs.name == ["leg1", "leg2"] and list(legs.position) == [0.5, 0.51]
    assert stamp(legs) == 3_000_000_007 and len(legs.velocity) == 0
    (_, p), = got["/pose_with_bounds"]
    assert p.header.frame_id == "base" and p.pose.pose.position.z == 0.5
    assert p.pose.covariance[0] == 1e-10 and p.pose.covariance[35] == 4e-6
    assert got["/stop"][0][1].data is True
    reader = open_reader(tmp_path / "b")
    qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    raw = next(raw for c, _, raw in reader.messages() if c.topic == "/legs")
    reader.close()
    assert qos["/stop"][0].durability.name == "TRANSIENT_LOCAL" and not qos["/legs"]
    assert deserialize_message(raw, JointState) == js  # rclpy reads what rosbags wrote


def test_writer_refuses_an_existing_bag_and_bad_storage(tmp_path):
    BagWriter(tmp_path / "b").close()
    with pytest.raises(BagError, match="cannot create bag"):
        BagWriter(tmp_path / "b")
    with pytest.raises(Exception, match="bag storage must be one of"):
        BagWriter(tmp_path / "c", "rosbag1")


# --------------------------------------------------------------------------- #
# Replay
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_replay_equals_the_tracker_on_the_same_samples(tmp_path, storage):
    n = write_sim_bag(tmp_path / "in", LegSimulator(ROBOT, FAULTY, START_NS), 1.0, storage=storage)
    assert n == 200
    summary = replay(tmp_path / "in", out_bag=tmp_path / "out", out_storage=storage, params=PARAMS, progress=False)
    expected = direct_labels(FAULTY, 1.0)
    assert summary.labels == expected
    assert expected[0] == "unique" and "none" in expected and expected[-1] == "stopped"
    assert summary.samples == 200 and summary.counts["unique"] == expected.count("unique")
    assert summary.stops == 1 and summary.stops_by_reason == {"no_solution": 1} and summary.relocalisations == 1
    # certified poses against the truth at the same stamps
    assert summary.truth_compared == summary.counts["unique"] and summary.truth_inside is True
    assert 0 < summary.max_position_error_m < 1e-3
    assert 0 < summary.solve_time_p50_s <= summary.solve_time_p99_s <= summary.solve_time_max_s
    # the output bag: the node's topics, at the input stamps
    out = read_all(tmp_path / "out")
    assert set(out) == {"/pose", "/pose_with_bounds", "/stop"}
    legs_stamps = [stamp(m) for _, m in read_all(tmp_path / "in")["/legs"]]
    unique_stamps = [s for s, lab in zip(legs_stamps, expected) if lab == "unique"]
    for topic in ("/pose", "/pose_with_bounds"):
        assert [t for t, _ in out[topic]] == unique_stamps == [stamp(m) for _, m in out[topic]]
    assert [m.data for _, m in out["/stop"]] == [True, False, True]
    first_none = legs_stamps[expected.index("none")]
    assert [t for t, _ in out["/stop"]] == [legs_stamps[0], legs_stamps[0], first_none]
    cov = np.array(out["/pose_with_bounds"][0][1].pose.covariance).reshape(6, 6)
    assert (np.diag(cov) > 0).all() and (cov - np.diag(np.diag(cov)) == 0).all()
    text = summary.format()
    assert "samples:      200" in text and "truth always inside bounds: yes" in text


def test_replay_of_a_dropout_stops_and_comes_back(tmp_path):
    config = SimConfig(rate_hz=200.0, faults=FaultConfig(dropout_start_s=0.3, dropout_duration_s=0.2))
    write_sim_bag(tmp_path / "in", LegSimulator(ROBOT, config, START_NS), 0.7)
    summary = replay(tmp_path / "in", params=PARAMS, progress=False)
    assert summary.stops_by_reason == {"stale_input": 1} and not summary.stopped_at_end
    (e,) = summary.episodes
    assert not e.hard and e.recovered_by in ("certify", "solve_all") and e.uncertified_s == pytest.approx(0.205, abs=0.006)
    assert summary.labels == direct_labels(config, 0.7)
    assert summary.truth_inside is True


def test_replay_cli_prints_the_summary_and_plots(tmp_path, capsys):
    write_sim_bag(tmp_path / "in", LegSimulator(ROBOT, FAULTY, START_NS), 0.8, storage="mcap")
    params = tmp_path / "p.yaml"
    params.write_text(f"gough_dk:\n  ros__parameters:\n    initial_pose: {HOME}\n    time_budget_s: 1.0\n")
    assert load_params(params) == {"initial_pose": HOME, "time_budget_s": 1.0}
    argv = ["replay", str(tmp_path / "in"), "--params", str(params), "--plot", str(tmp_path / "r.png"), "--out", str(tmp_path / "o")]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    for key in ("samples:      160", "verdicts:", "unique", "stops:        1 (no_solution 1)", "p50", "p99", "truth always inside bounds: yes"):
        assert key in text
    png = (tmp_path / "r.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.parametrize(
    "argv, message",
    [
        (["replay", "/nonexistent/bag"], "no such bag"),
        (["replay", "BAG", "--legs-topic", "joints"], "no topic 'joints'"),
        (["replay", "BAG", "--params", "PARAMS"], "unknown node parameters \\['max_speed'\\]"),
    ],
    ids=["missing bag", "missing topic", "unknown parameter"],
)
def test_replay_cli_errors_exit_2(tmp_path, capsys, argv, message):
    write_sim_bag(tmp_path / "in", LegSimulator(ROBOT, FAULTY, START_NS), 0.05)
    (tmp_path / "p.yaml").write_text("/**:\n  ros__parameters:\n    max_speed: 1.0\n")
    argv = [a.replace("BAG", str(tmp_path / "in")).replace("PARAMS", str(tmp_path / "p.yaml")) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("gough-dk: ") and pytest.importorskip("re").search(message, err), err


# --------------------------------------------------------------------------- #
# Live == replay, and play
# --------------------------------------------------------------------------- #
def test_live_node_and_replay_agree(ros, tmp_path):
    """sim_legs writes a bag while the node runs on its messages (one
    executor, so the node sees every sample); replaying the bag gives the
    poses, the verdict counts and the stop the node produced live."""
    node_mod = pytest.importorskip("gough_dk_ros.ros.node")
    from gough_dk_ros.ros.sim_legs import SimLegsNode

    ctx, ex = ros
    # tight velocity limits, so the bias is caught whatever the executor's
    # timing; a long stale limit, so a scheduling hiccup cannot stop it
    params = {**PARAMS, "max_linear_velocity": 0.05, "max_angular_velocity": 0.2, "max_uncertified_s": 1.0, "legs_queue_depth": 100}
    # 50 Hz: the backlog while the node localises (one executor: the sim
    # waits, then publishes what is due) stays within the queue depth (100)
    sim_params = {"rate_hz": 50.0, "duration_s": 2.0, "bias_start_s": 1.4, "bias_m": 0.01, "bag_path": str(tmp_path / "live")}
    dk = node_mod.DKNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    t = Node("live_test", context=ctx)
    poses, stops = [], []
    t.create_subscription(PoseStamped, "pose", poses.append, 1000)
    t.create_subscription(Bool, "stop", stops.append, node_mod.STOP_QOS)
    for n in (dk, t):
        ex.add_node(n)
    deadline = time.monotonic() + 10
    while not stops and time.monotonic() < deadline:  # the node is up: its latched stop arrived
        ex.spin_once(timeout_sec=0.02)
    sim = SimLegsNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in sim_params.items()])
    deadline = time.monotonic() + 10
    while not sim.legs_pub.get_subscription_count() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)  # the node must hear the first sample: its time starts at the first tick
    ex.add_node(sim)
    ex.spin_until_future_complete(sim.finished, timeout_sec=20)
    deadline = time.monotonic() + 0.5  # the last samples are still on their way (the grace time is 1 s)
    while dk.tracker.stats.samples < sim.published and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)
    live = dk.tracker.stats
    ex.remove_node(dk)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:  # deliver what the node already published
        ex.spin_once(timeout_sec=0.02)
    published = sim.published
    sim.destroy_node()
    dk.destroy_node()
    assert sim.finished.done() and published > 50
    assert live.samples == published, "the node missed samples: the comparison needs all of them"
    summary = replay(tmp_path / "live", params=params, progress=False)
    assert summary.samples == published
    assert [stamp(p) for p in poses] == [r.stamp_ns for r in summary.records if r.label == "unique"]
    assert summary.counts.get("unique", 0) == live.unique + live.relocalisations
    assert summary.counts.get("none", 0) == live.none == 1
    assert summary.stops == live.stops == 1 and summary.stops_by_reason == dict(live.stops_by_reason) == {"no_solution": 1}
    changes = [v for i, v in enumerate(m.data for m in stops) if i == 0 or v != stops[i - 1].data]
    assert changes == [True, False, True]  # the node also republishes it periodically
    assert summary.truth_inside is True


def test_play_republishes_a_bag_at_the_recorded_rate(ros, tmp_path):
    ctx, ex = ros
    write_sim_bag(tmp_path / "b", LegSimulator(ROBOT, SimConfig(rate_hz=100.0), START_NS), 1.0)
    t = Node("play_test", context=ctx)
    got, arrival = [], []

    def on_legs(msg):
        got.append(stamp(msg))
        arrival.append(time.monotonic())

    from rosgraph_msgs.msg import Clock

    clock = []
    t.create_subscription(JointState, "legs", on_legs, qos_profile_sensor_data)
    t.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    ex.add_node(t)
    result = {}
    run = lambda: result.setdefault("n", play(tmp_path / "b", rate=2.0, topics=["legs"], domain_id=DOMAIN, clock=True))  # noqa: E731
    th = threading.Thread(target=run)
    th.start()
    while th.is_alive():
        ex.spin_once(timeout_sec=0.01)
    th.join()
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    assert result["n"] == 100
    assert len(got) >= 90 and got == sorted(got) and got[0] >= START_NS
    assert set(got) <= set(clock) and clock == sorted(clock)  # the bag time, before each message
    assert clock[-1] == START_NS + 990_000_000
    span = arrival[-1] - arrival[0]
    assert 0.3 < span < 1.0  # 0.99 s of bag at twice the speed


def test_play_rejects_unknown_topics(tmp_path):
    write_sim_bag(tmp_path / "b", LegSimulator(ROBOT, SimConfig(rate_hz=100.0), START_NS), 0.1)
    with pytest.raises(BagError, match="no topic 'joints'"):
        play(tmp_path / "b", topics=["joints"], domain_id=DOMAIN, wait_s=0.0)


def test_bag_io_has_a_module_of_its_own() -> None:
    """sim_legs and bags used to import each other; now both use bagio and
    only bags imports sim_legs."""
    import ast
    from pathlib import Path

    import gough_dk_ros.ros as pkg

    def imports(name):
        tree = ast.parse((Path(pkg.__file__).parent / f"{name}.py").read_text())
        return {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}

    assert "bags" not in imports("sim_legs") and "bagio" in imports("sim_legs")
    assert "bagio" in imports("bags") and not ({"bags", "sim_legs"} & imports("bagio"))


# -- field report: several faults, rejected bags, the plot --------------------------------


def test_replay_with_resets_lists_every_episode(tmp_path, capsys):
    """NaN readings for 0.1 s from 0.3 s (a soft stop: back by itself once
    the readings are valid again) and a 4.5 mm jump at 0.7 s (beyond the
    3.5 mm ball: a hard stop). The node's own behaviour recovers from the
    first and stays latched after the second; the analysis mode relocalises
    after the second too, and lists both episodes."""
    config = SimConfig(rate_hz=200.0, faults=FaultConfig(nan_start_s=0.3, nan_samples=20, jump_start_s=0.7, jump_m=0.0045))
    write_sim_bag(tmp_path / "in", LegSimulator(ROBOT, config, START_NS), 1.0)
    plain = replay(tmp_path / "in", params=PARAMS, progress=False)
    assert [(e.reason, e.hard) for e in plain.episodes] == [("invalid_input", False), ("no_solution", True)]
    first, second = plain.episodes
    assert first.recovered_by in ("certify", "solve_all") and first.resumed_after_s < 0.1
    assert first.uncertified_s == pytest.approx(0.105, abs=0.011) and "nan" in first.message
    assert second.resumed_after_s is None and plain.labels[-1] == "stopped" and plain.stopped_at_end
    res = replay(tmp_path / "in", params=PARAMS, progress=False, reset_after_s=0.0, plot=tmp_path / "r.png",
                 out_bag=tmp_path / "out")
    assert [e.reason for e in res.episodes] == ["invalid_input", "no_solution"]
    # the NaN samples stay rejected with resets too, each sample is counted once, each pose written once
    assert res.counts["rejected"] == plain.counts["rejected"] == 20 and sum(res.counts.values()) == 200
    poses = [t for t, _ in read_all(tmp_path / "out")["/pose"]]
    assert len(poses) == len(set(poses)) == res.counts["unique"]
    assert res.episodes[0].start_s == pytest.approx(0.32, abs=0.011) and res.episodes[1].start_s == pytest.approx(0.7, abs=0.011)
    assert res.episodes[1].recovered_by == "reset" and res.episodes[1].resumed_after_s < 0.02
    assert res.labels[-1] == "unique" and not res.stopped_at_end
    assert res.counts["unique"] > plain.counts["unique"]
    assert cli.main(["replay", str(tmp_path / "in"), "--auto-reset", "--no-progress"] + _params_args(tmp_path)) == 0
    text = capsys.readouterr().out
    assert text.count("episode:") == 2 and "came back by reset" in text and "running at the end" in text



def test_the_replay_plot_labels_each_stop_once_and_keeps_legends_off_the_data(tmp_path, monkeypatch):
    """The verdict panel has a labelled row for the latched stop; stops
    closer than LABEL_SPACING of the run share one label, and no two labels
    overprint; every legend lies right of its panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gough_dk_ros.ros import bags

    config = SimConfig(rate_hz=200.0, faults=FaultConfig(nan_start_s=0.3, nan_samples=20, jump_start_s=0.7, jump_m=0.0045))
    write_sim_bag(tmp_path / "in", LegSimulator(ROBOT, config, START_NS), 1.0)
    res = replay(tmp_path / "in", params=PARAMS, progress=False, reset_after_s=0.0)

    def stop_labels(fig):
        return [c for c in fig.axes[1].texts if c.get_color() == "red"]

    fig = bags.replay_figure(res.records, summary=res)
    fig.canvas.draw()
    ax = fig.axes[1]
    assert [t.get_text() for t in ax.get_yticklabels()][0] == "stop latched"
    labels = stop_labels(fig)
    assert [t.get_text() for t in labels] == ["invalid_input", "no_solution"]
    boxes = [t.get_window_extent() for t in labels]
    assert not boxes[0].overlaps(boxes[1])
    for a in fig.axes:
        if a.get_legend() is not None:
            assert a.get_legend().get_window_extent().x0 >= a.get_window_extent().x1
    plt.close(fig)
    assert bags._stop_labels([0.1, 0.105, 0.11, 0.5], ["a", "a", "b", "c"], 1.0) == [(0.1, "3 stops: a, b"), (0.5, "c")]
    monkeypatch.setattr(bags, "LABEL_SPACING", 0.5)  # 0.38 s apart in a 1 s run: one label
    fig = bags.replay_figure(res.records, summary=res)
    assert [t.get_text() for t in stop_labels(fig)] == ["2 stops: invalid_input, no_solution"]
    plt.close(fig)

def _params_args(tmp_path) -> list[str]:
    p = tmp_path / "params.yaml"
    p.write_text(f"gough_dk:\n  ros__parameters:\n    initial_pose: {HOME}\n    time_budget_s: 1.0\n")
    return ["--params", str(p)]


def test_a_replay_whose_every_sample_is_rejected_says_why(tmp_path):
    sim = LegSimulator(ROBOT, SimConfig(rate_hz=200.0), START_NS)
    with BagWriter(tmp_path / "in") as bag:
        for sample in sim.samples(0.025):
            legs, _ = sample_messages(sample, ["a", "b", "c", "d", "e", "f"])
            bag.write("/legs", legs, sample.stamp_ns)
    res = replay(tmp_path / "in", params=PARAMS, progress=False)
    text = res.format()
    assert res.counts == {"rejected": 5} and sum(res.rejections.values()) == 5 and len(res.rejections) == 1
    assert "5 x missing legs" in text and "latched at the end: not_localised" in text
    assert "no valid sample yet (5 rejected; the last rejected: missing legs" in text, text  # not "no measurement"
    assert "nan" not in text.lower().replace("not_localised", "") and "solve time:   none" in text


def test_replay_plot_has_the_truth_panel_and_the_budget(tmp_path):
    from gough_dk_ros.ros.bags import plot_records

    write_sim_bag(tmp_path / "in", LegSimulator(ROBOT, FAULTY, START_NS), 0.8)
    res = replay(tmp_path / "in", params=PARAMS, progress=False)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    saved = []
    real_savefig = plt.Figure.savefig
    plt.Figure.savefig = lambda fig, *a, **k: (saved.append(fig), real_savefig(fig, *a, **k))[1]
    try:
        from gough_dk_ros.ros.bagio import open_reader, select
        from gough_dk_ros.ros.bags import _truth_at

        reader = open_reader(tmp_path / "in")
        truth = _truth_at(reader, select(reader, "ground_truth", "geometry_msgs/msg/PoseStamped", required=False))
        reader.close()
        plot_records(res.records, tmp_path / "p.png", summary=res, truth=truth)
    finally:
        plt.Figure.savefig = real_savefig
    fig = saved[0]
    assert len(fig.axes) == 4 and fig._suptitle is not None and "% unique" in fig._suptitle.get_text()
    assert any("budget" in t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts())
    assert any("ground_truth" in t.get_text() for t in fig.axes[3].get_legend().get_texts())


def test_play_warns_about_topics_without_subscribers_and_the_clock(tmp_path, capsys):
    write_sim_bag(tmp_path / "b", LegSimulator(ROBOT, SimConfig(rate_hz=100.0), START_NS), 0.05)
    warned = []
    n = play(tmp_path / "b", topics=["legs"], domain_id=DOMAIN, wait_s=0.05, warn=warned.append)
    assert n == 5 and len(warned) == 1 and "no subscriber on /legs" in warned[0]
    assert cli.main(["play", str(tmp_path / "b"), "--wait", "0.05", "--topics", "legs"]) == 0
    out = capsys.readouterr()
    assert "published 5 messages" in out.out and "--clock" in out.out and "use_sim_time" in out.out
    assert "no subscriber on /legs" in out.err
