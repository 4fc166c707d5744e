"""``gough_dk``: the ROS 2 node (executable ``dk_node``).

A thin shell: ``__init__`` declares the parameters and wires publishers,
subscriptions, timers and the service; every callback is *adapter ->
tracker -> adapters -> publish*. The per-sample logic is
:class:`gough_dk_ros.tracker.Tracker` (shared with the offline replay),
every message conversion is in :mod:`msg_adapters`, and the real-time
settings, the garbage collector and the loop's stall monitor are in
:mod:`gough_dk_ros.realtime`.

Topics (relative names, remap as usual)
---------------------------------------
- sub ``legs`` (``sensor_msgs/JointState``, sensor-data QoS, taken as
  serialized bytes and read by :class:`msg_adapters.JointStateReader`) in
  ``input_mode: joint_state``; or the six ``per_leg_topics``
  (``sensor_msgs/JointState`` or ``std_msgs/Float64``, sensor-data QoS),
  synchronised by stamp within ``sync_tolerance_s``.
- sub ``leg_errors`` (``std_msgs/Float64MultiArray``, 6 half-widths, m;
  RELIABLE, VOLATILE, depth 10): replaces the half-widths applied from the
  next sample on. An invalid message latches the stop (the accuracy is
  unknown).
- pub ``pose`` (``geometry_msgs/PoseStamped``, written as serialized bytes
  by :class:`msg_adapters.PoseWriter`): only on a certified current pose,
  stamped with the measurement time, in ``frame_id``.
- pub ``pose_with_bounds`` (``geometry_msgs/PoseWithCovarianceStamped``):
  the same pose; the covariance diagonal holds the squared certified
  half-widths (bounds, not probabilities: :func:`msg_adapters.bounds_covariance`).
- pub ``stop`` (``std_msgs/Bool``, RELIABLE + TRANSIENT_LOCAL, depth 1):
  true while no certified pose is current (beyond the grace time): a hard
  stop until ``~/reset``, a soft one until the tracker recovers by itself
  (:mod:`gough_dk_ros.tracker`); published on every change and every
  ``diagnostics_period_s``.
- pub ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``) every
  ``diagnostics_period_s``: status ``"gough_dk: tracker"``.
- pub ``enclosure_marker`` (``visualization_msgs/Marker``): a CUBE of the
  position bounds, at most every ``marker_period_s``; deleted when the
  stop is published.
- service ``~/reset`` (``std_srvs/Trigger``): relocalise on the last valid
  sample (``solve_all`` with the filters, or around ``initial_pose`` when
  set); resumes only on a unique relocalisation, and answers the reason.

Start-up follows the reset rule on the first valid sample. A 10 ms timer
publishes the stop when the grace time runs out with no sample
(:meth:`Tracker.check_stale`); it is also the loop's heartbeat, by which the
node tells a stall of its own process from a gap in its input.

``child_frame_id`` names the platform frame: it is the marker namespace and
the diagnostics' ``hardware_id`` suffix (no TF is broadcast; the wheels have
no tf2_ros).
"""

from __future__ import annotations

import functools
import math
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import rclpy
import rclpy.exceptions
import rclpy.logging
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
import rclpy.executors
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import Bool, Float64, Float64MultiArray
from std_srvs.srv import Trigger

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker

import msg_adapters as ad

from .. import native
from ..errors import GoughDKError, InputError
from ..kinematics import Pose, make_pose
from ..robot import Robot, default_robot, load_robot
from ..solver import DKSolver
from ..realtime import CollectorPolicy, LoopMonitor, RealtimeRequest, RealtimeStatus, apply_realtime
from ..tracker import Measurement, SampleOutcome, StopReason, Tracker, TrackerConfig, leg_speed_bounds

__all__ = [
    "DKNode", "ParameterError", "NODE_NAME", "INPUT_MODES", "STOP_QOS", "STALE_CHECK_PERIOD_S", "main", "make_executor", "spin",
]

NODE_NAME = "gough_dk"
INPUT_MODES = ("joint_state", "per_leg_joint_state", "per_leg_float64")
STALE_CHECK_PERIOD_S = 0.01
"""Period of the grace-time check (:meth:`Tracker.check_stale`): with no
sample at all, the stop is published at most 10 ms after
``max_uncertified_s``. It is also the loop's heartbeat: a longer silence
between callbacks is a stall of the process (:class:`LoopMonitor`)."""

