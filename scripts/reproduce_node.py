#!/usr/bin/env python3
"""The node at 1 kHz when the computer misbehaves: section 11 of
docs/BENCHMARKS.md, measured by ``scripts/reproduce_papers.py`` (or alone:
``.venv/bin/python scripts/reproduce_node.py [--quick]``).

Runs ``scripts/bench_ros.py`` (``dk_node`` and ``sim_legs`` at 1 kHz, default
parameters, a listener in this process's child) under each condition, and
``scripts/bench_rt.py`` (the tracker's own cost and the garbage collector,
offline):

1. 60 s, a quiet machine;
2. 60 s with two busy processes on the same cores (``--stress 2``), and the
   same under SCHED_FIFO (``--rt``);
3. freezes of the node's process of 2, 5, 10, 20 and 30 ms, ten of each
   (``--freeze-ms``);
4. an input gap of 200 ms (``--gap-ms 200``).

The ROS runs need the ``ros`` extra and take about four minutes: the
``--quick`` run (CI) skips them and says so; bench_rt runs in both, smaller
in ``--quick``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

RUNS = (
    ("quiet machine, 60 s", ["--seconds", "60"]),
    ("2 busy processes, 60 s", ["--seconds", "60", "--stress", "2"]),
    ("2 busy processes, SCHED_FIFO, 60 s", ["--seconds", "60", "--stress", "2", "--rt"]),
    ("50 freezes of the node: 2, 5, 10, 20, 30 ms, 10 each", ["--freeze-ms", "2,5,10,20,30", "--freezes-each", "10"]),
    ("an input gap of 200 ms", ["--seconds", "10", "--gap-ms", "200"]),
)


def _bench_ros(flags: list[str], failures: list[str]) -> dict | None:
    with tempfile.TemporaryDirectory() as td:
        jpath = os.path.join(td, "r.json")
        proc = subprocess.run([sys.executable, os.path.join(HERE, "bench_ros.py"), *flags, "--json", jpath],
                              capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0 or not os.path.exists(jpath):
            failures.append(f"bench_ros.py {' '.join(flags)} exited with {proc.returncode}: {proc.stderr.strip()[-300:]}")
            return None
        return json.loads(pathlib.Path(jpath).read_text())


def measure(quick: bool, failures: list[str] | None = None) -> dict:
    failures = [] if failures is None else failures
    m: dict = {"quick": quick, "runs": [], "rt": None}
    proc = subprocess.run([sys.executable, os.path.join(HERE, "bench_rt.py"), "--samples", "3000" if quick else "20000"],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        failures.append(f"bench_rt.py exited with {proc.returncode}: {proc.stderr.strip()[-300:]}")
    m["rt"] = proc.stdout
    if quick:
        return m
    try:
        import rclpy  # noqa: F401
    except ImportError:
        m["skipped"] = "the ros extra is not installed"
        return m
    for label, flags in RUNS:
        print(f"[reproduce_node] bench_ros.py {' '.join(flags)} ...", file=sys.stderr, flush=True)
        m["runs"].append((label, flags, _bench_ros(flags, failures)))
    return m


def _f(v, fmt: str, unit: str = "") -> str:
    return "n/a" if v is None else f"{v:{fmt}}{unit}"


def doc_section(doc, m: dict, failures: list[str]) -> None:
    doc("## 11. The node at 1 kHz under freezes, gaps and load: scripts/bench_ros.py, scripts/bench_rt.py")
    doc("`sim_legs` publishes at 1 kHz, stamping each sample when it publishes it; `dk_node` runs with its default "
        "parameters (a 4 ms budget, a 20 ms grace time, 0.5 m/s and 1 rad/s); a third process listens. A *soft* stop "
        "comes from time alone (a missed deadline, an input gap, a dropped sample) and ends by itself with a proof; a "
        "*hard* one latches until `~/reset`. *Stops* are the times the listener saw `stop` go true while the simulator "
        "ran; *ridden out* are stretches without a certified sample that ended within the grace time. Latency: from a "
        "sample's publish time to the listener's receipt of its `pose_with_bounds`. Node CPU: the whole process "
        "(100 % = one core); per sample: the CPU time of the node's own work on a sample (reading the bytes, the "
        "tracker, publishing), without the middleware's receive threads.")
    if m.get("quick"):
        doc("The ROS runs are skipped in the `--quick` run; run `scripts/reproduce_papers.py` (or "
            "`scripts/reproduce_node.py`) for them.")
    elif m.get("skipped"):
        doc(f"The ROS runs are skipped: {m['skipped']}.")
    else:
        rows = []
        for label, flags, r in m["runs"]:
            if r is None:
                rows.append((label, f"`{' '.join(flags)}`", *["failed"] * 9))
                continue
            stops = r.get("stops")
            if r.get("freezes"):
                stops = f"{stops} ({r.get('freeze_stops')} during the freezes)"
            back = r.get("back_after_gap_ms")
            rows.append((
                label, f"`{' '.join(flags)}`", _f(r.get("processed_pct"), ".2f", " %"), str(stops),
                f"{r.get('soft_stops')} / {r.get('hard_stops')}", str(r.get("recoveries_by") or "none")
                + (f"; back {back:.1f} ms after the samples resumed" if back is not None else ""),
                f"{r.get('rides')}; {_f(r.get('longest_uncertified_ms'), '.1f', ' ms')}",
                f"{_f(r.get('latency_p50_s') and 1e3 * r['latency_p50_s'], '.2f')} / "
                f"{_f(r.get('latency_p99_s') and 1e3 * r['latency_p99_s'], '.2f')} ms",
                f"{_f(r.get('node_cpu_pct'), '.1f', ' %')}; {_f(r.get('sample_cpu_p50_us'), '.0f')} / "
                f"{_f(r.get('sample_cpu_p99_us'), '.0f')} µs",
                "yes" if r.get("truth_inside") else ("NO" if r.get("truth_inside") is False else "n/a"),
            ))
            if r.get("truth_inside") is False:
                failures.append(f"bench_ros {' '.join(flags)}: a published bound missed the truth")
        doc.table(("condition", "command", "processed", "stops", "soft / hard (node)", "recoveries",
                   "ridden out; longest without a certified sample", "latency p50 / p99", "node CPU; per sample p50 / p99",
                   "truth inside every bound"), rows)
        doc("Under `--rt` the node runs SCHED_FIFO 60, the simulator 50 and the listener 40, all with locked memory; "
            "the busy processes stay at the normal priority.")
    doc("`scripts/bench_rt.py`, in this run: `Tracker.step` against `certify` alone on the same samples and balls, "
        "and the garbage collector three ways (every collection timed with `gc.callbacks`; one that starts inside a "
        "step is a sample that waited for it):")
    doc(m.get("rt") or "bench_rt.py printed nothing.")


def stand(m: dict) -> str:
    """One line for "Where we stand"."""
    if not m.get("runs"):
        return "The node under freezes, gaps and load: not measured in this run (ROS runs skipped)."
    parts = []
    for label, _, r in m["runs"]:
        if r is None:
            parts.append(f"{label}: failed")
            continue
        extra = f", back {r['back_after_gap_ms']:.0f} ms after the samples resumed" if r.get("back_after_gap_ms") is not None else ""
        parts.append(f"{label}: {r.get('stops')} stop(s), {r.get('processed_pct', 0):.2f} % processed{extra}")
    return "The node at 1 kHz (section 11): " + "; ".join(parts) + "."


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="skip the ROS runs (CI-sized)")
    args = ap.parse_args(argv)
    sys.path.insert(0, HERE)
    from mdoc import Doc

    failures: list[str] = []
    doc = Doc()
    doc_section(doc, measure(args.quick, failures), failures)
    if failures:
        print("failures: " + "; ".join(failures), file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
