#!/usr/bin/env python3
"""Benchmark of the certified core (a table, not a test).

Measures, in one run on this machine, for the compiled kernel and for the
numpy reference path (``DKSolver(compiled=False)``: fast path and search)
side by side:

1. ``certify`` over a 1 kHz trajectory (ball: 2 mm, 2 mrad), against a
   plain Newton from the same centre in the same language (the 9-variable
   system, to convergence): p50 and p99 of CPU time (``time.thread_time``,
   what this process itself spent) and of wall time (which a shared
   machine inflates), and the certify/Newton ratio: what certification
   costs beyond finding the pose;
2. the kernel call alone on the same samples;
3. ``certify`` for balls of ±5, ±20 and ±50 mm around the true pose (box of
   half-width r on every reference-point coordinate: ``linear_radius = r``,
   ``angular_radius = 0``), the setting of the IBEX reference;
4. ``solve_all`` with the platform above the base (compiled path);
5. the first certify in a new process, import included;

on the default robot and on the planar 6-6 reference instance, and prints
them beside the IBEX 2.9.1 and hexapod_kinematics figures and the targets.

    .venv/bin/python scripts/bench_core.py [--samples 2000] [--reps 20] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

from gough_dk_ros import Verdict, default_robot, inverse_kinematics, kernel, make_pose
from gough_dk_ros.existence import newton
from gough_dk_ros.robot import PLANAR_66_POSE, planar_66_instance
from gough_dk_ros.solver import DKSolver

IBEX = {"ball_5": (1.3e-3, 1.6e-3), "ball_20": 2.1e-3, "ball_50": 12e-3, "solve_all": 1.68}
"""IBEX 2.9.1 (C++, HC4 + ACID + Newton, SmearSumRelative, eps 1e-8) on the
planar 6-6 instance, built and measured on this machine (seconds)."""

HEXAPOD_NEWTON_S = 3.8e-6
"""A C++ Newton direct kinematics (hexapod_kinematics), uncertified, from a
±1 cm guess, measured on this machine (seconds)."""

TARGETS = {"cpu_p50": 60e-6, "cpu_p99": 150e-6, "kernel_p50": 30e-6, "ratio": 10.0, "first": 50e-3,
           "ball_20": 1e-3, "ball_50": 2e-3, "solve_all_planar": 0.2, "solve_all_default": 0.5, "box_ratio": 1.5}
"""The targets of the fast path (trajectory, ±5 mm, first certify) and of
the search (±20 and ±50 mm on planar_66, solve_all; boxes at most 1.5 times
IBEX's cells)."""

IBEX_CELLS = 2171
"""IBEX's cells for the planar 6-6 solve_all (measured with the times above)."""


def trajectory(home, n: int, rate_hz: float = 1000.0):
    """A smooth Lissajous path around ``home``: ±2 cm, ±3°, at 1 kHz."""
    t = np.arange(n) / rate_hz
    for ti in t:
        p = home.position + 0.02 * np.array([np.sin(1.3 * ti), np.sin(0.9 * ti + 1), 0.5 * np.sin(0.7 * ti)])
        rot = Rotation.from_euler("xyz", 0.05 * np.array([np.sin(0.8 * ti), np.cos(1.1 * ti), np.sin(0.5 * ti)]))
        yield make_pose(p, (rot * Rotation.from_quat(home.orientation)).as_quat())


def _timed(fn):
    c0, w0 = time.thread_time(), time.perf_counter()
    out = fn()
    return out, time.thread_time() - c0, time.perf_counter() - w0


def _stats(cpu, wall) -> dict:
    return {
        "cpu_p50": float(np.median(cpu)), "cpu_p99": float(np.percentile(cpu, 99)),
        "wall_p50": float(np.median(wall)), "wall_p99": float(np.percentile(wall, 99)),
    }


def bench_trajectory(solvers: dict, home, n: int, rng) -> dict:
    """certify on each path, Newton in each language, the kernel alone."""
    any_solver = next(iter(solvers.values()))
    robot, form = any_solver.robot, any_solver.form
    lin = 1.0 * 1e-3 + 1e-3  # 1 m/s over 1 ms, plus a 1 mm margin
    ang = 1.0 * 1e-3 + 1e-3  # 1 rad/s over 1 ms, plus 1 mrad
    poses = list(trajectory(home, n))
    readings = [inverse_kinematics(robot, p) + rng.uniform(-1, 1, 6) * robot.sensor_error for p in poses]
    out = {}
    for name, solver in solvers.items():
        cpu, wall, ncpu, verdicts, inside = [], [], [], {}, True
        kcpu = []
        centre = poses[0]  # the last certified pose, at start-up known
        for truth, r in zip(poses, readings):
            res, c, w = _timed(lambda: solver.certify(r, center=centre, linear_radius=lin, angular_radius=ang, budget_s=0.05))
            cpu.append(c)
            wall.append(w)
            target = form.rhs(r, robot.sensor_error).mid()
            x0 = form.pose_to_x(centre)
            if solver.compiled:
                _, c, _ = _timed(lambda: solver._compiled.newton(target, x0))
                inp = np.concatenate((r, robot.sensor_error, centre.position, centre.orientation, (lin, ang)))
                buf = np.empty(kernel._N_OUT)
                _, kc, _ = _timed(lambda: kernel._kernel.certify_fast_path(solver._compiled.constants, inp, buf))
                kcpu.append(kc)
            else:
                _, c, _ = _timed(lambda: newton(form, target, x0))
            ncpu.append(c)
            verdicts[res.status.value] = verdicts.get(res.status.value, 0) + 1
            if res.status is Verdict.UNIQUE:
                b = res.position_bounds
                inside &= bool(((b[:, 0] <= truth.position) & (truth.position <= b[:, 1])).all())
                centre = res.pose
            else:
                centre = truth  # a real controller would stop; keep measuring
        st = _stats(np.array(cpu), np.array(wall))
        st.update(newton_cpu_p50=float(np.median(ncpu)), ratio=st["cpu_p50"] / float(np.median(ncpu)),
                  verdicts=verdicts, truth_inside=inside)
        if kcpu:
            st["kernel_cpu_p50"] = float(np.median(kcpu))
            st["kernel_cpu_p99"] = float(np.percentile(kcpu, 99))
        out[name] = st
    return out


def bench_balls(solvers: dict, truth, reps: int) -> dict:
    robot = next(iter(solvers.values())).robot
    readings = inverse_kinematics(robot, truth)
    out = {}
    for name, solver in solvers.items():
        for mm in (5, 20, 50):
            cpu, wall = [], []
            # one untimed call (caches), and 10 times the repetitions for the
            # fast ±5 mm ball, so that its p99 is not a single sample
            res = solver.certify(readings, center=truth, linear_radius=mm * 1e-3, angular_radius=0.0, budget_s=5)
            for _ in range(reps * (10 if mm == 5 else 1)):
                res, c, w = _timed(lambda: solver.certify(readings, center=truth, linear_radius=mm * 1e-3, angular_radius=0.0, budget_s=5))
                cpu.append(c)
                wall.append(w)
            st = _stats(np.array(cpu), np.array(wall))
            st.update(status=res.status.value, boxes=res.boxes)
            out[f"{name}_ball_{mm}"] = st
    return out


def bench_solve_all(solver: DKSolver, truth, reps: int) -> dict:
    readings = inverse_kinematics(solver.robot, truth)
    cpu, wall = [], []
    for _ in range(reps):
        res, c, w = _timed(lambda: solver.solve_all(readings, above_base=True, budget_s=120))
        cpu.append(c)
        wall.append(w)
    return {"cpu": float(np.median(cpu)), "wall": float(np.median(wall)), "solutions": len(res.solutions),
            "complete": res.complete, "boxes": res.boxes}


FIRST_CERTIFY = """
import time
t0 = time.perf_counter()
from gough_dk_ros import default_robot, inverse_kinematics, make_pose
from gough_dk_ros.solver import DKSolver
s = DKSolver(default_robot())
pose = make_pose([0.0, 0.0, 0.52])
res = s.certify(inverse_kinematics(s.robot, pose), center=pose, linear_radius=2e-3, angular_radius=2e-3)
print(time.perf_counter() - t0, res.status.value, s.compiled)
"""


def bench_first_certify(reps: int = 5) -> dict:
    """Import, build the solver and certify once, in a new interpreter
    (median of ``reps``; the interpreter's own start-up is not counted)."""
    times = []
    for _ in range(reps):
        out = subprocess.run([sys.executable, "-c", FIRST_CERTIFY], capture_output=True, text=True, check=True).stdout.split()
        times.append(float(out[0]))
    return {"time": float(np.median(times)), "status": out[1], "compiled": out[2] == "True"}


def us(s: float) -> str:
    return f"{s * 1e6:8.1f} µs"


def ms(s: float) -> str:
    return f"{s * 1e3:8.3f} ms"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=2000, help="trajectory samples at 1 kHz (default 2000)")
    ap.add_argument("--reps", type=int, default=20, help="repetitions of each ball (default 20)")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    paths = {"compiled": True, "numpy": False} if kernel._kernel is not None else {"numpy": False}
    print(f"fast path: {kernel.status()}", file=sys.stderr)

    # The default robot's home pose is symmetric, and some of its assembly
    # modes there cannot be certified with ±5 um sensors (solve_all says
    # "incomplete"); its solve_all row uses a generic pose instead.
    generic = make_pose([0.01, 0.01, 0.56], Rotation.from_euler("xyz", np.radians([10, -5, 15])).as_quat())
    robots = {
        "default": (default_robot(), make_pose([0.0, 0.0, 0.512414]), generic),
        "planar_66": (planar_66_instance(), make_pose(*PLANAR_66_POSE), make_pose(*PLANAR_66_POSE)),
    }
    results = {}
    for name, (robot, home, solve_pose) in robots.items():
        solvers = {p: DKSolver(robot, compiled=c) for p, c in paths.items()}
        print(f"[{name}] trajectory ...", file=sys.stderr)
        r = {"trajectory": bench_trajectory(solvers, home, args.samples, rng)}
        print(f"[{name}] balls ...", file=sys.stderr)
        r.update(bench_balls(solvers, home, args.reps))
        print(f"[{name}] solve_all ...", file=sys.stderr)
        r["solve_all"] = bench_solve_all(next(iter(solvers.values())), solve_pose, 3)
        results[name] = r
    print("[first certify in a new process] ...", file=sys.stderr)
    results["first_certify"] = first = bench_first_certify()

    print("\n#### certify over a 1 kHz trajectory (ball: 2 mm, 2 mrad), CPU and wall time per sample\n")
    print("| robot | path | CPU p50 | CPU p99 | wall p50 | wall p99 | Newton CPU p50 (same language) | certify/Newton | verdicts | truth in bounds |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in robots:
        for path, t in results[name]["trajectory"].items():
            print(f"| {name} | {path} | {us(t['cpu_p50'])} | {us(t['cpu_p99'])} | {us(t['wall_p50'])} | {us(t['wall_p99'])} "
                  f"| {us(t['newton_cpu_p50'])} | {t['ratio']:.1f} | {t['verdicts']} | {t['truth_inside']} |")
    print(f"| hexapod_kinematics (C++ Newton, uncertified) | | | | | | {us(HEXAPOD_NEWTON_S)} | | | |")
    if "compiled" in paths:
        print("\nThe kernel call alone (compiled path, same samples): "
              + "; ".join(f"{n} CPU p50 {us(results[n]['trajectory']['compiled']['kernel_cpu_p50']).strip()}, "
                          f"p99 {us(results[n]['trajectory']['compiled']['kernel_cpu_p99']).strip()}" for n in robots) + ".")

    print("\n#### certify in a box of ±r around the truth, CPU p50 (IBEX 2.9.1 on planar_66, wall)\n")
    print("| robot | path | ±5 mm | ±20 mm | ±50 mm |")
    print("|---|---|---|---|---|")
    for name in robots:
        for path in paths:
            cells = [f"{ms(results[name][f'{path}_ball_{mm}']['cpu_p50'])} ({results[name][f'{path}_ball_{mm}']['status']}, "
                     f"{results[name][f'{path}_ball_{mm}']['boxes']} boxes)" for mm in (5, 20, 50)]
            print(f"| {name} | {path} | " + " | ".join(cells) + " |")
    print(f"| planar_66 | IBEX | {ms(IBEX['ball_5'][0])} – {ms(IBEX['ball_5'][1]).strip()} | {ms(IBEX['ball_20'])} | {ms(IBEX['ball_50'])} |")

    print("\n#### solve_all, platform above the base\n")
    print("| robot | CPU | wall | solutions | complete | boxes |")
    print("|---|---|---|---|---|---|")
    for name in robots:
        s = results[name]["solve_all"]
        print(f"| {name} | {s['cpu']:.3f} s | {s['wall']:.3f} s | {s['solutions']} | {s['complete']} | {s['boxes']} |")
    print(f"| IBEX (planar_66) | | {IBEX['solve_all']:.3f} s | 4 | True | {IBEX_CELLS} cells |")

    best = "compiled" if "compiled" in paths else "numpy"
    checks = []
    for name in robots:
        t = results[name]["trajectory"][best]
        b = results[name][f"{best}_ball_5"]
        checks += [
            (f"certify trajectory CPU p50 <= 60 µs ({name})", t["cpu_p50"], TARGETS["cpu_p50"], us),
            (f"certify trajectory CPU p99 <= 150 µs ({name})", t["cpu_p99"], TARGETS["cpu_p99"], us),
            (f"certify ±5 mm CPU p50 <= 60 µs ({name})", b["cpu_p50"], TARGETS["cpu_p50"], us),
            (f"certify ±5 mm CPU p99 <= 150 µs ({name})", b["cpu_p99"], TARGETS["cpu_p99"], us),
            (f"certify/Newton p50 ratio <= 10 ({name})", t["ratio"], TARGETS["ratio"], lambda v: f"{v:.1f}"),
        ]
        if "kernel_cpu_p50" in t:
            checks.append((f"kernel alone CPU p50 <= 30 µs ({name})", t["kernel_cpu_p50"], TARGETS["kernel_p50"], us))
    checks.append(("first certify in a new process, import included, <= 50 ms", first["time"], TARGETS["first"], ms))
    p66 = results["planar_66"]
    checks += [
        ("certify ±20 mm CPU p50 <= 1 ms (planar_66)", p66[f"{best}_ball_20"]["cpu_p50"], TARGETS["ball_20"], ms),
        ("certify ±50 mm CPU p50 <= 2 ms (planar_66)", p66[f"{best}_ball_50"]["cpu_p50"], TARGETS["ball_50"], ms),
        ("solve_all CPU <= 0.2 s (planar_66)", p66["solve_all"]["cpu"], TARGETS["solve_all_planar"], lambda v: f"{v:.3f} s"),
        (f"solve_all boxes <= 1.5 x IBEX's {IBEX_CELLS} cells (planar_66)", p66["solve_all"]["boxes"] / IBEX_CELLS,
         TARGETS["box_ratio"], lambda v: f"{v * IBEX_CELLS:.0f} ({v:.2f} x)"),
        ("solve_all CPU <= 0.5 s (default)", results["default"]["solve_all"]["cpu"], TARGETS["solve_all_default"],
         lambda v: f"{v:.3f} s"),
    ]
    print(f"\n#### targets ({best} path)\n")
    print("| target | measured | met |")
    print("|---|---|---|")
    for label, value, limit, fmt in checks:
        print(f"| {label} | {fmt(value).strip()} | {'yes' if value <= limit else 'no'} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
