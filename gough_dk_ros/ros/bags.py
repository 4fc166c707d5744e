"""``gough-dk replay`` and ``gough-dk play``, and simulated bags.

Bags are read and written by :mod:`gough_dk_ros.ros.bagio` (rosbags: no
rosbag2 and no DDS needed):

- :func:`write_sim_bag` writes what ``sim_legs`` would publish, offline.
- :func:`replay` runs every ``legs`` message of a bag through the node's own
  per-sample logic, offline: the raw CDR becomes an rclpy ``JointState``
  (``rclpy.serialization.deserialize_message``, which needs no DDS), the
  node's adapter turns it into a measurement, and
  :class:`~gough_dk_ros.tracker.Tracker` decides, exactly as in the node.
  The outputs go to a bag with the node's topics, stamped with the input
  stamps.
- :func:`play` republishes the raw CDR of a bag into a live graph at the
  recorded rate, for a real node to consume.

rclpy and rosbags are imported when a function needs them, not when this
module is imported.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..kinematics import rotation_angle
from ..tracker import Measurement
from .bagio import STORAGES, BagError, BagWriter, matching, open_reader, select, to_rosbags

if TYPE_CHECKING:
    from ..robot import Robot
    from .simulator import LegSimulator

__all__ = [
    "BagError",
    "BagWriter",
    "Episode",
    "ReplayRecord",
    "ReplaySummary",
    "STORAGES",
    "play",
    "replay",
    "to_rosbags",
    "write_sim_bag",
]

LEGS_TOPIC = "legs"
TRUTH_TOPIC = "ground_truth"
OUTPUT_TOPICS = ("pose", "pose_with_bounds", "stop")
"""The node's output topics that :func:`replay` writes (same names, same
namespace as the ``legs`` topic it read)."""



def write_sim_bag(
    path: str | os.PathLike[str],
    sim: LegSimulator,
    duration_s: float,
    *,
    storage: str = "mcap",
    leg_names: Sequence[str] | None = None,
    frame_id: str = "base",
) -> int:
    """Write ``duration_s`` seconds of ``sim``'s samples to a bag, without
    DDS: the same ``/legs`` and ``/ground_truth`` messages ``sim_legs``
    publishes, at each sample's stamp. Returns the number of samples."""
    from .simulator import DEFAULT_LEG_NAMES, sample_messages

    names = DEFAULT_LEG_NAMES if leg_names is None else leg_names
    n = 0
    with BagWriter(path, storage) as bag:
        for sample in sim.samples(duration_s):
            legs, truth = sample_messages(sample, names, frame_id)
            bag.write("/" + LEGS_TOPIC, legs, sample.stamp_ns)
            bag.write("/" + TRUTH_TOPIC, truth, sample.stamp_ns)
            n += 1
    return n



# --------------------------------------------------------------------------- #
# Replay
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class ReplayRecord:
    """What the tracker made of one ``legs`` message.

    Attributes
    ----------
    stamp_ns: the message's ``header.stamp``.
    label: the verdict (``unique``, ``multiple``, ``none``, ``undecided``)
        when the core decided (the start-up localisation gives ``unique``);
        else ``rejected`` (invalid input) or ``stopped`` (valid, but the
        stop is latched, or the localisation failed).
    stop: the stop signal after this sample.
    solve_time_s: time spent on the sample (0 when the core was not called).
    position: the certified pose's position, or None unless unique.
    position_bounds: (3, 2) ``[lo, hi]`` of the position, or None.
    orientation: the certified quaternion, or None.
    orientation_bound: certified rotation bound (rad), or None.
    """

    stamp_ns: int
    label: str
    stop: bool
    solve_time_s: float
    position: np.ndarray | None = None
    position_bounds: np.ndarray | None = None
    orientation: np.ndarray | None = None
    orientation_bound: float | None = None


