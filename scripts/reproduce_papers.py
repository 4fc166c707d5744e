#!/usr/bin/env python3
"""Reproduce the papers' uncertain-geometry examples and write docs/BENCHMARKS.md.

Measures in one run, beside the published numbers: (1) Grandon, Daney,
Papegay's 3-2-1 Table 1 as printed (``grandon_321(as_printed=True)``): no
solution, certified, and why; (2) the reading we use, ``grandon_321()``
(δ13 and δ23 swapped), and why; (3) every 2B and 3B region of
``solve_regions`` on it; (4) the selected solution (``solve_321`` branch 0)
beside Table 2, with the 3B step alone on its 2B hull (the paper's algorithm
3, like for like); (5) an inner estimate by closed-form trilateration at the
2^21 parameter-box vertices and random points, and a containment check;
(6) Merlet-style uncertainty on the default Gough robot (certify, 1 kHz
tracking, soundness); (7) plots like the paper's figures 2-3; (8) the tables
of ``scripts/bench_core.py``; (9) Daney, Papegay and Neumaier's certified
calibration, §V (``scripts/reproduce_calibration.py``); (10) Merlet's
certified workspace checks, §5.1.4 (``scripts/reproduce_workspace.py``);
(11) the node at 1 kHz under freezes, gaps and load
(``scripts/reproduce_node.py``: ``bench_ros.py`` and ``bench_rt.py``; the
ROS runs are skipped with ``--quick``); and "Where we stand".

    .venv/bin/python scripts/reproduce_papers.py [--quick] [--out FILE] [--img-dir DIR]

Exits 1 if a containment or soundness check fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.spatial.transform import Rotation

from gough_dk_ros import Proof, RegionStatus, Robot, Verdict, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.contractors import shave
from gough_dk_ros.existence import newton
from gough_dk_ros.kinematics import platform_points_in_base
from gough_dk_ros.robot import GRANDON_321_READINGS, grandon_321
from gough_dk_ros.solver import DEFAULT_REGION_PRECISION, DKSolver
from gough_dk_ros.tracker import RESET_ANGULAR_RADIUS_RAD, RESET_LINEAR_RADIUS_M
from gough_dk_ros.trilateration import sample_box, solve_321, three_spheres, update_hulls

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if HERE not in sys.path:
    sys.path.insert(0, HERE)  # bench_core (its trajectory and IBEX numbers), reproduce_calibration (section 9)
import reproduce_calibration  # noqa: E402
import reproduce_node  # noqa: E402
import reproduce_workspace  # noqa: E402
from mdoc import Doc  # noqa: E402

RADIUS_PLOT = "certify_radius.png"  # scripts/bench_core.py --plot
CALIBRATION_PLOT = "calibration_lm_offsets.png"
MM = 1e-3
READINGS = np.asarray(GRANDON_321_READINGS, float)

# The paper's numbers (Grandon, Daney, Papegay, Table 2; mm, mm^3, s)
PAPER_TABLE2 = [
    ("1: interval evaluation", (10.4, 17.2, 22.5, 125, 86, 155, 1350, 1350, 1400), (32244, 1.3283e7, 2.0331e10), 0.001),
    ("2: 2B after each step", (10.4, 17.2, 16.2, 45.6, 73.2, 15.5, 637, 395, 539), (23222, 415187, 1.0835e9), 0.002),
    ("3: 3B after each step", (10.3, 9.57, 6.74, 23.5, 32.8, 7.22, 56.6, 24.3, 25.4), (5321, 44438, 278634), 0.127),
    ("4: 3B + branch and prune", (10.3, 9.57, 6.74, 23.5, 32.8, 7.22, 56.6, 23.1, 25.4), None, 4.041),
]
PAPER_2B, PAPER_3B, PAPER_3B_TIME = np.array(PAPER_TABLE2[1][1]), np.array(PAPER_TABLE2[2][1]), PAPER_TABLE2[2][3]
# The paper's selected solution as we identify it (mm): its precisions match this branch only.
SELECTED_MM = np.array([701, 300, 800, 2100, 800, 899, 1500, 1900, 1000], float)
COORDS = ("x1", "y1", "z1", "x2", "y2", "z2", "x3", "y3", "z3")


# -- The parameter box of the 3-2-1 robot ------------------------------------
def parameter_box(robot: Robot, readings) -> tuple[np.ndarray, np.ndarray]:
    """``lo, hi`` (27,) of every interval parameter: A1..A6 (18, the fixed
    ones degenerate), the six geometric lengths (reading + offset ± sensor
    error ± offset tolerance) and the three distances (δ12, δ13, δ23)."""
    bp, bt = np.asarray(robot.base_points), np.asarray(robot.base_tolerance)
    geo = np.asarray(readings, float) + robot.leg_offsets
    err = robot.sensor_error + robot.leg_offset_tolerance
    pd = np.asarray(robot.platform_distances)
    return np.concatenate([(bp - bt).ravel(), geo - err, pd[:, 0]]), np.concatenate([(bp + bt).ravel(), geo + err, pd[:, 1]])


def split(points: np.ndarray):
    """(m, 27) parameter points -> base (m, 6, 3), lengths (m, 6), distances (m, 3)."""
    return points[:, :18].reshape(-1, 6, 3), points[:, 18:24], points[:, 24:27]


# -- Section 1: why Table 1 as printed has no solution -----------------------
def b3_reach(base, dists, b1, b2) -> tuple[np.ndarray, np.ndarray]:
    """Range ``[dmin, dmax]`` of ``|A6 B3|`` over the circle where ``B3``
    may lie given ``B1, B2`` (spheres ``(B1, δ13)``, ``(B2, δ23)``): the
    third step has a solution iff ``d6`` is in it."""
    d12 = np.linalg.norm(b2 - b1, axis=-1, keepdims=True)
    e, d13, d23 = (b2 - b1) / d12, dists[..., 1:2], dists[..., 2:3]
    a = (d13**2 - d23**2 + d12**2) / (2 * d12)
    rho = np.sqrt(np.maximum(d13**2 - a**2, 0.0))
    w = base[..., 5, :] - (b1 + a * e)
    wpar = np.sum(w * e, axis=-1, keepdims=True)
    wperp = np.linalg.norm(w - wpar * e, axis=-1, keepdims=True)
    return np.sqrt(wpar**2 + (wperp - rho) ** 2)[..., 0], np.sqrt(wpar**2 + (wperp + rho) ** 2)[..., 0]


def sampling_check(robot: Robot, readings, n: int, rng) -> dict:
    """Draw ``n`` geometries in the boxes; count those with a real B1, B2
    and (any branch) B3, and the range of ``|A6 B3|`` B3's circle allows."""
    lo, hi = parameter_box(robot, readings)
    counts = {"n": 0, "b1": 0, "b2": 0, "any": 0}
    dmin_all, dmax_all = np.inf, -np.inf
    signs = (1.0, -1.0)
    for pts in sample_box(lo, hi, n, rng, vertices=False, chunk=1 << 15):
        base, lengths, dists = split(pts)
        a, d = base.transpose(1, 0, 2), lengths.T
        b1 = np.stack([three_spheres(a[0], a[1], a[2], d[0], d[1], d[2], s) for s in signs], 1)  # (m, 2, 3)
        b2 = np.stack([np.stack([three_spheres(a[3], a[4], b1[:, i], d[3], d[4], dists[:, 0], s) for s in signs], 1)
                       for i in range(2)], 1)  # (m, 2, 2, 3)
        ok2 = ~np.isnan(b2).any(-1)
        counts["n"] += len(pts)
        counts["b1"] += int((~np.isnan(b1).any(-1)).any(1).sum())
        counts["b2"] += int(ok2.any((1, 2)).sum())
        counts["any"] += int((~np.isnan(solve_321(base, lengths, dists)).any(-1)).any(-1).sum())
        with np.errstate(invalid="ignore"):
            dmin, dmax = b3_reach(base[:, None, None], dists[:, None, None], b1[:, :, None], b2)
        dmin_all = min(dmin_all, float(np.nanmin(np.where(ok2, dmin, np.nan))))
        dmax_all = max(dmax_all, float(np.nanmax(np.where(ok2, dmax, np.nan))))
    return counts | {"d6_reach": (dmin_all, dmax_all), "d6_box": (float(lo[23]), float(hi[23]))}


