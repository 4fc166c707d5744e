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
   ``angular_radius`` 1 mrad, :data:`BOX_ANGLE`), near the setting of the IBEX reference, and the
   12 mm / 0.012 rad ball that a 20-30 ms input gap makes;
4. ``solve_all`` with the platform above the base (compiled path);
5. the first certify in a new process, import included;
6. certify's CPU time against the ball's radius, 1 to 50 mm (compiled
   path), beside the 1 ms period and the node's 4 ms budget (``--plot``
   draws it);
7. the search's contraction settings (HC4 passes, interval Newton's width)
   on the searched balls and the planar ``solve_all``, against the
   previous defaults in the same run;
8. uncertain geometry: ±0.1 mm on every coordinate, a 5 mm / 5 mrad ball;

on the default robot and on the planar 6-6 reference instance, and prints
them beside the IBEX 2.9.1 and hexapod_kinematics figures and the targets.

    .venv/bin/python scripts/bench_core.py [--samples 2000] [--reps 20] [--json FILE] [--plot PNG]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

from gough_dk_ros import Verdict, default_robot, inverse_kinematics, make_pose, native
from gough_dk_ros.existence import newton
from gough_dk_ros.robot import PLANAR_66_POSE, planar_66_instance
from gough_dk_ros.search import SearchSettings
from gough_dk_ros.solver import DKSolver
from gough_dk_ros.textio import output_problem

IBEX = {
    "as first written": {"ball_5": (1.3e-3, 1.6e-3), "ball_20": 2.1e-3, "ball_50": 11.0e-3, "solve_all": 1.67},
    "--simpl=2": {"ball_50": 2.54e-3, "solve_all": 0.080},
}
"""IBEX 2.9.1 (C++, HC4 + ACID + Hansen's Newton on every box, SmearSumRelative,
eps 1e-8, without its LP contractor) on the planar 6-6 instance, built and
measured on this machine (wall, seconds). "As first written": each platform
point written as ``x1 + u*(x2-x1) + v*(x3-x1)``; ``--simpl=2``: IBEX's own
simplification of the same input, or the same terms as linear forms, which
is the fair comparison."""

IBEX_CELLS = {"as first written": {"ball_50": 11, "solve_all": 2175}, "--simpl=2": {"ball_50": 1, "solve_all": 83}}
"""IBEX's cells in the runs above."""

HEXAPOD_NEWTON_S = 3.8e-6
"""A C++ Newton direct kinematics (hexapod_kinematics), uncertified, from a
±1 cm guess, measured on this machine (seconds)."""

TARGETS = {"cpu_p50": 60e-6, "cpu_p99": 150e-6, "kernel_p50": 30e-6, "ratio": 10.0, "first": 50e-3,
           "gap_p50": 0.3e-3, "gap_p99": 1e-3, "default_20": 0.5e-3, "default_50": 1e-3, "planar_50": 0.5e-3,
           "solve_all_default": 0.1, "solve_all_planar": 0.04, "solve_all_planar_boxes": 125,
           "uncertain_p50": 0.3e-3, "orientation": 1.3, "position": 1.15}
"""The targets of the fast path (trajectory, ±5 mm, first certify), of the
search (the gap's ball, ±20 and ±50 mm, solve_all: a ball decided inside one
1 ms period, boxes toward IBEX's cells) and of uncertain geometry."""

GAP_BALL = (12e-3, 0.012)
"""The ball (m, rad) after a 20-30 ms gap in the samples on the default robot."""

RADII_MM = (1, 2, 5, 8, 12, 16, 20, 30, 40, 50)
"""The radius curve: ``linear_radius = r``, ``angular_radius = 2 r`` rad/m,
the ratio of the tracker's default velocity bounds (0.5 m/s, 1 rad/s), so
that a gap of ``r / 0.5 m/s`` makes the ball."""

SWEEP = ((8, 0.0, "2B"), (4, 0.0, "2B"), (8, 0.3, "2B"), (4, 0.3, "2B"), (2, 0.3, "2B"), (2, 0.3, "3B"), (3, 0.3, "3B"))
"""(hc4_passes, gauss_seidel_width, consistency), for certify's search and
for solve_all alike: the defaults before interval Newton joined the loop
first, then certify's (2, 0.3, 2B) and solve_all's (3, 0.3, 3B) defaults
(3B: :func:`~gough_dk_ros.contractors.shave`, compiled in the point search)."""


