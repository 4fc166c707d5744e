"""Simulated leg sensors: the trajectory, noise and fault generator behind
the ``sim_legs`` node (:mod:`gough_dk_ros.ros.sim_legs`) and the simulated bags.

The generator (:class:`LegSimulator`) is plain Python and numpy: it turns a
time into a :class:`Sample` (stamp, the six noisy leg readings, the true
pose), so tests, ``scripts/demo``, ``scripts/bench_ros.py`` and the bag
helpers use it without DDS; this module never imports ``rclpy``
(:func:`sample_messages` imports only the message packages, when called).

Trajectories (:class:`TrajectoryKind`) all start at the centre pose at
``t = 0`` and stay within ``amplitude_m`` of it in each coordinate and
within ``amplitude_rad`` of its orientation (rotation angle), except the
circle, whose radius ramps in over the first period:

==========  ===============================================================
circle      the origin on a horizontal circle of radius ``amplitude_m``
            (radius ramped in smoothly over the first period), the
            platform tilted by ``amplitude_rad`` towards the motion
lissajous   ``(sin wt, sin 2wt, 0.5 sin 3wt) * amplitude_m``, rotation
            vector ``(sin 2wt, sin wt, 0.5 sin 3wt) * amplitude_rad / 2``
random      a smooth random path: per coordinate, four sinusoids with
            random frequencies in [0.5, 2] / period and random phases,
            seeded by ``seed``
file        poses read from a CSV or YAML file (:func:`load_pose_file`),
            linear interpolation of the position and slerp of the
            orientation between rows; held at the first and last rows
==========  ===============================================================

With ``w = 2 pi / period_s``. The defaults (±1 cm, ±3°, 4 s around the home
pose of the default robot) keep every leg within ``[0.50, 0.54]`` m, well
inside the default leg range ``[0.45, 0.60]`` m.

Readings are ``inverse_kinematics(truth) + u * sensor_error * noise_scale``
with ``u`` uniform in ``[-1, 1)`` per leg, so with ``noise_scale <= 1`` the
truth always lies in the error box the tracker is given. Faults
(:class:`FaultConfig`) change the readings or the truth on purpose; each
:class:`Sample` says which faults touched it.
"""

from __future__ import annotations

import csv
import enum
import functools
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Iterator, NamedTuple, Sequence

import numpy as np

from .. import yaml12
from ..errors import InputError
from ..kinematics import Pose, inverse_kinematics, make_pose
from ..robot import Robot, default_robot

__all__ = [
    "HOME_POSE",
    "DEFAULT_LEG_NAMES",
    "Fault",
    "FaultConfig",
    "LegSimulator",
    "Sample",
    "SimConfig",
    "TrajectoryConfig",
    "TrajectoryKind",
    "load_pose_file",
    "sample_messages",
]

HOME_POSE = make_pose([0.0, 0.0, 0.512414], [0.0, 0.0, 0.0, 1.0])
"""Home pose of the default robot (``data/default_robot.yaml``): every leg 0.52 m."""

DEFAULT_LEG_NAMES: tuple[str, ...] = tuple(f"leg{i}" for i in range(1, 7))
"""Joint names of the published JointState, in the robot's leg order."""

_SINGULAR_YAW_RAD = math.radians(100.0)
"""Default end of the singularity sweep: past the rotation of 90° about z at
which the default robot's Jacobian is singular (smallest singular value
1e-11, against 0.03 at home; its determinant changes sign between 80° and
100°, so any path from one to the other crosses the singularity)."""


# --------------------------------------------------------------------------- #
# Configuration
# --------------------------------------------------------------------------- #
class TrajectoryKind(enum.Enum):
    """Shape of the simulated path (see the module docstring)."""

    CIRCLE = "circle"
    LISSAJOUS = "lissajous"
    RANDOM = "random"
    FILE = "file"


class Fault(enum.Enum):
    """A fault that touched a sample (:attr:`Sample.faults`)."""

    BIAS = "bias"  #: one reading offset by more than its error bound
    NAN = "nan"  #: one reading is NaN
    JUMP = "jump"  #: the platform jumped, faster than any velocity limit
    SINGULARITY = "singularity"  #: on the sweep through the singular orientation
    DROPOUT = "dropout"  #: the sample was not delivered