def regions_runs(solver: DKSolver, reps: int) -> dict:
    """``solve_regions`` with 3B and 2B, ``reps`` times each: the last
    result and the median time."""
    out = {}
    for c in ("3B", "2B"):
        res = [solver.solve_regions(READINGS, consistency=c, budget_s=60) for _ in range(reps)]
        out[c] = {"res": res[-1], "time": float(np.median([r.time_s for r in res]))}
    return out


def shave_only(robot: Robot, region, reps: int) -> dict:
    """The paper's algorithm 3, like for like: 3B (``contractors.shave``)
    on one branch's box, here the 2B hull of the selected region; median
    time over ``reps`` runs and the shaved precision vector."""
    s, lo, hi, times = DKSolver(robot), region.bpoints.lo.ravel(), region.bpoints.hi.ravel(), []
    rhs = s.form.rhs(READINGS, robot.sensor_error)
    for _ in range(reps):
        t0 = time.perf_counter()
        with np.errstate(all="ignore"):  # as in regions.solution_regions
            slo, shi = shave(s.form, rhs, lo[None], hi[None])
        times.append(time.perf_counter() - t0)
    return {"time": float(np.median(times)), "precision": 0.5 * (shi[0] - slo[0])}


def fine_regions(robot: Robot, precision: float) -> dict:
    """``solve_regions`` (3B) at a fine precision: the leaves multiply (about
    400,000 boxes at 0.01 m), which the hulls' grouping must absorb."""
    t0 = time.perf_counter()
    res = DKSolver(robot).solve_regions(READINGS, precision=precision, budget_s=120)
    return {"precision": precision, "time": time.perf_counter() - t0, "res": res}


def model_inner_hull(solver: DKSolver, readings, centre) -> np.ndarray:
    """Half-widths (9,) of an inner estimate of the model's solution set
    around ``centre``: the anchors and right-hand sides vary in their boxes;
    for each coordinate the two members at the vertices that the
    linearisation says are extreme are solved exactly (Newton), so every
    half-width is reached by a member: an inner bound, up to the curvature
    of the set at that scale."""
    form = solver.form
    rhs = form.rhs(np.asarray(readings, float), solver.robot.sensor_error)
    a_mid, a_rad = 0.5 * (form.anchor_iv.lo + form.anchor_iv.hi), 0.5 * (form.anchor_iv.hi - form.anchor_iv.lo)
    r_mid, r_rad = 0.5 * (rhs.lo + rhs.hi), 0.5 * (rhs.hi - rhs.lo)
    x_start = form.pose_to_x(centre)

    def member(u):  # u (36,) in [-1, 1]: 27 anchor coordinates, then the 9 right-hand sides
        x, ok = newton(dataclasses.replace(form, anchor=a_mid + u[:27].reshape(9, 3) * a_rad), r_mid + u[27:] * r_rad,
                       x_start, max_iter=40)
        return x if ok else np.full(9, np.nan)

    x0, eps = member(np.zeros(36)), 1e-6
    slopes = np.array([(member(np.eye(36)[k] * eps) - x0) / eps for k in range(36)])  # (36, 9)
    out = np.zeros(9)
    for c in range(9):
        for sign in (1.0, -1.0):
            out[c] = max(out[c], abs(member(sign * np.sign(slopes[:, c]))[c] - x0[c]))
    return out


# -- The inner estimate and the containment check ----------------------------
def region_boxes(res) -> tuple[np.ndarray, np.ndarray]:
    """(R, 9) lower and upper corners of every region of a RegionsResult."""
    return tuple(np.array([getattr(g.bpoints, e).ravel() for g in res.regions]).reshape(-1, 9) for e in ("lo", "hi"))


def inner_estimate(robot, region_sets: dict, n_vertices, n_random: int, rng, keep: int = 6000) -> dict:
    """Sample the parameter box, solve each point problem in closed form,
    and accumulate per-branch hulls, region/branch counts, the containment
    violations of every region set, and the closest approach of each
    mirror pair of B3 solutions (branches 2k, 2k+1)."""
    lo, hi = parameter_box(robot, READINGS)
    k = int((lo < hi).sum())
    n_vert = 2**k if n_vertices is True else int(n_vertices)
    frac = {True: min(1.0, keep / max(n_vert, 1)), False: min(1.0, keep / max(n_random, 1))}
    per = {name: {"counts": np.zeros((len(rl), 8), np.int64), "viol": 0, "lo": rl, "hi": rh}
           for name, (rl, rh) in region_sets.items()}
    kept = {True: [[] for _ in range(8)], False: [[] for _ in range(8)]}  # is vertex -> per branch
    per_branch = np.zeros(8, np.int64)
    mirror, hulls, n, n_sol = np.full(4, np.inf), None, 0, 0
    t0 = time.perf_counter()
    for pts in sample_box(lo, hi, n_random, rng, vertices=n_vertices, chunk=1 << 15):
        is_vertex = n < n_vert  # sample_box yields the vertices first, in their own chunks
        sol = solve_321(*split(pts))  # (m, 8, 9)
        hulls = update_hulls(hulls, sol)
        with np.errstate(invalid="ignore"):
            gap = np.linalg.norm(sol[:, 0::2, 6:] - sol[:, 1::2, 6:], axis=-1)  # (m, 4)
        mirror = np.fmin(mirror, np.nanmin(np.where(np.isnan(gap), np.inf, gap), axis=0))
        valid = ~np.isnan(sol).any(-1)  # (m, 8)
        s, br = sol[valid], np.nonzero(valid)[1]
        n, n_sol, per_branch = n + len(pts), n_sol + len(s), per_branch + valid.sum(0)
        for d in per.values():
            inside = ((s[:, None, :] >= d["lo"][None]) & (s[:, None, :] <= d["hi"][None])).all(-1)  # (v, R)
            for r in range(inside.shape[1]):
                d["counts"][r] += np.bincount(br[inside[:, r]], minlength=8)
            d["viol"] += int((~inside.any(1)).sum())
        pick = rng.random(len(s)) < frac[is_vertex]
        for b in range(8):
            kept[is_vertex][b].append(s[pick & (br == b)])
    for d in per.values():  # per region: the branches with a sampled solution inside
        d["branches"] = [[int(b) for b in np.flatnonzero(row)] for row in d["counts"]]
    pts_of = lambda w: [np.concatenate(kept[w][b] + [np.zeros((0, 9))]) for b in range(8)]  # noqa: E731
    return {
        "n": n, "n_solutions": n_sol, "per_branch": per_branch, "k": k, "vertices": n_vert, "random": n_random,
        "hulls": hulls, "hw": 0.5 * (hulls[..., 1] - hulls[..., 0]), "mirror": mirror, "per": per,
        "points_vertex": pts_of(True), "points_random": pts_of(False),
        "time": time.perf_counter() - t0,
    }


def selected_branch(hulls: np.ndarray) -> int | None:
    """The branch whose sampled hull midpoint is nearest the paper's
    selected solution (``SELECTED_MM``), if within 50 mm of it."""
    dist = [np.inf if np.isnan(hulls[b]).any() else float(np.abs(hulls[b].mean(-1) / MM - SELECTED_MM).max()) for b in range(8)]
    b = int(np.argmin(dist))
    return b if dist[b] < 50 else None