def ibex_best(key: str):
    """IBEX's best time for ``key`` (``ball_5`` ... ``solve_all``), the low end of a range."""
    for variant in ("--simpl=2", "as first written"):
        v = IBEX[variant].get(key)
        if v is not None:
            return v[0] if isinstance(v, tuple) else v
    raise KeyError(key)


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
                buf = np.empty(native.fastpath._N_OUT)
                _, kc, _ = _timed(lambda: native._kernel.certify_fast_path(solver._compiled.constants, inp, buf))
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


BOX_ANGLE = 1e-3
"""The angular radius of the ±r balls: certify decides the ball itself, which
must hold the solution's rotation spread (about 0.4 mrad at 5 µm errors);
IBEX's box has none, and 1 mrad widens the box by about 0.1 mm."""

BALLS = {"ball_5": (5e-3, BOX_ANGLE), "ball_20": (20e-3, BOX_ANGLE), "ball_50": (50e-3, BOX_ANGLE), "gap": GAP_BALL}
"""The balls (linear, angular radius) centred at the truth."""


def _repeat(fn, reps: int):
    """The last result and the CPU / wall statistics of ``reps`` calls (after one untimed call: caches)."""
    res = fn()
    cpu, wall = [], []
    for _ in range(reps):
        res, c, w = _timed(fn)
        cpu.append(c)
        wall.append(w)
    return res, _stats(np.array(cpu), np.array(wall))


def _certify_at(solver: DKSolver, truth, lin: float, ang: float, reps: int) -> dict:
    readings = inverse_kinematics(solver.robot, truth)
    res, st = _repeat(lambda: solver.certify(readings, center=truth, linear_radius=lin, angular_radius=ang, budget_s=5), reps)
    st.update(status=res.status.value, boxes=res.boxes)
    return st


def bench_balls(solvers: dict, truth, reps: int) -> dict:
    """Each ball on each path; 10 times the repetitions for the fast ±5 mm
    ball, so that its p99 is not a single sample."""
    return {f"{name}_{key}": _certify_at(solver, truth, lin, ang, reps * (10 if key == "ball_5" else 1))
            for name, solver in solvers.items() for key, (lin, ang) in BALLS.items()}


def bench_radius(solver: DKSolver, truth, reps: int) -> list[dict]:
    """certify against the ball's radius (``RADII_MM``), centred at the truth."""
    return [dict(_certify_at(solver, truth, r * 1e-3, 2 * r * 1e-3, reps), r_mm=r) for r in RADII_MM]


