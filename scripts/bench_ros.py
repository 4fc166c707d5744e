#!/usr/bin/env python3
"""ROS benchmark of the node with simulated legs (a table, not a test).

Runs two processes, ``sim_legs`` (at ``--rate``, default 1 kHz) and
``dk_node`` (with its default parameters unless ``--params-file``), for
``--seconds`` (default 60), with this script as the listener in a third, and
prints:

- samples published by ``sim_legs`` and processed by the node (its
  ``/diagnostics`` counters), as counts and as the processed share; the
  node keeps only the newest sample (``legs_queue_depth`` 1), so a sample
  it did not process was skipped while it was busy, never queued;
- how late ``sim_legs`` itself published (it paces on an absolute clock
  and stamps each sample when it publishes it, so its own lateness never
  enters the latency below);
- the node's verdicts: certified (unique) %, stops and their reasons;
- latency from a sample's publish time (its ``header.stamp``) to the
  listener's receipt of the matching ``pose_with_bounds``: DDS twice plus
  the node's work, p50 / p99 / max; and the node's own solve time p50 / p99;
- CPU use of the node process over the run (psutil, or /proc), 100 % = one
  core, and the CPU time of its sample callbacks (its /diagnostics);
- stops by cause and kind (soft: time alone, recovers by itself; hard:
  latched), recoveries and how, the time without a certified pose, the
  node's stalls (its loop silent beyond its timer period) and its garbage
  collections;
- with ``--truth`` (on by default): whether the ground truth was always
  inside the published bounds (covariance diagonal = squared half-widths).

Hard conditions, to show that a timing hiccup is a pause, not a fault:

- ``--stress N``: N busy processes (a Python spin loop each) on the same
  cores, for the whole run;
- ``--freeze-ms 2,5,10,20,30``: once the node tracks, freeze its process
  (SIGSTOP, busy-wait, SIGCONT) ``--freezes-each`` times (default 10) for
  each length, 0.3 s apart; the stops published during the freezes are
  counted apart;
- ``--gap-ms 200``: no sample at all for that long, 5 s into the run (the
  simulator's dropout fault); the table gives how long after the samples
  resume the first certified pose arrives;
- ``--rt``: SCHED_FIFO and ``lock_memory`` for the node (priority 60), the
  simulator (50) and this listener (40, so that its own waits behind the
  busy processes do not count as latency); these machines run as root.

``--demo`` is what ``scripts/demo`` runs: 6 s with a live status line. The
processes run on their own ``ROS_DOMAIN_ID`` (random unless set) with
discovery limited to this machine (random ids are 150..229, clear of the
test files' own domains). The listener runs at a lower CPU priority
(``nice``), so that the node under test and its input get the CPU first.

    .venv/bin/python scripts/bench_ros.py [--seconds 60] [--rate 1000] [--json FILE]
    .venv/bin/python scripts/bench_ros.py --stress 2 --rt
    .venv/bin/python scripts/bench_ros.py --freeze-ms 2,5,10,20,30
    .venv/bin/python scripts/bench_ros.py --demo
"""

from __future__ import annotations

import argparse
import atexit
import json
import math
import os
import random
import re
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from msg_adapters.stamps import stamp_to_ns

from gough_dk_ros.kinematics import rotation_angle
from gough_dk_ros.realtime import RealtimeRequest, apply_realtime

