"""Per-sample logic of the node: validate, certify in the reachable ball,
latch the stop. Plain Python, no rclpy (STYLE lesson 10): the live node
(:mod:`gough_dk_ros.ros.node`) and the offline bag replay call exactly this code,
so their verdicts are the same.

One sample goes through :meth:`Tracker.process`:

1. **Validation** (never raises). A sample is rejected, counted, and the stop
   latched, when: the readings or half-widths are not 6 finite numbers, a
   half-width is negative, ``reading + leg_offset <= 0``, the stamp is not a
   positive integer (a zero stamp is an unset ``header.stamp``), the stamp is
   not strictly after the last valid sample's (equal: a duplicate; earlier:
   time went backwards, :attr:`StopReason.TIME_BACKWARDS`), or a length is
   outside the robot's leg range by more than its half-width. A rejected
   sample never yields a pose.
2. **While stopped**, a valid sample is remembered (a later :meth:`reset`
   relocalises on it) but not certified.
3. **While running**, the ball is the set of poses reachable since the last
   certified pose (Merlet §4.1, the "tracking" use of the certified solver)::

       dt             = (stamp - last_stamp) s
       linear_radius  = max_linear_velocity  * dt + linear_margin  + sqrt(3) h
       angular_radius = max_angular_velocity * dt + angular_margin + o   (<= pi)

   centred on the last certified pose estimate; ``h`` (largest position
   half-width) and ``o`` (orientation bound) of its certified enclosure add
   the distance from the estimate to any pose in that enclosure, which
   matters under uncertain geometry (a solution region). Then :meth:`DKSolver.certify` decides.
   ``unique`` publishes; ``multiple``, ``none`` and ``undecided`` latch the
   stop with :attr:`StopReason.MULTIPLE`, :attr:`~StopReason.NO_SOLUTION`,
   :attr:`~StopReason.UNDECIDED` and the core's reason.

The margins cover what the velocity bound does not: jitter of the stamps
(a stamp a little late makes ``dt`` too small), model error (the true
platform is not exactly the model) and sensor effects not in the half-widths.
They are engineering allowances, not proofs; the certificate itself is exact
for the model and the half-widths.

**The stop stays latched** until a successful :meth:`reset` (or
:meth:`localise`). Relocalisation resumes tracking only on a proof that the
measurement has exactly one solution: either :meth:`DKSolver.solve_all` with
a complete search and exactly one solution after the filters, or, with an
``initial_pose``, a ``unique`` certify verdict in the ball of
:data:`RESET_LINEAR_RADIUS_M` / :data:`RESET_ANGULAR_RADIUS_RAD` around it
(the operator asserts that the platform is within that ball).

**Start-up** follows the same rule: :meth:`Tracker.step` localises on the
first valid sample (once; after a failure only a reset relocalises), then
behaves like :meth:`process`. The node and the replay both call ``step``.

**Acquisition.** Right after a relocalisation the next sample can be far
away in time (a live caller receives nothing while ``solve_all`` runs, so
``dt`` is the relocalisation time). Its ball is large, and certifying it
takes longer than the real-time budget. Until one sample certifies
``unique`` within ``time_budget_s``, or by the core's fast path (Newton and
a uniqueness region covering the ball, no branch-and-prune), the tracker is
*acquiring* and gives each sample ``relocalise_budget_s``; the verdicts are
exactly as rigorous, only slower. Each certified sample shrinks the next ``dt``, so a live
tracker converges back to the real-time regime.

Units: metres, radians, seconds; stamps are integer nanoseconds.
"""

from __future__ import annotations