@dataclass(frozen=True)
class TrajectoryConfig:
    """Where the simulated platform goes.

    Attributes
    ----------
    kind: the path's shape; default circle, the gentlest.
    center: the pose the path starts at and moves around; default
        :data:`HOME_POSE`, the default robot's mid-stroke pose.
    amplitude_m: position amplitude, metres; default 0.01 (1 cm: legs stay
        within 2 cm of mid-stroke).
    amplitude_rad: orientation amplitude, radians; default 3° (0.0524).
    period_s: period of the motion, seconds; default 4 (peak speeds about
        16 mm/s and 0.08 rad/s, far below any sane velocity limit).
    file: pose file for :attr:`TrajectoryKind.FILE` (:func:`load_pose_file`).
    """

    kind: TrajectoryKind = TrajectoryKind.CIRCLE
    center: Pose = HOME_POSE
    amplitude_m: float = 0.01
    amplitude_rad: float = math.radians(3.0)
    period_s: float = 4.0
    file: str | None = None


@dataclass(frozen=True)
class FaultConfig:
    """Faults injected on purpose. A start time of None switches a fault off.

    Attributes
    ----------
    bias_leg, bias_m, bias_start_s: from ``bias_start_s`` on, leg
        ``bias_leg`` (counting from 0) reads ``bias_m`` metres too long. A
        bias far beyond the error bound (default 5 mm against 5 µm) moves
        the computed pose by millimetres in one sample, faster than the
        tracker's velocity limit allows.
    dropout_probability: each sample is dropped with this probability
        (default 0).
    dropout_start_s, dropout_duration_s: no sample at all during this
        interval (default 0.5 s: longer than any sane grace time, ``max_uncertified_s``).
    nan_leg, nan_start_s, nan_samples: from ``nan_start_s`` on, the next
        ``nan_samples`` samples (default 1) read NaN on leg ``nan_leg``.
    jump_start_s, jump_m: at ``jump_start_s`` the platform jumps by
        ``jump_m`` metres along x (default 1 cm, within one sample) and the
        path goes on from there. The truth jumps too.
    singularity_start_s, singularity_duration_s, singularity_yaw_rad: from
        ``singularity_start_s`` on, the platform turns about the base z axis
        by a smooth ramp from 0 to ``singularity_yaw_rad`` (default 100°)
        over ``singularity_duration_s`` (default 4 s, peak 0.65 rad/s), then
        holds. For the default robot the ramp crosses the singular
        orientation at 90°.
    """

    bias_leg: int = 0
    bias_m: float = 0.005
    bias_start_s: float | None = None
    dropout_probability: float = 0.0
    dropout_start_s: float | None = None
    dropout_duration_s: float = 0.5
    nan_leg: int = 0
    nan_start_s: float | None = None
    nan_samples: int = 1
    jump_start_s: float | None = None
    jump_m: float = 0.01
    singularity_start_s: float | None = None
    singularity_duration_s: float = 4.0
    singularity_yaw_rad: float = _SINGULAR_YAW_RAD

    def __post_init__(self) -> None:
        for name in ("bias_leg", "nan_leg"):
            leg = getattr(self, name)
            if not (isinstance(leg, int) and 0 <= leg < 6):
                raise InputError(f"{name} must be a leg index in 0..5, got {leg!r}")
        if not 0.0 <= self.dropout_probability <= 1.0:
            raise InputError(f"dropout_probability must be in [0, 1], got {self.dropout_probability!r}")
        if self.nan_samples < 1:
            raise InputError(f"nan_samples must be >= 1, got {self.nan_samples!r}")
        for name in ("dropout_duration_s", "singularity_duration_s"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"{name} must be > 0 s, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class SimConfig:
    """Everything the generator needs besides the robot.

    Attributes
    ----------
    rate_hz: sample rate of :meth:`LegSimulator.samples`; default 500 Hz,
        the issue's default for ``sim_legs``.
    noise_scale: noise half-width as a fraction of the robot's
        ``sensor_error``; default 1 (the whole error box). Above 1 the
        readings may leave their bounds.
    seed: seed of the noise, the dropouts and the random path; default 0,
        so that runs repeat.
    trajectory, faults: see :class:`TrajectoryConfig` and :class:`FaultConfig`.
    """

    rate_hz: float = 500.0
    noise_scale: float = 1.0
    seed: int = 0
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(f"rate_hz must be a finite positive number, got {self.rate_hz!r}")
        if not (math.isfinite(self.noise_scale) and self.noise_scale >= 0):
            raise InputError(f"noise_scale must be a finite number >= 0, got {self.noise_scale!r}")


class Sample(NamedTuple):
    """One simulated measurement.

    Attributes
    ----------
    stamp_ns: measurement time (``header.stamp``), nanoseconds.
    t_s: time since the start of the path, seconds.
    lengths: the six published readings, metres (noise and faults applied).
    truth: the true pose at ``t_s``.
    true_lengths: the exact readings at ``truth`` (no noise, no fault).
    faults: the faults that touched this sample.
    """

    stamp_ns: int
    t_s: float
    lengths: np.ndarray
    truth: Pose
    true_lengths: np.ndarray
    faults: frozenset[Fault]


# --------------------------------------------------------------------------- #
# Quaternion helpers (x, y, z, w)
# --------------------------------------------------------------------------- #
def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (rotate by ``b``, then by ``a``)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _rotvec_quat(v: Sequence[float]) -> np.ndarray:
    """Quaternion of the rotation vector ``v`` (axis times angle, radians)."""
    v = np.asarray(v, dtype=float)
    angle = float(np.linalg.norm(v))
    if angle < 1e-300:
        return np.array([0.0, 0.0, 0.0, 1.0])
    return np.concatenate([v / angle * math.sin(angle / 2), [math.cos(angle / 2)]])


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Spherical interpolation from ``a`` (s = 0) to ``b`` (s = 1), shortest arc."""
    d = float(a @ b)
    if d < 0:
        b, d = -b, -d
    if d > 1 - 1e-12:
        q = a + s * (b - a)
    else:
        th = math.acos(d)
        q = (math.sin((1 - s) * th) * a + math.sin(s * th) * b) / math.sin(th)
    return q / np.linalg.norm(q)


def _smooth_ramp(x: float) -> float:
    """0 for ``x <= 0``, 1 for ``x >= 1``, ``(1 - cos(pi x)) / 2`` between:
    continuous with a continuous first derivative at both ends."""
    if x <= 0:
        return 0.0
    if x >= 1:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * x))


# --------------------------------------------------------------------------- #
# Pose files
# --------------------------------------------------------------------------- #
_POSE_COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")


def _pose_rows(rows: list[Any], source: str) -> np.ndarray:
    out = []
    for i, row in enumerate(rows):
        where = f"{source}: row {i + 1}"
        if isinstance(row, dict):
            missing = [k for k in _POSE_COLUMNS if k not in row]
            if missing:
                raise InputError(f"{where}: missing keys {', '.join(missing)} (need {', '.join(_POSE_COLUMNS)})")
            row = [row[k] for k in _POSE_COLUMNS]
        if not isinstance(row, (list, tuple)) or len(row) != 8:
            raise InputError(f"{where}: expected 8 values ({', '.join(_POSE_COLUMNS)}), got {row!r}")
        try:
            values = [float(v) for v in row]
        except (TypeError, ValueError):
            raise InputError(f"{where}: every value must be a number, got {row!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{where}: every value must be finite, got {row!r}")
        if np.linalg.norm(values[4:]) < 1e-6:
            raise InputError(f"{where}: the quaternion has (near) zero norm")
        out.append(values)
    if not out:
        raise InputError(f"{source}: no poses")
    arr = np.array(out)
    if (np.diff(arr[:, 0]) <= 0).any():
        i = int(np.flatnonzero(np.diff(arr[:, 0]) <= 0)[0])
        raise InputError(f"{source}: row {i + 2}: times must increase strictly ({arr[i + 1, 0]!r} after {arr[i, 0]!r})")
    return arr


def load_pose_file(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a pose file into an (N, 8) array of ``t, x, y, z, qx, qy, qz, qw``.

    Formats, chosen by the extension:

    - ``.csv``: one pose a line, 8 comma-separated numbers; a first line
      that is not numeric is a header and must name the columns
      ``t,x,y,z,qx,qy,qz,qw`` (in any order);
    - ``.yaml`` / ``.yml``: a list of poses, each a mapping with those keys
      or a list of 8 numbers, optionally under a top-level ``poses`` key.

    Times in seconds from the start of the run, strictly increasing;
    positions in metres in the base frame.

    Raises
    ------
    InputError
        Naming the file and the row on any malformed content.
    """
    source = os.fspath(path)
    ext = os.path.splitext(source)[1].lower()
    if ext not in (".csv", ".yaml", ".yml"):
        raise InputError(f"{source}: unknown pose file type {ext!r} (use .csv, .yaml or .yml)")
    try:
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise InputError(f"{source}: cannot read pose file: {exc.strerror}") from None
    if ext == ".csv":
        rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
        if rows:
            try:
                [float(c) for c in rows[0]]
            except ValueError:
                header = [c.strip() for c in rows[0]]
                if sorted(header) != sorted(_POSE_COLUMNS):
                    raise InputError(
                        f"{source}: header {header} must name the columns {', '.join(_POSE_COLUMNS)}"
                    ) from None
                rows = [dict(zip(header, (c.strip() for c in r))) for r in rows[1:]]
        return _pose_rows(rows, source)
    data = yaml12.parse(text, source, InputError)
    if isinstance(data, dict) and "poses" in data:
        data = data["poses"]
    if not isinstance(data, list):
        raise InputError(f"{source}: expected a list of poses (or a mapping with key 'poses')")
    return _pose_rows(data, source)


# --------------------------------------------------------------------------- #
# Generator
# --------------------------------------------------------------------------- #
class LegSimulator:
    """Trajectory, noise and fault generator for one robot.

    The path is a function of time only (:meth:`pose_at`); noise, dropouts
    and the NaN count draw on state, so a simulator produces the same
    samples when called with the same times in the same order.

    Parameters
    ----------
    robot: the robot whose readings are simulated; default the embedded one.
    config: see :class:`SimConfig`.
    start_ns: stamp of ``t = 0`` (ns); default the wall-clock time now. It
        must be positive: a zero ``header.stamp`` means "unset" in ROS.
    """

    def __init__(self, robot: Robot | None = None, config: SimConfig | None = None, start_ns: int | None = None):
        self.robot = robot if robot is not None else default_robot()
        self.config = config if config is not None else SimConfig()
        self.start_ns = time.time_ns() if start_ns is None else int(start_ns)
        self._rng = np.random.default_rng(self.config.seed)
        self._nan_left = self.config.faults.nan_samples
        traj = self.config.trajectory
        if not (traj.amplitude_m >= 0 and traj.amplitude_rad >= 0 and traj.period_s > 0):
            raise InputError("amplitude_m and amplitude_rad must be >= 0, period_s > 0")
        self._rows: np.ndarray | None = None
        if traj.kind is TrajectoryKind.FILE:
            if not traj.file:
                raise InputError("trajectory 'file' needs a pose file (trajectory_file)")
            self._rows = load_pose_file(traj.file)
        # the random path: 4 sinusoids per coordinate, weights summing to 1/2
        # (the offset from t = 0 is at most twice the sum)
        rng = np.random.default_rng(self.config.seed + 1)
        self._freqs = rng.uniform(0.5, 2.0, (6, 4)) / traj.period_s
        self._phases = rng.uniform(0.0, 2 * math.pi, (6, 4))
        w = rng.uniform(0.2, 1.0, (6, 4))
        self._weights = 0.5 * w / w.sum(axis=1, keepdims=True)

    # -- the path -------------------------------------------------------------
    def _offsets(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position offset (m) and rotation vector (rad) of the path at ``t``."""
        traj = self.config.trajectory
        a, b = traj.amplitude_m, traj.amplitude_rad
        w = 2 * math.pi / traj.period_s
        if traj.kind is TrajectoryKind.CIRCLE:
            r = _smooth_ramp(t / traj.period_s)
            c, s = math.cos(w * t), math.sin(w * t)
            return r * a * np.array([c, s, 0.0]), r * b * np.array([-s, c, 0.0])
        if traj.kind is TrajectoryKind.LISSAJOUS:
            pos = a * np.array([math.sin(w * t), math.sin(2 * w * t), 0.5 * math.sin(3 * w * t)])
            rot = 0.5 * b * np.array([math.sin(2 * w * t), math.sin(w * t), 0.5 * math.sin(3 * w * t)])
            return pos, rot
        # RANDOM
        arg = 2 * math.pi * self._freqs * t + self._phases
        u = (self._weights * (np.sin(arg) - np.sin(self._phases))).sum(axis=1)
        return a * u[:3], b / math.sqrt(3) * u[3:]

    def pose_at(self, t: float) -> Pose:
        """The true pose at ``t`` seconds, with the jump and singularity faults."""
        traj, faults = self.config.trajectory, self.config.faults
        if traj.kind is TrajectoryKind.FILE:
            assert self._rows is not None
            rows = self._rows
            k = int(np.searchsorted(rows[:, 0], t, side="right"))
            if k == 0:
                pos, quat = rows[0, 1:4], rows[0, 4:] / np.linalg.norm(rows[0, 4:])
            elif k == len(rows):
                pos, quat = rows[-1, 1:4], rows[-1, 4:] / np.linalg.norm(rows[-1, 4:])
            else:
                r0, r1 = rows[k - 1], rows[k]
                s = (t - r0[0]) / (r1[0] - r0[0])
                pos = r0[1:4] + s * (r1[1:4] - r0[1:4])
                quat = _slerp(r0[4:] / np.linalg.norm(r0[4:]), r1[4:] / np.linalg.norm(r1[4:]), s)
        else:
            dp, rv = self._offsets(t)
            pos = traj.center.position + dp
            quat = _quat_mul(_rotvec_quat(rv), traj.center.orientation)
        if faults.jump_start_s is not None and t >= faults.jump_start_s:
            pos = pos + np.array([faults.jump_m, 0.0, 0.0])
        if faults.singularity_start_s is not None:
            x = (t - faults.singularity_start_s) / faults.singularity_duration_s
            yaw = faults.singularity_yaw_rad * _smooth_ramp(x)
            quat = _quat_mul(_rotvec_quat([0.0, 0.0, yaw]), quat)
        return make_pose(pos, quat)

    # -- samples ---------------------------------------------------------------
    def sample_at(self, t: float, stamp_ns: int | None = None) -> Sample | None:
        """The sample at ``t`` seconds (stamp ``start_ns + t`` unless given),
        or None when a dropout fault swallows it."""
        faults = self.config.faults
        stamp = self.start_ns + round(t * 1e9) if stamp_ns is None else int(stamp_ns)
        noise = self._rng.uniform(-1.0, 1.0, 6)  # drawn first, so dropouts don't shift it
        dropped = self._rng.random() < faults.dropout_probability
        if faults.dropout_start_s is not None and 0 <= t - faults.dropout_start_s < faults.dropout_duration_s:
            dropped = True
        if dropped:
            return None
        truth = self.pose_at(t)
        true_lengths = inverse_kinematics(self.robot, truth)
        lengths = true_lengths + noise * self.robot.sensor_error * self.config.noise_scale
        active: set[Fault] = set()
        if faults.bias_start_s is not None and t >= faults.bias_start_s:
            lengths[faults.bias_leg] += faults.bias_m
            active.add(Fault.BIAS)
        if faults.nan_start_s is not None and t >= faults.nan_start_s and self._nan_left > 0:
            self._nan_left -= 1
            lengths[faults.nan_leg] = math.nan
            active.add(Fault.NAN)
        if faults.jump_start_s is not None and t >= faults.jump_start_s:
            active.add(Fault.JUMP)
        if faults.singularity_start_s is not None and t >= faults.singularity_start_s:
            active.add(Fault.SINGULARITY)
        return Sample(stamp, float(t), lengths, truth, true_lengths, frozenset(active))

    def samples(self, duration_s: float | None = None, *, count: int | None = None) -> Iterator[Sample]:
        """Samples on the regular grid ``t = k / rate_hz``, for ``duration_s``
        seconds or ``count`` grid points (dropped ones are skipped, not
        replaced); without either, forever."""
        rate = self.config.rate_hz
        k = 0
        while True:
            if count is not None and k >= count:
                return
            t = k / rate
            if duration_s is not None and t >= duration_s:
                return
            sample = self.sample_at(t, self.start_ns + round(k * 1e9 / rate))
            k += 1
            if sample is not None:
                yield sample


# --------------------------------------------------------------------------- #
# ROS messages (rclpy imported here, not at module level)
# --------------------------------------------------------------------------- #
@functools.lru_cache(maxsize=1)
def _message_types() -> tuple[type, ...]:
    from geometry_msgs.msg import Point, Pose as PoseMsg, PoseStamped, Quaternion
    from msg_adapters.stamps import ns_to_stamp
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header

    return Point, PoseMsg, PoseStamped, Quaternion, JointState, Header, ns_to_stamp


def sample_messages(sample: Sample, leg_names: Sequence[str] = DEFAULT_LEG_NAMES, frame_id: str = "base") -> tuple[Any, Any]:
    """``(legs, ground_truth)``: the JointState and the PoseStamped that
    ``sim_legs`` publishes for ``sample``, both stamped ``sample.stamp_ns``.

    JointState: ``name`` the leg names, ``position`` the readings (m),
    ``velocity`` and ``effort`` empty, ``header.frame_id`` empty (a
    reading has no frame). PoseStamped: the truth in ``frame_id``.
    """
    Point, PoseMsg, PoseStamped, Quaternion, JointState, Header, ns_to_stamp = _message_types()
    stamp = ns_to_stamp(sample.stamp_ns)
    legs = JointState(header=Header(stamp=stamp), name=list(leg_names), position=[float(v) for v in sample.lengths])
    p, q = sample.truth
    truth = PoseStamped(
        header=Header(stamp=stamp, frame_id=frame_id),
        pose=PoseMsg(
            position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        ),
    )
    return legs, truth