HOME = [0.0, 0.0, 0.512414, 0.0, 0.0, 0.0, 1.0]
"""Home pose of the default robot, where sim_legs starts: the node's
``initial_pose`` (it relocalises in a 5 mm ball around it)."""


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, help="how long sim_legs publishes (default 60; 6 with --demo)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sim_legs rate_hz (default 1000)")
    ap.add_argument("--trajectory", default="circle", help="sim_legs trajectory (default circle)")
    ap.add_argument("--no-truth", dest="truth", action="store_false", help="do not check the ground truth against the bounds")
    ap.add_argument("--demo", action="store_true", help="the scripts/demo preset: 6 s, with a live status line")
    ap.add_argument("--params-file", help="extra parameter file for dk_node (--ros-args --params-file)")
    ap.add_argument("--sim-params-file", help="extra parameter file for sim_legs, e.g. its robot_file when the node's "
                                               "robot_file is a calibrated one")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else random)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--stress", type=int, default=0, metavar="N", help="N busy processes on the same cores (default 0)")
    ap.add_argument("--freeze-ms", default="", metavar="LIST",
                    help="freeze the node for these lengths, e.g. 2,5,10,20,30 (ms), --freezes-each times each")
    ap.add_argument("--freezes-each", type=int, default=10, help="freezes of each length (default 10)")
    ap.add_argument("--gap-ms", type=float, default=0.0, metavar="MS", help="an input gap of MS ms, 5 s into the run")
    ap.add_argument("--rt", action="store_true", help="SCHED_FIFO and locked memory for the node, sim_legs and the listener")
    args = ap.parse_args(argv)
    try:
        args.freezes = [float(v) * 1e-3 for v in args.freeze_ms.split(",") if v.strip()]
    except ValueError:
        ap.error(f"--freeze-ms: expected milliseconds separated by commas, got {args.freeze_ms!r}")
    if any(not (0 < f < 10) for f in args.freezes) or args.freezes_each < 1 or args.stress < 0 or not 0 <= args.gap_ms < 1e5:
        ap.error("--freeze-ms: lengths in (0, 10000) ms; --freezes-each >= 1; --stress >= 0; --gap-ms in [0, 1e5)")
    args.seconds = args.seconds if args.seconds is not None else (6.0 if args.demo else 60.0)
    need = 3.0 + len(args.freezes) * args.freezes_each * FREEZE_SPACING_S
    if args.freezes and args.seconds < need:
        args.seconds = need  # the freezes need the stream running
    return args


GAP_AT_S = 5.0
"""When the ``--gap-ms`` input gap begins (s into the simulated path)."""

FREEZE_SPACING_S = 0.3
"""Time between two freezes of the node (the first comes 2 s into tracking)."""


def freeze(pid: int, seconds: float) -> None:
    """SIGSTOP, a busy wait of ``seconds``, SIGCONT: a loaded machine or a
    page fault, as the node sees it."""
    os.kill(pid, signal.SIGSTOP)
    t = time.perf_counter()
    while time.perf_counter() - t < seconds:
        pass
    os.kill(pid, signal.SIGCONT)


def _pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