import collections
import enum
import math
import numbers
import time
import types
from dataclasses import dataclass
from typing import Mapping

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
    "SampleOutcome",
    "TrackerConfig",
    "TrackerStats",
    "Tracker",
    "RESET_LINEAR_RADIUS_M",
    "RESET_ANGULAR_RADIUS_RAD",
    "STATS_WINDOW",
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
:class:`TrackerStats` (2 s at 500 Hz)."""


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
            try:
                arr = np.array(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                continue  # left as is; process() rejects it
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


class StopReason(enum.Enum):
    """Why the stop is latched; :attr:`NONE` while running."""

    NONE = "none"  #: running: the last sample was certified unique
    NOT_LOCALISED = "not_localised"  #: start-up, or a relocalisation that did not prove a unique pose
    MULTIPLE = "multiple"  #: two or more poses in the ball match the readings
    NO_SOLUTION = "no_solution"  #: no pose in the ball matches: a fault, or motion beyond the limits
    UNDECIDED = "undecided"  #: the core could not decide within its budget (or near a singularity)
    INVALID_INPUT = "invalid_input"  #: a sample (or error message) failed validation
    STALE_INPUT = "stale_input"  #: no valid sample for ``max_sample_gap_s``
    TIME_BACKWARDS = "time_backwards"  #: a stamp not strictly after the last valid one (incl. duplicates)


_VERDICT_STOP = {
    Verdict.MULTIPLE: StopReason.MULTIPLE,
    Verdict.NONE: StopReason.NO_SOLUTION,
    Verdict.UNDECIDED: StopReason.UNDECIDED,
}


@dataclass(frozen=True, eq=False)
class SampleOutcome:
    """What one call did.

    Attributes
    ----------
    stamp_ns: the sample's stamp (0 when it had none usable; for
        :meth:`Tracker.check_stale` the ``now_ns`` it was given).
    accepted: True when the sample passed validation; False for a rejected
        sample (never solved) or a stale/failed check.
    result: the core's verdict when the sample was certified (also the
        relocalisation's certificate, as a ``unique`` result, after a
        successful :meth:`Tracker.localise`); None otherwise.
    stop: the latched stop state after this call.
    stop_reason: why the stop is latched (:attr:`StopReason.NONE` when
        running). It names the *first* cause since the last successful
        relocalisation; ``message`` says what this call saw.
    message: a human-readable sentence.
    solve_time_s: wall time spent in the core (0 when not solved).
    """

    stamp_ns: int
    accepted: bool
    result: CertifyResult | None
    stop: bool
    stop_reason: StopReason
    message: str
    solve_time_s: float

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
    time_budget_s: 0.004 s per certify: two periods at 500 Hz. A sample the
        core cannot decide in time is "undecided" and stops. > 0.
    max_sample_gap_s: 0.05 s (25 periods at 500 Hz) without a valid sample
        is stale input and stops (:meth:`Tracker.check_stale`). > 0.
    above_base: True: relocalisation keeps only poses with the platform above
        the base (removes the mirror assembly modes of planar robots).
    joint_limits: True: relocalisation keeps only poses within the base joint
        limits (when the robot has joint axes).
    relocalise_budget_s: 10 s for a relocalisation (and for each sample
        while acquiring); not real-time, the platform is at rest. > 0.
    max_future_s: 0.1 s: a stamp further ahead of the clock (the node's,
        a replay's record time, else the wall clock) is invalid input. A
        sample from the future would otherwise become the last valid one, and
        every real sample after it would look like time going backwards. > 0.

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
    max_sample_gap_s: float = 0.05
    above_base: bool = True
    joint_limits: bool = True
    relocalise_budget_s: float = 10.0
    max_future_s: float = 0.1

    def __post_init__(self) -> None:
        _check_number("max_linear_velocity", self.max_linear_velocity, positive=True)
        _check_number("max_angular_velocity", self.max_angular_velocity, positive=True)
        _check_number("linear_margin", self.linear_margin, positive=False)
        _check_number("angular_margin", self.angular_margin, positive=False, upper=math.pi)
        _check_number("time_budget_s", self.time_budget_s, positive=True)
        _check_number("max_sample_gap_s", self.max_sample_gap_s, positive=True)
        _check_number("relocalise_budget_s", self.relocalise_budget_s, positive=True)
        _check_number("max_future_s", self.max_future_s, positive=True)
        for name in ("above_base", "joint_limits"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InputError(f"{name} must be a boolean, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class TrackerStats:
    """Snapshot of a tracker's counters (for diagnostics and summaries).

    Attributes
    ----------
    samples: calls of process/step (every sample, valid or not).
    accepted: samples that passed validation.
    unique, multiple, none, undecided: certify verdicts while tracking.
    rejected: rejected samples; ``rejected_by_reason`` splits them by
        :class:`StopReason` value (``invalid_input``, ``time_backwards``).
    stops: times the stop was latched; ``stops_by_reason`` by reason.
    relocalisations, relocalisation_failures: successful and failed
        :meth:`Tracker.localise` / :meth:`Tracker.reset` calls.
    solve_time_p50_s, solve_time_p99_s, solve_time_max_s: over the last
        :data:`STATS_WINDOW` certify calls (None before the first).
    last_position_half_width_m: largest half-width of the last certified
        position bounds around the pose; last_orientation_bound_rad: the last
        orientation bound (None before the first certified pose).
    last_verdict: the last certify verdict; last_message: the last outcome's
        message.
    errors: the half-widths of the last valid sample (m), None before one.
    stopped, stop_reason, acquiring: the current state.
    stop_message, stop_stamp_ns: while stopped, what latched the stop (the
        message of the sample or check that caused it) and that sample's
        stamp (0 if none); kept until a relocalisation succeeds, whatever
        samples come after.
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

    Public state (read-only): :attr:`stopped`, :attr:`stop_reason`,
    :attr:`last_pose` (the last certified pose), :attr:`last_stamp_ns` (its
    stamp), :attr:`acquiring`, :attr:`stats`.

    Not thread-safe: call it from one thread (the node uses one executor
    thread).
    """

    def __init__(self, solver: DKSolver, config: TrackerConfig = TrackerConfig()):
        if not isinstance(solver, DKSolver):
            raise TypeError(f"solver must be a DKSolver, got {type(solver).__name__}")
        self.solver = solver
        self.config = config
        self.stopped: bool = True
        self.stop_reason: StopReason = StopReason.NOT_LOCALISED
        self.last_pose: Pose | None = None
        self.last_stamp_ns: int | None = None
        self.acquiring: bool = False
        self.start_attempted: bool = False
        self._last_valid: Measurement | None = None
        self._busy_s = 0.0
        self._samples = self._accepted = self._rejected = self._stops = 0
        self._verdicts = {v: 0 for v in Verdict}
        self._rejected_by: collections.Counter[str] = collections.Counter()
        self._stops_by: collections.Counter[str] = collections.Counter()
        self._reloc_ok = self._reloc_fail = 0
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

    # -- validation -----------------------------------------------------------
    def _validate(
        self, m: Measurement, *, allow_equal: bool = False, now_ns: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, int]:
        if not isinstance(m, Measurement):
            raise TypeError(f"expected a Measurement, got {type(m).__name__}")
        r, e = m.lengths, m.errors
        for name, a in (("lengths", r), ("errors", e)):
            if not (isinstance(a, np.ndarray) and a.dtype.kind == "f"):
                raise _Rejected(StopReason.INVALID_INPUT, f"{name} are not numbers")
            if a.shape != (N_LEGS,):
                raise _Rejected(StopReason.INVALID_INPUT, f"{name}: expected {N_LEGS} values, got shape {a.shape}")
            values = a.tolist()
            if not all(map(math.isfinite, values)):
                i = next(i for i, v in enumerate(values) if not math.isfinite(v))
                raise _Rejected(StopReason.INVALID_INPUT, f"{name}: leg {i} is {values[i]!r} (NaN or infinite)")
        el = e.tolist()
        if min(el) < 0:
            i = next(i for i, v in enumerate(el) if v < 0)
            raise _Rejected(StopReason.INVALID_INPUT, f"errors: leg {i} half-width {el[i]!r} m is negative")
        stamp = m.stamp_ns
        if isinstance(stamp, (bool, np.bool_)) or not isinstance(stamp, numbers.Integral):
            raise _Rejected(StopReason.INVALID_INPUT, f"stamp must be integer nanoseconds, got {stamp!r}")
        stamp = int(stamp)
        if stamp <= 0:
            raise _Rejected(StopReason.INVALID_INPUT, f"stamp {stamp} ns is not positive (header.stamp not set?)")
        offsets = self.solver.robot.leg_offsets
        nonpositive = [i for i, (v, o) in enumerate(zip(r.tolist(), offsets.tolist())) if not v + o > 0]
        if nonpositive:
            i = nonpositive[0]
            raise _Rejected(
                StopReason.INVALID_INPUT,
                f"leg {i}: reading {float(r[i])!r} m gives a non-positive length with offset {float(offsets[i])!r} m",
            )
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
        # the core's own range test (one place computes it, STYLE lesson 12)
        if leg_out_of_range(self.solver.robot, r, e) >= 0:
            raise _Rejected(StopReason.INVALID_INPUT, self.solver.out_of_range(r, e))
        return r, e, stamp

    # -- state changes ----------------------------------------------------------
    def _latch(self, reason: StopReason, message: str = "", stamp=0) -> None:
        """Latch the stop for ``reason``; ``message`` and ``stamp`` (the
        sample that caused it) are kept until the next relocalisation."""
        if not self.stopped:
            self.stopped = True
            self.stop_reason = reason
            self.acquiring = False
            self._stops += 1
            self._stops_by[reason.value] += 1
            self._stop_cause = (message, _int_stamp(stamp))

    def _outcome(self, stamp, accepted, result, message, solve_time=0.0) -> SampleOutcome:
        self._last_message = message
        s = _int_stamp(stamp)
        return SampleOutcome(s, accepted, result, self.stopped, self.stop_reason, message, float(solve_time))

    def _reject(self, stamp, reason: StopReason, message: str) -> SampleOutcome:
        self._rejected += 1
        self._rejected_by[reason.value] += 1
        self._latch(reason, f"rejected: {message}", stamp)
        return self._outcome(stamp, False, None, f"rejected: {message}")

    def _record_solution(self, result: CertifyResult) -> None:
        sol = result.solutions[0]
        b = sol.position_bounds.tolist()
        self._last_hw = max(max(p - lo, hi - p) for p, (lo, hi) in zip(sol.pose.position.tolist(), b))
        self._last_ob = float(sol.orientation_bound)

    # -- per sample ---------------------------------------------------------------
    def process(self, m: Measurement, now_ns: int | None = None) -> SampleOutcome:
        """Validate one sample and, while running, certify it (module docstring).

        ``now_ns``: the clock the stamps are on (default the wall clock), for
        the ``max_future_s`` check. Never raises for a bad measurement; a
        ``TypeError`` for something that is not a :class:`Measurement` is a
        programming error.
        """
        t0 = time.perf_counter()
        try:
            return self._process(m, now_ns)
        finally:
            self._busy_s = time.perf_counter() - t0

    def _process(self, m: Measurement, now_ns: int | None = None) -> SampleOutcome:
        self._samples += 1
        try:
            r, e, stamp = self._validate(m, now_ns=now_ns)
        except _Rejected as exc:
            return self._reject(m.stamp_ns, exc.reason, str(exc))
        self._accepted += 1
        self._last_valid = m
        if self.stopped:
            return self._outcome(stamp, True, None, f"stopped ({self.stop_reason.value}): sample kept for reset, not certified")
        cfg = self.config
        dt = (stamp - self.last_stamp_ns) * 1e-9
        # The true last pose lies anywhere in the last certified enclosure
        # (a region under uncertain geometry), not only at its estimate.
        lin = cfg.max_linear_velocity * dt + cfg.linear_margin + _SQRT3_UP * (self._last_hw or 0.0)
        ang = min(cfg.max_angular_velocity * dt + cfg.angular_margin + (self._last_ob or 0.0), math.pi)
        budget = cfg.relocalise_budget_s if self.acquiring else cfg.time_budget_s
        try:
            res = self.solver.certify(
                r, e, center=self.last_pose, linear_radius=lin, angular_radius=ang, budget_s=budget
            )
        except InputError as exc:  # validated above; anything left is still bad input
            return self._reject(stamp, StopReason.INVALID_INPUT, str(exc))
        self._times.append(res.time_s)
        self._verdicts[res.status] += 1
        self._last_verdict = res.status
        if res.status is Verdict.UNIQUE:
            self.last_pose = res.pose
            self.last_stamp_ns = stamp
            self._record_solution(res)
            if self.acquiring and (res.boxes == 0 or res.time_s <= cfg.time_budget_s):
                self.acquiring = False  # back in the real-time regime
            return self._outcome(stamp, True, res, res.reason, res.time_s)
        message = f"{res.status.value}: {res.reason}"
        self._latch(_VERDICT_STOP[res.status], message, stamp)
        return self._outcome(stamp, True, res, message, res.time_s)

    def reject(self, stamp_ns: int, message: str, reason: StopReason = StopReason.INVALID_INPUT) -> SampleOutcome:
        """Record a sample rejected before it became a :class:`Measurement`
        (by a message adapter: unknown joint names, an unmatched size, a bad
        error message). Counted and latched exactly like a rejected sample."""
        if reason not in (StopReason.INVALID_INPUT, StopReason.TIME_BACKWARDS):
            raise ValueError(f"a rejection is invalid_input or time_backwards, not {reason.value}")
        self._samples += 1
        return self._reject(stamp_ns, reason, message)

    def check_stale(self, now_ns: int) -> SampleOutcome | None:
        """Latch :attr:`StopReason.STALE_INPUT` when running and no valid
        sample has been seen for ``max_sample_gap_s``.

        ``now_ns`` is on the stamps' clock (the node passes its ROS clock;
        a replay, the record time). A caller that solves on the thread that
        receives samples cannot receive any while it solves, so the wall time
        of the tracker's last call is added to the allowed gap. Returns None
        when nothing changed (already stopped, or not stale).
        """
        if self.stopped or self.last_stamp_ns is None:
            return None
        gap = (int(now_ns) - self.last_stamp_ns) * 1e-9
        allowed = self.config.max_sample_gap_s + self._busy_s
        if gap <= allowed:
            return None
        message = f"stale input: no valid sample for {gap:.3f} s (limit {allowed:.3f} s)"
        self._latch(StopReason.STALE_INPUT, message, now_ns)
        return self._outcome(now_ns, False, None, message)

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
        one older than ``max_sample_gap_s`` (plus the relocalisation's own
        time) leaves the stop latched as stale input, so that success means
        tracking has truly resumed.
        """
        t0 = time.perf_counter()
        try:
            o = self._localise(m, initial_pose, now_ns)
        finally:
            self._busy_s = time.perf_counter() - t0
        if now_ns is not None and not o.stop:
            o = self.check_stale(now_ns + round(self._busy_s * 1e9)) or o
        if o.stop and self.stop_reason is StopReason.NOT_LOCALISED:
            self._stop_cause = (o.message, o.stamp_ns)  # why this relocalisation did not resume
        return o

    def _localise(self, m: Measurement | None, initial_pose: Pose | None, now_ns: int | None = None) -> SampleOutcome:
        self.start_attempted = True
        if not self.stopped:
            self._latch(StopReason.NOT_LOCALISED, "relocalising", 0)
        self.stopped, self.stop_reason, self.acquiring = True, StopReason.NOT_LOCALISED, False
        if initial_pose is not None and not isinstance(initial_pose, Pose):
            raise TypeError(f"initial_pose must be a Pose, got {type(initial_pose).__name__}")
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
        try:
            if initial_pose is not None:
                centre = make_pose(initial_pose.position, initial_pose.orientation)
                res = self.solver.certify(
                    r, e, center=centre, linear_radius=RESET_LINEAR_RADIUS_M,
                    angular_radius=RESET_ANGULAR_RADIUS_RAD, budget_s=cfg.relocalise_budget_s,
                )
                ok = res.status is Verdict.UNIQUE
                how = f"around the initial pose ({RESET_LINEAR_RADIUS_M:g} m, {RESET_ANGULAR_RADIUS_RAD:g} rad)"
                why = res.reason if ok else f"{res.status.value}: {res.reason}"
                t = res.time_s
            else:
                sa = self.solver.solve_all(
                    r, e, above_base=cfg.above_base, joint_limits=cfg.joint_limits,
                    budget_s=cfg.relocalise_budget_s,
                )
                ok, why = _solve_all_verdict(sa)
                how = "by solve_all"
                t = sa.time_s
                res = (
                    CertifyResult(Verdict.UNIQUE, sa.solutions, why, (Proof.SOLVE_ALL,), sa.time_s, sa.boxes, True)
                    if ok else None
                )
        except InputError as exc:
            self._reloc_fail += 1
            return self._outcome(stamp, False, None, f"relocalisation refused: {exc}")
        if not ok:
            self._reloc_fail += 1
            return self._outcome(stamp, True, None, f"relocalisation {how} failed: {why}", t)
        self._reloc_ok += 1
        self.stopped, self.stop_reason, self.acquiring = False, StopReason.NONE, True
        self._stop_cause = None
        self.last_pose, self.last_stamp_ns = res.pose, stamp
        self._record_solution(res)
        return self._outcome(stamp, True, res, f"relocalised {how}: {why}", t)

    def reset(
        self, m: Measurement | None = None, initial_pose: Pose | None = None, now_ns: int | None = None
    ) -> tuple[bool, str]:
        """:meth:`localise`, answered as ``(resumed, reason)``."""
        o = self.localise(m, initial_pose, now_ns)
        return (not o.stop, o.message)

    def step(self, m: Measurement, initial_pose: Pose | None = None, now_ns: int | None = None) -> SampleOutcome:
        """:meth:`process` with the start-up rule: until a localisation has
        been attempted, a valid sample triggers :meth:`localise` on it (with
        ``initial_pose`` when given). The node and the replay call this.

        With ``now_ns`` (the receive time on the stamps' clock: the node's
        clock, a bag's record time), a sample that leaves the tracker running
        is then checked with :meth:`check_stale`: a sample already older than
        ``max_sample_gap_s`` is stale input, and the stale outcome is
        returned instead (its pose is not published).
        """
        o = self.process(m, now_ns)  # validates, counts and remembers the sample
        if not self.start_attempted and o.accepted:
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
