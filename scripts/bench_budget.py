#!/usr/bin/env python3
"""How well the solvers keep their time budget (a table, not a test).

A budget is a deadline: every phase of ``certify``, ``solve_all`` and
``solve_regions`` must stop at it and answer (undecided, or incomplete).
This script runs each on hard cases, with budgets from the node's 4 ms up,
and prints the distribution of the overrun ``time_s - budget_s`` (wall
time, as the deadline is): p50, p99 and max, against the target p99
overrun <= max(10 % of the budget, 0.2 ms).

Hard cases: the default robot near its singular orientation (the rotation
of 90 deg about z), large balls (±20 mm, ±50 mm) and a 3-2-1 robot under
uncertain geometry, where the search runs until the budget ends.

    .venv/bin/python scripts/bench_budget.py [--reps 30]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.spatial.transform import Rotation

from gough_dk_ros import default_robot, inverse_kinematics, make_pose
from gough_dk_ros.robot import GRANDON_321_READINGS, grandon_321
from gough_dk_ros.solver import DKSolver


def _cases(rng):
    """(label, solver, call(budget) -> result) triples."""
    d = DKSolver(default_robot())
    out = []
    for yaw in (80.0, 89.0, 90.0):
        pose = make_pose([0.0, 0.0, 0.52], Rotation.from_euler("z", yaw, degrees=True).as_quat())
        lengths = inverse_kinematics(d.robot, pose)
        out.append((f"certify near the singularity (yaw {yaw:g} deg), ±5 mm",
                    lambda b, L=lengths, p=pose: d.certify(L, center=p, linear_radius=5e-3, angular_radius=0.05, budget_s=b)))
    home = make_pose([0.005, 0.002, 0.515], [0.01, 0.0, 0.02, 1.0])
    lengths = inverse_kinematics(d.robot, home)
    for r in (0.02, 0.05):
        out.append((f"certify ±{r * 1e3:g} mm ball",
                    lambda b, r=r: d.certify(lengths, center=home, linear_radius=r, angular_radius=r, budget_s=b)))
    out.append(("solve_all, default robot", lambda b: d.solve_all(lengths, above_base=True, budget_s=b)))
    out.append(("solve_regions, default robot at home, zero errors",
                lambda b: d.solve_regions(inverse_kinematics(d.robot, make_pose([0, 0, 0.512414])), np.zeros(6), budget_s=b)))
    g = DKSolver(grandon_321())
    out.append(("solve_regions, Grandon 3-2-1 (3B)", lambda b: g.solve_regions(GRANDON_321_READINGS, budget_s=b)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=30, help="runs of each case and budget (default 30)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    budgets = (0.004, 0.02, 0.2)
    print("| case | budget | runs over budget | overrun p50 | overrun p99 | overrun max | target p99 | met |")
    print("|---|---|---|---|---|---|---|---|")
    misses = 0
    for label, call in _cases(rng):
        for b in budgets:
            reps = args.reps if b < 0.1 else max(3, args.reps // 10)
            over = []
            for _ in range(reps):
                res = call(b)
                over.append(res.time_s - b)
            over = np.array(over)
            target = max(0.1 * b, 2e-4)
            p99 = float(np.percentile(over, 99))
            ok = p99 <= target
            misses += not ok
            print(f"| {label} | {b * 1e3:g} ms | {int((over > 0).sum())}/{reps} | {np.median(over) * 1e3:.2f} ms | "
                  f"{p99 * 1e3:.2f} ms | {over.max() * 1e3:.2f} ms | {target * 1e3:.2f} ms | {'yes' if ok else 'no'} |",
                  flush=True)
    print(f"\n{misses} case/budget pairs miss the target.", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