def bench_settings(robots: dict, reps: int) -> dict:
    """The contraction settings (``SWEEP``) on the searched balls and the
    planar ``solve_all``: boxes and CPU p50 (compiled path when built)."""
    out = {}
    for passes, gs, consistency in SWEEP:
        st = SearchSettings(hc4_passes=passes, gauss_seidel_width=gs, consistency=consistency,
                            solve_all_consistency=consistency, solve_all_hc4_passes=passes)
        row = {}
        for name, (robot, home, _) in robots.items():
            solver = DKSolver(robot, settings=st)
            for key in ("gap", "ball_20", "ball_50"):
                row[f"{name}_{key}"] = _certify_at(solver, home, *BALLS[key], reps)
            if name == "planar_66":
                row["solve_all"] = bench_solve_all(solver, home, max(1, reps // 3))
        out[f"{passes},{gs},{consistency}"] = row
    return out


UNCERTAIN_BALLS = {"small": (5e-3, 5e-3), "holding": (1e-2, 0.06)}
"""The uncertain-geometry balls: 5 mm / 5 mrad, and one that holds the
solution region (about ±3.4 mm and 0.03 rad at ±0.1 mm): the verdict is
about the ball for every geometry, so only the second can be unique."""


def bench_uncertain(reps: int) -> dict:
    """certify at home with ±0.1 mm on every base and platform coordinate,
    in each of :data:`UNCERTAIN_BALLS` (compiled path when built)."""
    d = default_robot()
    tol = np.full((6, 3), 1e-4)
    solver = DKSolver(dataclasses.replace(d, base_tolerance=tol, platform_tolerance=tol))
    return {k: _certify_at(solver, make_pose([0.0, 0.0, 0.512414]), lin, ang, reps) for k, (lin, ang) in UNCERTAIN_BALLS.items()}


def plot_radius(path: str, curves: dict) -> None:
    """certify's CPU p50 and p99 against the radius, with the period and the node's budget."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for (name, rows), colour in zip(curves.items(), ("tab:blue", "tab:orange")):
        r = [row["r_mm"] for row in rows]
        ax.plot(r, [row["cpu_p50"] * 1e3 for row in rows], "o-", color=colour, label=f"{name}, CPU p50")
        ax.plot(r, [row["cpu_p99"] * 1e3 for row in rows], "x--", color=colour, alpha=0.6, label=f"{name}, CPU p99")
    ax.axhline(1.0, color="k", lw=1, label="1 ms: the period at 1 kHz")
    ax.axhline(4.0, color="grey", lw=1, ls=":", label="4 ms: the node's time_budget_s")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("ball radius r (mm), angular radius 2r mrad  (a gap of 2r ms at 0.5 m/s, 1 rad/s)")
    ax.set_ylabel("certify CPU time (ms)")
    ax.set_title("certify against the ball's radius (compiled path, centred at the truth)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bench_tightness(solver: DKSolver, home, n: int, rng) -> dict:
    """The enclosures against their members: the orientation bound over the
    largest rotation of the 64 vertex solutions of the error box (5 µm) from
    the estimate, and each axis's half-width over the largest deviation; the
    box-only orientation bound (the rotation enclosure of the existence box)
    beside it, for the 4x it had."""
    import itertools

    from gough_dk_ros.kinematics import orientation_bound, rotation_angle

    form, ob, box_ob, axes = solver.form, [], [], []
    for _ in range(n):
        pose = make_pose(home.position + rng.uniform(-0.02, 0.02, 3),
                         (Rotation.from_rotvec(rng.uniform(-0.05, 0.05, 3)) * Rotation.from_quat(home.orientation)).as_quat())
        lengths, errors = inverse_kinematics(solver.robot, pose), np.full(6, 5e-6)
        res = solver.certify(lengths, errors, center=pose, linear_radius=0.01, angular_radius=0.1, budget_s=5.0)
        if res.status is not Verdict.UNIQUE:
            continue
        sol = res.solutions[0]
        members = []
        for signs in itertools.product([-1.0, 1.0], repeat=6):
            x, ok = newton(form, form.rhs(lengths + np.array(signs) * errors, np.zeros(6)).mid(), form.pose_to_x(pose))
            if ok:
                members.append(form.x_to_pose(x))
        spread = max(rotation_angle(m.orientation, sol.pose.orientation) for m in members)
        dev = np.max(np.abs(np.array([m.position for m in members]) - sol.pose.position), axis=0)
        lo, hi = sol.position_bounds.T
        ob.append(sol.orientation_bound / spread)
        box_ob.append(orientation_bound(sol.pose.orientation, form.pose_enclosure(sol.bpoints.reshape(9))[1]) / spread)
        axes.append(np.maximum(hi - sol.pose.position, sol.pose.position - lo) / dev)
    axes = np.array(axes)
    return {"n": len(ob), "ob_max": max(ob), "ob_p50": float(np.median(ob)), "box_ob_p50": float(np.median(box_ob)),
            "axes_max": axes.max(axis=0).tolist()}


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
    ap.add_argument("--plot", help="draw the radius curve to this PNG (needs matplotlib)")
    args = ap.parse_args(argv)
    if args.samples < 1 or args.reps < 1:
        ap.error("--samples and --reps must be at least 1")
    why = output_problem(args.plot, "--plot", endings=(".png",), needs="matplotlib")  # before the work
    if why is not None:
        ap.error(why)
    rng = np.random.default_rng(0)
    paths = {"compiled": True, "numpy": False} if native._kernel is not None else {"numpy": False}
    print(f"fast path: {native.status()}", file=sys.stderr)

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
        print(f"[{name}] radius curve ...", file=sys.stderr)
        r["radius"] = bench_radius(next(iter(solvers.values())), home, args.reps)
        print(f"[{name}] tightness ...", file=sys.stderr)
        r["tightness"] = bench_tightness(next(iter(solvers.values())), home, 10, rng)
        results[name] = r
    print("[search settings] ...", file=sys.stderr)
    results["settings"] = sweep = bench_settings(robots, max(3, args.reps // 2))
    print("[uncertain geometry] ...", file=sys.stderr)
    results["uncertain"] = unc = bench_uncertain(max(3, args.reps // 2))
    print("[first certify in a new process] ...", file=sys.stderr)
    results["first_certify"] = first = bench_first_certify()
    best = "compiled" if "compiled" in paths else "numpy"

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
    print(f"The balls of ±5, ±20 and ±50 mm have `angular_radius` {BOX_ANGLE * 1e3:g} mrad (IBEX's box has none; "
          "the verdict is about the ball, which must hold the solution's rotation spread); the gap's ball is "
          f"{GAP_BALL[0] * 1e3:g} mm / {GAP_BALL[1]:g} rad, what a 20-30 ms gap in the samples makes.\n")
    print("| robot | path | ±5 mm | ±20 mm | ±50 mm | gap's ball |")
    print("|---|---|---|---|---|---|")
    for name in robots:
        for path in paths:
            cells = [f"{ms(results[name][f'{path}_{k}']['cpu_p50'])} ({results[name][f'{path}_{k}']['status']}, "
                     f"{results[name][f'{path}_{k}']['boxes']} boxes)" for k in BALLS]
            print(f"| {name} | {path} | " + " | ".join(cells) + " |")
    first_w, simpl = IBEX["as first written"], IBEX["--simpl=2"]
    print(f"| planar_66 | IBEX, as first written | {ms(first_w['ball_5'][0])} – {ms(first_w['ball_5'][1]).strip()} "
          f"| {ms(first_w['ball_20'])} | {ms(first_w['ball_50'])} ({IBEX_CELLS['as first written']['ball_50']} cells) | |")
    print(f"| planar_66 | IBEX `--simpl=2` | | | {ms(simpl['ball_50'])} ({IBEX_CELLS['--simpl=2']['ball_50']} cell) | |")

    print("\n#### solve_all, platform above the base\n")
    print("| robot | CPU | wall | solutions | complete | boxes |")
    print("|---|---|---|---|---|---|")
    for name in robots:
        s = results[name]["solve_all"]
        print(f"| {name} | {s['cpu']:.3f} s | {s['wall']:.3f} s | {s['solutions']} | {s['complete']} | {s['boxes']} |")
    for variant in ("as first written", "--simpl=2"):
        print(f"| IBEX {variant} (planar_66) | | {IBEX[variant]['solve_all']:.3f} s | 4 | True "
              f"| {IBEX_CELLS[variant]['solve_all']} cells |")

    print("\n#### how tight: the enclosures against the 64 vertex solutions of the error box (5 µm sensors)\n")
    print("Ratios over 10 poses near home, each bound over the members' largest deviation from the estimate "
          "(1 is exact; a bound below 1 would be unsound). The box-only orientation bound is the rotation "
          "enclosure of the existence box, all the bound was before the mean-value form.\n")
    print("| robot | orientation max | orientation p50 | box-only orientation p50 | x max | y max | z max |")
    print("|---|---|---|---|---|---|---|")
    for name in robots:
        t = results[name]["tightness"]
        print(f"| {name} | {t['ob_max']:.3f} | {t['ob_p50']:.3f} | {t['box_ob_p50']:.2f} | "
              + " | ".join(f"{v:.3f}" for v in t["axes_max"]) + " |")

    print(f"\n#### certify against the ball's radius ({best} path, centred at the truth)\n")
    print("Linear radius r, angular radius 2r rad/m: the ball a gap of 2r ms makes at the tracker's default "
          "velocity bounds (0.5 m/s, 1 rad/s). A 1 kHz node has 1 ms a sample; its `time_budget_s` is 4 ms.\n")
    print("| r (mm) | gap at 0.5 m/s | " + " | ".join(f"{n} CPU p50 | {n} p99 | {n} boxes" for n in robots) + " | within 1 ms (p50) |")
    print("|---|---|" + "---|---|---|" * len(robots) + "---|")
    for i, rm in enumerate(RADII_MM):
        rows = [results[n]["radius"][i] for n in robots]
        cells = " | ".join(f"{ms(x['cpu_p50']).strip()} | {ms(x['cpu_p99']).strip()} | {x['boxes']} ({x['status']})" for x in rows)
        fits = ", ".join(n for n, x in zip(robots, rows) if x["cpu_p50"] <= 1e-3) or "neither"
        print(f"| {rm} | {2 * rm} ms | {cells} | {fits} |")
    if args.plot:
        plot_radius(args.plot, {n: results[n]["radius"] for n in robots})
        print(f"\nPlotted: `{args.plot}`.")

    base = ",".join(str(v) for v in SWEEP[0])
    print(f"\n#### the search's contraction: HC4 passes, interval Newton's width, 2B or 3B ({best} path)\n")
    print(f"CPU p50 and boxes; the ratio is to ({base.replace(',', ', ')}), the defaults before interval Newton joined the loop, in this run (HC4 in its present order). "
          "Interval Newton (Gauss-Seidel) runs on boxes no wider than `gauss_seidel_width` m (0: never). "
          "3B shaves each variable's bounds by slices, each slice contracted by 2B (`consistency`).\n")
    keys = ("default_gap", "default_ball_20", "default_ball_50", "planar_66_ball_50")
    print("| hc4_passes, gauss_seidel_width, consistency | " + " | ".join(keys) + " | planar_66 solve_all |")
    print("|---|" + "---|" * (len(keys) + 1))
    for tag, row in sweep.items():
        cells = [f"{ms(row[k]['cpu_p50']).strip()}, {row[k]['boxes']} boxes ({row[k]['cpu_p50'] / sweep[base][k]['cpu_p50']:.2f}×)"
                 for k in keys]
        sa = row["solve_all"]
        cells.append(f"{sa['cpu']:.3f} s, {sa['boxes']} boxes ({sa['cpu'] / sweep[base]['solve_all']['cpu']:.2f}×)")
        d = SearchSettings()
        mark = " (certify's default)" if tag == f"{d.hc4_passes},{d.gauss_seidel_width},{d.consistency}" else ""
        if tag == f"{d.solve_all_hc4_passes},{d.gauss_seidel_width},{d.solve_all_consistency}":
            mark = " (solve_all's default)"
        print(f"| {tag.replace(',', ', ')}{mark} | " + " | ".join(cells) + " |")

    print(f"\n#### uncertain geometry ({best} path)\n")
    for key, (lin, ang) in UNCERTAIN_BALLS.items():
        u = unc[key]
        print(f"Default robot, ±0.1 mm on every base and platform coordinate, at home, {lin * 1e3:g} mm / {ang * 1e3:g} mrad "
              f"ball: CPU p50 {ms(u['cpu_p50']).strip()}, p99 {ms(u['cpu_p99']).strip()}, {u['status']}, {u['boxes']} boxes.\n")
    print("The verdict is about the ball for every geometry in the tolerances: the 5 mrad ball cannot hold the "
          "region's rotations (up to about 0.012 rad among sampled geometries), so it is undecided.")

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
    d, p66 = results["default"], results["planar_66"]
    checks += [
        ("certify, the gap's ball, CPU p50 <= 0.3 ms (default)", d[f"{best}_gap"]["cpu_p50"], TARGETS["gap_p50"], ms),
        ("certify, the gap's ball, CPU p99 <= 1 ms (default)", d[f"{best}_gap"]["cpu_p99"], TARGETS["gap_p99"], ms),
        ("certify ±20 mm CPU p50 <= 0.5 ms (default)", d[f"{best}_ball_20"]["cpu_p50"], TARGETS["default_20"], ms),
        ("certify ±50 mm CPU p50 <= 1 ms (default)", d[f"{best}_ball_50"]["cpu_p50"], TARGETS["default_50"], ms),
        ("certify ±50 mm CPU p50 <= 0.5 ms (planar_66)", p66[f"{best}_ball_50"]["cpu_p50"], TARGETS["planar_50"], ms),
        ("solve_all CPU <= 0.1 s (default)", d["solve_all"]["cpu"], TARGETS["solve_all_default"], lambda v: f"{v:.3f} s"),
        ("solve_all CPU <= 0.04 s (planar_66)", p66["solve_all"]["cpu"], TARGETS["solve_all_planar"], lambda v: f"{v:.3f} s"),
        ("solve_all boxes <= 125 (planar_66; IBEX --simpl=2: 83 cells)", p66["solve_all"]["boxes"],
         TARGETS["solve_all_planar_boxes"], lambda v: f"{v:.0f}"),
        ("uncertain geometry ±0.1 mm, 5 mm ball, CPU p50 <= 0.3 ms (default)", unc["small"]["cpu_p50"], TARGETS["uncertain_p50"], ms),
    ]
    for name in robots:
        t = results[name]["tightness"]
        checks += [(f"orientation bound / vertex spread <= 1.3 ({name})", t["ob_max"], TARGETS["orientation"], lambda v: f"{v:.3f}"),
                   (f"position half-width / vertex reach <= 1.15, every axis ({name})", max(t["axes_max"]),
                    TARGETS["position"], lambda v: f"{v:.3f}")]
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
