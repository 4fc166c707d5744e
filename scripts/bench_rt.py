#!/usr/bin/env python3
"""The tracker's own cost and the garbage collector, offline (a table, not a test).

On a 1 kHz trajectory of the default robot (every sample decided by the
fast path), in one process and one run:

1. ``Tracker.step`` per sample against ``DKSolver.certify`` alone on the same
   samples with the same balls, interleaved sample by sample: the tracker's
   overhead (validation, the ball, the verdict, the counters) is the
   difference, CPU and wall.
2. The garbage collector, three ways, over the same samples:
   - ``default``: Python's automatic collector;
   - ``frozen``: ``gc.freeze()`` after start-up, automatic collector still on;
   - ``policy``: the node's :class:`gough_dk_ros.realtime.CollectorPolicy`
     (frozen, automatic collection off, the young generations collected
     every 500 samples between two of them, as the node's diagnostics timer
     does every 0.5 s at 1 kHz).

   The loop builds each sample's Measurement as the node does and keeps
   every outcome (as a recorder or a replay would), so that the heap grows
   as in a long run. Every collection is timed through ``gc.callbacks``; one
   that starts inside a sample's step is a sample that waited for it. The
   table counts them and gives the longest, and the worst step.

Times are CPU time of this thread (``time.thread_time``) beside wall time:
the machine is shared, and wall time on it is noisy.

    .venv/bin/python scripts/bench_rt.py [--samples 20000]
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time

import numpy as np

from gough_dk_ros import default_robot, inverse_kinematics, make_pose
from gough_dk_ros.realtime import CollectorPolicy
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.tracker import Measurement, Tracker, TrackerConfig

PERIOD_NS = 1_000_000
T0 = 1_700_000_000_000_000_000


def trajectory(n: int):
    """A 1 cm circle with a 0.02 rad wobble, 4 s a turn (sim_legs' default)."""
    for k in range(n):
        t = k * 1e-3
        w = 2 * math.pi / 4.0
        yaw = 0.02 * math.sin(w * t)
        yield make_pose([0.01 * math.sin(w * t), 0.01 * (math.cos(w * t) - 1), 0.512414],
                        [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def samples(robot, n: int) -> list[Measurement]:
    rng = np.random.default_rng(1)
    e = robot.sensor_error
    return [Measurement(inverse_kinematics(robot, p) + rng.uniform(-e, e), e, T0 + k * PERIOD_NS)
            for k, p in enumerate(trajectory(n))]


def readings(items: list[Measurement]) -> list[tuple[list[float], int]]:
    """What the node's reader hands the tracker: plain readings and a stamp."""
    return [(m.lengths.tolist(), m.stamp_ns) for m in items]


class Timer:
    """CPU and wall time of each step, and the collections that started in one."""

    def __init__(self) -> None:
        self.cpu: list[float] = []
        self.wall: list[float] = []
        self.in_step = False
        self.gc_start = 0.0
        self.collections: list[tuple[float, bool]] = []  # (duration s, started inside a step)

    def on_gc(self, phase: str, info: dict) -> None:
        if phase == "start":
            self.gc_start = time.perf_counter()
            self._inside = self.in_step
        else:
            self.collections.append((time.perf_counter() - self.gc_start, self._inside))

    def run(self, step, items, between=None) -> None:
        for k, m in enumerate(items):
            if between is not None:
                between(k)
            c0, w0 = time.thread_time(), time.perf_counter()
            self.in_step = True
            step(m)
            self.in_step = False
            self.cpu.append(time.thread_time() - c0)
            self.wall.append(time.perf_counter() - w0)


def pct(v, q) -> float:
    return float(np.percentile(v, q)) * 1e6


def overhead(robot, items) -> list[tuple]:
    """Tracker.step against certify on the same samples and balls,
    interleaved sample by sample (both see the same state of the machine):
    each certify call the tracker makes is recorded, and repeated alone
    right after the step."""
    calls = []

    class Recording(DKSolver):
        def certify(self, *a, **kw):
            calls.append((a, kw))
            return super().certify(*a, **kw)

    solver = Recording(robot)
    plain = DKSolver(robot)
    tr = Tracker(solver, TrackerConfig(max_future_s=1e9))
    assert not tr.step(items[0], initial_pose=next(trajectory(1)), now_ns=items[0].stamp_ns).stop
    t_step, t_cert = Timer(), Timer()
    for m in items[1:]:
        calls.clear()
        t_step.run(lambda x: tr.step(x, now_ns=x.stamp_ns), (m,))
        ((a, kw),) = calls
        t_cert.run(lambda c: plain.certify(*c[0], **c[1]), ((a, kw),))
    st = tr.stats
    assert st.unique == len(items) - 1 and not st.stopped, st.last_message
    rows = []
    for name, t in (("certify alone", t_cert), ("Tracker.step", t_step)):
        rows.append((name, pct(t.cpu, 50), pct(t.cpu, 99), pct(t.wall, 50), pct(t.wall, 99)))
    diff_cpu = np.subtract(t_step.cpu, t_cert.cpu)
    diff_wall = np.subtract(t_step.wall, t_cert.wall)
    rows.append(("Tracker.step - certify (per sample)", pct(diff_cpu, 50), pct(diff_cpu, 99), pct(diff_wall, 50),
                 pct(diff_wall, 99)))
    return rows


def collector(robot, items, policy: str) -> tuple:
    solver = DKSolver(robot)
    tr = Tracker(solver, TrackerConfig(max_future_s=1e9))
    tr.step(items[0], initial_pose=next(trajectory(1)), now_ns=items[0].stamp_ns)
    timer = Timer()
    c = CollectorPolicy()
    kept = []
    errors = items[0].errors
    raw = readings(items[1:])
    gc.collect()
    if policy == "frozen":
        gc.freeze()
    elif policy == "policy":
        c.start()
    gc.callbacks.append(timer.on_gc)
    try:
        between = (lambda k: c.collect_young() if k % 500 == 499 else None) if policy == "policy" else None
        timer.run(lambda x: kept.append(tr.step(Measurement(x[0], errors, x[1]), now_ns=x[1])), raw, between)
    finally:
        gc.callbacks.remove(timer.on_gc)
        c.stop()
        gc.unfreeze()
        gc.enable()
    inside = [d for d, i in timer.collections if i]
    longest = max((d for d, _ in timer.collections), default=0.0)
    return (policy, len(timer.collections), len(inside), 1e3 * max(inside, default=0.0), 1e3 * longest,
            1e3 * max(timer.cpu), 1e3 * max(timer.wall))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=20000, help="samples of the 1 kHz trajectory (default 20000)")
    args = ap.parse_args(argv)
    robot = default_robot()
    items = samples(robot, args.samples + 1)
    print(f"{args.samples} samples of a 1 kHz trajectory, default robot, compiled path: "
          f"{'yes' if DKSolver(robot)._compiled is not None else 'no (numpy)'}\n")
    print("| per sample | CPU p50 | CPU p99 | wall p50 | wall p99 |")
    print("|---|---|---|---|---|")
    for name, *v in overhead(robot, items):
        print(f"| {name} | " + " | ".join(f"{x:.1f} µs" for x in v) + " |")
    print("\n| collector | collections | inside a step | longest inside | longest | worst step CPU | worst step wall |")
    print("|---|---|---|---|---|---|---|")
    for policy in ("default", "frozen", "policy"):
        name, n, n_in, l_in, longest, cpu, wall = collector(robot, items, policy)
        print(f"| {name} | {n} | {n_in} | {l_in:.3f} ms | {longest:.3f} ms | {cpu:.3f} ms | {wall:.3f} ms |")
    print("\n(collections: every one during the run, timed with gc.callbacks; \"inside a step\": those that "
          "started while Tracker.step ran, a sample that waited for one)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