def union_hw(inner: dict, branches: list[int]) -> np.ndarray:
    """Half-widths (m) of the hull of the sampled solutions of ``branches``."""
    return 0.5 * (inner["hulls"][branches][..., 1].max(0) - inner["hulls"][branches][..., 0].min(0))


# -- Merlet-style uncertainty on the default Gough robot ---------------------
HOME = make_pose([0.0, 0.0, 0.512414])
TRACK_V, TRACK_W = 0.1, 0.3  # m/s, rad/s bounds of the tracking ball
LIN_MARGIN, ANG_MARGIN, SENSOR = 1e-3, 2e-3, 5e-6  # m, rad, m


def random_pose(rng):
    """A pose within ±2 cm, ±3° of home."""
    return make_pose(HOME.position + rng.uniform(-0.02, 0.02, 3), Rotation.from_euler("xyz", rng.uniform(-3, 3, 3), degrees=True).as_quat())


def true_robot(r0: Robot, tol: float, rng) -> Robot:
    """A point robot drawn uniformly in the tolerance boxes (its platform is
    planar only to within 2·tol, so the planarity check is relaxed)."""
    return dataclasses.replace(r0, base_points=r0.base_points + rng.uniform(-tol, tol, (6, 3)), name="drawn",
                               platform_points=r0.platform_points + rng.uniform(-tol, tol, (6, 3)), planarity_tolerance=max(1e-9, 4 * tol))


def half(pb: np.ndarray) -> np.ndarray:
    """Half-widths of ``(3, 2)`` position bounds."""
    return 0.5 * (pb[:, 1] - pb[:, 0])


def certify_reset(solver: DKSolver, readings, centre):
    """Certify in the tracker's relocalisation ball around ``centre``."""
    return solver.certify(readings, None, center=centre, linear_radius=RESET_LINEAR_RADIUS_M,
                          angular_radius=RESET_ANGULAR_RADIUS_RAD, budget_s=2.0)


def gough_tracking(solver: DKSolver, truth_robot: Robot, n: int, rng, budget: float) -> dict:
    """1 kHz tracking along bench_core's trajectory; the ball explicitly
    adds the previous enclosure's spread (√3·h, o), as the Tracker does."""
    from bench_core import trajectory  # same path as scripts/bench_core.py

    dt, times, verdicts, inside, hws, oris, relocs, state = 1e-3, [], {}, 0, [], [], [], None
    for truth in trajectory(HOME, n):
        readings = inverse_kinematics(truth_robot, truth) + rng.uniform(-1, 1, 6) * SENSOR
        if state is None:  # start-up, or after a stop: relocalise (not timed)
            res = certify_reset(solver, readings, truth)
            relocs.append(res.status.value)
            if res.status is not Verdict.UNIQUE:
                verdicts["not localised"] = verdicts.get("not localised", 0) + 1
                continue
            state = (res.pose, float(half(res.position_bounds).max()), float(res.orientation_bound))
        centre, h, o = state
        lin = TRACK_V * dt + LIN_MARGIN + math.sqrt(3.0) * h
        ang = min(math.pi, TRACK_W * dt + ANG_MARGIN + o)
        res = solver.certify(readings, None, center=centre, linear_radius=lin, angular_radius=ang, budget_s=budget)
        times.append(res.time_s)
        verdicts[res.status.value] = verdicts.get(res.status.value, 0) + 1
        if res.status is Verdict.UNIQUE:
            pb = res.position_bounds
            inside += bool(((pb[:, 0] <= truth.position) & (truth.position <= pb[:, 1])).all())
            state = (res.pose, float(half(pb).max()), float(res.orientation_bound))
            hws, oris = hws + [half(pb)], oris + [state[2]]
        else:
            state = None  # a real tracker latches the stop; here: relocalise on the next sample
    t = np.array(times) if times else np.full(1, np.nan)
    return {
        "relocalisations": relocs, "verdicts": verdicts, "unique_pct": 100.0 * verdicts.get("unique", 0) / n,
        "p50": float(np.median(t)), "p99": float(np.percentile(t, 99)), "over_1ms": int((t > 1e-3).sum()),
        "truth_inside": inside, "hw_max": np.max(hws, axis=0) if hws else None, "ori_max": max(oris) if oris else None,
    }


def gough_soundness(solver: DKSolver, r0: Robot, tol: float, n: int, rng) -> dict:
    """Certify lengths of ``n`` drawn true geometries; count true positions
    and true B-points outside the certified bounds."""
    refs, verdicts = list(solver.form.refs), {}
    uniq = viol_pos = viol_b = 0
    for _ in range(n):
        truth_r = true_robot(r0, tol, rng) if tol > 0 else r0
        pose = random_pose(rng)
        res = certify_reset(solver, inverse_kinematics(truth_r, pose) + rng.uniform(-1, 1, 6) * SENSOR, pose)
        verdicts[res.status.value] = verdicts.get(res.status.value, 0) + 1
        if res.status is not Verdict.UNIQUE:
            continue
        uniq += 1
        pb = res.position_bounds
        viol_pos += not bool(((pb[:, 0] <= pose.position) & (pose.position <= pb[:, 1])).all())
        # the unknowns are the *nominal* reference points p + R b_rk (platform
        # tolerances are moved into the leg lengths; see formulation.py)
        b_true, bp = platform_points_in_base(r0.platform_points[refs], pose), res.solutions[0].bpoints
        viol_b += not bool(((bp.lo <= b_true) & (b_true <= bp.hi)).all())
    return {"n": n, "verdicts": verdicts, "unique": uniq, "viol_pos": viol_pos, "viol_b": viol_b}


# -- Plots -------------------------------------------------------------------
def _pyplot():
    """matplotlib.pyplot on the Agg backend, and Rectangle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    return plt, Rectangle


def _save(fig, plt, path: str, **layout) -> None:
    """Tight layout, save at 110 dpi, close."""
    fig.tight_layout(**layout)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_selected(path: str, runs: dict, inner: dict, sel: int, sel_region: dict) -> None:
    """B1, B2, B3 panels (x-y and x-z): our 3B and 2B boxes of the selected
    solution, its sampled solutions, the paper's 3B half-widths centred on
    the sampled hull's midpoint (the paper gives no centres)."""
    plt, Rectangle = _pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 8.5))
    centre, vpts, rpts = inner["hulls"][sel].mean(-1), inner["points_vertex"][sel], inner["points_random"][sel]
    boxes = [(runs[c]["res"].regions[sel_region[c]].bpoints, style, f"ours {c}")
             for c, style in (("2B", dict(ec="tab:orange", lw=1.2)), ("3B", dict(ec="tab:blue", lw=1.8)))]
    for k in range(3):
        for row, (i, j) in enumerate(((0, 1), (0, 2))):
            ax, ci, cj = axes[row, k], 3 * k + i, 3 * k + j
            ax.scatter(rpts[:, ci] / MM, rpts[:, cj] / MM, s=1.5, c="tab:green", alpha=0.4, lw=0, label="sampled: random points")
            ax.scatter(vpts[:, ci] / MM, vpts[:, cj] / MM, s=1, c="0.3", alpha=0.5, lw=0, label="sampled: vertices")
            for bp, style, label in boxes:
                lo, hi = bp.lo.ravel() / MM, bp.hi.ravel() / MM
                ax.add_patch(Rectangle((lo[ci], lo[cj]), hi[ci] - lo[ci], hi[cj] - lo[cj], fill=False, label=label, **style))
            hw_i, hw_j = PAPER_3B[ci], PAPER_3B[cj]
            ax.add_patch(Rectangle((centre[ci] / MM - hw_i, centre[cj] / MM - hw_j), 2 * hw_i, 2 * hw_j, fill=False, ec="k",
                                   ls="--", lw=1.0, label="paper 3B half-widths (centred on the sampled hull)"))
            ax.set(xlabel=f"{'xyz'[i]}_B{k + 1} (mm)", ylabel=f"{'xyz'[j]}_B{k + 1} (mm)", title=f"B{k + 1}, {'xyz'[i]}-{'xyz'[j]}")
            ax.autoscale_view()
            ax.set_aspect("equal", adjustable="datalim")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=5, markerscale=6, frameon=False)
    fig.suptitle(f"Grandon et al. 3-2-1, grandon_321() (δ13, δ23 swapped): selected solution (branch {sel})")
    _save(fig, plt, path, rect=(0, 0.05, 1, 0.96))