@dataclass(frozen=True)
class Episode:
    """One stop during a replay, and what ended it (the tracker's
    :class:`~gough_dk_ros.tracker.Episode`, in seconds of the bag).

    Attributes
    ----------
    start_s: when the stop was published, seconds after the first sample.
    reason: the :class:`~gough_dk_ros.tracker.StopReason` value.
    message: what published it (the sample's or the check's message).
    resumed_after_s: seconds from the stop until a certified pose ended it,
        None when it did not end.
    hard: True when it latched (it needed a reset: ``reset_after_s``).
    recovered_by: ``certify``, ``solve_all`` (by itself, after a soft
        stop), ``reset`` (a relocalisation of ``reset_after_s``), or None.
    uncertified_s: time without a certified pose, from the last certified
        sample before the stop to the one that ended it (None when open).
    """

    start_s: float
    reason: str
    message: str
    resumed_after_s: float | None = None
    hard: bool = False
    recovered_by: str | None = None
    uncertified_s: float | None = None

    @classmethod
    def of(cls, e: Any, t_first_ns: int) -> "Episode":
        return cls((e.stop_ns - t_first_ns) * 1e-9, e.cause.value, e.message,
                   None if e.end_ns is None else (e.end_ns - e.stop_ns) * 1e-9, e.hard, e.recovered_by, e.duration_s)


@dataclass(frozen=True)
class ReplaySummary:
    """Result of :func:`replay`.

    Attributes
    ----------
    bag: the bag read; out_bag, plot: what was written (or None).
    samples: ``legs`` messages processed.
    counts: records per label (see :attr:`ReplayRecord.label`).
    stops: times the stop latched after running (the tracker's count; the
        stop before the start-up localisation is not one);
        stops_by_reason: the same by :class:`~gough_dk_ros.tracker.StopReason` value.
    relocalisations: successful localisations (start-up included).
    solve_time_p50_s, solve_time_p99_s, solve_time_max_s: over the samples
        on which the core was called (NaN when none).
    truth_compared: unique poses that had a ``ground_truth`` at the same stamp.
    max_position_error_m, max_orientation_error_rad: largest error of those
        poses against the truth (None when none was compared).
    truth_inside: True when the truth was inside the certified position
        bounds and orientation bound every time (None when none was compared).
        A certificate is about the readings: a sensor fault the tracker did
        not catch (a bias within the velocity ball) gives a certified pose
        away from the truth, and False here.
    records: one per sample, in bag order.
    rejections: the rejected samples' reasons (stamps elided) with counts.
    stopped_at_end, stop_reason_at_end, stop_message_at_end: the stop at
        the last sample and what latched it.
    episodes: every stop, in order (:class:`Episode`): a soft one ends by
        itself; with ``reset_after_s`` a latched one is followed by a
        relocalisation, as an operator would do it.
    time_budget_s: the tracker's real-time budget (for the plot).
    """

    bag: str
    samples: int
    counts: Mapping[str, int]
    stops: int
    stops_by_reason: Mapping[str, int]
    relocalisations: int
    solve_time_p50_s: float
    solve_time_p99_s: float
    solve_time_max_s: float
    truth_compared: int
    max_position_error_m: float | None
    max_orientation_error_rad: float | None
    truth_inside: bool | None
    out_bag: str | None = None
    plot: str | None = None
    records: tuple[ReplayRecord, ...] = field(default=(), repr=False)
    rejections: Mapping[str, int] = field(default_factory=dict)
    stopped_at_end: bool = False
    stop_reason_at_end: str = ""
    stop_message_at_end: str = ""
    episodes: tuple[Episode, ...] = ()
    time_budget_s: float | None = None

    @property
    def labels(self) -> list[str]:
        """The verdict sequence, one label per sample."""
        return [r.label for r in self.records]

    def format(self) -> str:
        """The summary as printed by ``gough-dk replay``."""
        n = self.samples
        counts = ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items(), key=lambda kv: -kv[1])) or "none"
        unique = self.counts.get("unique", 0)
        lines = [
            f"bag:          {self.bag}",
            f"samples:      {n}",
            f"verdicts:     {counts}",
            f"certified:    {100.0 * unique / n if n else 0.0:.1f} % unique",
            f"stops:        {self.stops}"
            + (f" ({', '.join(f'{k} {v}' for k, v in sorted(self.stops_by_reason.items()))})" if self.stops else "")
            + (f"; latched at the end: {self.stop_reason_at_end}: {self.stop_message_at_end}" if self.stopped_at_end
               else "; running at the end"),
        ]
        for why, k in sorted(self.rejections.items(), key=lambda kv: -kv[1]):
            lines.append(f"rejected:     {k} x {why}")
        for e in self.episodes:
            kind = "hard" if e.hard else "soft"
            after = ("not resumed" if e.resumed_after_s is None else
                     f"came back by {e.recovered_by} {e.resumed_after_s:.3f} s later"
                     + (f" ({e.uncertified_s:.3f} s without a certified pose)" if e.uncertified_s is not None else ""))
            lines.append(f"episode:      at {e.start_s:.3f} s, {e.reason} ({kind}): {e.message}; {after}")
        if math.isfinite(self.solve_time_p50_s):
            lines.append(f"solve time:   p50 {1e3 * self.solve_time_p50_s:.3f} ms, p99 {1e3 * self.solve_time_p99_s:.3f} ms, "
                         f"max {1e3 * self.solve_time_max_s:.3f} ms")
        else:
            lines.append("solve time:   none (the core never certified a sample)")
        if self.truth_compared:
            lines.append(
                f"vs truth:     {self.truth_compared} poses, largest error {1e6 * self.max_position_error_m:.2f} um, "
                f"{1e3 * self.max_orientation_error_rad:.4f} mrad; truth always inside bounds: "
                f"{'yes' if self.truth_inside else 'NO'}"
            )
        else:
            lines.append("vs truth:     no ground_truth at the stamps of unique poses")
        if self.out_bag:
            lines.append(f"output bag:   {self.out_bag}")
        if self.plot:
            lines.append(f"plot:         {self.plot}")
        return "\n".join(lines)


