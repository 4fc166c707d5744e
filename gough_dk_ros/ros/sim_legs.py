"""The ROS node ``sim_legs``: publishes the simulated leg sensors of
:mod:`gough_dk_ros.ros.simulator` (a trajectory, noise and faults) as a
JointState at a fixed rate, with the ground truth beside it.

The node (:class:`SimLegsNode`, executable ``sim_legs``) is a thin shell
around :class:`~gough_dk_ros.ros.simulator.LegSimulator`: one thread
publishes on the clock (sleep, then a short spin before each sample is
due), the executor serves the parameters and services. ``rclpy`` is
imported only when the node is built, so importing this module leaves it
out of ``sys.modules``.
"""

from __future__ import annotations

import gc
import math
import sys
import threading
import time
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from ..kinematics import inverse_kinematics, make_pose
from ..realtime import CollectorPolicy, RealtimeRequest, apply_realtime
from ..robot import default_robot
from .simulator import (
    DEFAULT_LEG_NAMES, HOME_POSE, FaultConfig, LegSimulator, Sample, SimConfig, TrajectoryConfig, TrajectoryKind,
    sample_messages,
)

__all__ = ["lateness_summary", "spin_until_finished", "main"]


# --------------------------------------------------------------------------- #
# The node
# --------------------------------------------------------------------------- #
SPIN_MARGIN_NS = 150_000
"""The publisher sleeps until this long (0.15 ms) before a sample is due,
then spins on the clock: a sleep alone overshoots by about 0.1 ms (p99
0.4 ms on a loaded 2-core machine), which would make the simulator itself
late. A wider margin costs CPU that the node under test needs; the stamps
are taken at publish time anyway, so lateness changes the rate's
regularity, never a latency measured from the stamp."""

LATENESS_WINDOW = 100_000
"""Latest publish delays kept for :attr:`SimLegsNode.lateness` (a fixed
ring: memory stays flat however long the node runs)."""


_OFF = -1.0  # a negative start time switches a fault off (ROS parameters have no None)


def _start(value: float) -> float | None:
    return None if value < 0 else float(value)