def plot_overview(path: str, runs: dict, inner: dict, base: np.ndarray, sel_region: dict) -> None:
    """x-y projection of every 3B region (B1, B2, B3 boxes), the sampled
    solutions and the base points, like the paper's fig. 2."""
    plt, Rectangle = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 7))
    colours = ("tab:blue", "tab:orange", "tab:green")
    for pts in inner["points_vertex"] + inner["points_random"]:
        for k in range(3):
            ax.scatter(pts[:, 3 * k] / MM, pts[:, 3 * k + 1] / MM, s=1, c="0.5", alpha=0.3, lw=0)
    for r, g in enumerate(runs["3B"]["res"].regions):
        lo, hi = g.bpoints.lo.ravel() / MM, g.bpoints.hi.ravel() / MM
        for k in range(3):
            ax.add_patch(Rectangle((lo[3 * k], lo[3 * k + 1]), hi[3 * k] - lo[3 * k], hi[3 * k + 1] - lo[3 * k + 1],
                                   fill=False, ec=colours[k], lw=2.4 if r == sel_region["3B"] else 1.0))
    for k in range(3):
        ax.plot([], [], c=colours[k], label=f"B{k + 1} regions (3B; thick: selected)")
    ax.scatter(base[:, 0] / MM, base[:, 1] / MM, marker="^", c="k", s=30, label="A1..A6 (nominal)")
    for i, a in enumerate(base):
        ax.annotate(f"A{i + 1}", (a[0] / MM, a[1] / MM), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set(xlabel="x (mm)", ylabel="y (mm)", title="grandon_321(): every 3B region (x-y), sampled solutions in grey")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.legend(loc="best")
    _save(fig, plt, path)


# -- Formatting --------------------------------------------------------------
def f3(v, fmt: str = ".3g") -> str:
    """Numbers comma separated (three significant digits by default)."""
    return ", ".join(f"{x:{fmt}}" for x in v)


def vols(prec_mm) -> tuple[float, float, float]:
    """Volumes (mm³) of the B1, B2, B3 boxes of a precision vector (mm)."""
    return tuple(float(np.prod(w)) for w in 2.0 * np.asarray(prec_mm).reshape(3, 3))


def ms(seconds: float) -> str:
    """Milliseconds, or a dash for NaN."""
    return "—" if not math.isfinite(seconds) else f"{seconds * 1e3:.2f} ms"


def log(msg: str) -> None:
    """Progress to stderr."""
    print(f"[reproduce_papers] {msg}", file=sys.stderr, flush=True)


def run_bench_core(flags: list[str], failures: list[str]) -> tuple[str, dict | None]:
    """Run scripts/bench_core.py as a subprocess: its markdown and its JSON."""
    with tempfile.TemporaryDirectory() as td:
        jpath = os.path.join(td, "bench.json")
        proc = subprocess.run([sys.executable, os.path.join(HERE, "bench_core.py"), *flags, "--json", jpath],
                              capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            failures.append(f"bench_core.py exited with {proc.returncode}: {proc.stderr.strip()[-300:]}")
        data = json.loads(pathlib.Path(jpath).read_text()) if os.path.exists(jpath) else None
    return proc.stdout, data


# -- The document ------------------------------------------------------------
def doc_printed(doc, printed: dict, check: dict, failures: list[str]) -> bool:
    """Section 1: Table 1 as printed has no solution; returns whether the
    complete search certified it."""
    doc("## 1. Grandon, Daney, Papegay, Table 1 as printed: no solution")
    doc("C. Grandon, D. Daney, Y. Papegay, *Combining CP and Interval Methods for solving the Direct Kinematic of a "
        "Parallel Robot under Uncertainties* (COPRIN, INRIA): a 3-2-1 robot, Table 1 (data) and Table 2 (results).")
    doc("Robot: `gough_dk_ros.robot.grandon_321(as_printed=True)`, Table 1 exactly as printed: A6 = ([1300, 1301], "
        "[2199, 2200], [200, 201]) mm (the extracted table's `y_A6` cell holds `[2199, 2200] [200, 201]`), "
        "δ12 = [1489, 1490], δ13 = [1256, 1257], δ23 = [1799, 1800] mm; readings `GRANDON_321_READINGS`, "
        "the midpoints of the printed length intervals, ±5 mm.")
    doc.table(("consistency", "regions", "complete", "time", "boxes", "reason"),
              [(c, len(r.regions), r.complete, f"{r.time_s:.3f} s", r.boxes, r.reason)
               for c, r in ((c, printed[c]["res"]) for c in ("3B", "2B"))])
    n, (dlo, dhi), (blo, bhi) = check["n"], check["d6_reach"], check["d6_box"]
    doc(f"Sampling check: {n} geometries drawn uniformly in the 21 parameter intervals, solved in closed form "
        "(`trilateration.solve_321`, float, not a proof):")
    doc.table(("step", "geometries with a real solution"), [(label, f"{check[k]} / {n}") for k, label in (
        ("b1", "B1 (spheres A1, A2, A3)"), ("b2", "B2 (spheres A4, A5, B1)"), ("any", "B3 (spheres A6, B1, B2): any branch"))])
    doc(f"Over those samples, the distance |A6 B3| can only range over [{dlo / MM:.0f}, {dhi / MM:.0f}] mm (B3 on the circle of "
        f"the spheres (B1, δ13), (B2, δ23)), while d6,3 ∈ [{blo / MM:.0f}, {bhi / MM:.0f}] mm: the third sphere never meets the "
        "circle.")
    empty = all(len(printed[c]["res"].regions) == 0 and printed[c]["res"].complete for c in ("3B", "2B"))
    if empty:
        doc("**Certified: no solution for any geometry in the boxes** (complete search, zero regions).")
    else:
        doc("**The certified search did not end with zero regions on the printed data; see the table.**")
        failures.append("Table 1 as printed: expected a complete search with zero regions")
    return empty


def doc_reading(doc, robot: Robot, inner: dict, sel: int | None, empty: bool) -> None:
    """Section 2: why we read Table 1 with δ13 and δ23 swapped."""
    pd = np.asarray(robot.platform_distances) / MM
    doc("## 2. The reading we use: δ13 and δ23 swapped")
    found = [b for b in range(8) if not np.isnan(inner["hulls"][b]).any()]
    lines = [f"`gough_dk_ros.robot.grandon_321()` (the default) takes Table 1 with δ13 = [{pd[1, 0]:.0f}, {pd[1, 1]:.0f}] and "
             f"δ23 = [{pd[2, 0]:.0f}, {pd[2, 1]:.0f}] mm, everything else as printed; `grandon_321(as_printed=True)` "
             "reproduces the printed table. Why:", "",
             "- as printed, the example has " + ("**no solution at all**, certified (section 1);" if empty
                                                 else "regions, unexpectedly (section 1);"),
             f"- swapped, it has {len(found)} real branches (sampled: {found})"
             + (f", and the paper's selected solution is one of them (branch {sel}: B1 ≈ ({f3(SELECTED_MM[:3], '.0f')}), "
                f"B2 ≈ ({f3(SELECTED_MM[3:6], '.0f')}), B3 ≈ ({f3(SELECTED_MM[6:], '.0f')}) mm);" if sel is not None
                else ", but none matches the paper's selected solution;")]
    if sel is not None:
        r = inner["hw"][sel] / MM / PAPER_3B
        lines.append(f"- the sampled inner hull of that branch (section 5) is at {100 * r.min():.0f}–{100 * r.max():.0f} % of "
                     "Table 2's 3B precision vector (" + ", ".join(f"{COORDS[i]} {100 * r[i]:.0f} %" for i in range(9)) + "): "
                     + ("the true solutions we sample spread less than the paper's half-widths in every coordinate, B3 "
                        "included, and nearly fill them." if (r <= 1).all() else "**wider than the paper's half-widths somewhere**.")
                     + " B1 does not depend on the distances and B2 only on δ12; B3 depends on δ13 and δ23, and only the "
                     "swap gives it a solution at all.")
    doc("\n".join(lines))


def doc_regions(doc, runs: dict, inner: dict, cfg: dict, sel_region: dict) -> None:
    """Section 3: every region with 2B and 3B."""
    doc("## 3. Solution regions on `grandon_321()`")
    doc(f"`DKSolver(grandon_321()).solve_regions(GRANDON_321_READINGS, consistency=...)` "
        f"(default precision {DEFAULT_REGION_PRECISION:g} m). "
        f"Timings are the whole problem (every branch, the search included), median of {cfg['reps']} run(s). "
        "Branches are `solve_321`'s numbering b = 4 s1 + 2 s2 + s3 (s1 = 0: B1 above the plane A1 A2 A3), "
        "matched by the sampled solutions (section 5) that fall in each region.")
    doc.table(("consistency", "regions", "proved", "complete", "time (median)", "boxes", "reason"),
              [(c, len(r.regions), sum(g.status is RegionStatus.PROVED for g in r.regions), r.complete, f"{runs[c]['time']:.3f} s",
                r.boxes, r.reason) for c, r in ((c, runs[c]["res"]) for c in ("3B", "2B"))])
    for c in ("3B", "2B"):
        counts = inner["per"][c]["counts"]
        doc(f"### {c} regions")
        rows = []
        for i, g in enumerate(runs[c]["res"].regions):
            p = g.precision / MM
            cnt = ", ".join(f"{b}: {int(counts[i, b])}" for b in inner["per"][c]["branches"][i]) or "none sampled"
            tag = " **selected**" if i == sel_region.get(c) else ""
            rows.append((f"{i}{tag}", g.status.value, cnt, f3(p), f3(vols(p), ".4g"), g.leaves))
        doc.table(("region", "status", "branch(es): sampled solutions inside", "precision (mm)", "volumes B1, B2, B3 (mm³)", "leaves"),
                  rows)
    res3 = runs["3B"]["res"]
    for i, bs in enumerate(inner["per"]["3B"]["branches"]):
        if len(bs) > 1:
            doc(f"3B region {i} holds branches {' and '.join(map(str, bs))}, which differ only by s3, the side of B3 with "
                "respect to the plane (A6, B1, B2). B3's last sphere intersection is singular for some geometries in the "
                f"boxes: the two mirror solutions meet there (closest sampled pair {inner['mirror'][bs[0] // 2] / MM:.2g} mm "
                f"apart; {inner['n'] - int(inner['per_branch'][bs[0]])} of {inner['n']} sampled geometries have no real B3 "
                "for them at all), so their solution sets connect and one region encloses both; no enclosure can separate them.")
    r3lo, r3hi = region_boxes(res3)
    for i, g in enumerate(runs["2B"]["res"].regions):
        if not inner["per"]["2B"]["branches"][i]:
            lo, hi = g.bpoints.lo.ravel(), g.bpoints.hi.ravel()
            meet = [j for j in range(len(r3lo)) if ((r3lo[j] <= hi) & (lo <= r3hi[j])).all()]
            doc(f"2B region {i} (leaves: {g.leaves}) holds no sampled solution; "
                + (f"it overlaps 3B regions {meet}." if meet else "no 3B region overlaps it: 3B filtering proved it empty."))
    n_enc = sum(g.status is RegionStatus.ENCLOSED for g in res3.regions)
    n_cont = sum(g.proof is Proof.CONTINUATION for g in res3.regions)
    doc(f"Status: {len(res3.regions) - n_enc} of {len(res3.regions)} 3B regions PROVED ({n_cont} by continuation), "
        f"{n_enc} ENCLOSED (region enclosed, existence not proved). The regions span every geometry in the boxes (1 mm on "
        "the base points, 10 mm on the lengths, 1 mm on the distances): parametric Krawczyk cannot prove existence over "
        "boxes this wide (the Krawczyk image of each region box, tens of mm wide, is not inside it). The continuation "
        "proof (`regions._prove_by_continuation`) needs no small box: the search was complete and the region boxes are "
        "pairwise disjoint, the Jacobian is regular on the region box for every geometry (Perron root of |I - C J| below 1), "
        "and one member of the family has a certified solution in it; so every geometry has exactly one solution in it. "
        "The region where branches 6 and 7 meet holds a singularity and stays ENCLOSED. The enclosures are sound (section 5).")


def doc_selected(doc, runs: dict, inner: dict, sel: int, sel_region: dict, step: dict, cfg: dict) -> dict:
    """Section 4: the selected solution beside Table 2; returns our 2B and 3B precision (mm)."""
    doc("## 4. The selected solution beside Table 2")
    doc(f"Branch {sel} (3B region {sel_region['3B']}, 2B region {sel_region['2B']}). All nine entries are comparable. "
        "Our 2B and 3B rows time the whole problem (every region, the search included); the paper's time one selected "
        "solution on 2006 hardware. *3B step only* is the paper's algorithm 3 like for like: `contractors.shave` "
        f"(3B) applied to this branch's 2B hull, median of {cfg['shave_reps']} runs.")
    rows = [(f"paper {name}", f3(p[:3]), f3(p[3:6]), f3(p[6:]), f3(v, ".4g") if v else "—", f"{t:.3f} s")
            for name, p, v, t in PAPER_TABLE2]
    ours = {c: runs[c]["res"].regions[sel_region[c]].precision / MM for c in ("2B", "3B")}
    ih, ps = inner["hw"][sel] / MM, step["precision"] / MM
    for label, p, t in ((f"**ours 2B** (region {sel_region['2B']})", ours["2B"], f"{runs['2B']['time']:.3f} s (all regions)"),
                        (f"**ours 3B** (region {sel_region['3B']})", ours["3B"], f"{runs['3B']['time']:.3f} s (all regions)"),
                        ("**ours, 3B step only** (on the 2B hull)", ps, f"{step['time']:.3f} s"),
                        ("sampled inner hull", ih, f"{inner['time']:.1f} s ({inner['n']} samples)")):
        rows.append((label, f3(p[:3]), f3(p[3:6]), f3(p[6:]), f3(vols(p), ".4g"), t))
    doc.table(("algorithm", "precision B1 (mm)", "precision B2 (mm)", "precision B3 (mm)", "volumes (mm³)", "time"), rows)
    doc("Ratios per coordinate (half-widths; > 1: the first is wider):")
    ratios = (("ours 3B / paper 3B", ours["3B"] / PAPER_3B), ("ours 3B / inner", ours["3B"] / ih), ("paper 3B / inner", PAPER_3B / ih),
              ("ours 2B / paper 2B", ours["2B"] / PAPER_2B), ("ours 2B / inner", ours["2B"] / ih))
    doc.table(("ratio", *COORDS), [(label, *(f"{x:.3f}" for x in r)) for label, r in ratios])
    doc("The inner hull is a lower bound of the exact hull, so 'paper 3B / inner' below 1 would mean the paper's box "
        "misses true solutions, and 'ours / inner' is an upper bound of our overestimation.")
    return ours


def doc_inner(doc, runs: dict, inner: dict, cfg: dict, failures: list[str]) -> None:
    """Section 5: the inner estimate, per-region ratios, containment."""
    doc("## 5. Inner estimate and containment")
    k, nv = inner["k"], inner["vertices"]
    vdesc = f"all 2^{k} = {nv} vertices" if cfg["vertices"] is True else f"{nv} random vertices (of 2^{k})"
    doc(f"The {inner['k']} non-degenerate parameters (12 base coordinates, 6 lengths ±5 mm, 3 distances) sampled at "
        f"{vdesc} and {inner['random']} uniform random points; each point problem solved in closed form "
        f"({inner['n_solutions']} real solutions in {inner['time']:.1f} s; per branch: {inner['per_branch'].tolist()}). "
        "The per-branch hull is an *inner* estimate: every sampled solution is a true solution (up to float rounding), "
        "so the exact hull is at least this large.")
    doc("Ours / inner ratio of half-widths per coordinate (inner: the hull of the region's branches; '(part)': some of "
        "their samples lie outside this region):")
    rows = []
    for c in ("3B", "2B"):
        counts = inner["per"][c]["counts"]
        for i, g in enumerate(runs[c]["res"].regions):
            bs = inner["per"][c]["branches"][i]
            if not bs:
                rows.append((c, i, "none sampled", *("—",) * 9))
                continue
            whole = all(counts[i, b] == inner["per_branch"][b] for b in bs)
            ratio = g.precision / union_hw(inner, bs)
            rows.append((c, i, ", ".join(map(str, bs)) + ("" if whole else " (part)"), *(f"{x:.3f}" for x in ratio)))
    doc.table(("consistency", "region", "branch(es)", *COORDS), rows)
    doc.table(("consistency", "sampled solutions", "outside every region (must be 0)"),
              [(c, inner["n_solutions"], inner["per"][c]["viol"]) for c in ("3B", "2B")])
    failures += [f"containment: {inner['per'][c]['viol']} sampled solutions outside every {c} region"
                 for c in ("3B", "2B") if inner["per"][c]["viol"]]


def doc_gough(doc, gough: dict, cfg: dict, failures: list[str]) -> None:
    """Section 6: Merlet-style uncertainty on the default Gough robot."""
    doc("## 6. Merlet-style geometric uncertainty on the default Gough robot")
    doc("Tolerances ±0.05 mm and ±0.1 mm on every base and platform coordinate (36 intervals), sensors ±5 µm, "
        "beside the exact geometry (tolerance 0) in the same run.")
    doc(f"### Certify at poses around home (ball ±{RESET_LINEAR_RADIUS_M * 1e3:g} mm, {RESET_ANGULAR_RADIUS_RAD:g} rad: "
        "the tracker's relocalisation ball)")
    rows = []
    for tol, g in gough.items():
        for k, res in enumerate(g["poses"]):
            u = res.status is Verdict.UNIQUE
            rows.append((f"±{tol * 1e3:g} mm", "home" if k == 0 else k, res.status.value + ("" if u else f" ({res.reason})"),
                         f3(half(res.position_bounds) / MM) if u else "—", f"{res.orientation_bound * 1e3:.3g}" if u else "—",
                         f"{res.time_s * 1e3:.2f} ms", res.boxes))
    doc.table(("tolerance", "pose", "verdict", "position half-widths x, y, z (mm)", "orientation bound (mrad)", "time", "boxes"), rows)
    doc("### The certified region at home against the model's inner hull")
    doc("The B-point enclosure of the certify at home (above) beside an inner estimate of the model's solution set "
        "(anchors and right-hand sides in their boxes; for each coordinate the two members the linearisation says are "
        "extreme, solved exactly): half-widths in mm, and their ratio (1 would be the tightest possible enclosure).")
    rows = []
    for tol, g in gough.items():
        res = g["poses"][0]
        if "inner" not in g or res.status is not Verdict.UNIQUE:
            continue
        bp = res.solutions[0].bpoints
        ours, inner = 0.5 * (bp.hi - bp.lo).ravel(), g["inner"]
        rows.append((f"±{tol * 1e3:g} mm", f3(ours / MM), f3(inner / MM), f3(ours / inner), f"{float(np.max(ours / inner)):.2f}"))
    doc.table(("tolerance", "certified (mm)", "model inner hull (mm)", "ratio", "max ratio"), rows)
    doc(f"### Tracking at 1 kHz ({cfg['track_n']} samples, the bench_core trajectory: ±2 cm, ±0.05 rad)")
    doc(f"Lengths from a *true* geometry drawn once inside the tolerance boxes, plus uniform noise within ±5 µm; "
        f"each sample certified around the previous estimate with linear_radius = {TRACK_V:g} m/s·dt + {LIN_MARGIN:g} + "
        f"√3·h and angular_radius = {TRACK_W:g} rad/s·dt + {ANG_MARGIN:g} + o (h, o: the previous enclosure's largest "
        "position half-width and orientation bound, added explicitly here, as `gough_dk_ros.tracker` does), budget 50 ms. "
        "The run starts, and restarts after any verdict other than unique (where a real tracker latches the stop), by a "
        "relocalisation: certify in the relocalisation ball around the true pose, whose enclosure seeds h and o (untimed, "
        "not counted in the verdicts). Percentages are of all samples; 'not localised' counts samples whose relocalisation was not unique.")
    rows = []
    for tol, g in gough.items():
        t, rl = g["track"], g["track"]["relocalisations"]
        rows.append((f"±{tol * 1e3:g} mm", f"{t['unique_pct']:.1f} %", t["verdicts"], f"{len(rl)} ({rl.count('unique')} unique)",
                     ms(t["p50"]), ms(t["p99"]), t["over_1ms"], f"{t['truth_inside']} / {t['verdicts'].get('unique', 0)}",
                     *((f3(t["hw_max"] / MM), f"{t['ori_max'] * 1e3:.3g}") if t["hw_max"] is not None else ("—", "—"))))
        if t["truth_inside"] != t["verdicts"].get("unique", 0):
            failures.append(f"tracking ±{tol * 1e3:g} mm: the true position left the certified bounds")
    doc.table(("tolerance", "unique", "verdicts", "relocalisations", "certify p50", "certify p99", "samples > 1 ms",
               "truth in bounds", "max half-widths (mm)", "max orientation bound (mrad)"), rows)
    doc(f"### Soundness: {cfg['sound_n']} true geometries drawn in the tolerance boxes")
    doc("Each: a geometry drawn uniformly in the boxes (a point robot), a pose within ±2 cm, ±3° of home, its lengths by "
        "inverse kinematics of that geometry plus uniform noise within ±5 µm, certified with the nominal-plus-tolerance "
        "robot in the relocalisation ball around the true pose. When the verdict is unique, the true position must lie in "
        "the position bounds and the true (nominal-frame) reference points in the certified B-point enclosure.")
    doc.table(("tolerance", "verdicts", "unique", "position outside bounds", "B-points outside enclosure"),
              [(f"±{tol * 1e3:g} mm", s["verdicts"], f"{s['unique']} / {s['n']}", s["viol_pos"], s["viol_b"])
               for tol, s in ((t, g["sound"]) for t, g in gough.items())])
    failures += [f"soundness ±{tol * 1e3:g} mm: {g['sound']['viol_pos']} positions, {g['sound']['viol_b']} B-point sets outside"
                 for tol, g in gough.items() if g["sound"]["viol_pos"] or g["sound"]["viol_b"]]


def where_we_stand(runs, inner, ours, step, gough, bench_json, empty, fine=None) -> list[str]:
    """The plain list of where we are against the papers and targets."""
    stand = []
    if empty:
        stand.append("Data: Table 1 as printed has no solution (certified, complete search); with δ13 and δ23 swapped "
                     "(`grandon_321()`) it reproduces Table 2, B3 included (section 2).")
    if ours:
        r = ours["3B"] / PAPER_3B
        wider = [f"{COORDS[i]} +{100 * (r[i] - 1):.2f} %" for i in range(9) if r[i] > 1]
        narrower = [f"{COORDS[i]} {100 * (r[i] - 1):.2f} %" for i in range(9) if r[i] < 1]
        stand.append(f"Precision of the selected solution, ours 3B vs the paper's 3B row, all 9 entries: wider in {len(wider)} "
                     f"({', '.join(wider) or 'none'}), narrower in {len(narrower)} ({', '.join(narrower) or 'none'})"
                     + (f", equal in {9 - len(wider) - len(narrower)}" if len(wider) + len(narrower) < 9 else "") + ". "
                     + (f"Target (no wider than 3B) **not met**, by at most {100 * (r.max() - 1):.1f} %." if wider
                        else "Target (no wider than 3B) met."))
        p2 = ours["2B"]
        stand.append(f"2B: precision ({f3(p2)}) mm, " + ("narrower than the paper's 2B row in every entry" if (p2 <= PAPER_2B).all()
                     else "not narrower than the paper's 2B row everywhere") + f"; {runs['2B']['time']:.3f} s for all regions.")
        t3 = runs["3B"]["time"]
        stand.append(f"Time, 3B: {t3:.3f} s for the whole problem (search and all {len(runs['3B']['res'].regions)} regions) vs the "
                     f"paper's {PAPER_3B_TIME} s for one selected solution; the 3B step alone on the selected branch's box "
                     f"(like for like): {step['time']:.3f} s, " + ("**slower** than" if step["time"] > PAPER_3B_TIME else "faster than")
                     + f" the paper's {PAPER_3B_TIME} s (its hardware of 2006; here {os.cpu_count()} CPUs). Targets: the 3B step "
                     f"≤ 0.05 s ({'met' if step['time'] <= 0.05 else '**not met**'}), the whole problem ≤ 0.3 s "
                     f"({'met' if t3 <= 0.3 else '**not met**'}).")
    if fine:
        fr = fine["res"]
        stand.append(f"solve_regions at precision {fine['precision']:g} m: {fine['time']:.1f} s, {fr.boxes} boxes, "
                     f"{len(fr.regions)} regions ({fr.reason}); target under 10 s " + ("met." if fine["time"] < 10 else "**not met**."))
    g1 = gough.get(1e-4, {})
    if "inner" in g1 and g1["poses"][0].status is Verdict.UNIQUE:
        bp = g1["poses"][0].solutions[0].bpoints
        ratio = float(np.max(0.5 * (bp.hi - bp.lo).ravel() / g1["inner"]))
        stand.append(f"Gough ±0.1 mm at home: the certified B-point region is at most {ratio:.2f} times the model's inner "
                     "hull (section 6); target 1.3 " + ("met." if ratio <= 1.3 else "**not met**."))
    res3 = runs["3B"]["res"]
    over = [g.precision / union_hw(inner, bs) for g, bs in zip(res3.regions, inner["per"]["3B"]["branches"]) if bs]
    if over:
        stand.append(f"Soundness: of {inner['n_solutions']} sampled solutions, {inner['per']['3B']['viol']} lie outside our 3B "
                     f"regions and {inner['per']['2B']['viol']} outside our 2B regions; our 3B half-widths are "
                     f"{100 * (np.min(over) - 1):.1f} to {100 * (np.max(over) - 1):.0f} % above the sampled hulls (section 5).")
    n_proved = sum(g.status is RegionStatus.PROVED for g in res3.regions)
    stand.append(f"Existence under uncertainty: {n_proved} of {len(res3.regions)} 3B regions PROVED (exactly one solution "
                 "for every geometry and length in the boxes, by continuation), "
                 + ("none" if n_proved == len(res3.regions) else "the others") + " ENCLOSED; the paper certifies no existence.")
    for tol in (5e-5, 1e-4):
        t, pr = gough[tol]["track"], gough[tol]["poses"]
        why = sorted({r.reason for r in pr if r.status is not Verdict.UNIQUE})
        stand.append(f"Gough ±{tol * 1e3:g} mm (Merlet-style, section 6): {sum(r.status is Verdict.UNIQUE for r in pr)} of {len(pr)} "
                     "poses certified unique" + (f" (otherwise: {'; '.join(why)})" if why else "") + f"; tracking "
                     f"{t['unique_pct']:.0f} % unique, p50 {ms(t['p50'])} (exact geometry: {ms(gough[0.0]['track']['p50'])})"
                     + ("; **over the 1 ms period** at p50." if math.isfinite(t["p50"]) and t["p50"] > 1e-3 else "."))
    bad = sum(g["sound"]["viol_pos"] + g["sound"]["viol_b"] for g in gough.values())
    stand.append(f"Gough soundness with drawn true geometries: {bad} violations.")
    if bench_json:
        from bench_core import ibex_best

        p66 = bench_json.get("planar_66", {})
        path = "compiled" if "compiled_ball_5" in p66 else "numpy"
        for k, label in (("ball_5", "certify ±5 mm"), ("ball_20", "certify ±20 mm"), ("ball_50", "certify ±50 mm"),
                         ("solve_all", "solve_all")):
            key = k if k == "solve_all" else f"{path}_{k}"
            if key in p66:
                ref = ibex_best(k)
                v, fmt = (p66[key]["wall"], lambda x: f"{x:.3f} s") if k == "solve_all" else (p66[key]["wall_p50"], ms)
                stand.append(f"{label} on planar_66 ({path if k != 'solve_all' else 'wall'}): {fmt(v)} vs IBEX's best {fmt(ref)}: "
                             + ("faster." if v < ref else "**slower**."))
    return stand


# -- main --------------------------------------------------------------------
def measure(cfg: dict, rng, skip_bench_core: bool, failures: list[str]) -> dict:
    """Every measurement of the run (sections 1-6 and 8)."""
    log("Table 1 as printed, then grandon_321(): solve_regions 3B / 2B, inner estimate ...")
    m = {"robot": grandon_321(), "printed": regions_runs(DKSolver(grandon_321(as_printed=True)), 1)}
    m["check"] = sampling_check(grandon_321(as_printed=True), READINGS, cfg["check_n"], rng)
    m["runs"] = runs = regions_runs(DKSolver(m["robot"]), cfg["reps"])
    boxes = {c: region_boxes(runs[c]["res"]) for c in ("3B", "2B")}
    m["inner"] = inner = inner_estimate(m["robot"], boxes, cfg["vertices"], cfg["random"], rng)
    sel = m["sel"] = selected_branch(inner["hulls"])
    m["sel_region"], m["step"] = {}, None
    if sel is None:
        failures.append("no sampled branch matches the paper's selected solution")
    else:
        m["sel_region"] = {c: int(np.argmax(inner["per"][c]["counts"][:, sel])) for c in ("3B", "2B")}
        log(f"selected: branch {sel}, regions {m['sel_region']}; 3B step alone on its 2B hull ...")
        m["step"] = shave_only(m["robot"], runs["2B"]["res"].regions[m["sel_region"]["2B"]], cfg["shave_reps"])
    m["fine"] = None
    if not cfg["quick"]:
        log("grandon_321(): solve_regions at precision 0.01 m ...")
        m["fine"] = fine_regions(m["robot"], 0.01)
    r0, m["gough"] = default_robot(), {}
    poses = [HOME] + [random_pose(rng) for _ in range(4)]
    for tol in (0.0, 5e-5, 1e-4):
        log(f"Gough, tolerance {tol * 1e3:g} mm ...")
        solver = DKSolver(dataclasses.replace(r0, base_tolerance=np.full((6, 3), tol), platform_tolerance=np.full((6, 3), tol)))
        truth_r = true_robot(r0, tol, rng) if tol > 0 else r0
        m["gough"][tol] = {"poses": [certify_reset(solver, inverse_kinematics(r0, pose), pose) for pose in poses],
                           "track": gough_tracking(solver, truth_r, cfg["track_n"], rng, budget=0.05),
                           "sound": gough_soundness(solver, r0, tol, cfg["sound_n"], rng)}
        if tol > 0:
            m["gough"][tol]["inner"] = model_inner_hull(solver, inverse_kinematics(r0, HOME), HOME)
    log("certified calibration (Daney, Papegay, Neumaier §V) ...")
    m["calibration"] = reproduce_calibration.measure(cfg["quick"], rng)
    log("certified workspace checks (Merlet §5.1.4) ...")
    m["workspace"] = reproduce_workspace.measure(cfg["quick"])
    log("the node at 1 kHz: freezes, gaps, load ...")
    m["node"] = reproduce_node.measure(cfg["quick"], failures)
    m["bench_text"], m["bench_json"] = "", None
    if not skip_bench_core:
        log("scripts/bench_core.py " + " ".join(cfg["bench_core"]) + " ...")
        m["bench_text"], m["bench_json"] = run_bench_core(cfg["bench_core"] + ["--plot", cfg["bench_plot"]], failures)
    return m


def draw_plots(img_dir: str, m: dict) -> list[tuple[str, str]]:
    """Section 7: the selected solution and the overview; (caption, path) pairs."""
    p1, p2 = os.path.join(img_dir, "grandon_321_selected.png"), os.path.join(img_dir, "grandon_321_regions.png")
    plot_selected(p1, m["runs"], m["inner"], m["sel"], m["sel_region"])
    plot_overview(p2, m["runs"], m["inner"], np.asarray(m["robot"].base_points), m["sel_region"])
    return [("Selected solution: our 3B and 2B boxes, sampled inner points, the paper's 3B half-widths", p1),
            ("Every 3B region, x–y projection, like the paper's fig. 2", p2)]


def write_doc(m: dict, images: list, cfg: dict, args, failures: list[str]) -> Doc:
    """The markdown of the run, section by section."""
    doc, q = Doc(), args.quick
    doc("# Benchmarks: the papers' examples, reproduced")
    doc("<!-- Generated by scripts/reproduce_papers.py; do not edit by hand. -->")
    cmd = "scripts/reproduce_papers.py" + (" --quick" if q else "") + (f" --seed {args.seed}" if args.seed else "")
    doc(f"Generated by `{cmd}` on {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')}; "
        f"machine: `{platform.platform()}`, {os.cpu_count()} CPUs, Python {platform.python_version()}, numpy {np.__version__}. "
        "Every number below was measured in that run (the papers' numbers are quoted). "
        + ("This is the `--quick` (CI-sized) run: fewer samples and repetitions." if q else "Full run."))
    doc("Units: the package works in metres; tables print mm (and mm³ for volumes). "
        "*Precision* is Grandon et al.'s precision vector: the half-widths of the B1, B2, B3 coordinates "
        "(x1, y1, z1, x2, …, z3). *Volume* is the volume of each B-point box (full widths multiplied).")
    runs, inner, sel, sel_region = m["runs"], m["inner"], m["sel"], m["sel_region"]
    empty = doc_printed(doc, m["printed"], m["check"], failures)
    doc_reading(doc, m["robot"], inner, sel, empty)
    doc_regions(doc, runs, inner, cfg, sel_region)
    ours = doc_selected(doc, runs, inner, sel, sel_region, m["step"], cfg) if sel is not None else {}
    doc_inner(doc, runs, inner, cfg, failures)
    doc_gough(doc, m["gough"], cfg, failures)
    img_rel = os.path.relpath(os.path.abspath(args.img_dir), os.path.dirname(os.path.abspath(args.out)))
    doc("## 7. Figures")
    if images:
        doc("The paper's figures 2–3 show the boxes of its algorithms around the three points. Ours: our 3B and 2B "
            "boxes, the sampled solutions (green: random points; grey: vertices of the parameter box) and the paper's 3B "
            "half-widths as a dashed box centred on the midpoint of the sampled hull (the paper gives no centres).")
        for caption, path in images:
            doc(f"![{caption}]({os.path.join(img_rel, os.path.basename(path))})")
    else:
        doc("No selected solution was found, so no figure was drawn.")
    doc("## 8. The certified core: scripts/bench_core.py (IBEX comparison)")
    if m["bench_text"]:
        plot = os.path.join(img_rel, RADIUS_PLOT)
        body = "\n".join(f"![certify against the ball's radius]({plot})" if ln.startswith("Plotted: ")
                         else "#" + ln if ln.startswith("## ") else ln for ln in m["bench_text"].strip("\n").splitlines())
        flags = " ".join(cfg["bench_core"] + ["--plot", os.path.relpath(cfg["bench_plot"], ROOT)])
        doc(f"`scripts/bench_core.py {flags}`, run as a subprocess in this run:\n\n{body}")
    else:
        doc("Skipped (`--skip-bench-core`)." if args.skip_bench_core else "bench_core.py printed nothing.")
    reproduce_calibration.doc_section(doc, m["calibration"], failures, (
        "Like the paper's Fig. 3: the least-squares solutions' offset l beside the certified x1",
        os.path.join(img_rel, CALIBRATION_PLOT)))
    reproduce_workspace.doc_section(doc, m["workspace"], failures)
    reproduce_node.doc_section(doc, m["node"], failures)
    doc("## Where we stand")
    stand = where_we_stand(runs, inner, ours, m["step"], m["gough"], m["bench_json"], empty, m["fine"])
    doc("\n".join(f"- {s}" for s in stand + [reproduce_calibration.stand(m["calibration"]), reproduce_workspace.stand(m["workspace"]),
                                            reproduce_node.stand(m["node"])]))
    return doc


def main(argv=None) -> int:
    """Measure everything, write the markdown and the PNGs; 1 on any failed check."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="CI-sized run (fewer samples and repetitions)")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "BENCHMARKS.md"), help="markdown to write (default docs/BENCHMARKS.md)")
    ap.add_argument("--img-dir", default=os.path.join(ROOT, "docs", "img"), help="where the PNGs go (default docs/img)")
    ap.add_argument("--seed", type=int, default=0, help="seed of every random draw (default 0)")
    ap.add_argument("--skip-bench-core", action="store_true", help="do not run scripts/bench_core.py")
    args = ap.parse_args(argv)
    t_start, q = time.perf_counter(), args.quick
    cfg = {
        "reps": 1 if q else 5, "shave_reps": 3 if q else 7, "check_n": 10_000 if q else 100_000,
        "vertices": 4096 if q else True, "random": 20_000 if q else 200_000, "track_n": 100 if q else 500, "sound_n": 40 if q else 200,
        "bench_core": ["--samples", "50", "--reps", "1"] if q else ["--samples", "300", "--reps", "3"], "quick": q,
    }
    for d in (args.img_dir, os.path.dirname(os.path.abspath(args.out))):
        os.makedirs(d, exist_ok=True)
    cfg["bench_plot"] = os.path.join(args.img_dir, RADIUS_PLOT)
    failures: list[str] = []
    m = measure(cfg, np.random.default_rng(args.seed), args.skip_bench_core, failures)
    images = draw_plots(args.img_dir, m) if m["sel"] is not None else []
    reproduce_calibration.plot_lm(os.path.join(args.img_dir, CALIBRATION_PLOT), m["calibration"]["leg"])
    doc = write_doc(m, images, cfg, args, failures)
    total = time.perf_counter() - t_start
    doc(f"Run time of this script: {total:.0f} s.")
    if failures:
        doc("**Failures:** " + "; ".join(failures))
    pathlib.Path(args.out).write_text("\n".join(doc), encoding="utf-8")
    log(f"wrote {args.out} in {total:.0f} s")
    if failures:
        print("FAILED: " + "; ".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