STOP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Latched stop: a subscriber created after the publish still receives it."""

# The ``legs`` subscription keeps only the newest sample by default
# (``legs_queue_depth`` = 1, best effort). When certifying takes longer than a
# sample period, the node then always solves the latest reading instead of a
# growing backlog: the ball is built from the stamps, so a skipped sample costs
# nothing in rigour, while a backlog would grow ``dt``, the ball, and the solve
# time, until the budget runs out. Skipped samples show up as the gap between
# published and processed counts.

ERRORS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

_TRACKER_FIELDS = (
    "max_linear_velocity",
    "max_angular_velocity",
    "linear_margin",
    "angular_margin",
    "time_budget_s",
    "max_uncertified_s",
    "auto_recover",
    "recovery_radius_m",
    "above_base",
    "joint_limits",
    "relocalise_budget_s",
    "max_future_s",
    "initial_pose_linear_radius",
    "initial_pose_angular_radius",
)


class ParameterError(GoughDKError, ValueError):
    """A parameter value the node cannot run with; the message names it."""


# --------------------------------------------------------------------------- #
# Parameters: declarations and validation (plain functions, no state)
# --------------------------------------------------------------------------- #
def _range(lo: float, hi: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]


@dataclass(frozen=True)
class _Decl:
    default: Any
    description: str
    read_only: bool = False
    fp_range: tuple[float, float] | None = None
    constraints: str = ""
    # An optional list ([] = unset) is dynamically typed: rclpy infers an
    # empty list's type as a byte array, and a parameter declared with a type
    # but no value makes the GetParameters service answer nothing at all, so
    # that `ros2 param dump` prints `ros__parameters: {}`. Its type is
    # checked here instead (parse_numbers).
    dynamic: bool = False


PARAMETERS: dict[str, _Decl] = {
    "robot_file": _Decl("", "Robot YAML file (gough_dk_ros robot format); '' = the embedded default robot.", True),
    "sensor_error": _Decl(
        [],
        "Half-width of each leg reading's error [m]: 6 doubles (or 1 for all legs); empty = the robot file's. "
        "The leg_errors topic replaces it at run time.",
        constraints="a list of 0, 1 or 6 doubles, finite, >= 0",
        dynamic=True,
    ),
    "leg_names": _Decl(list(ad.DEFAULT_LEG_NAMES), "Joint name of each leg in robot order (JointState.name matching).", True),
    "input_mode": _Decl("joint_state", "Input shape: joint_state | per_leg_joint_state | per_leg_float64.", True,
                        constraints="one of " + ", ".join(INPUT_MODES)),
    "per_leg_topics": _Decl([f"{n}/joint_states" for n in ad.DEFAULT_LEG_NAMES],
                            "The six per-leg topics, robot order (per_leg_* input modes).", True),
    "legs_queue_depth": _Decl(
        1,
        "Queue depth of the legs subscription (best effort). 1 = always solve the newest sample: when a solve "
        "takes longer than a sample period, samples are skipped instead of queued (the ball comes from the "
        "stamps, so skipping is sound). Larger = process every sample of short bursts.",
        True,
        constraints="integer in [1, 100]",
    ),
    "sync_tolerance_s": _Decl(0.001, "Largest stamp spread [s] of six per-leg readings forming one sample.", True, (1e-6, 1.0)),
    "max_linear_velocity": _Decl(0.5, "Fastest platform translation [m/s]: sets the tracking ball.", False, (1e-6, 100.0)),
    "max_angular_velocity": _Decl(1.0, "Fastest platform rotation [rad/s]: sets the tracking ball.", False, (1e-6, 100.0)),
    "linear_margin": _Decl(1e-3, "Added to the ball radius [m]: stamp jitter, model and sensor effects.", False, (0.0, 1.0)),
    "angular_margin": _Decl(2e-3, "Added to the angular radius [rad].", False, (0.0, math.pi)),
    "initial_pose": _Decl(
        [],
        "Start/reset pose x y z qx qy qz qw [m, quaternion]: relocalise in a 5 mm / 0.05 rad ball around it; "
        "empty = solve_all with the filters.",
        constraints="empty, or a list of 7 finite doubles, quaternion not zero",
        dynamic=True,
    ),
    "time_budget_s": _Decl(
        0.004, "Per-sample certify budget [s]; a sample not decided in time is dropped (a soft cause).", False, (1e-5, 10.0)),
    "max_uncertified_s": _Decl(
        0.02,
        "Grace time [s]: the stop is published when no sample has been certified for this long (missed deadlines, "
        "input gaps, dropped samples); the node's own stalls do not count. 0 = the first soft cause stops.",
        False, (0.0, 10.0)),
    "auto_recover": _Decl(
        True,
        "After a soft stop (time alone: deadlines, input gaps, dropped samples) come back by itself with a proof; "
        "false = every stop latches until ~/reset."),
    "recovery_radius_m": _Decl(
        0.1,
        "Largest linear radius [m] of the ball in which a soft stop is recovered by certify (the velocity bounds times "
        "the elapsed time); beyond it, by solve_all with the filters.",
        False, (1e-6, 10.0)),
    "max_future_s": _Decl(0.1, "A stamp further ahead of the node's clock [s] is invalid input (stop).", False, (1e-6, 60.0)),
    "relocalise_budget_s": _Decl(10.0, "Budget of a relocalisation (start-up, ~/reset) [s].", False, (1e-3, 600.0)),
    "initial_pose_linear_radius": _Decl(
        0.005,
        "Linear radius [m] of the ball around initial_pose in which a relocalisation proves one pose; under uncertain "
        "geometry it must hold the solution region too.", False, (1e-6, 1.0)),
    "initial_pose_angular_radius": _Decl(
        0.05, "Angular radius [rad] of the same ball.", False, (1e-6, 3.141592653589793)),
    "frame_id": _Decl("base", "Frame of the published poses and marker (the base frame).", True),
    "child_frame_id": _Decl("platform", "Name of the platform frame (marker namespace, diagnostics).", True),
    "above_base": _Decl(True, "Relocalisation keeps only poses with the platform above the base."),
    "joint_limits": _Decl(True, "Relocalisation keeps only poses within the base joint limits (if the robot has them)."),
    "diagnostics_period_s": _Decl(0.5, "Period of /diagnostics and of the periodic stop republish [s].", True, (0.01, 60.0)),
    "publish_pose": _Decl(True, "Publish pose (PoseStamped) on each certified sample (about 30 us of CPU each)."),
    "publish_pose_with_bounds": _Decl(True, "Publish pose_with_bounds (the certified bounds as covariance) on each certified sample."),
    "publish_marker": _Decl(True, "Publish enclosure_marker (an RViz cube of the position bounds)."),
    "marker_period_s": _Decl(
        0.1, "Least time [s] between two enclosure_marker messages (a display needs no more than 10 Hz); "
        "0 = on every unique verdict.", True, (0.0, 60.0)),
    "rt_priority": _Decl(
        0, "SCHED_FIFO priority (1..99) of every thread of the node, set at start; 0 = the normal scheduler. "
        "Needs rtprio in /etc/security/limits.conf or CAP_SYS_NICE; refused: a warning, and the node runs on.", True,
        constraints="integer in [0, 99]"),
    "cpu_affinity": _Decl(
        [], "CPUs the node may run on, set at start; empty = all.", True,
        constraints="a list of distinct CPU numbers", dynamic=True),
    "lock_memory": _Decl(
        False, "mlockall(MCL_CURRENT | MCL_FUTURE) at start: no page fault in the loop. Needs memlock in "
        "/etc/security/limits.conf or CAP_IPC_LOCK; refused: a warning, and the node runs on.", True),
}


def _descriptor(name: str, d: _Decl) -> ParameterDescriptor:
    desc = ParameterDescriptor(
        description=d.description, read_only=d.read_only, additional_constraints=d.constraints, dynamic_typing=d.dynamic
    )
    if d.fp_range is not None:
        desc.floating_point_range = _range(*d.fp_range)
        if not d.constraints:
            desc.additional_constraints = f"[{d.fp_range[0]:g}, {d.fp_range[1]:g}]"
    return desc


def parse_numbers(value, name: str) -> list[float]:
    """A list parameter as floats (None or empty: []); ParameterError naming
    ``name`` for anything else (a dynamically typed parameter can be set to
    any type)."""
    if value is None:
        return []
    if isinstance(value, (str, bytes, bool, int, float)):
        raise ParameterError(f"{name}: expected a list of doubles, got {value!r}")
    v = list(value)
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise ParameterError(f"{name}: expected a list of doubles, got {v!r}")
    return [float(x) for x in v]


def parse_initial_pose(value) -> Pose | None:
    """``initial_pose``: empty -> None, else 7 numbers x y z qx qy qz qw."""
    v = parse_numbers(value, "initial_pose")
    if not v:
        return None
    if len(v) != 7:
        raise ParameterError(f"initial_pose: expected 7 numbers (x y z qx qy qz qw) or empty, got {len(v)}")
    try:
        return make_pose(v[:3], v[3:])
    except InputError as exc:
        raise ParameterError(f"initial_pose: {exc}") from None


def parse_sensor_error(value, robot: Robot) -> np.ndarray:
    """``sensor_error``: empty -> the robot's; 1 value -> every leg; 6 values."""
    v = parse_numbers(value, "sensor_error")
    if not v:
        e = np.array(robot.sensor_error, dtype=float)
        e.setflags(write=False)  # each Measurement shares it
        return e
    if len(v) not in (1, 6):
        raise ParameterError(f"sensor_error: expected 6 half-widths (or 1, or empty), got {len(v)}")
    e = np.broadcast_to(np.asarray(v, dtype=float), (6,)).copy()
    if not (np.isfinite(e).all() and (e >= 0).all()):
        raise ParameterError(f"sensor_error: half-widths must be finite and >= 0, got {v}")
    e.setflags(write=False)  # each Measurement shares it
    return e