class _Progress:
    """A progress bar on stderr for long bags: tqdm when installed and stderr
    is a terminal, nothing otherwise (``enabled=False`` switches it off)."""

    def __init__(self, total: int, enabled: bool):
        self._bar = None
        if enabled and total >= 2000 and sys.stderr.isatty():
            try:
                from tqdm import tqdm
            except ImportError:
                return
            self._bar = tqdm(total=total, unit="msg", file=sys.stderr, desc="replay", leave=False)

    def update(self) -> None:
        if self._bar is not None:
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _percentile(values: Sequence[float], q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


def pose_messages(reader: Any, conns: list[Any] | None):
    """``(stamp_ns, position, quaternion)`` of every ``geometry_msgs/PoseStamped``
    on ``conns``, in bag order (the replay's ground truth, a calibration's
    measured poses)."""
    if not conns:
        return
    from msg_adapters.stamps import stamp_to_ns
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    for conn, _, raw in reader.messages(connections=conns):
        msg = ts.deserialize_cdr(raw, conn.msgtype)
        p, q = msg.pose.position, msg.pose.orientation
        yield stamp_to_ns(msg.header.stamp), np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w])


def _truth_at(reader: Any, conns: list[Any] | None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """``stamp_ns -> (position, quaternion)`` of every ground_truth message."""
    return {stamp: (p, q) for stamp, p, q in pose_messages(reader, conns)}


def _record(outcome: Any) -> ReplayRecord:
    """A :class:`ReplayRecord` of a tracker outcome."""
    res = outcome.result
    if res is None:
        label = "stopped" if outcome.accepted else "rejected"
        return ReplayRecord(outcome.stamp_ns, label, outcome.stop, float(outcome.solve_time_s))
    pose = outcome.pose
    if pose is None:
        return ReplayRecord(outcome.stamp_ns, res.status.value, outcome.stop, float(outcome.solve_time_s))
    return ReplayRecord(
        outcome.stamp_ns,
        res.status.value,
        outcome.stop,
        float(outcome.solve_time_s),
        np.array(pose.position, dtype=float),
        np.array(res.position_bounds, dtype=float),
        np.array(pose.orientation, dtype=float),
        float(res.orientation_bound),
    )


def replay(
    bag: str | os.PathLike[str],
    *,
    out_bag: str | os.PathLike[str] | None = None,
    out_storage: str = "mcap",
    plot: str | os.PathLike[str] | None = None,
    robot: Robot | None = None,
    params: Mapping[str, Any] | None = None,
    legs_topic: str = LEGS_TOPIC,
    truth_topic: str = TRUTH_TOPIC,
    progress: bool = True,
    reset_after_s: float | None = None,
) -> ReplaySummary:
    """Run every ``legs`` message of ``bag`` through the node's per-sample
    logic and summarise; see the module docstring.

    Parameters
    ----------
    bag: a rosbag2 bag folder, or a bare ``.mcap`` / ``.db3`` file.
    out_bag: bag folder to create with the node's ``pose``,
        ``pose_with_bounds`` and ``stop`` messages, each at the stamp of the
        ``legs`` message it answers; ``stop`` is written on every change, as
        the node publishes it (latched). None: no output bag.
    out_storage: ``"mcap"`` or ``"sqlite3"``.
    plot: PNG to draw (enclosure size, verdicts and solve time against time).
    robot: the robot model; default the embedded one.
    params: the node's ROS parameters (the ``ros__parameters`` mapping of a
        params file), for the tracker settings; default the node's defaults.
    legs_topic, truth_topic: topic names; a relative name matches in any
        namespace.
    progress: show a progress bar on long bags (on a terminal).
    reset_after_s: None (default): the node's own behaviour, a hard stop
        stays latched (a soft one recovers by itself). A number: an analysis
        mode that relocalises (``~/reset``) at the first sample at least this
        long after each latched stop, as an operator would, so that every
        fault of the bag shows as an :class:`Episode` (0: at the next
        sample).

    Raises
    ------
    BagError
        When the bag cannot be read, lacks the legs topic, or the output
        bag cannot be created.
    """
    reader = open_reader(bag)
    try:
        legs_conns = select(reader, legs_topic, "sensor_msgs/msg/JointState", required=True)
        truth_conns = select(reader, truth_topic, "geometry_msgs/msg/PoseStamped", required=False)
        truth = _truth_at(reader, truth_conns)
        total = sum(c.msgcount for c in legs_conns)
        ns = legs_conns[0].topic[: -len(legs_topic.strip("/").split("/")[-1])]
        session = _ReplaySession(robot, params)
        writer = BagWriter(out_bag, out_storage) if out_bag is not None else None
        records: list[ReplayRecord] = []
        rejections: dict[str, int] = {}
        episodes: list[Any] = []  # the tracker's, every one
        t_first = None
        bar = _Progress(total, progress)
        try:
            tracker = session.tracker
            for _, t_ns, raw in reader.messages(connections=legs_conns):
                t_first = t_ns if t_first is None else t_first
                outcomes, outputs = session.step(raw, t_ns)
                for o in outcomes:
                    if not o.accepted and o.message.startswith("rejected: "):
                        why = _elide_stamps(o.message[len("rejected: "):])
                        rejections[why] = rejections.get(why, 0) + 1
                _follow(tracker, episodes)
                last = tracker.last_episode
                if (reset_after_s is not None and tracker.latched and last is not None and last.end_ns is None
                        and tracker.start_attempted and (t_ns - last.stop_ns) * 1e-9 >= reset_after_s):
                    o, more = session.reset(t_ns)
                    outputs += more
                    _follow(tracker, episodes)
                    if not o.stop:
                        outcomes.append(o)
                records.append(_record(outcomes[-1]))
                if writer is not None:
                    for topic, out_msg, latched, t_out in outputs:
                        writer.write(ns + topic, out_msg, t_out, latched=latched)
                bar.update()
        finally:
            bar.close()
            if writer is not None:
                writer.close()
    finally:
        reader.close()
    t_first = t_first or 0
    eps = tuple(Episode.of(e, t_first) for e in episodes)
    summary = _summarise(os.fspath(bag), records, truth, session.tracker.stats, out_bag, plot)
    summary = replace(summary, rejections=rejections, episodes=eps, time_budget_s=session.tracker.config.time_budget_s)
    if plot is not None:
        plot_records(records, plot, summary=summary, truth=truth)
    return summary


def _follow(tracker: Any, episodes: list[Any]) -> None:
    """Keep every episode of the tracker in ``episodes`` (it keeps only the
    last ones): a new one is appended, a changed open one replaced."""
    if tracker.episodes_opened > len(episodes):
        episodes.append(tracker.last_episode)
    elif episodes and episodes[-1] is not tracker.last_episode:
        episodes[-1] = tracker.last_episode


def _elide_stamps(message: str) -> str:
    """``message`` with its nanosecond stamps (10 digits or more) elided, so
    that the same reason counts once."""
    import re

    return re.sub(r"\d{10,}", "…", message)


def _summarise(bag: str, records: list[ReplayRecord], truth: Mapping[int, Any], stats: Any, out_bag: Any, plot: Any) -> ReplaySummary:
    counts: dict[str, int] = {}
    solve = []
    max_pos: float | None = None
    max_rot: float | None = None
    inside: bool | None = None
    compared = 0
    for r in records:
        counts[r.label] = counts.get(r.label, 0) + 1
        if r.solve_time_s > 0:
            solve.append(r.solve_time_s)
        if r.position is not None and r.stamp_ns in truth:
            tp, tq = truth[r.stamp_ns]
            e_pos = float(np.linalg.norm(r.position - tp))
            e_rot = rotation_angle(r.orientation, tq)
            ok = bool(np.all(r.position_bounds[:, 0] <= tp) and np.all(tp <= r.position_bounds[:, 1]))
            ok = ok and e_rot <= r.orientation_bound
            compared += 1
            max_pos = e_pos if max_pos is None else max(max_pos, e_pos)
            max_rot = e_rot if max_rot is None else max(max_rot, e_rot)
            inside = ok if inside is None else (inside and ok)
    return ReplaySummary(
        bag=bag,
        samples=len(records),
        counts=counts,
        stops=stats.stops,
        stops_by_reason=dict(stats.stops_by_reason),
        relocalisations=stats.relocalisations,
        solve_time_p50_s=_percentile(solve, 50),
        solve_time_p99_s=_percentile(solve, 99),
        solve_time_max_s=max(solve) if solve else math.nan,
        truth_compared=compared,
        max_position_error_m=max_pos,
        max_orientation_error_rad=max_rot,
        truth_inside=inside,
        out_bag=None if out_bag is None else os.fspath(out_bag),
        plot=None if plot is None else os.fspath(plot),
        records=tuple(records),
        stopped_at_end=stats.stopped,
        stop_reason_at_end=stats.stop_reason.value if stats.stopped else "",
        stop_message_at_end=(stats.stop_message or stats.last_message) if stats.stopped else "",
    )


def plot_records(
    records: Sequence[ReplayRecord],
    path: str | os.PathLike[str],
    *,
    summary: ReplaySummary | None = None,
    truth: Mapping[int, Any] | None = None,
) -> None:
    """Write :func:`replay_figure` to a PNG (matplotlib, Agg backend: no
    display needed)."""
    import matplotlib.pyplot as plt

    fig = replay_figure(records, summary=summary, truth=truth)
    fig.savefig(os.fspath(path), dpi=100)
    plt.close(fig)


LABEL_SPACING = 0.03
"""Stops closer than this fraction of the replay's length share one label
in the verdict panel (one line each, one label for the group)."""


def _stop_labels(starts: Sequence[float], reasons: Sequence[str], span: float) -> list[tuple[float, str]]:
    """``(time, text)`` of the stop labels: the stops in order, grouped while
    each starts within :data:`LABEL_SPACING` of the group's first; a group
    of one keeps its reason, a larger one says how many and which reasons."""
    out: list[tuple[float, list[str]]] = []
    gap = LABEL_SPACING * max(span, 1e-9)
    for t, r in sorted(zip(starts, reasons)):
        if out and t - out[-1][0] < gap:
            out[-1][1].append(r)
        else:
            out.append((t, [r]))
    texts = []
    for t, rs in out:
        kinds = sorted(set(rs), key=rs.index)
        texts.append((t, rs[0] if len(rs) == 1 else f"{len(rs)} stops: {', '.join(kinds)}"))
    return texts


def replay_figure(
    records: Sequence[ReplayRecord],
    *,
    summary: ReplaySummary | None = None,
    truth: Mapping[int, Any] | None = None,
):
    """The replay as a figure: enclosure size, verdicts (a row for the
    latched stop, each stop's reason, close stops under one label), solve
    time against the real-time budget, and, when the bag has ground truth,
    the position error beside the certified half-width. Legends sit right
    of the panels, where they cover no data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not records:
        raise InputError("nothing to plot: the bag has no legs messages")
    t0 = records[0].stamp_ns
    t = np.array([(r.stamp_ns - t0) * 1e-9 for r in records])
    half = np.array(
        [np.nan if r.position_bounds is None else 0.5 * float(np.max(r.position_bounds[:, 1] - r.position_bounds[:, 0])) for r in records]
    )
    rot = np.array([np.nan if r.orientation_bound is None else r.orientation_bound for r in records])
    errors = None
    if truth:
        errors = np.array([np.nan if r.position is None or r.stamp_ns not in truth
                           else float(np.max(np.abs(r.position - truth[r.stamp_ns][0]))) for r in records])
        if np.isnan(errors).all():
            errors = None
    labels = sorted({r.label for r in records}, key=lambda s: (s != "unique", s))
    row = {lab: i for i, lab in enumerate(labels)}
    n_panels = 4 if errors is not None else 3
    fig, ax = plt.subplots(n_panels, 1, sharex=True, figsize=(12, 2.5 * n_panels + 0.5))
    if summary is not None:
        n = summary.samples
        title = (f"{os.path.basename(os.path.normpath(summary.bag))}: {n} samples, "
                 f"{100.0 * summary.counts.get('unique', 0) / n if n else 0:.1f} % unique, {summary.stops} stop(s)")
        if summary.stopped_at_end:
            title += f"; latched at the end: {summary.stop_reason_at_end}"
        fig.suptitle(title)
    outside = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
    ax[0].plot(t, half * 1e6, ".", ms=2, label="position half-width [um]")
    ax[0].plot(t, rot * 1e6, ".", ms=2, label="orientation bound [urad]")
    if np.isnan(half).all():
        ax[0].text(0.5, 0.5, "no certified pose", transform=ax[0].transAxes, ha="center", fontsize=9)
    ax[0].set_yscale("log")
    ax[0].set_ylabel("enclosure")
    ax[0].legend(**outside)
    ax[1].scatter(t, [row[r.label] for r in records], s=4, c=[0 if r.label == "unique" else 1 for r in records], cmap="RdYlGn_r", vmin=0, vmax=1)
    stop_t = [ti for ti, r in zip(t, records) if r.stop]
    ax[1].plot(stop_t, [-1] * len(stop_t), "|", color="red", ms=6)
    episodes = summary.episodes if summary is not None else ()
    for e in episodes:
        ax[1].axvline(e.start_s, color="red", lw=0.8, alpha=0.6)
    for start, text in _stop_labels([e.start_s for e in episodes], [e.reason for e in episodes], float(t[-1] - t[0])):
        ax[1].annotate(text, (start, len(labels) + 1.4), fontsize=7, color="red", rotation=90, va="top",
                       xytext=(2, 0), textcoords="offset points")
    ax[1].set_yticks([-1, *range(len(labels))], ["stop latched", *labels])
    ax[1].set_ylim(-1.6, len(labels) + 1.5)  # the top rows hold the stops' labels, above the verdicts
    ax[1].set_ylabel("verdict")
    solve = np.array([r.solve_time_s for r in records])
    ax[2].plot(t[solve > 0], solve[solve > 0] * 1e3, ".", ms=2, label="solve time")
    if summary is not None and summary.time_budget_s:
        ax[2].axhline(summary.time_budget_s * 1e3, color="red", ls="--", lw=1, label=f"budget {summary.time_budget_s * 1e3:g} ms")
    if not (solve > 0).any():
        ax[2].text(0.5, 0.5, "the core was never called (no valid sample)", transform=ax[2].transAxes, ha="center", fontsize=9)
    ax[2].set_yscale("log")
    ax[2].set_ylabel("solve time [ms]")
    ax[2].legend(**outside)
    if errors is not None:
        ax[3].plot(t, errors * 1e6, ".", ms=2, label="error against\nground_truth\n(largest axis) [um]")
        ax[3].plot(t, half * 1e6, ".", ms=1, alpha=0.5, label="certified\nhalf-width [um]")
        ax[3].set_yscale("log")
        ax[3].set_ylabel("position")
        ax[3].legend(**outside)
    ax[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------- #
# The node's per-sample logic, offline. All the glue with node.py, tracker.py
# and msg_adapters is in this section.
# --------------------------------------------------------------------------- #
def load_params(path: str | os.PathLike[str], node_name: str | None = None) -> dict[str, Any]:
    """The ``ros__parameters`` of the node in a ROS parameter file
    (``gough_dk: {ros__parameters: {...}}``, ``/gough_dk``, or the wildcard
    ``/**``; a node entry overrides the wildcard)."""
    from .. import yaml12
    from .node import NODE_NAME

    name = node_name or NODE_NAME
    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{source}: cannot read parameter file: {getattr(exc, 'strerror', None) or exc}") from None
    data = yaml12.parse(text, source, InputError)
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected '{name}: {{ros__parameters: {{...}}}}'")
    out: dict[str, Any] = {}
    found = False
    for key in ("/**", name, "/" + name):
        entry = data.get(key)
        if isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
            out.update(entry["ros__parameters"])
            found = True
    if not found:
        raise InputError(f"{source}: no '{name}' (or '/**') entry with ros__parameters")
    return out


class _ReplaySession:
    """The node's handling of ``legs`` messages, without DDS.

    It builds the tracker, the half-widths, the leg names and the initial
    pose from the node's own parameter parsers (:mod:`gough_dk_ros.ros.node`),
    converts each message with the node's adapter
    (:func:`msg_adapters.joint_state_to_measurement`), calls
    :meth:`Tracker.check_stale` at the message's record time (the node runs
    it on a 10 ms timer) and then :meth:`Tracker.step`, and produces the
    messages :meth:`DKNode._publish` would publish.
    """

    def __init__(self, robot: Robot | None, params: Mapping[str, Any] | None, frame_id: str | None = None):
        import msg_adapters as ad

        from .node import INPUT_MODES, PARAMETERS, load_robot_param, parse_initial_pose, parse_sensor_error, tracker_config
        from ..solver import DKSolver
        from ..tracker import Tracker

        params = dict(params or {})
        unknown = sorted(set(params) - set(PARAMETERS))
        if unknown:
            raise InputError(f"unknown node parameters {unknown} (known: {', '.join(PARAMETERS)})")

        def get(name: str) -> Any:
            return params[name] if name in params else PARAMETERS[name].default

        if get("input_mode") != INPUT_MODES[0]:
            raise InputError(f"replay reads a JointState legs topic: input_mode {get('input_mode')!r} is not supported")
        self.ad = ad
        self.robot = robot if robot is not None else load_robot_param(get("robot_file"))
        self.leg_names = ad.check_leg_names(get("leg_names"))
        self.reader = ad.JointStateReader(self.leg_names)
        self.errors = parse_sensor_error(get("sensor_error"), self.robot)
        self.initial_pose = parse_initial_pose(get("initial_pose"))
        self.frame_id = frame_id or get("frame_id")
        self.tracker = Tracker(DKSolver(self.robot), tracker_config(get))
        self._stop_published: bool | None = None

    @property
    def stopped(self) -> bool:
        return self.tracker.stopped

    def step(self, raw: bytes, record_ns: int) -> tuple[list[Any], list[tuple[str, Any, bool, int]]]:
        """One serialized ``legs`` message recorded at ``record_ns`` (read by
        the node's own :class:`msg_adapters.JointStateReader`): the outcomes
        (a stale-input one, if any, then the sample's) and the node's outputs
        ``(topic, message, latched, t_ns)`` in publish order, ``t_ns`` the
        stamp of the sample they answer."""
        outcomes, outputs = [], []
        if self._stop_published is None:  # the node publishes stop=true at start
            self._stop_published = True
            outputs.append(("stop", self.ad.stop_msg(True), True, record_ns))
        stale = self.tracker.check_stale(record_ns)
        if stale is not None:
            outcomes.append(stale)
        try:
            stamp, lengths = self.reader.read(raw)
        except self.ad.AdapterError as exc:
            outcomes.append(self.tracker.reject(exc.stamp_ns, str(exc), now_ns=record_ns))
        else:  # the node passes its clock
            outcomes.append(self.tracker.step(Measurement(lengths, self.errors, stamp), self.initial_pose, now_ns=record_ns))
        self._outputs(outcomes, record_ns, outputs)
        return outcomes, outputs

    def reset(self, record_ns: int) -> tuple[Any, list[tuple[str, Any, bool, int]]]:
        """What ``~/reset`` does at ``record_ns``: relocalise on the last
        valid sample; the outcome and the outputs, as :meth:`step`."""
        o = self.tracker.localise(None, self.initial_pose, now_ns=record_ns)
        outputs: list[tuple[str, Any, bool, int]] = []
        self._outputs([o], record_ns, outputs)
        return o, outputs

    def _outputs(self, outcomes: list[Any], record_ns: int, outputs: list) -> None:
        for o in outcomes:
            t = o.stamp_ns if o.stamp_ns > 0 else record_ns
            if o.pose is not None:
                outputs.append(("pose", self.ad.pose_stamped(o.result, o.stamp_ns, self.frame_id), False, t))
                outputs.append(("pose_with_bounds", self.ad.pose_with_bounds(o.result, o.stamp_ns, self.frame_id), False, t))
            if o.stop != self._stop_published:
                self._stop_published = o.stop
                outputs.append(("stop", self.ad.stop_msg(o.stop), True, t))


# --------------------------------------------------------------------------- #
# Play
# --------------------------------------------------------------------------- #
def _message_class(msgtype: str) -> Any:
    """The rclpy class of ``pkg/msg/Name``."""
    pkg, _, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {msgtype} is not installed (no Python package {pkg}.msg)") from None


def _play_qos(conn: Any) -> Any:
    """Reliable (it reaches best-effort and reliable subscribers alike);
    transient-local with depth 1 when the recording offered it (``stop``),
    so that late subscribers still get the latched value."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    offered = getattr(conn.ext, "offered_qos_profiles", None) or []
    latched = any(getattr(q.durability, "name", "") == "TRANSIENT_LOCAL" for q in offered)
    if latched:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def play(
    bag: str | os.PathLike[str],
    *,
    rate: float = 1.0,
    topics: Sequence[str] | None = None,
    wait_s: float = 2.0,
    args: Sequence[str] | None = None,
    domain_id: int | None = None,
    clock: bool = False,
    on_message: Callable[[int], None] | None = None,
    warn: Callable[[str], None] = lambda text: print(text, file=sys.stderr),
) -> int:
    """Republish ``bag``'s raw CDR into the live graph at ``rate`` times the
    recorded speed; returns the number of messages published.

    Parameters
    ----------
    rate: speed factor (> 0); 1 is the recorded rate.
    topics: topics to play (relative names match in any namespace);
        default all.
    wait_s: wait up to this long for a subscriber on some played topic
        before starting, so that discovery does not eat the first messages.
    args: ROS arguments for ``rclpy.init`` (e.g. remappings).
    domain_id: DDS domain; default ``ROS_DOMAIN_ID``.
    clock: also publish the bag's time on ``/clock`` (``rosgraph_msgs/Clock``)
        before each message, like ``ros2 bag play --clock``. A node run with
        ``use_sim_time:=true`` then judges stale input on the bag's time;
        without it, the node's clock is the wall clock and the recorded
        stamps are old.
    on_message: called with the running count after each publish.
    warn: gets a line for each played topic that no one subscribes to
        (default: printed on stderr).
    """
    import rclpy
    from rclpy.node import Node

    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"rate must be a finite positive number, got {rate!r}")
    reader = open_reader(bag)
    ctx = rclpy.Context()
    init_kwargs = {} if domain_id is None else {"domain_id": int(domain_id)}
    rclpy.init(args=args, context=ctx, **init_kwargs)
    node = None
    count = 0
    try:
        conns = list(reader.connections)
        if topics:
            chosen = []
            for name in topics:
                found = matching(conns, name)
                if not found:
                    have = ", ".join(sorted({c.topic for c in conns}))
                    raise BagError(f"{reader.path}: no topic {name!r} (topics: {have})")
                chosen += [c for c in found if c not in chosen]
            conns = chosen
        node = Node("gough_dk_play", context=ctx)
        pubs = {}
        for c in conns:
            if c.topic not in pubs:
                pubs[c.topic] = node.create_publisher(_message_class(c.msgtype), c.topic, _play_qos(c))
        clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock

            clock_pub = node.create_publisher(Clock, "/clock", 10)
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and not any(p.get_subscription_count() for p in pubs.values()):
            time.sleep(0.02)
        for topic, p in sorted(pubs.items()):
            if not p.get_subscription_count():
                warn(f"play: no subscriber on {topic} after {wait_s:g} s: nothing will receive it")
        wall0: float | None = None
        bag0 = 0
        for conn, t_ns, raw in reader.messages(connections=conns):
            if wall0 is None:
                wall0, bag0 = time.monotonic(), t_ns
            delay = wall0 + (t_ns - bag0) * 1e-9 / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if clock_pub is not None:
                sec, nsec = divmod(int(t_ns), 1_000_000_000)
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = sec, nsec
                clock_pub.publish(msg)
            pubs[conn.topic].publish(raw)
            count += 1
            if on_message is not None:
                on_message(count)
        time.sleep(0.1)  # let the last messages leave
    finally:
        reader.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return count