class CpuMeter:
    """CPU seconds (user + system) of one process: psutil, else /proc."""

    def __init__(self, pid: int):
        self.pid = pid
        try:
            import psutil

            self._proc = psutil.Process(pid)
        except ImportError:
            self._proc = None

    def seconds(self) -> float | None:
        try:
            if self._proc is not None:
                t = self._proc.cpu_times()
                return t.user + t.system
            fields = Path(f"/proc/{self.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except Exception:  # the process is gone
            return None


class Listener:
    """The third process's node: pose_with_bounds, stop, /diagnostics and,
    with ``truth``, ground_truth. The two 1 kHz topics are taken raw (CDR
    bytes, no conversion to Python messages in the callback): the receipt
    time and the stamp (at a fixed offset in the CDR) are read at once, the
    rest is decoded after the run, so the listener stays cheap and prompt."""

    def __init__(self, ctx, truth: bool):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from std_msgs.msg import Bool

        self.node = Node("bench_listener", context=ctx)
        self.latency_s: list[float] = []
        self.raw_poses: list[bytes] = []
        self.raw_truth: list[bytes] = []
        self.stop: bool | None = None
        self.stop_events: list[tuple[float, bool]] = []  # (monotonic time, new value)
        self.diag: dict[str, str] = {}
        self.diag_messages: list[tuple[float, str]] = []
        stop_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(PoseWithCovarianceStamped, "pose_with_bounds", self._on_pose, 1000, raw=True)
        self.node.create_subscription(Bool, "stop", self._on_stop, stop_qos)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        # always subscribed: its last arrival marks the end of the input stream
        self.keep_truth = truth
        self.gap_watch = False  # keep each pose's receipt time (--gap-ms)
        self.received_ns: dict[int, int] = {}
        self.last_input: float | None = None
        self.node.create_subscription(PoseStamped, "ground_truth", self._on_truth, qos_profile_sensor_data, raw=True)

    @staticmethod
    def _stamp(raw: bytes) -> int:
        sec, nsec = struct.unpack_from("<iI", raw, 4)  # after the 4-byte CDR encapsulation header
        return sec * 1_000_000_000 + nsec

    def _on_pose(self, raw: bytes) -> None:
        now, stamp = time.time_ns(), self._stamp(raw)
        self.latency_s.append((now - stamp) * 1e-9)
        self.raw_poses.append(raw)
        if self.gap_watch and stamp not in self.received_ns:
            self.received_ns[stamp] = now

    def _on_truth(self, raw: bytes) -> None:
        self.last_input = time.monotonic()
        if self.keep_truth:
            self.raw_truth.append(raw)

    @property
    def poses(self) -> dict[int, tuple]:
        """stamp -> (position, quaternion, covariance diagonal), decoded."""
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from rclpy.serialization import deserialize_message

        out = {}
        for raw in self.raw_poses:
            msg = deserialize_message(raw, PoseWithCovarianceStamped)
            p, q, c = msg.pose.pose.position, msg.pose.pose.orientation, msg.pose.covariance
            out[stamp_to_ns(msg.header.stamp)] = ((p.x, p.y, p.z), (q.x, q.y, q.z, q.w), (c[0], c[7], c[14], c[21]))
        return out

    @property
    def truth(self) -> dict[int, tuple]:
        from geometry_msgs.msg import PoseStamped
        from rclpy.serialization import deserialize_message

        out = {}
        for raw in self.raw_truth:
            msg = deserialize_message(raw, PoseStamped)
            p, q = msg.pose.position, msg.pose.orientation
            out[stamp_to_ns(msg.header.stamp)] = ((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        return out

    def _on_stop(self, msg) -> None:
        if bool(msg.data) != self.stop:
            self.stop_events.append((time.monotonic(), bool(msg.data)))
        self.stop = bool(msg.data)

    def stops_between(self, t0: float, t1: float) -> int:
        """Times the stop went false -> true between monotonic ``t0`` and ``t1``."""
        n, prev = 0, None
        for when, value in self.stop_events:
            if t0 <= when <= t1:
                n += prev is False and value
            prev = value
        return n

    def stops_before(self, t: float) -> int:
        """Times the stop latched (false -> true) before monotonic time ``t``."""
        n, prev = 0, None
        for when, value in self.stop_events:
            if when > t:
                break
            n += prev is False and value
            prev = value
        return n

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name.endswith(": tracker"):
                self.diag = {kv.key: kv.value for kv in st.values}
                self.diag["_message"] = st.message
                self.diag_messages.append((time.monotonic(), st.message))

    def back_after_gap_ms(self, gap_s: float) -> float | None:
        """Time (ms) from the publication of the first sample after the
        input gap (the first ground_truth stamp more than ``gap_s / 2`` after
        the one before: the simulator stamps a sample when it publishes it)
        to the receipt of the first pose certified after it."""
        truth = sorted(self._stamp(r) for r in self.raw_truth)
        resumed = next((b for a, b in zip(truth, truth[1:]) if b - a > gap_s * 0.5e9), None)
        if resumed is None:
            return None
        after = [t for s, t in self.received_ns.items() if s >= resumed]
        return (min(after) - resumed) * 1e-6 if after else None

    def truth_check(self) -> tuple[int, bool | None, float | None]:
        """(poses compared, truth always inside, largest position error m)."""
        n, inside, worst = 0, None, None
        truth = self.truth
        for stamp, (p, q, var) in self.poses.items():
            t = truth.get(stamp)
            if t is None:
                continue
            d = np.abs(np.subtract(t[0], p))
            ok = bool(np.all(d <= np.sqrt(var[:3])) and rotation_angle(t[1], q) <= math.sqrt(var[3]))
            n += 1
            inside = ok if inside is None else (inside and ok)
            e = float(np.linalg.norm(d))
            worst = e if worst is None else max(worst, e)
        return n, inside, worst


WARM_UP_POSES = 500
"""Poses left out of the latency percentiles (the first 0.5 s at 1 kHz):
while DDS completes the match of a reliable topic the first samples wait
for it (up to about 0.3 s here); their worst latency is reported apart."""


def _diag_int(diag: dict, key: str) -> int | None:
    try:
        return int(diag[key])
    except (KeyError, ValueError):
        return None


def _diag_float(diag: dict, key: str) -> float | None:
    try:
        return float(diag[key])
    except (KeyError, ValueError):
        return None


NODE_RT_PRIORITY = 60
"""SCHED_FIFO priority of the node under ``--rt``: above the simulator (50),
whose publisher busy-waits the last 0.15 ms before each tick, as a safety
node sits above the drivers' bookkeeping."""

LISTENER_RT_PRIORITY = 40
"""SCHED_FIFO priority of this process, the listener, under ``--rt``: below
the node and the simulator (50), above the ``--stress`` processes."""

LISTENER_NICE = 5
"""This process, the listener, runs at a lower CPU priority (``nice``): on
a machine with fewer free cores than busy processes, the node under test
and its input come first. (Not sim_legs: a starved simulator leaves gaps
in the input, which the node rightly answers with a large ball.)"""


def _spawn(module: str, ros_args: list[str], log: Path, env: dict, nice: int = 0) -> subprocess.Popen:
    cmd = [sys.executable, "-m", module, "--ros-args", *ros_args]
    return subprocess.Popen(cmd, stdout=log.open("w"), stderr=subprocess.STDOUT, env=env, start_new_session=True,
                            preexec_fn=(lambda: os.nice(nice)) if nice else None)


def _stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> int | None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def run(args: argparse.Namespace) -> dict:
    import rclpy

    from gough_dk_ros.ros.node import make_executor

    domain = args.domain_id if args.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID") or random.randint(150, 229))
    # the same discovery settings in all three processes: this one's
    # participant is created by rclpy.init below, after this
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env = dict(os.environ)
    logs = Path(tempfile.mkdtemp(prefix="gough_dk_bench_"))
    # before this process turns real-time (--rt): they must not inherit it
    stress = [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True) for _ in range(args.stress)]
    atexit.register(lambda: [p.kill() for p in stress])  # whatever happens below
    if not args.rt:
        os.nice(LISTENER_NICE)  # this process is the listener: harness, not under test
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    ex = make_executor(context=ctx)
    lis = Listener(ctx, args.truth)
    lis.gap_watch = bool(args.gap_ms)
    ex.add_node(lis.node)
    if args.rt:  # under --rt the listener is real-time too (below the node), or its own waits would be the latency
        apply_realtime(RealtimeRequest(LISTENER_RT_PRIORITY), lambda _: None, print)
    pose_param = "initial_pose:=[" + ",".join(repr(v) for v in HOME) + "]"
    rt_args = ["-p", "rt_priority:=50", "-p", "lock_memory:=true"] if args.rt else []  # the simulator's
    node_rt = ["-p", f"rt_priority:={NODE_RT_PRIORITY}", "-p", "lock_memory:=true"] if args.rt else []
    node_args = ["-p", pose_param, *node_rt] + (["--params-file", args.params_file] if args.params_file else [])
    node = _spawn("gough_dk_ros.ros.node", node_args, logs / "dk_node.log", env)
    sim = None
    stop_at_sim_end, stops_during, message_at_sim_end = None, 0, None
    out: dict = {"domain_id": domain, "rate_hz": args.rate, "seconds": args.seconds, "logs": str(logs)}
    try:
        deadline = time.monotonic() + 30.0  # the node publishes stop=true once it is up
        while lis.stop is None:
            ex.spin_once(timeout_sec=0.05)
            if node.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"dk_node did not come up; its log:\n{(logs / 'dk_node.log').read_text()}")
        # sim_legs starts once the node (legs) and this listener (ground_truth) hear it
        sim_args = ["-p", f"rate_hz:={args.rate!r}", "-p", f"duration_s:={args.seconds!r}", "-p", f"trajectory:={args.trajectory}",
                    "-p", "wait_for_subscribers:=1", *rt_args]
        if args.sim_params_file:
            sim_args += ["--params-file", args.sim_params_file]
        if args.gap_ms:
            sim_args += ["-p", f"dropout_start_s:={GAP_AT_S!r}", "-p", f"dropout_duration_s:={args.gap_ms * 1e-3!r}"]
        sim = _spawn("gough_dk_ros.ros.sim_legs", sim_args, logs / "sim_legs.log", env)
        cpu = CpuMeter(node.pid)
        cpu0, wall0 = cpu.seconds(), time.monotonic()
        last_line = 0.0
        tty = sys.stdout.isatty()
        plan = [f for f in args.freezes for _ in range(args.freezes_each)]
        next_freeze, freeze_window = None, None
        while sim.poll() is None:
            ex.spin_once(timeout_sec=0.005 if plan else 0.05)
            now = time.monotonic()
            if plan and lis.stop is False and next_freeze is None:
                next_freeze = now + 2.0  # tracking: the freezes start 2 s later
            if plan and next_freeze is not None and now >= next_freeze:
                if freeze_window is None:
                    freeze_window = [now, None]
                freeze(node.pid, plan.pop(0))
                next_freeze = time.monotonic() + FREEZE_SPACING_S
                if not plan:
                    freeze_window[1] = time.monotonic() + FREEZE_SPACING_S
            if args.demo and now - last_line >= (0.25 if tty else 1.0):
                last_line = now
                lat = lis.latency_s[-2000:]
                line = (
                    f"t {now - wall0:5.1f} s | poses {len(lis.raw_poses):6d} | node samples {lis.diag.get('samples', '-'):>6} "
                    + (f"| stop {lis.stop} | latency p50 {1e3 * _pct(lat, 50):6.2f} ms p99 {1e3 * _pct(lat, 99):6.2f} ms"
                       if lat else f"| stop {lis.stop} | waiting for the first poses")
                )
                print("\r" + line if tty else line, end="" if tty else "\n", flush=True)
            if now - wall0 > args.seconds + 60:
                raise RuntimeError("sim_legs did not finish in time")
        cpu1, wall1 = cpu.seconds(), time.monotonic()
        # the node goes stale max_sample_gap_s after the last sample: not a stop of the run
        stream_end = lis.last_input if lis.last_input is not None else wall1
        end = time.monotonic() + 1.5  # drain, and let a final /diagnostics arrive
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        stops_during = lis.stops_before(stream_end + 0.01)
        if freeze_window is not None:
            out["freeze_stops"] = lis.stops_between(*freeze_window)
            out["freezes"] = {f"{1e3 * f:g} ms": args.freezes_each for f in args.freezes}
        stop_at_sim_end = next((v for t, v in reversed(lis.stop_events) if t <= stream_end + 0.01), lis.stop)
        message_at_sim_end = next((m for t, m in reversed(lis.diag_messages) if t <= stream_end + 0.01), None)
        if args.demo and tty:
            print()
    finally:
        for p in stress:
            p.kill()
        node_rc = _stop_process(node)
        if sim is not None:
            _stop_process(sim)
        ex.shutdown()
        lis.node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    sim_log = (logs / "sim_legs.log").read_text()
    m = re.search(r"published (\d+) samples, skipped (\d+)", sim_log)
    published, skipped = (int(m.group(1)), int(m.group(2))) if m else (None, None)
    m = re.search(r"late by p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms", sim_log)
    sim_late = tuple(float(v) for v in m.groups()) if m else (None, None, None)
    d = lis.diag
    samples = _diag_int(d, "samples")
    unique = _diag_int(d, "unique")
    compared, inside, worst = lis.truth_check() if args.truth else (0, None, None)
    out.update(
        published=published,
        sim_skipped=skipped,
        node_samples=samples,
        dropped=None if published is None or samples is None else published - samples,
        processed_pct=None if not published or samples is None else 100.0 * samples / published,
        sim_late_p50_ms=sim_late[0],
        sim_late_p99_ms=sim_late[1],
        sim_late_max_ms=sim_late[2],
        unique=unique,
        certified_pct=None if not samples or unique is None else 100.0 * unique / samples,
        poses_received=len(lis.raw_poses),
        truth_received=len(lis.raw_truth),
        stops=stops_during,
        stops_by_reason=d.get("stops_by_reason"),
        rejected=_diag_int(d, "rejected"),
        stop_at_end=stop_at_sim_end,
        last_message=message_at_sim_end,
        latency_p50_s=_pct(lis.latency_s[WARM_UP_POSES:], 50),
        latency_p99_s=_pct(lis.latency_s[WARM_UP_POSES:], 99),
        latency_max_s=max(lis.latency_s[WARM_UP_POSES:]) if lis.latency_s[WARM_UP_POSES:] else math.nan,
        warm_up_latency_max_s=max(lis.latency_s[:WARM_UP_POSES]) if lis.latency_s else math.nan,

        solve_p50_ms=_diag_float(d, "solve_time_p50_ms"),
        solve_p99_ms=_diag_float(d, "solve_time_p99_ms"),
        # the node's own figures, as its /diagnostics gives them
        **{k: _diag_float(d, k) for k in ("sample_cpu_p50_us", "sample_cpu_p99_us", "stopped_total_s",
                                          "longest_uncertified_ms", "loop_longest_gap_ms", "loop_longest_callback_ms",
                                          "gc_longest_ms")},
        **{k: _diag_int(d, k) for k in ("soft_stops", "hard_stops", "rides", "stalls", "gc_collections")},
        **{k: d.get(k) for k in ("recoveries_by", "missed_by_reason", "rt_scheduler")},
        stress=args.stress,
        rt=args.rt,
        node_cpu_pct=None if cpu0 is None or cpu1 is None else 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
        truth_compared=compared,
        gap_ms=args.gap_ms or None,
        back_after_gap_ms=lis.back_after_gap_ms(args.gap_ms * 1e-3) if args.gap_ms else None,
        truth_inside=inside,
        max_position_error_m=worst,
        node_exit=node_rc,
    )
    return out


def _fmt(v, unit="", scale=1.0, digits=2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if isinstance(v, float):
        return f"{v * scale:.{digits}f}{unit}"
    return f"{v}{unit}"


def table(r: dict) -> str:
    rows = [
        ("sim_legs rate", _fmt(r.get("rate_hz"), " Hz", digits=0)),
        ("duration", _fmt(r.get("seconds"), " s", digits=1)),
        ("samples published (sim_legs)", _fmt(r.get("published")) + (f" (+{r.get('sim_skipped')} ticks missed by sim_legs)" if r.get("sim_skipped") else "")),
        ("sim_legs late (p50 / p99 / max)", f"{_fmt(r.get('sim_late_p50_ms'), ' ms', digits=3)} / {_fmt(r.get('sim_late_p99_ms'), ' ms', digits=3)} / {_fmt(r.get('sim_late_max_ms'), ' ms', digits=3)}"),
        ("samples processed (dk_node)", _fmt(r.get("node_samples")) + f" ({_fmt(r.get('processed_pct'), ' %', digits=2)} of published)"),
        ("skipped by the node (newest-sample policy)", _fmt(r.get("dropped"))),
        ("certified (unique)", _fmt(r.get("certified_pct"), " %", digits=1)),
        ("poses received (listener)", _fmt(r.get("poses_received"))),
        ("conditions", f"--stress {r.get('stress')}" + (", --rt" if r.get("rt") else "")
         + (f", freezes {r.get('freezes')}" if r.get("freezes") else "") + (f", an input gap of {r.get('gap_ms'):g} ms" if r.get("gap_ms") else "")),
        ("stops while sim_legs ran", _fmt(r.get("stops")) + (f" (node totals: {r.get('stops_by_reason')})" if r.get("stops") else "")),
        ("  of which during the freezes", _fmt(r.get("freeze_stops")) if r.get("freezes") else "no freezes"),
        ("  soft / hard (node totals)", f"{_fmt(r.get('soft_stops'))} / {_fmt(r.get('hard_stops'))}"),
        ("recoveries (node totals)", _fmt(r.get("recoveries_by"))),
        ("uncertified stretches ridden out (no stop)", _fmt(r.get("rides")) + f" (soft causes seen: {_fmt(r.get('missed_by_reason'))})"),
        ("time without a certified pose", f"{_fmt(r.get('stopped_total_s'), ' s', digits=3)} in stops; longest gap between certified samples {_fmt(r.get('longest_uncertified_ms'), ' ms', digits=1)}"),
        ("stop latched when sim_legs ended", _fmt(r.get("stop_at_end"))),
        *([("certified poses again after the gap", _fmt(r.get("back_after_gap_ms"), " ms after the samples resumed", digits=1))]
          if r.get("gap_ms") else []),
        ("latency publish -> pose received p50", _fmt(r.get("latency_p50_s"), " ms", 1e3, 3)),
        ("latency publish -> pose received p99", _fmt(r.get("latency_p99_s"), " ms", 1e3, 3)),
        ("latency publish -> pose received max", _fmt(r.get("latency_max_s"), " ms", 1e3, 3)),
        (f"  (the first {WARM_UP_POSES} poses, DDS still matching: max", _fmt(r.get("warm_up_latency_max_s"), " ms)", 1e3, 3)),

        ("node solve time p50 / p99", f"{_fmt(r.get('solve_p50_ms'), ' ms', digits=3)} / {_fmt(r.get('solve_p99_ms'), ' ms', digits=3)}"),
        ("node CPU (100 % = one core)", _fmt(r.get("node_cpu_pct"), " %", digits=1)),
        ("node CPU per sample callback p50 / p99", f"{_fmt(r.get('sample_cpu_p50_us'), ' us', digits=0)} / {_fmt(r.get('sample_cpu_p99_us'), ' us', digits=0)}"),
        ("node stalls; longest loop gap; longest callback", f"{_fmt(r.get('stalls'))}; {_fmt(r.get('loop_longest_gap_ms'), ' ms', digits=1)}; {_fmt(r.get('loop_longest_callback_ms'), ' ms', digits=1)}"),
        ("node garbage collections (between samples); longest", f"{_fmt(r.get('gc_collections'))}; {_fmt(r.get('gc_longest_ms'), ' ms', digits=3)}"),
        ("node scheduler", _fmt(r.get("rt_scheduler"))),
    ]
    if r.get("truth_compared"):
        rows.append(("truth always inside the bounds", "yes" if r.get("truth_inside") else "NO"))
        rows.append(("poses checked against truth", _fmt(r.get("truth_compared"))))
        rows.append(("largest position error", _fmt(r.get("max_position_error_m"), " um", 1e6, 2)))
    w = max(len(k) for k, _ in rows)
    lines = [f"{k:<{w}}  {v}" for k, v in rows]
    if r.get("stop_at_end"):
        lines.append(f"(node: {r.get('last_message')})")
    return "\n".join(lines) + "\n\n" + LEGEND


LEGEND = """What the figures mean:
- published: samples sim_legs sent. It paces on an absolute clock and stamps each sample when it
  publishes it; "late" is how far behind its schedule it was (the simulator's own delay, outside
  the latency below); a tick it missed altogether is skipped, not sent in a burst.
- processed: samples the node counted (its /diagnostics). The rest were skipped by the node: they
  arrived while it was busy and a newer one replaced them (legs_queue_depth 1, the newest-sample
  policy). Skipping is sound: the next ball is built from the stamps, so it covers the gap.
- certified: processed samples with a unique verdict, each published with its bounds.
- stops: times the stop latched while sim_legs ran (after its last sample the node goes stale,
  which is not counted).
- latency: from a sample's publish time (its header.stamp) to the listener's receipt of the
  matching pose_with_bounds: DDS into the node, the node's work, DDS out; over the poses after the
  first 500 (while DDS completes the match of a reliable topic, the first ones wait for it). The
  node's solve time is the certify call alone.
- node CPU: CPU seconds of the dk_node process per second of the run (100 % = one core); per sample
  callback: the CPU time of the node's own work on one sample (reading the bytes, the tracker,
  publishing), from its /diagnostics, without the middleware's receive threads.
- stops: times the listener saw stop go true while sim_legs ran; the node's totals also count the stale
  stop after sim_legs' last sample. Soft ones come from time alone (deadlines, gaps, dropped samples) and recover by themselves
  with a proof; hard ones latch until ~/reset. A stretch without a certified sample that ends within
  max_uncertified_s publishes no stop ("ridden out").
- stalls: times the node's loop was silent for longer than its 10 ms timer allows (frozen or starved);
  such time is not held against the grace time. Garbage collections run between samples only (the
  automatic collector is off in the loop)."""


def main(argv=None) -> int:
    args = parse_args(argv)
    print(f"sim_legs at {args.rate:g} Hz and dk_node for {args.seconds:g} s ...", flush=True)
    try:
        r = run(args)
    except RuntimeError as exc:
        print(f"bench_ros: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    print(table(r))
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
