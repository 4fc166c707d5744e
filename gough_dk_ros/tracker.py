"""Per-sample logic of the node: validate, certify in the reachable ball,
stop when no certified pose is current, and come back with a proof. Plain
Python, no rclpy (the numeric core never imports it): the live node
(:mod:`gough_dk_ros.ros.node`) and the offline bag replay call exactly this
code, so their verdicts are the same.

One sample goes through :meth:`Tracker.process`:

1. **Validation** (never raises). A sample is rejected and counted when the
   readings or half-widths are not 6 finite numbers, a half-width is
   negative, the stamp is not a positive integer (a zero stamp is an unset
   ``header.stamp``), is not strictly after the last valid sample's
   (:attr:`StopReason.TIME_BACKWARDS`), or is more than ``max_future_s``
   ahead of the clock; or when a reading is impossible for the robot: a
   non-positive length, or a length outside the leg's stroke by more than
   its half-width (:attr:`StopReason.OUT_OF_RANGE`). A rejected sample
   never yields a pose.
2. **The ball** is the set of poses reachable since the last certified pose
   (Merlet §4.1, the "tracking" use of the certified solver)::

       dt             = (stamp - last_stamp) s
       linear_radius  = max_linear_velocity  * dt + linear_margin  + sqrt(3) h
       angular_radius = max_angular_velocity * dt + angular_margin + o   (<= pi)

   centred on the last certified pose estimate; ``h`` (largest position
   half-width) and ``o`` (orientation bound) of its certified enclosure add
   the distance from the estimate to any pose in that enclosure, which
   matters under uncertain geometry (a solution region). Then
   :meth:`DKSolver.certify` decides about the ball itself, not the box that
   encloses it: a certified pose outside the ball is a jump faster than the
   velocity bounds (``none``, a fault), one whose enclosure straddles the
   ball's boundary is ``undecided``; ``unique`` publishes.

**Hard and soft stops.** What the tracker cannot certify falls in one of
two kinds:

- **hard** (a fault of the robot, its sensors or its model): ``multiple``
  (:attr:`StopReason.MULTIPLE`, two certified poses in reach),
  ``none`` (:attr:`~StopReason.NO_SOLUTION`: no pose in reach),
  ``undecided`` for a structural reason (:attr:`~StopReason.UNDECIDED`: a
  box unresolved at the minimum width, near a singularity; an existence that
  cannot be proved), a reading no pose can produce
  (:attr:`~StopReason.OUT_OF_RANGE`), an error-bound message that cannot be
  used (:attr:`~StopReason.INVALID_ERRORS`), and a relocalisation that
  proved an ambiguity (:attr:`~StopReason.NOT_LOCALISED`). The stop is
  published at once and **stays latched** until :meth:`reset`.
- **soft** (time alone): certify's deadline passed
  (:attr:`~StopReason.DEADLINE`), no valid sample arrived
  (:attr:`~StopReason.STALE_INPUT`), or samples arrived that carry no
  information: malformed (:attr:`~StopReason.INVALID_INPUT`) or out of
  order (:attr:`~StopReason.TIME_BACKWARDS`). Such a sample is dropped.
  The stop is published only when **no sample has been certified for
  ``max_uncertified_s``** (the grace time; at least :data:`GRACE_PERIODS`
  periods of the input, for slower sensors), so a single missed deadline or
  a dropped sample publishes nothing. Time in which the caller itself did
  not run (a freeze of its process, reported by :meth:`excuse_stall`, at
  most :data:`MAX_EXCUSED_STALL_S` a stretch) does not count against it.

**Recovery with a proof** (``auto_recover``, on by default). After a soft
stop each valid sample tries to come back:

- by certify in the ball that the velocity bounds give for the time since
  the last certified pose (sound as long as the bounds hold), when its
  linear radius is at most ``recovery_radius_m``, with
  ``relocalise_budget_s``;
- otherwise, or when that ball holds several poses or its budget ran out,
  by the relocalisation rule: :meth:`DKSolver.solve_all` with the filters,
  and exactly one solution.

``none`` there is a hard stop (no pose in reach: motion beyond the limits,
or a fault), and so is ``undecided`` for a structural reason (near a
singularity: a later ball, larger still, keeps it), and an ambiguous or
empty relocalisation. The stop is released only on
a certified pose whose sample is current (at most ``max_uncertified_s``
old, plus the time the proof took). With ``auto_recover`` off, a soft stop
latches like a hard one, as in earlier releases.

**Episodes.** Every published stop is an :class:`Episode`: its cause, when
the uncertified time began (the last certified sample), when the stop was
published, when a certified pose came back and how (``certify``,
``solve_all``, ``reset``). :attr:`Tracker.stats` carries the last
:data:`EPISODES_KEPT` and the counters.

**Start-up** follows the relocalisation rule: :meth:`Tracker.step`
localises on the first valid sample; a localisation cut short by its budget
is tried again on a later sample (``auto_recover``), one that proved an
ambiguity or no pose latches the stop until a reset.

**Acquisition.** Right after a relocalisation the next sample can be far
away in time (a live caller receives nothing while ``solve_all`` runs, so
``dt`` is the relocalisation time). Until one sample certifies ``unique``
within ``time_budget_s``, or by the core's fast path, the tracker is
*acquiring* and gives each sample ``relocalise_budget_s``; the verdicts are
exactly as rigorous, only slower.

The margins cover what the velocity bound does not: jitter of the stamps
(a stamp a little late makes ``dt`` too small), model error (the true
platform is not exactly the model) and sensor effects not in the
half-widths. They are engineering allowances, not proofs; the certificate
itself is exact for the model and the half-widths.

Units: metres, radians, seconds; stamps are integer nanoseconds.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
import numbers
import time
import types
from dataclasses import dataclass
from typing import Mapping, NamedTuple

import numpy as np

from .errors import InputError
from .fastpath import leg_out_of_range
from .kinematics import Pose, make_pose
from .results import CertifyResult, Proof, SolveAllResult, Verdict
from .solver import DKSolver

_SQRT3_UP = 1.7320508075688774  # > sqrt(3)

__all__ = [
    "Measurement",
    "StopReason",
    "Episode",
    "SampleOutcome",
    "TrackerConfig",
    "TrackerStats",
    "Tracker",
    "RESET_LINEAR_RADIUS_M",
    "RESET_ANGULAR_RADIUS_RAD",
    "STATS_WINDOW",
    "EPISODES_KEPT",
    "MAX_EXCUSED_STALL_S",
    "GRACE_PERIODS",
    "leg_speed_bounds",
]

N_LEGS = 6

RESET_LINEAR_RADIUS_M = 5e-3
"""Ball radius (m) around ``initial_pose`` in which a relocalisation must be
certified unique: 5 mm, a hand-measured or last-known pose of a platform at
rest. The operator asserts the platform is inside it; the proof is that
exactly one pose in it matches the readings."""

RESET_ANGULAR_RADIUS_RAD = 0.05
"""Angular radius (rad, about 2.9 deg) of the same ball."""

STATS_WINDOW = 1000
"""Number of most recent certify times behind the p50/p99 in
:class:`TrackerStats` (1 s at 1 kHz)."""

EPISODES_KEPT = 100
"""Stop episodes kept in :attr:`TrackerStats.episodes` (the counters count
them all)."""

GRACE_PERIODS = 3
"""The grace time is at least this many periods of the input (the median
interval between the last 16 valid samples): ``max_uncertified_s`` is meant
for 1 kHz, and a 50 Hz sensor would otherwise outrun it on every sample."""

MAX_EXCUSED_STALL_S = 0.1
"""Most stall time (s) of the caller that one uncertified stretch may leave
out of the grace time (:meth:`Tracker.excuse_stall`): a process frozen for
longer publishes the stop on its first sample that does not certify, and a
process frozen again and again cannot postpone it forever."""


# --------------------------------------------------------------------------- #
# Plain types
# --------------------------------------------------------------------------- #
@dataclass(frozen=True, eq=False)
class Measurement:
    """One sample, plain types.

    Attributes
    ----------
    lengths: (6,) sensor readings, metres, robot leg order.
    errors: (6,) half-widths of the readings, metres.
    stamp_ns: measurement time (``header.stamp``), integer nanoseconds.

    Nothing is validated here, so that a bad sample can be represented and
    then rejected (with a reason) by :meth:`Tracker.process`. Numeric inputs
    are copied into read-only float arrays.
    """

    lengths: np.ndarray
    errors: np.ndarray
    stamp_ns: int

    def __post_init__(self) -> None:
        for name in ("lengths", "errors"):
            v = getattr(self, name)
            if isinstance(v, np.ndarray) and v.dtype == np.float64 and not v.flags.writeable:
                continue  # already a read-only float array (the node's half-widths): shared, not copied
            try:
                arr = np.array(v, dtype=float)
            except (TypeError, ValueError):
                continue  # left as is; process() rejects it
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


class StopReason(enum.Enum):
    """Why no certified pose is current; :attr:`NONE` while tracking.
    :attr:`soft` tells the two kinds apart (module docstring)."""

    NONE = "none"  #: tracking: the last sample was certified unique
    NOT_LOCALISED = "not_localised"  #: start-up, or a relocalisation that did not prove a unique pose
    MULTIPLE = "multiple"  #: hard: two or more poses in the ball match the readings
    NO_SOLUTION = "no_solution"  #: hard: no pose in the ball matches (a fault, or motion beyond the limits)
    UNDECIDED = "undecided"  #: hard: undecided for a structural reason (near a singularity, existence not provable)
    OUT_OF_RANGE = "out_of_range"  #: hard: a reading no pose can produce (outside the stroke beyond its error)
    INVALID_ERRORS = "invalid_errors"  #: hard: an error-bound message that cannot be used (the accuracy is unknown)
    DEADLINE = "deadline"  #: soft: certify's time budget ran out
    INVALID_INPUT = "invalid_input"  #: soft: a malformed sample, dropped
    STALE_INPUT = "stale_input"  #: soft: no valid sample
    TIME_BACKWARDS = "time_backwards"  #: soft: a stamp not strictly after the last valid one (incl. duplicates), dropped

    @property
    def soft(self) -> bool:
        """True for the causes of time alone, which recover by themselves."""
        return self in _SOFT


_SOFT = frozenset({StopReason.DEADLINE, StopReason.INVALID_INPUT, StopReason.STALE_INPUT, StopReason.TIME_BACKWARDS})

_VERDICT_STOP = {
    Verdict.MULTIPLE: StopReason.MULTIPLE,
    Verdict.NONE: StopReason.NO_SOLUTION,
    Verdict.UNDECIDED: StopReason.UNDECIDED,
}


@dataclass(frozen=True)
class Episode:
    """One published stop, from the last certified sample to the next.

    Attributes
    ----------
    cause: what published the stop (the first cause after the last
        certified sample; for a hard stop, what latched it).
    hard: True when it needed (or needs) a reset: a hard cause, or a soft
        one with ``auto_recover`` off.
    message: what the sample or check that published it saw.
    start_ns: stamp of the last certified sample before it (0: none yet),
        the start of the time without a certified pose.
    stop_ns: when the stop was published (a sample's stamp, or the clock
        of a check).
    end_ns: stamp of the certified sample that ended it; None while open.
    recovered_by: ``"certify"`` (in the ball of the velocity bounds),
        ``"solve_all"`` (the relocalisation rule), ``"reset"`` (an
        operator's :meth:`Tracker.reset`, or a start-up), None while open.
    """

    cause: StopReason
    hard: bool
    message: str
    start_ns: int
    stop_ns: int
    end_ns: int | None = None
    recovered_by: str | None = None

    @property
    def duration_s(self) -> float | None:
        """Time without a certified pose (s), None while open or without a
        certified sample before it."""
        if self.end_ns is None or not self.start_ns:
            return None
        return (self.end_ns - self.start_ns) * 1e-9

    def as_dict(self) -> dict[str, object]:
        return {"cause": self.cause.value, "hard": self.hard, "message": self.message, "start_ns": self.start_ns,
                "stop_ns": self.stop_ns, "end_ns": self.end_ns, "recovered_by": self.recovered_by,
                "duration_s": self.duration_s}


class SampleOutcome(NamedTuple):
    """What one call did (a named tuple: one is made per sample).

    Attributes
    ----------
    stamp_ns: the sample's stamp (0 when it had none usable; for
        :meth:`Tracker.check_stale` the ``now_ns`` it was given).
    accepted: True when the sample passed validation; False for a rejected
        sample (never solved) or a stale/failed check.
    result: the core's verdict when the sample was certified (also the
        relocalisation's certificate, as a ``unique`` result, after a
        successful relocalisation); None otherwise.
    stop: the published stop after this call (True while no certified pose
        is current, beyond the grace time).
    stop_reason: why the stop is published (:attr:`StopReason.NONE` when
        not). It names the cause that published it; ``message`` says what
        this call saw.
    message: a human-readable sentence.
    solve_time_s: wall time spent in the core (0 when not solved).
    latched: True when the stop waits for a reset (a hard stop).
    """

    stamp_ns: int
    accepted: bool
    result: CertifyResult | None
    stop: bool
    stop_reason: StopReason
    message: str
    solve_time_s: float
    latched: bool = False

    @property
    def pose(self) -> Pose | None:
        """The certified pose to publish, or None."""
        if self.stop or self.result is None or self.result.status is not Verdict.UNIQUE:
            return None
        return self.result.pose


def _check_number(name: str, value, *, positive: bool, upper: float | None = None) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v) or (v <= 0 if positive else v < 0):
        raise InputError(f"{name} must be a finite number {'> 0' if positive else '>= 0'}, got {value!r}")
    if upper is not None and v > upper:
        raise InputError(f"{name} must be at most {upper:g}, got {value!r}")
    return v


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of :class:`Tracker`; each default has its reason.

    Attributes
    ----------
    max_linear_velocity: 0.5 m/s, the fastest the platform origin may move
        (an assumption about the machine: set it from its drives). > 0.
    max_angular_velocity: 1.0 rad/s, the fastest it may rotate. > 0.
    linear_margin: 1e-3 m added to the ball radius: covers stamp jitter
        (1 ms at 0.5 m/s is 0.5 mm), model error and sensor effects not in
        the half-widths. >= 0.
    angular_margin: 2e-3 rad, the same for the orientation. >= 0, <= pi.
    time_budget_s: 0.004 s per certify: four periods at 1 kHz. A sample the
        core cannot decide in time is dropped (a soft cause). > 0.
    max_uncertified_s: 0.02 s, the grace time: the stop is published when
        no sample has been certified for this long (20 periods at 1 kHz; a
        platform at 0.5 m/s moves 10 mm in it, a ball the search decides in
        about 1.5 ms). >= 0 (0: the first soft cause publishes the stop).
    auto_recover: True: after a soft stop, come back by itself with a proof
        (module docstring). False: every stop latches until a reset.
    recovery_radius_m: 0.1 m, the largest linear radius of a recovery ball
        decided by certify (about 8 ms on the default robot, 0.2 s of
        input gap at the default velocity); beyond it, solve_all. > 0.
    above_base: True: relocalisation keeps only poses with the platform above
        the base (removes the mirror assembly modes of planar robots).
    joint_limits: True: relocalisation keeps only poses within the base joint
        limits (when the robot has joint axes).
    relocalise_budget_s: 10 s for a relocalisation, a recovery (and each
        sample while acquiring); not real-time, no pose is published
        meanwhile. > 0.
    max_future_s: 0.1 s: a stamp further ahead of the clock (the node's,
        a replay's record time, else the wall clock) is invalid input. A
        sample from the future would otherwise become the last valid one, and
        every real sample after it would look like time going backwards. > 0.
    initial_pose_linear_radius, initial_pose_angular_radius: the ball around
        ``initial_pose`` in which a relocalisation must prove one pose,
        :data:`RESET_LINEAR_RADIUS_M` and :data:`RESET_ANGULAR_RADIUS_RAD` by
        default. The verdict is about the ball for every geometry, so under
        uncertain geometry (a calibrated file) it must hold the solution
        region as well as the operator's doubt. > 0; the angle <= pi.

    Raises
    ------
    InputError
        naming the field, on a non-number, non-finite or out-of-range value.
    """

    max_linear_velocity: float = 0.5
    max_angular_velocity: float = 1.0
    linear_margin: float = 1e-3
    angular_margin: float = 2e-3
    time_budget_s: float = 0.004
    max_uncertified_s: float = 0.02
    auto_recover: bool = True
    recovery_radius_m: float = 0.1
    above_base: bool = True
    joint_limits: bool = True
    relocalise_budget_s: float = 10.0
    max_future_s: float = 0.1
    initial_pose_linear_radius: float = RESET_LINEAR_RADIUS_M
    initial_pose_angular_radius: float = RESET_ANGULAR_RADIUS_RAD

    def __post_init__(self) -> None:
        _check_number("max_linear_velocity", self.max_linear_velocity, positive=True)
        _check_number("max_angular_velocity", self.max_angular_velocity, positive=True)
        _check_number("linear_margin", self.linear_margin, positive=False)
        _check_number("angular_margin", self.angular_margin, positive=False, upper=math.pi)
        _check_number("time_budget_s", self.time_budget_s, positive=True)
        _check_number("max_uncertified_s", self.max_uncertified_s, positive=False)
        _check_number("recovery_radius_m", self.recovery_radius_m, positive=True)
        _check_number("relocalise_budget_s", self.relocalise_budget_s, positive=True)
        _check_number("max_future_s", self.max_future_s, positive=True)
        _check_number("initial_pose_linear_radius", self.initial_pose_linear_radius, positive=True)
        _check_number("initial_pose_angular_radius", self.initial_pose_angular_radius, positive=True, upper=math.pi)
        for name in ("above_base", "joint_limits", "auto_recover"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InputError(f"{name} must be a boolean, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class TrackerStats:
    """Snapshot of a tracker's counters (for diagnostics and summaries).

    Attributes
    ----------
    samples: calls of process/step (every sample, valid or not).
    accepted: samples that passed validation.
    unique, multiple, none, undecided: certify verdicts while tracking
        (recoveries included).
    rejected: rejected samples; ``rejected_by_reason`` splits them by
        :class:`StopReason` value.
    missed_by_reason: soft causes seen (a dropped sample, a missed
        deadline, a grace time run out by a check), by reason, published
        or not.
    stops: times the stop was published after tracking (the stop before
        the start-up localisation is not one); ``stops_by_reason`` by
        reason; ``soft_stops`` those with a soft cause, ``hard_stops``
        those that latched (a hard cause, a soft stop that turned hard, or
        any with ``auto_recover`` off).
    rides: stretches without a certified sample that ended within the grace
        time (no stop published).
    recoveries: soft stops that ended by themselves; ``recoveries_by``
        by how (``certify``, ``solve_all``).
    relocalisations, relocalisation_failures: successful and failed
        relocalisations (start-up and resets; not recoveries).
    longest_uncertified_s: the longest time between two certified samples
        (stamps), with or without a stop.
    stopped_s: total time of the closed episodes without a certified pose.
    excused_stall_s: stall time of the caller left out of the grace times.
    episodes: the last :data:`EPISODES_KEPT` episodes (:class:`Episode`),
        the open one last.
    solve_time_p50_s, solve_time_p99_s, solve_time_max_s: over the last
        :data:`STATS_WINDOW` certify calls (None before the first).
    last_position_half_width_m: largest half-width of the last certified
        position bounds around the pose; last_orientation_bound_rad: the last
        orientation bound (None before the first certified pose).
    last_verdict: the last certify verdict; last_message: the last outcome's
        message.
    errors: the half-widths of the last valid sample (m), None before one.
    stopped, stop_reason, latched, acquiring: the current state
        (``latched``: the stop waits for a reset).
    stop_message, stop_stamp_ns: while stopped, what published the stop
        (the message of the sample or check that caused it) and that
        sample's stamp (0 if none); kept until the stop ends, whatever
        samples come after.
    uncertified_s: time from the last certified sample to the last call
        (0 when the last sample was certified).
    """

    samples: int
    accepted: int
    unique: int
    multiple: int
    none: int
    undecided: int
    rejected: int
    rejected_by_reason: Mapping[str, int]
    stops: int
    stops_by_reason: Mapping[str, int]
    relocalisations: int
    relocalisation_failures: int
    solve_time_p50_s: float | None
    solve_time_p99_s: float | None
    solve_time_max_s: float | None
    last_position_half_width_m: float | None
    last_orientation_bound_rad: float | None
    last_verdict: Verdict | None
    last_message: str
    errors: tuple[float, ...] | None
    stopped: bool
    stop_reason: StopReason
    acquiring: bool
    stop_message: str = ""
    stop_stamp_ns: int = 0
    latched: bool = False
    missed_by_reason: Mapping[str, int] = dataclasses.field(default_factory=dict)
    soft_stops: int = 0
    hard_stops: int = 0
    rides: int = 0
    recoveries: int = 0
    recoveries_by: Mapping[str, int] = dataclasses.field(default_factory=dict)
    longest_uncertified_s: float = 0.0
    stopped_s: float = 0.0
    excused_stall_s: float = 0.0
    uncertified_s: float = 0.0
    episodes: tuple[Episode, ...] = ()


def leg_speed_bounds(robot, config: TrackerConfig) -> np.ndarray:
    """Upper bound (m/s) of each leg's length rate under the velocity limits.

    ``l_i = |p + R b_i - a_i|``, so ``|dl_i/dt| <= |v| + |w| |b_i|``
    (``b_i`` the platform point in the platform frame). Used to widen the
    half-width of a reading taken ``s`` seconds away from a measurement's
    stamp by ``speed_i * s`` (per-leg inputs, :mod:`msg_adapters`).
    """
    b = np.linalg.norm(np.asarray(robot.platform_points, dtype=float), axis=1)
    return config.max_linear_velocity + config.max_angular_velocity * b


# --------------------------------------------------------------------------- #
# The tracker
# --------------------------------------------------------------------------- #
class _Rejected(Exception):
    def __init__(self, reason: StopReason, message: str):
        self.reason = reason
        super().__init__(message)


class Tracker:
    """Certified tracking of one robot's pose from its leg readings.

    Parameters
    ----------
    solver: the robot's :class:`DKSolver`.
    config: the settings (:class:`TrackerConfig`); may be replaced between
        samples through :attr:`config`.

    Public state (read-only): :attr:`stopped` (the published stop),
    :attr:`stop_reason`, :attr:`latched` (the stop waits for a reset),
    :attr:`localised`, :attr:`last_pose` (the last certified pose),
    :attr:`last_stamp_ns` (its stamp), :attr:`acquiring`, :attr:`stats`.

    Not thread-safe: call it from one thread (the node uses one executor
    thread).
    """

    def __init__(self, solver: DKSolver, config: TrackerConfig = TrackerConfig()):
        if not isinstance(solver, DKSolver):
            raise TypeError(f"solver must be a DKSolver, got {type(solver).__name__}")
        self.solver = solver
        self.config = config
        # each leg's stroke in reading terms, shrunk by the quick test's margin (_inside_stroke)
        self._strokes = [(max(lo, 0.0) - off + 1e-9, hi - off - 1e-9) for (lo, hi), off in
                         zip(solver.robot.leg_range.tolist(), solver.robot.leg_offsets.tolist())]
        self.stopped: bool = True
        self.stop_reason: StopReason = StopReason.NOT_LOCALISED
        self.latched: bool = False
        self.localised: bool = False
        self.last_pose: Pose | None = None
        self.last_stamp_ns: int | None = None
        self.acquiring: bool = False
        self.start_attempted: bool = False
        self._last_valid: Measurement | None = None
        self._busy_s = 0.0
        self._pending: tuple[StopReason, str, int] | None = None  # first soft cause since the last certified sample
        self._excused_s = 0.0
        self._excused_until_ns = 0  # when the last excused stall ended (the caller's clock)
        self._latest_ns = 0  # the latest time seen (a sample's stamp or a check's clock)
        self._intervals: collections.deque[int] = collections.deque(maxlen=16)  # ns between valid samples
        self._period_s = 0.0  # their median
        self._samples = self._accepted = self._rejected = self._stops = 0
        self._verdicts = {v: 0 for v in Verdict}
        self._rejected_by: collections.Counter[str] = collections.Counter()
        self._stops_by: collections.Counter[str] = collections.Counter()
        self._missed_by: collections.Counter[str] = collections.Counter()
        self._recovered_by: collections.Counter[str] = collections.Counter()
        self._soft_stops = self._hard_stops = self._rides = 0
        self._reloc_ok = self._reloc_fail = 0
        self._longest_gap_s = 0.0
        self._stopped_s = 0.0
        self._excused_total_s = 0.0
        self._episodes: collections.deque[Episode] = collections.deque(maxlen=EPISODES_KEPT)
        self._episode: Episode | None = None  # the open one, also the last of _episodes
        self.episodes_opened = 0
        self._times: collections.deque[float] = collections.deque(maxlen=STATS_WINDOW)
        self._last_hw: float | None = None
        self._last_ob: float | None = None
        self._last_verdict: Verdict | None = None
        self._last_message = "not localised: no measurement received yet"
        self._stop_cause: tuple[str, int] | None = ("not localised: no measurement received yet", 0)

    # -- configuration -----------------------------------------------------
    @property
    def config(self) -> TrackerConfig:
        return self._config

    @config.setter
    def config(self, value: TrackerConfig) -> None:
        if not isinstance(value, TrackerConfig):
            raise TypeError(f"config must be a TrackerConfig, got {type(value).__name__}")
        self._config = value

    @property
    def last_measurement(self) -> Measurement | None:
        """The last valid sample seen (kept while stopped, for :meth:`reset`)."""
        return self._last_valid

    @property
    def last_episode(self) -> Episode | None:
        """The latest :class:`Episode` (open or closed), None before the
        first; with :attr:`episodes_opened` a caller can keep every one
        (the bag replay does)."""
        return self._episode

    @property
    def recovering(self) -> bool:
        """True while a soft stop is published and the tracker tries to come
        back by itself."""
        return self.stopped and not self.latched and self.localised

    # -- validation -----------------------------------------------------------
    def _validate(
        self, m: Measurement, *, allow_equal: bool = False, now_ns: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, int]:
        if not isinstance(m, Measurement):
            raise TypeError(f"expected a Measurement, got {type(m).__name__}")
        r, e = m.lengths, m.errors
        lists = []
        for name, a in (("lengths", r), ("errors", e)):
            if not (isinstance(a, np.ndarray) and a.dtype.kind == "f"):
                raise _Rejected(StopReason.INVALID_INPUT, f"{name} are not numbers")
            if a.shape != (N_LEGS,):
                raise _Rejected(StopReason.INVALID_INPUT, f"{name}: expected {N_LEGS} values, got shape {a.shape}")
            values = a.tolist()
            if not all(map(math.isfinite, values)):
                i = next(i for i, v in enumerate(values) if not math.isfinite(v))
                raise _Rejected(StopReason.INVALID_INPUT, f"{name}: leg {i + 1} is {values[i]!r} (NaN or infinite)")
            lists.append(values)
        rl, el = lists
        if min(el) < 0:
            i = next(i for i, v in enumerate(el) if v < 0)
            raise _Rejected(StopReason.INVALID_INPUT, f"errors: leg {i + 1} half-width {el[i]!r} m is negative")
        stamp = m.stamp_ns
        if type(stamp) is not int and (isinstance(stamp, (bool, np.bool_)) or not isinstance(stamp, numbers.Integral)):
            raise _Rejected(StopReason.INVALID_INPUT, f"stamp must be integer nanoseconds, got {stamp!r}")
        stamp = int(stamp)
        if stamp <= 0:
            raise _Rejected(StopReason.INVALID_INPUT, f"stamp {stamp} ns is not positive (header.stamp not set?)")
        now = time.time_ns() if now_ns is None else int(now_ns)
        ahead = (stamp - now) * 1e-9
        if ahead > self.config.max_future_s:
            raise _Rejected(
                StopReason.INVALID_INPUT,
                f"stamp {stamp} ns is {ahead:.6g} s ahead of the clock (max_future_s = {self.config.max_future_s:g} s)",
            )
        if self._last_valid is not None:
            last = self._last_valid.stamp_ns
            if stamp == last and not allow_equal:
                raise _Rejected(StopReason.TIME_BACKWARDS, f"duplicate stamp {stamp} ns (same as the last valid sample)")
            if stamp < last:
                raise _Rejected(
                    StopReason.TIME_BACKWARDS,
                    f"stamp {stamp} ns is {(last - stamp) * 1e-9:.6g} s before the last valid sample's {last} ns",
                )
        if not self._inside_stroke(rl, el):  # then the exact test below, which may still pass
            offsets = self.solver.robot.leg_offsets.tolist()
            nonpositive = [i for i, (v, o) in enumerate(zip(rl, offsets)) if not v + o > 0]
            if nonpositive:
                i = nonpositive[0]
                raise _Rejected(
                    StopReason.OUT_OF_RANGE,
                    f"leg {i + 1}: reading {rl[i]!r} m gives a non-positive length with offset {offsets[i]!r} m",
                )
            # the core's own range test (one place computes it)
            if leg_out_of_range(self.solver.robot, r, e) >= 0:
                raise _Rejected(StopReason.OUT_OF_RANGE, self.solver.out_of_range(r, e))
        return r, e, stamp

    def _inside_stroke(self, readings: list[float], errors: list[float]) -> bool:
        """A quick float test that every leg is well inside its stroke
        (``lo + m < reading + offset - error`` and ``reading + offset + error
        < hi - m``, with a margin ``m`` of 1e-9 m, a million times the
        rounding of these sums): then :func:`leg_out_of_range`, rounded
        outward, cannot find a leg outside. False only means "test
        exactly"."""
        for v, er, (lo, hi) in zip(readings, errors, self._strokes):
            if not (lo < v - er and v + er < hi):
                return False
        return True

    # -- state changes ----------------------------------------------------------
    def _open_episode(self, reason: StopReason, message: str, stamp: int, hard: bool) -> None:
        start = self.last_stamp_ns if self.localised and self.last_stamp_ns else 0
        self._episode = Episode(reason, hard, message, start, _int_stamp(stamp))
        self._episodes.append(self._episode)
        self.episodes_opened += 1

    def _update_episode(self, **changes) -> None:
        new = dataclasses.replace(self._episode, **changes)
        self._episodes[-1] = new
        self._episode = new

    def _latch(self, reason: StopReason, message: str = "", stamp=0) -> None:
        """A hard stop for ``reason`` (or a soft one with ``auto_recover``
        off): published at once, latched until a reset. ``message`` and
        ``stamp`` (the sample that caused it) are kept until then."""
        if self.latched:
            return
        self.latched = True
        self.acquiring = False
        self.stop_reason = reason
        self._stop_cause = (message, _int_stamp(stamp))
        if not self.stopped:  # from tracking: a new stop
            self.stopped = True
            self._stops += 1
            self._stops_by[reason.value] += 1
            self._hard_stops += 1
            self._soft_stops += reason.soft
            self._open_episode(reason, message, stamp, hard=True)
        elif self._episode is not None and self._episode.end_ns is None:  # a soft stop that turned hard
            self._hard_stops += 1
            self._update_episode(hard=True, cause=reason, message=message)

    def _publish_soft(self, stamp) -> None:
        """The grace time ran out: publish the stop for the first soft cause
        (stale input when no sample came at all)."""
        if self._pending is not None:
            reason, message, _ = self._pending
        else:
            reason, message = StopReason.STALE_INPUT, "stale input: no valid sample"
            self._missed_by[reason.value] += 1
        gap = (_int_stamp(stamp) - (self.last_stamp_ns or 0)) * 1e-9
        message = f"{message} (no certified sample for {gap:.3f} s, grace time {self.grace_s:.3g} s)"
        if not self.config.auto_recover:
            return self._latch(reason, message, stamp)
        self.stopped = True
        self.stop_reason = reason
        self._stop_cause = (message, _int_stamp(stamp))
        self._latest_ns = max(self._latest_ns, _int_stamp(stamp))
        self._stops += 1
        self._stops_by[reason.value] += 1
        self._soft_stops += 1
        self._open_episode(reason, message, stamp, hard=False)

    def _soft(self, reason: StopReason, message: str, stamp, t_ns) -> None:
        """A soft cause at ``t_ns`` (the clock, else the sample's stamp): kept
        as the pending cause; the stop is published once the grace time has
        run out."""
        self._missed_by[reason.value] += 1
        self._latest_ns = max(self._latest_ns, int(t_ns or 0))
        if self._pending is None:
            self._pending = (reason, message, _int_stamp(stamp))
        if self.localised and not self.stopped and self._grace_expired(t_ns):
            self._publish_soft(t_ns)

    def _note_interval(self, dt_ns: int) -> None:
        self._intervals.append(dt_ns)
        if len(self._intervals) == self._intervals.maxlen and self._accepted % 16 == 0:
            self._period_s = sorted(self._intervals)[8] * 1e-9

    @property
    def grace_s(self) -> float:
        """The grace time in effect: ``max_uncertified_s``, or
        :data:`GRACE_PERIODS` periods of the input when that is longer."""
        return max(self.config.max_uncertified_s, GRACE_PERIODS * self._period_s)

    def _grace_expired(self, t_ns: int) -> bool:
        if self.last_stamp_ns is None:
            return True
        excused = min(self._excused_s, MAX_EXCUSED_STALL_S)
        return (int(t_ns) - self.last_stamp_ns) * 1e-9 - excused > self.grace_s

    def _certified(self, res: CertifyResult, stamp: int, how: str | None, now_ns: int | None) -> str:
        """A certified pose at ``stamp``: tracking from it. Releases a
        published stop when the sample is current; returns a note for the
        message."""
        if self.localised and self.last_stamp_ns:
            self._longest_gap_s = max(self._longest_gap_s, (stamp - self.last_stamp_ns) * 1e-9)
        if self._pending is not None and not self.stopped:
            self._rides += 1
        self.localised = True
        self.last_pose, self.last_stamp_ns = res.pose, stamp
        self._record_solution(res)
        self._pending = None
        if stamp >= self._excused_until_ns:  # a stall after this sample was taken still stands
            self._excused_s = 0.0
        if not self.stopped:
            return ""
        age = 0.0 if now_ns is None else (int(now_ns) - stamp) * 1e-9
        if age > self.grace_s + self._busy_s:
            self._pending = (StopReason.STALE_INPUT, f"stale input: the certified sample is {age:.3f} s old", stamp)
            return f"; stale input: the sample is {age:.3f} s old, the stop stays until a current sample is certified"
        if self._episode is not None and self._episode.end_ns is None:
            self._update_episode(end_ns=stamp, recovered_by=how)
            if self._episode.duration_s is not None:
                self._stopped_s += self._episode.duration_s
        if how in ("certify", "solve_all"):
            self._recovered_by[how] += 1
        self.stopped, self.latched, self.stop_reason = False, False, StopReason.NONE
        self._stop_cause = None
        return ""

    def _outcome(self, stamp, accepted, result, message, solve_time=0.0) -> SampleOutcome:
        self._last_message = message
        s = _int_stamp(stamp)
        return SampleOutcome(s, accepted, result, self.stopped, self.stop_reason, message, float(solve_time), self.latched)

    def _reject(self, stamp, reason: StopReason, message: str, now_ns: int | None = None) -> SampleOutcome:
        self._rejected += 1
        self._rejected_by[reason.value] += 1
        message = f"rejected: {message}"
        if not reason.soft:
            self._latch(reason, message, stamp)
        elif self.localised and not self.latched:
            # a rejected sample's stamp is not to be trusted: without a clock, no time has passed
            t = now_ns if now_ns is not None else (self._last_valid.stamp_ns if self._last_valid is not None else 0)
            self._soft(reason, message, stamp, t)
        elif not self.localised and not self.latched and self._last_valid is None:
            # still waiting for a first valid sample: say why none came (not "no measurement")
            self._stop_cause = (f"not localised: no valid sample yet ({self._rejected} rejected; the last {message})", stamp)
        return self._outcome(stamp, False, None, message)

    def _record_solution(self, result: CertifyResult) -> None:
        sol = result.solutions[0]
        b = sol.position_bounds.tolist()
        self._last_hw = max(max(p - lo, hi - p) for p, (lo, hi) in zip(sol.pose.position.tolist(), b))
        self._last_ob = float(sol.orientation_bound)

    def excuse_stall(self, seconds: float, now_ns: int | None = None) -> None:
        """The caller did not run for ``seconds`` until ``now_ns`` (its
        process was frozen or starved:
        :class:`gough_dk_ros.realtime.LoopMonitor`): that time is not counted
        against the grace time of the present uncertified stretch (at most
        :data:`MAX_EXCUSED_STALL_S` of it), nor of the next one when the next
        certified sample was taken before the stall ended (a sample that
        waited in a queue through it). No effect on any ball: those come from
        the stamps."""
        s = float(seconds)
        if s > 0 and math.isfinite(s) and self.localised and not self.stopped:
            self._excused_s += s
            self._excused_total_s += s
            if now_ns is not None:
                self._excused_until_ns = max(self._excused_until_ns, int(now_ns))

    # -- per sample ---------------------------------------------------------------
    def process(self, m: Measurement, now_ns: int | None = None) -> SampleOutcome:
        """Validate one sample and, while localised, certify it (module
        docstring).

        ``now_ns``: the clock the stamps are on (default the wall clock), for
        the ``max_future_s`` check and the grace time. Never raises for a bad
        measurement; a ``TypeError`` for something that is not a
        :class:`Measurement` is a programming error.
        """
        t0 = time.perf_counter()
        try:
            return self._process(m, now_ns)
        finally:
            self._busy_s = time.perf_counter() - t0

    def _ball(self, stamp: int) -> tuple[float, float]:
        cfg = self.config
        dt = (stamp - self.last_stamp_ns) * 1e-9
        # The true last pose lies anywhere in the last certified enclosure
        # (a region under uncertain geometry), not only at its estimate.
        lin = cfg.max_linear_velocity * dt + cfg.linear_margin + _SQRT3_UP * (self._last_hw or 0.0)
        ang = min(cfg.max_angular_velocity * dt + cfg.angular_margin + (self._last_ob or 0.0), math.pi)
        return lin, ang

    def _certify(self, r, e, lin: float, ang: float, budget: float) -> CertifyResult:
        res = self.solver.certify(r, e, center=self.last_pose, linear_radius=lin, angular_radius=ang, budget_s=budget)
        self._times.append(res.time_s)
        self._verdicts[res.status] += 1
        self._last_verdict = res.status
        return res

    def _process(self, m: Measurement, now_ns: int | None = None) -> SampleOutcome:
        self._samples += 1
        try:
            r, e, stamp = self._validate(m, now_ns=now_ns)
        except _Rejected as exc:
            return self._reject(m.stamp_ns, exc.reason, str(exc), now_ns)
        self._accepted += 1
        if self._last_valid is not None:
            self._note_interval(stamp - self._last_valid.stamp_ns)
        self._last_valid = m
        self._latest_ns = max(self._latest_ns, stamp)
        if self.latched:
            return self._outcome(stamp, True, None, f"stopped ({self.stop_reason.value}): sample kept for reset, not certified")
        if not self.localised:
            return self._outcome(stamp, True, None, "not localised: sample kept, not certified")
        if self.stopped:
            return self._recover(r, e, stamp, now_ns)
        if self._grace_expired(now_ns if now_ns is not None else stamp):
            # the first sample after a long silence (the caller could not check meanwhile: it was frozen, or
            # this is a replay): try to recover on it at once; the stop is published only if that fails
            if self._pending is None:
                self._pending = (StopReason.STALE_INPUT, "stale input: no valid sample", stamp)
                self._missed_by[StopReason.STALE_INPUT.value] += 1
            return self._recover(r, e, stamp, now_ns)
        cfg = self.config
        lin, ang = self._ball(stamp)
        budget = cfg.relocalise_budget_s if self.acquiring else cfg.time_budget_s
        try:
            res = self._certify(r, e, lin, ang, budget)
        except InputError as exc:  # validated above; anything left is still bad input
            return self._reject(stamp, StopReason.INVALID_INPUT, str(exc), now_ns)
        if res.status is Verdict.UNIQUE:
            self._certified(res, stamp, None, now_ns)
            if self.acquiring and (res.boxes == 0 or res.time_s <= cfg.time_budget_s):
                self.acquiring = False  # back in the real-time regime
            return self._outcome(stamp, True, res, res.reason, res.time_s)
        message = f"{res.status.value}: {res.reason}"
        if res.status is Verdict.UNDECIDED and res.timed_out:
            self._soft(StopReason.DEADLINE, message, stamp, now_ns if now_ns is not None else stamp)
        else:
            self._latch(_VERDICT_STOP[res.status], message, stamp)
        return self._outcome(stamp, True, res, message, res.time_s)

    def _recover(self, r, e, stamp: int, now_ns: int | None) -> SampleOutcome:
        """One attempt to end a soft stop (or an uncertified stretch past its
        grace time) with a proof (module docstring)."""
        cfg = self.config
        t0 = time.perf_counter()
        lin, ang = self._ball(stamp)
        why = ""
        if lin <= cfg.recovery_radius_m or self.acquiring:
            res = self._certify(r, e, lin, ang, cfg.relocalise_budget_s)
            if res.status is Verdict.UNIQUE:
                note = self._certified(res, stamp, "certify", now_ns)
                self.acquiring = bool(note) or not (res.boxes == 0 or res.time_s <= cfg.time_budget_s)
                msg = f"recovered by certify in the ball of {lin:.4g} m, {ang:.4g} rad: {res.reason}{note}"
                return self._outcome(stamp, True, res, msg, res.time_s)
            if res.status is Verdict.NONE or (res.status is Verdict.UNDECIDED and not res.timed_out):
                # no pose in reach, or a structural reason (a singularity) that a later, larger ball keeps
                message = f"{res.status.value}: {res.reason} (recovery ball {lin:.4g} m, {ang:.4g} rad)"
                self._latch(_VERDICT_STOP[res.status], message, stamp)
                return self._outcome(stamp, True, res, message, res.time_s)
            why = f"certify in the ball of {lin:.4g} m: {res.status.value} ({res.reason}); "
        try:
            sa = self.solver.solve_all(r, e, above_base=cfg.above_base, joint_limits=cfg.joint_limits,
                                       budget_s=cfg.relocalise_budget_s)
        except InputError as exc:
            return self._reject(stamp, StopReason.INVALID_INPUT, str(exc), now_ns)
        ok, verdict = _solve_all_verdict(sa)
        spent = time.perf_counter() - t0
        if ok:
            res = CertifyResult(Verdict.UNIQUE, sa.solutions, verdict, (Proof.SOLVE_ALL,), sa.time_s, sa.boxes, True)
            self._busy_s = spent
            note = self._certified(res, stamp, "solve_all", now_ns)
            self.acquiring = True  # the next ball spans the relocalisation's own time
            return self._outcome(stamp, True, res, f"recovered by solve_all: {why}{verdict}{note}", spent)
        message = f"recovery by solve_all failed: {why}{verdict}"
        if sa.timed_out:  # time alone: try again on a later sample
            self._missed_by[StopReason.DEADLINE.value] += 1
            if not self.stopped:
                self._publish_soft(now_ns if now_ns is not None else stamp)
        else:
            reason = StopReason.NO_SOLUTION if sa.complete and not sa.solutions else (
                StopReason.NOT_LOCALISED if sa.complete else StopReason.UNDECIDED)
            self._latch(reason, message, stamp)
        return self._outcome(stamp, True, None, message, spent)

    def reject(self, stamp_ns: int, message: str, reason: StopReason = StopReason.INVALID_INPUT,
               now_ns: int | None = None) -> SampleOutcome:
        """Record a sample rejected before it became a :class:`Measurement`
        (by a message adapter: unknown joint names, an unmatched size), or
        an error-bound message that cannot be used
        (:attr:`StopReason.INVALID_ERRORS`). Counted exactly like a rejected
        sample: soft reasons are dropped within the grace time, hard ones
        latch."""
        if reason not in (StopReason.INVALID_INPUT, StopReason.TIME_BACKWARDS, StopReason.INVALID_ERRORS):
            raise ValueError(f"a rejection is invalid_input, time_backwards or invalid_errors, not {reason.value}")
        self._samples += 1
        return self._reject(stamp_ns, reason, message, now_ns)

    def check_stale(self, now_ns: int) -> SampleOutcome | None:
        """Publish the soft stop when no sample has been certified for
        ``max_uncertified_s`` (less the excused stalls) by ``now_ns``, on
        the stamps' clock (the node passes its ROS clock every 10 ms; a
        replay, the record time). The cause is the first soft cause since the
        last certified sample, or :attr:`StopReason.STALE_INPUT` when no
        sample came. Returns None when nothing changed."""
        if self.stopped or not self.localised:
            return None
        self._latest_ns = max(self._latest_ns, int(now_ns))
        if not self._grace_expired(now_ns):
            return None
        self._publish_soft(now_ns)
        return self._outcome(now_ns, False, None, self._stop_cause[0] if self._stop_cause else "stale input")

    # -- relocalisation ---------------------------------------------------------
    def localise(
        self, m: Measurement | None = None, initial_pose: Pose | None = None, now_ns: int | None = None
    ) -> SampleOutcome:
        """Relocalise (module docstring); the outcome carries the certificate.

        ``m`` None uses the last valid sample seen. The tracker first drops
        its localisation (a reset while running stops it until proven
        again), then resumes only on a proof of exactly one pose. On success
        ``result`` is a ``unique`` :class:`CertifyResult` (from ``solve_all``
        its proofs are ``(Proof.SOLVE_ALL,)``), so a caller can publish it.

        With ``now_ns`` (the node's clock) the sample must also be current:
        one older than ``max_uncertified_s`` (plus the relocalisation's own
        time) leaves the stop published, as stale input, until a current
        sample is certified (by itself, with ``auto_recover``).
        """
        t0 = time.perf_counter()
        try:
            o = self._localise(m, initial_pose, now_ns)
        finally:
            self._busy_s = time.perf_counter() - t0
        if o.stop and not self.latched and not self.localised:
            self._stop_cause = (o.message, o.stamp_ns)  # why this relocalisation did not resume
        return o

    def _localise(self, m: Measurement | None, initial_pose: Pose | None, now_ns: int | None = None) -> SampleOutcome:
        t_start = time.perf_counter()
        self.start_attempted = True
        if initial_pose is not None and not isinstance(initial_pose, Pose):
            raise TypeError(f"initial_pose must be a Pose, got {type(initial_pose).__name__}")
        if not self.stopped:  # a reset while tracking: a stop of its own
            self._stops += 1
            self._stops_by[StopReason.NOT_LOCALISED.value] += 1
            self._open_episode(StopReason.NOT_LOCALISED, "relocalising", 0, hard=True)
        self.stopped, self.stop_reason, self.latched, self.acquiring = True, StopReason.NOT_LOCALISED, False, False
        self.localised = False
        self._pending = None
        if m is None:
            m = self._last_valid
            if m is None:
                self._reloc_fail += 1
                return self._outcome(0, False, None, "no measurement received yet")
        try:
            # equal stamps are fine here: relocalising on the last sample itself
            r, e, stamp = self._validate(m, allow_equal=True, now_ns=now_ns)
        except _Rejected as exc:
            self._reloc_fail += 1
            self._rejected += 1
            self._rejected_by[exc.reason.value] += 1
            return self._outcome(m.stamp_ns, False, None, f"relocalisation refused: {exc}")
        self._last_valid = m
        cfg = self.config
        timed_out = False
        try:
            if initial_pose is not None:
                centre = make_pose(initial_pose.position, initial_pose.orientation)
                res = self.solver.certify(
                    r, e, center=centre, linear_radius=cfg.initial_pose_linear_radius,
                    angular_radius=cfg.initial_pose_angular_radius, budget_s=cfg.relocalise_budget_s,
                )
                ok = res.status is Verdict.UNIQUE
                how = f"around the initial pose ({cfg.initial_pose_linear_radius:g} m, {cfg.initial_pose_angular_radius:g} rad)"
                why = res.reason if ok else f"{res.status.value}: {res.reason}"
                t, timed_out = res.time_s, res.timed_out
            else:
                sa = self.solver.solve_all(
                    r, e, above_base=cfg.above_base, joint_limits=cfg.joint_limits,
                    budget_s=cfg.relocalise_budget_s,
                )
                ok, why = _solve_all_verdict(sa)
                how = "by solve_all"
                t, timed_out = sa.time_s, sa.timed_out
                res = (
                    CertifyResult(Verdict.UNIQUE, sa.solutions, why, (Proof.SOLVE_ALL,), sa.time_s, sa.boxes, True)
                    if ok else None
                )
        except InputError as exc:
            self._reloc_fail += 1
            return self._outcome(stamp, False, None, f"relocalisation refused: {exc}")
        if not ok:
            self._reloc_fail += 1
            message = f"relocalisation {how} failed: {why}"
            if not timed_out or not cfg.auto_recover:  # a proof of no pose, or of an ambiguity: needs a reset
                self._latch(StopReason.NOT_LOCALISED, message, stamp)
            return self._outcome(stamp, True, None, message, t)
        self._reloc_ok += 1
        self._busy_s = time.perf_counter() - t_start
        note = self._certified(res, stamp, "reset", now_ns)
        self.acquiring = True
        if note:
            self._stop_cause = (f"relocalised {how}, but the sample is stale input{note}", stamp)
            self.stop_reason = StopReason.STALE_INPUT
        return self._outcome(stamp, True, res, f"relocalised {how}: {why}{note}", t)

    def reset(
        self, m: Measurement | None = None, initial_pose: Pose | None = None, now_ns: int | None = None
    ) -> tuple[bool, str]:
        """:meth:`localise`, answered as ``(resumed, reason)``."""
        o = self.localise(m, initial_pose, now_ns)
        return (not o.stop, o.message)

    def step(self, m: Measurement, initial_pose: Pose | None = None, now_ns: int | None = None) -> SampleOutcome:
        """:meth:`process` with the start-up rule: while not localised and
        not latched, a valid sample triggers :meth:`localise` on it (with
        ``initial_pose`` when given): the first sample, and, with
        ``auto_recover``, every later one after a localisation cut short by
        its budget. The node and the replay call this.

        With ``now_ns`` (the receive time on the stamps' clock: the node's
        clock, a bag's record time), the grace time is checked too, as by
        :meth:`check_stale`.
        """
        o = self.process(m, now_ns)  # validates, counts and remembers the sample
        if not self.localised and not self.latched and o.accepted:
            return self.localise(m, initial_pose, now_ns)
        if now_ns is not None and not o.stop:
            o = self.check_stale(now_ns) or o
        return o

    # -- statistics -------------------------------------------------------------------
    @property
    def stats(self) -> TrackerStats:
        """A frozen snapshot of the counters (cheap; the node calls it a few
        times a second)."""
        if self._times:
            t = np.fromiter(self._times, dtype=float)
            p50, p99, tmax = (float(v) for v in np.percentile(t, [50, 99, 100]))
        else:
            p50 = p99 = tmax = None
        lv = self._last_valid
        errs = tuple(float(x) for x in lv.errors) if lv is not None else None
        cause = self._stop_cause if self.stopped else None
        uncertified = 0.0
        if self.localised and self.last_stamp_ns and (self._pending is not None or self.stopped):
            uncertified = max(0.0, (self._latest_ns - self.last_stamp_ns) * 1e-9)
        return TrackerStats(
            samples=self._samples,
            accepted=self._accepted,
            unique=self._verdicts[Verdict.UNIQUE],
            multiple=self._verdicts[Verdict.MULTIPLE],
            none=self._verdicts[Verdict.NONE],
            undecided=self._verdicts[Verdict.UNDECIDED],
            rejected=self._rejected,
            rejected_by_reason=types.MappingProxyType(dict(self._rejected_by)),
            stops=self._stops,
            stops_by_reason=types.MappingProxyType(dict(self._stops_by)),
            relocalisations=self._reloc_ok,
            relocalisation_failures=self._reloc_fail,
            solve_time_p50_s=p50,
            solve_time_p99_s=p99,
            solve_time_max_s=tmax,
            last_position_half_width_m=self._last_hw,
            last_orientation_bound_rad=self._last_ob,
            last_verdict=self._last_verdict,
            last_message=self._last_message,
            errors=errs,
            stopped=self.stopped,
            stop_reason=self.stop_reason,
            acquiring=self.acquiring,
            stop_message=cause[0] if cause else "",
            stop_stamp_ns=cause[1] if cause else 0,
            latched=self.latched,
            missed_by_reason=types.MappingProxyType(dict(self._missed_by)),
            soft_stops=self._soft_stops,
            hard_stops=self._hard_stops,
            rides=self._rides,
            recoveries=sum(self._recovered_by.values()),
            recoveries_by=types.MappingProxyType(dict(self._recovered_by)),
            longest_uncertified_s=self._longest_gap_s,
            stopped_s=self._stopped_s,
            excused_stall_s=self._excused_total_s,
            uncertified_s=uncertified,
            episodes=tuple(self._episodes),
        )


def _int_stamp(stamp) -> int:
    return int(stamp) if isinstance(stamp, numbers.Integral) and not isinstance(stamp, bool) else 0


def _solve_all_verdict(sa: SolveAllResult) -> tuple[bool, str]:
    """Resume only on a complete search with exactly one solution."""
    n = len(sa.solutions)
    if not sa.complete:
        return False, f"search incomplete ({sa.reason}); {n} solution(s) found so far"
    if n == 1:
        return True, f"exactly one solution after the filters, search complete ({sa.boxes} boxes, {sa.time_s:.3g} s)"
    if n == 0:
        return False, "no solution matches the readings (search complete)"
    return False, f"{n} certified solutions match the readings: ambiguous (give initial_pose, or tighter filters)"