def _define_node_class() -> type:
    """Build :class:`SimLegsNode` (deferred so that the generator needs no rclpy)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import ParameterException
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.serialization import serialize_message
    from rclpy.task import Future
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    from ..robot import load_robot

    def desc(text: str, lo: float | None = None, hi: float | None = None, integer: bool = False,
             dynamic: bool = False) -> ParameterDescriptor:
        # dynamic: an empty list has no type of its own in rclpy (see gough_dk_ros.ros.node._Decl)
        d = ParameterDescriptor(description=text, read_only=True, dynamic_typing=dynamic)
        if lo is not None:
            if integer:
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        return d

    defaults_t, defaults_f = TrajectoryConfig(), FaultConfig()
    home = [*HOME_POSE.position.tolist(), *HOME_POSE.orientation.tolist()]
    params: list[tuple[str, Any, ParameterDescriptor]] = [
        ("rate_hz", 500.0, desc("publish rate of legs and ground_truth [Hz]", 1.0, 10000.0)),
        ("duration_s", 0.0, desc("stop publishing and exit after this long [s]; 0 runs until shut down", 0.0, 1e9)),
        ("wait_for_subscribers", 0, desc(
            "start the path (t = 0) only once legs and ground_truth each have this many subscribers; "
            "0 starts at once (DDS discovery may then eat the first samples)", 0, 1000, integer=True)),
        ("robot_file", "", desc("robot model (YAML); empty: the embedded robot")),
        ("leg_names", list(DEFAULT_LEG_NAMES), desc("JointState names, in the robot's leg order")),
        ("frame_id", "base", desc("frame of ground_truth")),
        ("trajectory", defaults_t.kind.value, desc("circle | lissajous | random | file")),
        ("trajectory_file", "", desc("pose file for trajectory 'file': CSV or YAML of t, x, y, z, qx, qy, qz, qw")),
        ("center", home, desc("pose the path starts at and moves around: x, y, z, qx, qy, qz, qw")),
        ("amplitude_m", defaults_t.amplitude_m, desc("position amplitude [m]", 0.0, 1.0)),
        ("amplitude_rad", defaults_t.amplitude_rad, desc("orientation amplitude [rad]", 0.0, math.pi)),
        ("period_s", defaults_t.period_s, desc("period of the motion [s]", 0.01, 1e6)),
        ("seed", 0, desc("seed of noise, dropouts and the random path", 0, 2**31 - 1, integer=True)),
        ("noise_scale", 1.0, desc("noise half-width as a fraction of the robot's sensor_error", 0.0, 1000.0)),
        ("bias_leg", defaults_f.bias_leg, desc("fault: leg (0..5) whose reading is biased", 0, 5, integer=True)),
        ("bias_m", defaults_f.bias_m, desc("fault: bias added to that reading [m]", -1.0, 1.0)),
        ("bias_start_s", _OFF, desc("fault: bias from this time on [s]; negative: off", -1.0, 1e9)),
        ("dropout_probability", 0.0, desc("fault: probability that a sample is not published", 0.0, 1.0)),
        ("dropout_start_s", _OFF, desc("fault: no sample from this time [s]; negative: off", -1.0, 1e9)),
        ("dropout_duration_s", defaults_f.dropout_duration_s, desc("fault: ... for this long [s]", 1e-9, 1e9)),
        ("nan_leg", defaults_f.nan_leg, desc("fault: leg (0..5) that reads NaN", 0, 5, integer=True)),
        ("nan_start_s", _OFF, desc("fault: NaN readings from this time on [s]; negative: off", -1.0, 1e9)),
        ("nan_samples", defaults_f.nan_samples, desc("fault: number of NaN samples", 1, 2**31 - 1, integer=True)),
        ("jump_start_s", _OFF, desc("fault: the platform jumps at this time [s]; negative: off", -1.0, 1e9)),
        ("jump_m", defaults_f.jump_m, desc("fault: jump along x [m]", -1.0, 1.0)),
        ("singularity_start_s", _OFF, desc("fault: start of the sweep about z through the singular orientation [s]; negative: off", -1.0, 1e9)),
        ("singularity_duration_s", defaults_f.singularity_duration_s, desc("fault: duration of the sweep [s]", 1e-3, 1e9)),
        ("singularity_yaw_rad", defaults_f.singularity_yaw_rad, desc("fault: rotation about z at the end of the sweep [rad]", -2 * math.pi, 2 * math.pi)),
        ("bag_path", "", desc("also write everything published to this rosbag2 folder; empty: no bag")),
        ("bag_storage", "mcap", desc("storage of bag_path: mcap | sqlite3")),
        ("rt_priority", 0, desc("SCHED_FIFO priority (1..99) of every thread, set at start; 0: the normal scheduler",
                                0, 99, integer=True)),
        ("cpu_affinity", [], desc("CPUs the simulator may run on, set at start; []: all", dynamic=True)),
        ("lock_memory", False, desc("mlockall(MCL_CURRENT | MCL_FUTURE) at start")),
    ]

    class SimLegsNode(Node):
        """``sim_legs``: publishes ``legs`` (JointState) and ``ground_truth``
        (PoseStamped), both with the sensor-data QoS (best effort: subscribe
        with ``qos_profile_sensor_data``), at ``rate_hz``.

        A publisher thread paces the samples on an absolute clock: sample
        ``k`` is due ``k / rate_hz`` after the start; the thread sleeps to
        just before that (:data:`SPIN_MARGIN_NS`), spins to it, then takes
        the node clock, evaluates the path at that time and publishes the
        sample **stamped with the time it is published**. Its delay past the
        due time is the simulator's own lateness (:attr:`lateness`); a
        sample more than a period late skips the ticks it missed (counted in
        :attr:`skipped`) rather than catching up in a burst. The executor
        spinning the node serves only parameters and services. With
        ``duration_s`` > 0 the node stops after that long and
        :attr:`finished` completes.
        """

        def __init__(self, **kwargs: Any):
            super().__init__("sim_legs", **kwargs)
            try:
                self._setup()
            except BaseException:
                self.destroy_node()
                raise

        def _setup(self) -> None:
            for name, default, descriptor in params:
                try:
                    self.declare_parameter(name, default, descriptor)
                except (ParameterException, TypeError, ValueError) as exc:
                    raise InputError(f"{name}: {exc}") from None
            p = {name: self.get_parameter(name).value for name, _, _ in params}
            robot = load_robot(p["robot_file"]) if p["robot_file"] else default_robot()
            if len(p["leg_names"]) != 6:
                raise InputError(f"leg_names must name 6 legs, got {list(p['leg_names'])!r}")
            try:
                kind = TrajectoryKind(p["trajectory"])
            except ValueError:
                raise InputError(
                    f"trajectory must be one of {', '.join(k.value for k in TrajectoryKind)}, got {p['trajectory']!r}"
                ) from None
            c = list(p["center"])
            if len(c) != 7:
                raise InputError(f"center must be x, y, z, qx, qy, qz, qw, got {c!r}")
            config = SimConfig(
                rate_hz=p["rate_hz"],
                noise_scale=p["noise_scale"],
                seed=p["seed"],
                trajectory=TrajectoryConfig(
                    kind=kind,
                    center=make_pose(c[:3], c[3:]),
                    amplitude_m=p["amplitude_m"],
                    amplitude_rad=p["amplitude_rad"],
                    period_s=p["period_s"],
                    file=p["trajectory_file"] or None,
                ),
                faults=FaultConfig(
                    bias_leg=p["bias_leg"],
                    bias_m=p["bias_m"],
                    bias_start_s=_start(p["bias_start_s"]),
                    dropout_probability=p["dropout_probability"],
                    dropout_start_s=_start(p["dropout_start_s"]),
                    dropout_duration_s=p["dropout_duration_s"],
                    nan_leg=p["nan_leg"],
                    nan_start_s=_start(p["nan_start_s"]),
                    nan_samples=p["nan_samples"],
                    jump_start_s=_start(p["jump_start_s"]),
                    jump_m=p["jump_m"],
                    singularity_start_s=_start(p["singularity_start_s"]),
                    singularity_duration_s=p["singularity_duration_s"],
                    singularity_yaw_rad=p["singularity_yaw_rad"],
                ),
            )
            try:
                self.realtime = RealtimeRequest.of(p["rt_priority"], p["cpu_affinity"], p["lock_memory"])
            except ValueError as exc:
                raise InputError(str(exc)) from None
            self.leg_names = tuple(p["leg_names"])
            self.frame_id = p["frame_id"]
            self.duration_s = float(p["duration_s"])
            self.wait_for_subscribers = int(p["wait_for_subscribers"])
            self._waiting_since: int | None = None
            self.published = 0
            self.skipped = 0
            self._late = np.full(LATENESS_WINDOW, 0.0)  # seconds, a ring, its pages touched now (a flat RSS)
            self._late_n = 0
            self.lateness_max_s = 0.0
            self.sim = LegSimulator(robot, config)
            if p["bag_path"]:
                from .bagio import BagWriter

                self.bag = BagWriter(p["bag_path"], p["bag_storage"])
            self.finished = Future()
            self.legs_pub = self.create_publisher(JointState, "legs", qos_profile_sensor_data)
            self.truth_pub = self.create_publisher(PoseStamped, "ground_truth", qos_profile_sensor_data)
            self._warm_up()
            log = self.get_logger()
            # before the publisher thread, which inherits it; mlockall would pause it otherwise
            self.realtime_status = apply_realtime(self.realtime, log.info, log.warning)
            # what the node's setup made (message types, serialisers, the middleware's objects) out of
            # every later collection's scan: the first young collection would otherwise pause the
            # publisher for tens of ms
            gc.freeze()
            self._halt = threading.Event()
            self._thread = threading.Thread(target=self._run, name="sim_legs publisher", daemon=True)
            self._thread.start()

        def _subscribed(self, now_ns: int) -> bool:
            """True once both topics have ``wait_for_subscribers`` subscribers
            (logs every 5 s while waiting)."""
            n = self.wait_for_subscribers
            if n == 0 or min(self.legs_pub.get_subscription_count(), self.truth_pub.get_subscription_count()) >= n:
                return True
            if self._waiting_since is None or now_ns - self._waiting_since >= 5_000_000_000:
                self._waiting_since = now_ns
                self.get_logger().info(f"waiting for {n} subscriber(s) on legs and ground_truth")
            return False

        def _warm_up(self) -> None:
            """Load the type support and the bag serialisers now: done on the
            first sample, they delay it by tens of ms, a gap in the stream
            that a node would take for stale input."""
            truth = self.sim.pose_at(0.0)
            lengths = inverse_kinematics(self.sim.robot, truth)
            legs, truth_msg = sample_messages(Sample(1, 0.0, lengths, truth, lengths, frozenset()), self.leg_names, self.frame_id)
            for msg in (legs, truth_msg):
                serialize_message(msg)
                if self.bag is not None:
                    self.bag.serialize(msg)

        @property
        def lateness(self) -> np.ndarray:
            """Delays (s) of the latest publishes past their due times (up
            to :data:`LATENESS_WINDOW` of them)."""
            return self._late[: min(self._late_n, LATENESS_WINDOW)].copy()

        def _run(self) -> None:
            try:
                self._publish_loop()
            except Exception as exc:
                # a signal shuts the context down before destroy_node stops this thread: the
                # publish that fails then is the shutdown, not an error
                if not self._halt.is_set() and not self.finished.done() and self.context.ok():
                    self.get_logger().error(f"publisher thread stopped: {exc!r}")
            finally:
                if not self.finished.done():
                    self.finished.set_result(self.published)

        def _publish_loop(self) -> None:
            clock, halt = self.get_clock(), self._halt
            while not halt.is_set() and not self._subscribed(clock.now().nanoseconds):
                halt.wait(0.01)
            period_ns = 1e9 / self.sim.config.rate_hz
            start_perf = time.perf_counter_ns()
            start_ns = clock.now().nanoseconds
            k = 0
            while not halt.is_set():
                due = start_perf + round(k * period_ns)
                wait = due - time.perf_counter_ns()
                if wait > SPIN_MARGIN_NS:
                    halt.wait((wait - SPIN_MARGIN_NS) * 1e-9)
                while time.perf_counter_ns() < due:
                    pass
                stamp = clock.now().nanoseconds
                late = (time.perf_counter_ns() - due) * 1e-9
                missed = int(late * 1e9 // period_ns)
                if missed:  # more than a period late: skip, do not burst
                    self.skipped += missed
                    k += missed
                t = (stamp - start_ns) * 1e-9
                if self.duration_s > 0 and t >= self.duration_s:
                    return
                k += 1
                self._late[self._late_n % LATENESS_WINDOW] = late
                self._late_n += 1
                self.lateness_max_s = max(self.lateness_max_s, late)
                sample = self.sim.sample_at(t, stamp)
                if sample is None:
                    continue
                legs, truth = sample_messages(sample, self.leg_names, self.frame_id)
                self.legs_pub.publish(legs)
                self.truth_pub.publish(truth)
                self.published += 1
                if self.bag is not None:
                    self.bag.write(self.legs_pub.topic_name, legs, stamp)
                    self.bag.write(self.truth_pub.topic_name, truth, stamp)

        bag = None
        _thread = None

        def destroy_node(self) -> None:
            if self._thread is not None:
                self._halt.set()
                self._thread.join(timeout=5.0)
                self._thread = None
            if self.bag is not None:
                self.bag.close()
                self.bag = None
            super().destroy_node()

    return SimLegsNode


def __getattr__(name: str) -> Any:
    if name == "SimLegsNode":
        cls = _define_node_class()
        globals()["SimLegsNode"] = cls
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def lateness_summary(node) -> str:
    """One line: samples published and skipped, and how late the simulator
    itself published them (the node's latency does not include this)."""
    late = node.lateness * 1e3
    if late.size:
        p50, p99 = np.percentile(late, [50, 99])
        how = f"late by p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {node.lateness_max_s * 1e3:.3f} ms"
    else:
        how = "none due yet"
    return f"sim_legs: published {node.published} samples, skipped {node.skipped} (ticks missed); {how}"


def spin_until_finished(executor, node, context=None, collect=None) -> None:
    """Serve the node's services until it has published everything (or the
    context shuts down): ``spin_once`` in a loop, and ``collect()`` (the
    young generations of the garbage collector) every 0.5 s. Not
    ``spin_until_future_complete(node.finished)``: that adds a
    done-callback to the future on every iteration, which grew the process
    by about 120 KB/s at 500 Hz."""
    import rclpy

    next_collect = time.monotonic() + COLLECT_PERIOD_S
    while rclpy.ok(context=context) and not node.finished.done():
        executor.spin_once(timeout_sec=0.1)
        if collect is not None and time.monotonic() >= next_collect:
            next_collect += COLLECT_PERIOD_S
            collect()


COLLECT_PERIOD_S = 0.5
"""Period of the young-generation garbage collections in ``sim_legs``
(automatic collection is off: :class:`gough_dk_ros.realtime.CollectorPolicy`)."""


def main(args: Sequence[str] | None = None) -> int:
    """Run ``sim_legs`` until shut down (SIGINT, SIGTERM) or ``duration_s``.
    Exit status 0, or 2 on a bad parameter (the reason on stderr). The
    executor is spun with ``spin_once`` (``spin_until_future_complete``
    adds a done-callback on every iteration: memory would grow)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from ..errors import GoughDKError

    rclpy.init(args=args)
    node = None
    collector = CollectorPolicy()
    try:
        # before the node, whose publisher thread starts with it: the full collection that start()
        # does first would hold the interpreter for tens of ms, a gap in the samples
        collector.start()  # then no automatic collection pauses the publisher (gough_dk_ros.realtime)
        node = __getattr__("SimLegsNode")()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spin_until_finished(executor, node, collect=collector.collect_young)
    except GoughDKError as exc:
        print(f"sim_legs: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # a signal shut the context down while a tick was publishing
    finally:
        if node is not None:
            # stderr, not the node's logger: after a signal its /rosout publisher is gone
            print(lateness_summary(node), file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
