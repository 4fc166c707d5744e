#!/usr/bin/env python3
"""Benchmark of the certified core (a table, not a test).

Measures, in one run on this machine:

1. ``certify`` against a plain numpy Newton from the same centre (the
   9-variable system, to convergence) over a 1 kHz trajectory: p50, p99
   and their ratio;
2. ``certify`` for balls of ±5, ±20 and ±50 mm around the true pose (box
   of half-width r on every reference-point coordinate: ``linear_radius =
   r``, ``angular_radius = 0``), the setting of the IBEX reference;
3. ``solve_all`` with the platform above the base.

on the default robot and on the planar 6-6 reference instance, and prints
them beside the IBEX 2.9.1 reference and the targets of the issue.

    .venv/bin/python scripts/bench_core.py [--samples 2000] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

from gough_dk_ros import Verdict, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.existence import newton
from gough_dk_ros.robot import PLANAR_66_POSE, planar_66_instance
from gough_dk_ros.solver import DKSolver

IBEX = {"ball_5": 1.3e-3, "ball_20": 2.1e-3, "ball_50": 10e-3, "solve_all": 1.66}
TARGETS = {"p50_5": 0.2e-3, "p99_5": 1e-3, "p50_50": 2e-3, "ratio": 3.0, "solve_all": 1.5}


def trajectory(home, n: int, rate_hz: float = 1000.0):
    """A smooth Lissajous path around ``home``: ±2 cm, ±3°, at 1 kHz."""
    t = np.arange(n) / rate_hz
    for ti in t:
        p = home.position + 0.02 * np.array([np.sin(1.3 * ti), np.sin(0.9 * ti + 1), 0.5 * np.sin(0.7 * ti)])
        rot = Rotation.from_euler("xyz", 0.05 * np.array([np.sin(0.8 * ti), np.cos(1.1 * ti), np.sin(0.5 * ti)]))
        yield make_pose(p, (rot * Rotation.from_quat(home.orientation)).as_quat())


def bench_trajectory(solver: DKSolver, home, n: int, rng) -> dict:
    robot, form = solver.robot, solver.form
    lin = 1.0 * 1e-3 + 1e-3  # 1 m/s over 1 ms, plus a 1 mm margin
    ang = 1.0 * 1e-3 + 1e-3  # 1 rad/s over 1 ms, plus 1 mrad
    t_cert, t_newt, verdicts = [], [], {}
    inside = True
    poses = list(trajectory(home, n))
    centre = poses[0]  # the last certified pose, at start-up known
    for truth in poses:
        readings = inverse_kinematics(robot, truth) + rng.uniform(-1, 1, 6) * robot.sensor_error
        t0 = time.perf_counter()
        res = solver.certify(readings, center=centre, linear_radius=lin, angular_radius=ang, budget_s=0.05)
        t1 = time.perf_counter()
        target = form.rhs(readings, robot.sensor_error).mid()
        t2 = time.perf_counter()
        newton(form, target, form.pose_to_x(centre))
        t3 = time.perf_counter()
        t_cert.append(t1 - t0)
        t_newt.append(t3 - t2)
        verdicts[res.status.value] = verdicts.get(res.status.value, 0) + 1
        if res.status is Verdict.UNIQUE:
            b = res.position_bounds
            inside &= bool(((b[:, 0] <= truth.position) & (truth.position <= b[:, 1])).all())
            centre = res.pose
        else:
            centre = truth  # a real controller would stop; keep measuring
    c, w = np.array(t_cert), np.array(t_newt)
    return {
        "p50": float(np.median(c)),
        "p99": float(np.percentile(c, 99)),
        "newton_p50": float(np.median(w)),
        "newton_p99": float(np.percentile(w, 99)),
        "ratio": float(np.median(c) / np.median(w)),
        "verdicts": verdicts,
        "truth_inside": inside,
    }


def bench_balls(solver: DKSolver, truth, reps: int) -> dict:
    readings = inverse_kinematics(solver.robot, truth)
    out = {}
    for mm in (5, 20, 50):
        times, status = [], None
        for _ in range(reps):
            res = solver.certify(readings, center=truth, linear_radius=mm * 1e-3, angular_radius=0.0, budget_s=5)
            times.append(res.time_s)
            status = res.status.value
        out[f"ball_{mm}"] = {"p50": float(np.median(times)), "status": status, "boxes": res.boxes}
    return out


def bench_solve_all(solver: DKSolver, truth, reps: int) -> dict:
    readings = inverse_kinematics(solver.robot, truth)
    times = []
    for _ in range(reps):
        res = solver.solve_all(readings, above_base=True, budget_s=120)
        times.append(res.time_s)
    return {"time": float(np.median(times)), "solutions": len(res.solutions), "complete": res.complete, "boxes": res.boxes}


def fmt_ms(s: float) -> str:
    return f"{s * 1e3:8.3f} ms"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=2000, help="trajectory samples at 1 kHz (default 2000)")
    ap.add_argument("--reps", type=int, default=20, help="repetitions of each ball (default 20)")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)

    # The default robot's home pose is symmetric, and some of its assembly
    # modes there cannot be certified with ±5 um sensors (solve_all says
    # "incomplete"); its solve_all row uses a generic pose instead.
    generic = make_pose([0.01, 0.01, 0.56], Rotation.from_euler("xyz", np.radians([10, -5, 15])).as_quat())
    robots = {
        "default": (DKSolver(default_robot()), make_pose([0.0, 0.0, 0.512414]), generic),
        "planar_66": (DKSolver(planar_66_instance()), make_pose(*PLANAR_66_POSE), make_pose(*PLANAR_66_POSE)),
    }
    results = {}
    for name, (solver, home, solve_pose) in robots.items():
        print(f"[{name}] trajectory ...", file=sys.stderr)
        r = {"trajectory": bench_trajectory(solver, home, args.samples, rng)}
        print(f"[{name}] balls ...", file=sys.stderr)
        r.update(bench_balls(solver, home, args.reps))
        print(f"[{name}] solve_all ...", file=sys.stderr)
        r["solve_all"] = bench_solve_all(solver, solve_pose, 3)
        results[name] = r

    print("\n## certify over a 1 kHz trajectory (ball: 2 mm, 2 mrad)\n")
    print("| robot | certify p50 | certify p99 | Newton p50 | Newton p99 | p50 ratio | verdicts | truth in bounds |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        t = r["trajectory"]
        print(
            f"| {name} | {fmt_ms(t['p50'])} | {fmt_ms(t['p99'])} | {fmt_ms(t['newton_p50'])} | {fmt_ms(t['newton_p99'])} "
            f"| {t['ratio']:.2f} | {t['verdicts']} | {t['truth_inside']} |"
        )
    print("\n## certify in a box of ±r around the truth (IBEX 2.9.1 reference on planar_66)\n")
    print("| robot | ±5 mm | ±20 mm | ±50 mm |")
    print("|---|---|---|---|")
    for name, r in results.items():
        cells = [f"{fmt_ms(r[k]['p50'])} ({r[k]['status']}, {r[k]['boxes']} boxes)" for k in ("ball_5", "ball_20", "ball_50")]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print(f"| IBEX | {fmt_ms(IBEX['ball_5'])} | {fmt_ms(IBEX['ball_20'])} | {fmt_ms(IBEX['ball_50'])} |")
    print("\n## solve_all, platform above the base\n")
    print("| robot | time | solutions | complete | boxes |")
    print("|---|---|---|---|---|")
    for name, r in results.items():
        s = r["solve_all"]
        print(f"| {name} | {s['time']:.3f} s | {s['solutions']} | {s['complete']} | {s['boxes']} |")
    print(f"| IBEX (planar_66) | {IBEX['solve_all']:.3f} s | 4 | True | 2171 cells |")

    p = results["planar_66"]
    checks = [
        ("certify ±5 mm p50 <= 0.2 ms (planar_66)", p["ball_5"]["p50"], TARGETS["p50_5"]),
        ("certify trajectory p99 <= 1 ms (planar_66)", p["trajectory"]["p99"], TARGETS["p99_5"]),
        ("certify ±50 mm p50 <= 2 ms (planar_66)", p["ball_50"]["p50"], TARGETS["p50_50"]),
        ("certify/Newton p50 ratio <= 3 (planar_66)", p["trajectory"]["ratio"], TARGETS["ratio"]),
        ("solve_all <= 1.5 s (planar_66)", p["solve_all"]["time"], TARGETS["solve_all"]),
    ]
    print("\n## targets\n")
    print("| target | measured | met |")
    print("|---|---|---|")
    for label, value, limit in checks:
        print(f"| {label} | {value:.4g} | {'yes' if value <= limit else 'no'} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