def tracker_config(get: Callable[[str], Any]) -> TrackerConfig:
    """The :class:`TrackerConfig` of the parameters read through ``get``."""
    try:
        return TrackerConfig(**{f: get(f) for f in _TRACKER_FIELDS})
    except InputError as exc:
        raise ParameterError(str(exc)) from None


def load_robot_param(path: str) -> Robot:
    try:
        return load_robot(path) if path else default_robot()
    except GoughDKError as exc:
        raise ParameterError(f"robot_file {path!r}: {exc}") from None


def realtime_request(get: Callable[[str], Any]) -> RealtimeRequest:
    """The :class:`RealtimeRequest` of ``rt_priority``, ``cpu_affinity`` and
    ``lock_memory``; ParameterError naming the parameter."""
    try:
        return RealtimeRequest.of(get("rt_priority"), get("cpu_affinity"), get("lock_memory"))
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


# --------------------------------------------------------------------------- #
# The node
# --------------------------------------------------------------------------- #
def _when_active(callback):
    """A callback of the node's that does nothing while the node is not
    active (a managed node before ``activate`` or after ``deactivate``)."""

    @functools.wraps(callback)
    def wrapper(self, *args):
        if self._active:
            return callback(self, *args)
        return None

    return wrapper


class _Core:
    """What the plain node (:class:`DKNode`) and the managed one
    (:class:`~gough_dk_ros.ros.managed.ManagedDKNode`) share: the parameters
    (:meth:`_declare`), the tracker with its topics, timers and service
    (:meth:`_build`, :meth:`_teardown`), and every callback."""

    _active = True
    _built: list | tuple = ()  # (kind, entity) pairs, in the order _build made them

    def _publisher(self, msg_type, topic: str, qos):
        return self.create_publisher(msg_type, topic, qos)

    def _declare(self) -> None:
        for name, d in PARAMETERS.items():
            try:
                self.declare_parameter(name, d.default, _descriptor(name, d))
            except (rclpy.exceptions.ParameterException, TypeError, ValueError) as exc:
                raise ParameterError(f"{name}: {exc}") from None

    def _teardown(self) -> None:
        """Destroy what :meth:`_build` made (a managed node's cleanup)."""
        for kind, entity in reversed(self._built):
            {"sub": self.destroy_subscription, "timer": self.destroy_timer, "service": self.destroy_service,
             "pub": self._destroy_publisher, "on_set": self.remove_on_set_parameters_callback,
             "post_set": self.remove_post_set_parameters_callback}[kind](entity)
        self._built = []

    def _destroy_publisher(self, pub) -> None:
        self.destroy_publisher(pub)

    def _build(self) -> None:
        """The robot, the tracker, the publishers, subscriptions, timers, the
        reset service and the parameter callbacks, from the parameters."""
        built = self._built = []
        get = self._param
        self.robot = load_robot_param(get("robot_file"))
        try:
            self.leg_names = ad.check_leg_names(get("leg_names"))
        except ad.AdapterError as exc:
            raise ParameterError(str(exc)) from None
        self.input_mode = get("input_mode")
        if self.input_mode not in INPUT_MODES:
            raise ParameterError(f"input_mode: {self.input_mode!r} is not one of {', '.join(INPUT_MODES)}")
        topics = list(get("per_leg_topics"))
        if self.input_mode != "joint_state" and (len(topics) != 6 or len(set(topics)) != 6 or "" in topics):
            raise ParameterError(f"per_leg_topics: expected 6 distinct topic names, got {topics}")
        self.frame_id, self.child_frame_id = get("frame_id"), get("child_frame_id")
        for name in ("frame_id", "child_frame_id"):
            if not get(name):
                raise ParameterError(f"{name}: must not be empty (RViz and TF consumers need a frame)")
            if "\x00" in get(name):
                raise ParameterError(f"{name}: must not hold a NUL character")
        self.errors = parse_sensor_error(get("sensor_error"), self.robot)
        self.initial_pose = parse_initial_pose(get("initial_pose"))
        self.publish_pose = bool(get("publish_pose"))
        self.publish_pose_with_bounds = bool(get("publish_pose_with_bounds"))
        self.publish_marker = bool(get("publish_marker"))
        self.marker_period_ns = round(get("marker_period_s") * 1e9)
        self.realtime = realtime_request(get)
        self.realtime_status: RealtimeStatus | None = None  # set by apply_realtime(), from main()
        self.collector: CollectorPolicy | None = None  # set by main()
        self.tracker = Tracker(DKSolver(self.robot), tracker_config(get))
        self.loop = LoopMonitor(STALE_CHECK_PERIOD_S)
        self._stop_published: bool | None = None
        self._latched_logged = False  # a latched stop was logged
        self._t_ns = 0  # the clock when the present callback began (_enter)
        self._last_tick = time.monotonic()  # the last grace-time check's tick
        self._deferred = False  # that check was put off (a late tick)
        self._marker_ns = 0  # stamp of the last marker published
        self._last_sample_mono = time.monotonic()

        self._msg_marker = Marker()
        self._writer = ad.PoseWriter(self.frame_id)

        def made(kind, entity):
            built.append((kind, entity))
            return entity

        def pub(msg_type, topic, qos):
            return made("pub", self._publisher(msg_type, topic, qos))

        self.pub_pose = pub(PoseStamped, "pose", 10)
        self.pub_bounds = pub(PoseWithCovarianceStamped, "pose_with_bounds", 10)
        self.pub_stop = pub(Bool, "stop", STOP_QOS)
        self.pub_diag = pub(DiagnosticArray, "/diagnostics", 10)
        self.pub_marker = pub(Marker, "enclosure_marker", 10)

        self.sync: ad.LegSynchroniser | None = None
        if self.input_mode == "joint_state":
            depth = get("legs_queue_depth")
            if not (isinstance(depth, int) and 1 <= depth <= 100):
                raise ParameterError(f"legs_queue_depth: expected an integer in [1, 100], got {depth!r}")
            qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
            self._reader = ad.JointStateReader(self.leg_names)
            # serialized: the readings are read from the bytes, no Python message is built
            made("sub", self.create_subscription(JointState, "legs", self._on_legs, qos, raw=True))
        else:
            self.sync = ad.LegSynchroniser(get("sync_tolerance_s"))
            cls, cb = (JointState, self._on_leg_joint_state) if self.input_mode == "per_leg_joint_state" else (Float64, self._on_leg_float64)
            for i, topic in enumerate(topics):
                made("sub", self.create_subscription(cls, topic, lambda msg, i=i: cb(i, msg), qos_profile_sensor_data))
        made("sub", self.create_subscription(Float64MultiArray, "leg_errors", self._on_leg_errors, ERRORS_QOS))
        made("service", self.create_service(Trigger, "~/reset", self._on_reset))
        made("timer", self.create_timer(STALE_CHECK_PERIOD_S, self._on_stale_timer))
        made("timer", self.create_timer(get("diagnostics_period_s"), self._on_diagnostics_timer))
        self.add_on_set_parameters_callback(self._check_parameters)
        made("on_set", self._check_parameters)  # removed by the callback itself
        self.add_post_set_parameters_callback(self._apply_parameters)
        made("post_set", self._apply_parameters)

    def _start(self) -> None:
        """Certify from the next sample on: stop until it localises."""
        self._publish_stop(True)
        how = "around initial_pose" if self.initial_pose is not None else "by solve_all"
        self.get_logger().info(
            f"robot {self.robot.name!r}, input {self.input_mode}; stopped until the first valid sample localises {how}"
        )

    def apply_realtime(self) -> RealtimeStatus:
        """Apply ``rt_priority``, ``cpu_affinity`` and ``lock_memory`` to
        every thread of the process (call it once the middleware's threads
        exist), with a log line each; a refusal is a warning, never an
        error."""
        log = self.get_logger()
        self.realtime_status = apply_realtime(self.realtime, log.info, log.warning)
        return self.realtime_status

    # -- helpers ------------------------------------------------------------------
    def _param(self, name: str):
        return self.get_parameter_or(name, Parameter(name, value=None)).value

    def _now_ns(self) -> int:
        clock = self.get_clock()
        # ROS time is the system time unless simulated time is active
        return clock.now().nanoseconds if clock.ros_time_is_active else time.time_ns()

    def _enter(self) -> float:
        """Start of a callback: the clock is read once (``self._t_ns``, the
        receive time of what the callback handles: a freeze in the middle
        of the callback does not age it), and a stall of the process since
        the last callback (:class:`LoopMonitor`) is not held against the
        tracker's grace time. Returns the stall (s)."""
        self._t_ns = self._now_ns()
        stall = self.loop.enter()
        if stall:
            self.tracker.excuse_stall(stall, self._t_ns)
        return stall

    def _publish_stop(self, stop: bool) -> None:
        self.pub_stop.publish(ad.stop_msg(stop))
        self._stop_published = stop

    def _publish(self, o: SampleOutcome) -> None:
        """Adapters out: pose and bounds of a certified current pose (as
        serialized bytes); the marker at most every ``marker_period_s``;
        the stop on change."""
        if o.pose is not None:
            if self.publish_pose:
                self.pub_pose.publish(self._writer.pose_stamped(o.result, o.stamp_ns))
            if self.publish_pose_with_bounds:
                self.pub_bounds.publish(self._writer.pose_with_bounds(o.result, o.stamp_ns))
            if self.publish_marker and o.stamp_ns - self._marker_ns >= self.marker_period_ns:
                self._marker_ns = o.stamp_ns
                self.pub_marker.publish(
                    ad.enclosure_marker(o.result, o.stamp_ns, self.frame_id, self.child_frame_id, self._msg_marker)
                )
        if o.stop != self._stop_published:
            self._publish_stop(o.stop)
            if o.stop:
                self._marker_ns = 0
                self.pub_marker.publish(ad.delete_marker(o.stamp_ns, self.frame_id, self.child_frame_id))
                kind = "latched until ~/reset" if o.latched else "recovers by itself"
                self.get_logger().warning(f"STOP ({o.stop_reason.value}, {kind}): {o.message}")
            else:
                self.get_logger().info(f"tracking: {o.message}")
        elif o.stop and o.latched and not self._latched_logged:  # a soft stop that turned hard
            self.get_logger().warning(f"STOP ({o.stop_reason.value}) now latched until ~/reset: {o.message}")
        self._latched_logged = o.stop and o.latched

    def _step(self, m: Measurement) -> None:
        self._last_sample_mono = time.monotonic()
        self._publish(self.tracker.step(m, self.initial_pose, now_ns=self._t_ns))

    def _reject(self, exc: ad.AdapterError, reason: StopReason = StopReason.INVALID_INPUT) -> None:
        self._publish(self.tracker.reject(exc.stamp_ns, str(exc), reason, now_ns=self._t_ns))

    # -- inputs -------------------------------------------------------------------
    @_when_active
    def _on_legs(self, raw: bytes) -> None:
        self._enter()
        try:
            try:
                stamp, lengths = self._reader.read(raw)
            except ad.AdapterError as exc:
                return self._reject(exc)
            self._step(Measurement(lengths, self.errors, stamp))
        finally:
            self.loop.leave(sample=True)

    @_when_active
    def _on_leg_joint_state(self, leg: int, msg: JointState) -> None:
        self._enter()
        try:
            try:
                value, stamp = ad.per_leg_joint_state(msg, self.leg_names[leg])
            except ad.AdapterError as exc:
                return self._reject(exc)
            self._on_reading(leg, value, stamp)
        finally:
            self.loop.leave()

    @_when_active
    def _on_leg_float64(self, leg: int, msg: Float64) -> None:
        self._enter()
        try:
            try:
                value, stamp = ad.float64_reading(msg, self._t_ns)
            except ad.AdapterError as exc:
                return self._reject(exc)
            self._on_reading(leg, value, stamp)
        finally:
            self.loop.leave()

    def _on_reading(self, leg: int, value: float, stamp_ns: int) -> None:
        s = self.sync.add(leg, value, stamp_ns)
        if s is None:
            return
        speeds = leg_speed_bounds(self.robot, self.tracker.config)
        self._step(Measurement(s.lengths, ad.skew_inflated_errors(self.errors, s.skew_s, speeds), s.stamp_ns))

    @_when_active
    def _on_leg_errors(self, msg: Float64MultiArray) -> None:
        self._enter()
        try:
            self.errors = ad.errors_from_multiarray(msg)
        except ad.AdapterError as exc:
            self._reject(exc, StopReason.INVALID_ERRORS)  # unknown accuracy: a hard stop; the previous half-widths stay
        finally:
            self.loop.leave()

    # -- timers and service -----------------------------------------------------------
    @_when_active
    def _on_stale_timer(self) -> None:
        busy = self.loop.last_callback_s  # the callback before this one
        self._enter()
        try:
            now = time.monotonic()
            late = now - self._last_tick - STALE_CHECK_PERIOD_S
            self._last_tick = now
            if (late > TICK_SLACK_S or busy > TICK_SLACK_S) and not self._deferred:
                # this tick is late, or comes right after a long callback (a relocalisation, a
                # search): samples may be waiting behind it; judge at the next tick (never two in a row)
                self._deferred = True
                return
            self._deferred = False
            o = self.tracker.check_stale(self._t_ns)
            if o is not None:
                self._publish(o)
        finally:
            self.loop.leave()

    @_when_active
    def _on_diagnostics_timer(self) -> None:
        self._enter()
        try:
            self._collect()
            extra: dict[str, object] = {
                "fast_path": native.status(),
                "input_mode": self.input_mode,
                "robot": self.robot.name,
                "relocalisation": "initial_pose" if self.initial_pose is not None else "solve_all",
                **self.loop.as_dict(),
                **(self.realtime_status.as_dict() if self.realtime_status is not None else {}),
                **(self.collector.as_dict() if self.collector is not None else {}),
            }
            if self.sync is not None:
                st = self.sync.stats
                extra.update(sync_matched=st.matched, sync_unmatched=st.unmatched, sync_unmatched_by_leg=st.unmatched_by_leg)
            self.pub_diag.publish(
                ad.diagnostics(self.tracker.stats, self.get_name(), self._now_ns(), f"{self.robot.name}/{self.child_frame_id}", extra)
            )
            self._publish_stop(self.tracker.stopped)
        finally:
            self.loop.leave()

    def _collect(self) -> None:
        """The garbage collector's turn, between two samples: the young
        generations (tens of microseconds), or everything once no sample
        has come for :data:`IDLE_COLLECT_S`."""
        if self.collector is None:
            return
        if time.monotonic() - self._last_sample_mono > IDLE_COLLECT_S:
            self.collector.collect_idle()
        else:
            self.collector.collect_young()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self._active:
            response.success, response.message = False, "the node is not active (lifecycle state): activate it first"
            return response
        self._enter()
        try:
            # with the clock: resumes only on a current sample (stale input otherwise)
            o = self.tracker.localise(None, self.initial_pose, self._t_ns)
            self._publish(o)
            response.success, response.message = (not o.stop), o.message
            self.get_logger().info(f"~/reset: {'resumed' if response.success else 'refused'}: {o.message}")
            return response
        finally:
            self.loop.leave()

    # -- parameters ------------------------------------------------------------------
    def _candidate(self, params: list[Parameter]) -> Callable[[str], Any]:
        new = {p.name: p.value for p in params}
        return lambda n: new[n] if n in new else self._param(n)

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse a change the node cannot run with (ranges are checked by
        rclpy from the descriptors; this checks the rest)."""
        get = self._candidate(params)
        try:
            tracker_config(get)
            parse_initial_pose(get("initial_pose"))
            parse_sensor_error(get("sensor_error"), self.robot)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        get = self._param
        if names & set(_TRACKER_FIELDS):
            self.tracker.config = tracker_config(get)
        if "initial_pose" in names:
            self.initial_pose = parse_initial_pose(get("initial_pose"))
        if "sensor_error" in names:
            self.errors = parse_sensor_error(get("sensor_error"), self.robot)
        self.publish_pose = bool(get("publish_pose"))
        self.publish_pose_with_bounds = bool(get("publish_pose_with_bounds"))
        self.publish_marker = bool(get("publish_marker"))


class DKNode(_Core, Node):
    """The ``gough_dk`` node. Keyword arguments go to ``rclpy.node.Node``
    (``context``, ``parameter_overrides``, ...). It certifies from
    construction on; :class:`~gough_dk_ros.ros.managed.ManagedDKNode` is
    the same node with a lifecycle.

    Raises
    ------
    ParameterError
        at construction, on a parameter it cannot run with (the message
        names the parameter).
    """

    def __init__(self, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        try:
            self._declare()
            self._build()
            self._start()
        except BaseException:
            self.destroy_node()
            raise


TICK_SLACK_S = 0.002
"""A grace-time check more than this late (s), or right after a callback
longer than this, is put off to the next tick: the process was not running
on time (frozen, starved) or was busy, so samples may be waiting behind the
tick."""

IDLE_COLLECT_S = 1.0
"""No sample for this long [s]: the diagnostics timer runs a full garbage
collection (otherwise only the young generations)."""


def make_executor(context=None):
    """``rclpy.experimental.EventsExecutor`` where the wheels have it (about
    half the CPU per received message), else ``SingleThreadedExecutor``,
    with a log line saying which."""
    log = rclpy.logging.get_logger(NODE_NAME)
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError as exc:
        log.info(f"EventsExecutor unavailable ({exc}); using SingleThreadedExecutor")
        return rclpy.executors.SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def spin(executor, context=None, stop: threading.Event | None = None) -> None:
    """Spin until the context shuts down or ``stop`` is set (checked at least
    every 0.1 s). A callback's exception propagates (to :func:`main`, which
    stops the node).

    EventsExecutor: ``spin_until_future_complete`` on a future that never
    completes, with a 0.1 s timeout, in a loop. It dispatches every event in
    C++ (one ``spin_once`` per event costs more than the sample's work); the
    timeout lets signals through (without one it blocks them). Each call
    adds a done-callback to the future: :class:`_NeverDone` keeps none, so
    memory stays flat, and it is made once, at import (a future built while
    a signal arrives is left half-made). SingleThreadedExecutor:
    ``spin_once`` in a loop (its ``spin_until_future_complete`` adds a
    done-callback on every iteration: rclpy #1371, memory grows).
    """
    ok = rclpy.ok
    stop = stop if stop is not None else threading.Event()
    if isinstance(executor, rclpy.executors.Executor):
        while ok(context=context) and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        return
    while ok(context=context) and not stop.is_set():
        executor.spin_until_future_complete(_NEVER_DONE, timeout_sec=0.1)


class _NeverDone(Future):
    """A future that never completes, so needs no done-callbacks: it keeps
    none (see :func:`spin`)."""

    def add_done_callback(self, callback) -> None:
        pass


_NEVER_DONE = _NeverDone()  # made at import: a signal cannot interrupt its construction


def init_with_stop_flag(args=None) -> threading.Event:
    """``rclpy.init`` without rclpy's signal handlers, and a flag that SIGINT
    and SIGTERM set (see :func:`main`)."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stopping = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.set())
    return stopping


def main(args=None) -> int:
    """Init, spin, clean shutdown on SIGINT/SIGTERM. Exit status 2 when a
    parameter is invalid (the reason is logged); 1 when a callback raised
    (logged with its traceback; the stop is published first, so no
    consumer keeps a stale "go").

    SIGINT and SIGTERM set a flag that :func:`spin` checks between its
    0.1 s waits; the node then stops in order (executor, node, context).
    rclpy's own handlers would shut the context down under a spinning
    EventsExecutor, which now and then crashes it on the way out.
    """
    stopping = init_with_stop_flag(args)
    node = executor = None
    status = 0
    try:
        try:
            executor = make_executor()
            node = DKNode()
            executor.add_node(node)
            node.apply_realtime()
            node.collector = CollectorPolicy()
            node.collector.start()  # no automatic collection inside a sample (gough_dk_ros.realtime)
            spin(executor, stop=stopping)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except _rclpy.RCLError:
            # rclpy race: a signal shuts the context down between the executor's
            # ok() check and its next wait set; that is a shutdown, not an error
            if rclpy.ok():
                raise
        except ParameterError as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f"invalid parameter: {exc}")
            status = 2
        except Exception:
            rclpy.logging.get_logger(NODE_NAME).fatal(f"a callback raised; stopping the node:\n{traceback.format_exc()}")
            status = 1
            if node is not None:
                try:
                    node._publish_stop(True)
                except Exception:  # the context may be gone already
                    pass
    except KeyboardInterrupt:  # rclpy's handler raises it after shutting down: it may land in a handler above
        pass
    finally:
        _tear_down(executor, node)
    return status


def _tear_down(executor, node) -> None:
    """Executor first, then the node, then the context. An EventsExecutor
    destroyed at interpreter exit with the node's callbacks still
    registered aborts the process ("Destroying callback manager with
    callbacks remaining"), so it is shut down and released here."""
    for step in (
        lambda: executor.remove_node(node) if executor is not None and node is not None else None,
        lambda: executor.shutdown() if executor is not None else None,
        lambda: node.destroy_node() if node is not None else None,
    ):
        try:
            step()
        except BaseException:  # the context may be gone already
            pass
    try:
        rclpy.try_shutdown()
    except BaseException:
        pass


if __name__ == "__main__":
    sys.exit(main())
