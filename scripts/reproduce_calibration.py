#!/usr/bin/env python3
"""Reproduce Daney, Papegay and Neumaier §V (certified calibration): the
section "9" of docs/BENCHMARKS.md, measured by ``scripts/reproduce_papers.py``
(or alone: ``.venv/bin/python scripts/reproduce_calibration.py [--quick]``
prints it).

1. Table I's leg, 21 random configurations, ``x0`` = the truth perturbed by
   ±0.1 cm, ±0.1 cm; noise ±5 µm (position, leg, axis direction) and ±1e-3
   degree (angle). Our ``x1`` (Newton), ``x2`` (4 refinement steps) and
   ``x_s`` (the hull of Levenberg-Marquardt solutions on measurements drawn
   inside ``M^r ∩ [M^a - ε, M^a + ε]``) beside Tables II-IV, and how many LM
   solutions fall outside ``x1`` (the paper's Fig. 3).
2. Coverage: the true parameters inside ``x1`` in every one of 100 trials
   (new configurations, noise and perturbation each), with the time per leg.
3. The whole default robot: 6 legs calibrated from the README's example
   (``config/calibration_example.yaml``), then tracking with the calibrated
   interval geometry, the true pose inside the certified bounds.

The configurations (the paper does not give them): positions x, y ± 5 cm,
z = 0.512 ± 0.04 m, a uniformly random axis and an angle up to 20°.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

from gough_dk_ros import Verdict, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.calibration import MeasurementErrors, NewtonSettings, calibrate, calibrate_leg, load_measurements, simulate
from gough_dk_ros.calibration.calibrate import initial_box, leg_truth
from gough_dk_ros.calibration.model import rotation
from gough_dk_ros.interval import Interval
from gough_dk_ros.robot import load_robot
from gough_dk_ros.solver import DKSolver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CM = 1e-2
TABLE_I = np.array([-9.7, 9.1, 0.0, -3.0, 7.3, 0.0, 52.2496]) * CM
NAMES = ("x", "y", "z", "u", "v", "w", "l")
# Tables II-IV (cm): (mid, rad) of x0, x1, x2, x_s for each parameter
PAPER = {
    "x0": ((-9.6609, 0.1), (9.0442, 0.1), (0.0251, 0.1), (-3.0468, 0.1), (7.2122, 0.1), (-0.0334, 0.1), (52.3376, 0.1)),
    "x1": ((-9.6825, 0.0784), (9.0988, 0.0455), (0.0041, 0.0791), (-3.0055, 0.0587), (7.2937, 0.0187), (-0.0127, 0.0793), (52.3164, 0.0789)),
    "x2": ((-9.6842, 0.0767), (9.1011, 0.0433), (0.0038, 0.0788), (-3.0026, 0.0558), (7.2946, 0.0177), (-0.0119, 0.0786), (52.3161, 0.0787)),
    "x_s": ((-9.6904, 0.0735), (9.0978, 0.0205), (0.0210, 0.1895), (-2.9943, 0.0562), (7.3002, 0.0071), (-0.0080, 0.0726), (52.2366, 0.1597)),
}
ERRORS = MeasurementErrors(position=5e-6, reading=5e-6, axis=5e-6, angle=float(np.radians(1e-3)))


def table_i_robot():
    """The default robot with Table I's leg as leg 1 (only that leg is calibrated)."""
    r = default_robot()
    bp, pp, off = r.base_points.copy(), r.platform_points.copy(), r.leg_offsets.copy()
    bp[0], pp[0], off[0] = TABLE_I[0:3], TABLE_I[3:6], TABLE_I[6]
    return dataclasses.replace(r, base_points=bp, platform_points=pp, leg_offsets=off, leg_range=np.array([[0.3, 0.8]] * 6))


def configurations(rng, n: int) -> list:
    out = []
    for _ in range(n):
        axis = rng.normal(size=3)
        out.append((np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.512 + rng.uniform(-0.04, 0.04)]),
                    axis / np.linalg.norm(axis), float(np.radians(rng.uniform(0, 20)))))
    return out


def _f(x, pos, quat, reading):
    """f(x, M_k) of §III in floats (the least-squares residuals)."""
    from gough_dk_ros.kinematics import quat_to_matrix

    rot = np.array([quat_to_matrix(q) for q in quat])
    v = pos + rot @ x[3:6] - x[0:3]
    return np.sum(v * v, axis=1) - (reading + x[6]) ** 2


def lm_hull(truth_m, meas_m, configs, x_r, n: int, rng) -> np.ndarray:
    """``n`` Levenberg-Marquardt solutions (scipy least_squares, method 'lm',
    from ``x_r``) on measurements drawn in ``M^r ∩ [M^a - ε, M^a + ε]``."""
    from scipy.optimize import least_squares

    e = ERRORS
    sols = []
    pa, pr = truth_m["pos"], meas_m.positions
    la, lr = truth_m["reading"], meas_m.readings[:, 0]
    for _ in range(n):
        pos = rng.uniform(np.maximum(pa, pr) - e.position, np.minimum(pa, pr) + e.position)
        reading = rng.uniform(np.maximum(la, lr) - e.reading, np.minimum(la, lr) + e.reading)
        quat = []
        for (_, axis_a, th_a), q_r in zip(configs, meas_m.quaternions):
            s = np.linalg.norm(q_r[:3])
            axis_r, th_r = q_r[:3] / s, 2 * np.arctan2(s, q_r[3])
            while True:
                u = rng.uniform(np.maximum(axis_a, axis_r) - e.axis, np.minimum(axis_a, axis_r) + e.axis)
                u /= np.linalg.norm(u)
                if np.all(np.abs(u - axis_a) <= e.axis) and np.all(np.abs(u - axis_r) <= e.axis):
                    break
            th = rng.uniform(max(th_a, th_r) - e.angle, min(th_a, th_r) + e.angle)
            quat.append([*(np.sin(th / 2) * u), np.cos(th / 2)])
        res = least_squares(_f, x_r, args=(pos, np.array(quat), reading), method="lm", xtol=1e-15, ftol=1e-15)
        sols.append(res.x)
    return np.array(sols)


def consistent_extremes(configs, boxes, x0: Interval, truth: np.ndarray) -> np.ndarray:
    """An inner estimate of the solution set: for each coordinate and side, the
    extreme of the readings' linearisation at the truth within the reading
    boxes (an LP), pulled back toward the truth until it fits every reading box
    exactly (the readings recomputed; positions and orientations held at their
    true values, which lie in their boxes). Each returned row is a parameter
    vector consistent with the measurements, so the certified box must hold it."""
    from scipy.optimize import linprog

    from gough_dk_ros.kinematics import quat_to_matrix

    rot = [quat_to_matrix([*(np.sin(a / 2) * ax), np.cos(a / 2)]) for _, ax, a in configs]
    pos = [p for p, _, _ in configs]

    def readings(x):
        return np.array([np.linalg.norm(p + r @ x[3:6] - x[0:3]) - x[6] for p, r in zip(pos, rot)])

    lo, hi = boxes.reading.lo + 1e-12, boxes.reading.hi - 1e-12
    h = 1e-7
    jac = np.array([(readings(truth + h * e) - readings(truth - h * e)) / (2 * h) for e in np.eye(7)]).T
    l0 = readings(truth)
    points = []
    for i in range(7):
        for sign in (1.0, -1.0):
            res = linprog(-sign * np.eye(7)[i], A_ub=np.vstack([jac, -jac]), b_ub=np.concatenate([hi - l0, l0 - lo]),
                          bounds=list(zip(x0.lo - truth, x0.hi - truth)), method="highs")
            for t in np.linspace(1.0, 0.0, 81):
                x = truth + t * res.x
                r = readings(x)
                if np.all((r >= lo) & (r <= hi)) and np.all((x >= x0.lo) & (x <= x0.hi)):
                    points.append(x)
                    break
    return np.array(points)


def table_leg(rng, n_lm: int) -> dict:
    robot = table_i_robot()
    configs = configurations(rng, 21)
    m = simulate(robot, configs, ERRORS, rng)
    x_r = TABLE_I + rng.uniform(-0.1, 0.1, 7) * CM
    x0 = Interval.around(x_r, 0.1 * CM)
    t0 = time.thread_time()
    x1 = calibrate_leg(0, x0, m.boxes(0))
    t1 = time.thread_time() - t0
    t0 = time.thread_time()
    x2 = calibrate_leg(0, x0, m.boxes(0), NewtonSettings(refine_steps=4))
    t2 = time.thread_time() - t0
    truth_m = {"pos": np.array([c[0] for c in configs]), "reading": inverse_kinematics(robot, make_pose(configs[0][0]))[0]}
    truth_m["reading"] = np.array([inverse_kinematics(robot, make_pose(p, [*(np.sin(a / 2) * ax), np.cos(a / 2)]))[0]
                                   for p, ax, a in configs])
    lm = lm_hull(truth_m, m, configs, x_r, n_lm, rng)
    out_x1 = ~np.all((lm >= x1.box.lo) & (lm <= x1.box.hi), axis=1)
    in_x0 = np.all((lm >= x0.lo) & (lm <= x0.hi), axis=1)
    inner = consistent_extremes(configs, m.boxes(0), x0, TABLE_I)
    return {"x0": x0, "x1": x1, "x2": x2, "t1": t1, "t2": t2, "lm": lm, "outside": int(out_x1.sum()), "refuted": int(np.sum(out_x1 & in_x0)), "inner": inner,
            "outside_l": int(np.sum((lm[:, 6] < x1.box.lo[6]) | (lm[:, 6] > x1.box.hi[6])))}


def coverage(rng, n: int) -> dict:
    robot = table_i_robot()
    inside, times, rads, iters = 0, [], [], []
    for _ in range(n):
        m = simulate(robot, configurations(rng, 21), ERRORS, rng)
        x0 = Interval.around(TABLE_I + rng.uniform(-0.1, 0.1, 7) * CM, 0.1 * CM)
        t0 = time.thread_time()
        o = calibrate_leg(0, x0, m.boxes(0))
        times.append(time.thread_time() - t0)
        inside += bool(o.consistent and o.box.contains(TABLE_I).all())
        rads.append(o.box.rad() if o.consistent else np.full(7, np.nan))
        iters.append(o.iterations)
    return {"n": n, "inside": inside, "times": np.array(times), "rad_p50": np.nanmedian(np.array(rads), axis=0), "iters": iters}


TRACK_BALL = (0.01, 0.03)
"""The ball (m, rad) of the calibrated robot's certify: the verdict is about the
ball for every geometry, so it must hold the solution region; with the file's
leg sets that region is the sets' effect on the lengths only."""
DOWNSTREAM_RADII = (1e-4, 1e-3, 2e-3)
"""Initial radii (m) of the downstream check: designs this far off the truth."""


def scenario(seed: int, radius: float, records: int = 30):
    """A random robot (the default one, points moved by up to 5 mm, offsets by up
    to 2 mm), ``records`` simulated measurements (``make_calibration_example``'s
    poses and error bounds), and a design up to 0.7 ``radius`` off the truth,
    calibrated with ``--radius radius``. Returns (truth, calibration result, rng)."""
    from make_calibration_example import ERRORS as EXAMPLE_ERRORS, poses

    rng = np.random.default_rng(seed)
    r = default_robot()
    truth = dataclasses.replace(
        r, name="truth", base_points=r.base_points + rng.uniform(-5e-3, 5e-3, (6, 3)),
        platform_points=r.platform_points + rng.uniform(-5e-3, 5e-3, (6, 3)) * [1, 1, 0],
        leg_offsets=rng.uniform(-2e-3, 2e-3, 6))
    m = simulate(truth, poses(truth, rng, records), EXAMPLE_ERRORS, rng)
    design = dataclasses.replace(
        truth, base_points=truth.base_points + rng.uniform(-radius, radius, (6, 3)) * 0.7,
        platform_points=truth.platform_points + rng.uniform(-radius, radius, (6, 3)) * [0.7, 0.7, 0],
        leg_offsets=truth.leg_offsets + rng.uniform(-radius, radius, 6) * 0.7)
    return truth, calibrate(design, m, radius=radius), rng


def downstream(robots: int, poses_each: int) -> dict:
    """certify with each calibrated file in a TRACK_BALL ball at poses of the
    measured workspace (lengths of the truth, noise within ±4 µm): per initial
    radius, how many are unique with the truth inside, and the CPU time."""
    from make_calibration_example import poses

    out = {}
    for radius in DOWNSTREAM_RADII:
        unique = inside = n = 0
        times, t_cal = [], []
        for seed in range(robots):
            t0 = time.thread_time()
            truth, res, rng = scenario(100 + seed, radius)
            t_cal.append((time.thread_time() - t0) / 6)
            solver = DKSolver(res.robot())
            for p, axis, angle in poses(truth, rng, poses_each):
                pose = make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])
                lengths = inverse_kinematics(truth, pose) + rng.uniform(-4e-6, 4e-6, 6)
                t0 = time.thread_time()
                r = solver.certify(lengths, np.full(6, 5e-6), center=pose, linear_radius=TRACK_BALL[0],
                                   angular_radius=TRACK_BALL[1], budget_s=5.0)
                times.append(time.thread_time() - t0)
                n += 1
                if r.status is Verdict.UNIQUE:
                    unique += 1
                    pb = np.asarray(r.position_bounds)
                    inside += bool(np.all((pb[:, 0] <= p) & (p <= pb[:, 1])))
        out[radius] = {"n": n, "unique": unique, "inside": inside, "times": np.array(times), "leg_s": float(np.median(t_cal))}
    return out


def _f_float(x: np.ndarray, pos: np.ndarray, rod: np.ndarray, reading: np.ndarray) -> np.ndarray:
    """``f(x, M) = |P + R(q) b - a|² - (L + l)²`` (calibration.model) per
    record, in floats (R from the model's own formula at point boxes)."""
    rot = rotation(Interval(rod)).mid()
    v = pos + np.einsum("kij,j->ki", rot, x[3:6]) - x[0:3]
    return np.sum(v * v, axis=1) - (reading + x[6]) ** 2


def _spread(x: np.ndarray, m) -> np.ndarray:
    """``Σ_j |∂f/∂M_j| rad(M_j)`` per record at ``x``: the half-range of the
    linearisation of ``f(x, ·)`` over the measurement boxes (central
    differences; the second-order term is below 1e-10 at these radii)."""
    mid = m.mid()
    cols = [(m.position, mid.position.mid()), (m.rodrigues, mid.rodrigues.mid())]
    pos, rod, rdg = mid.position.mid(), mid.rodrigues.mid(), mid.reading.mid()
    out = 2.0 * np.abs(rdg + x[6]) * m.reading.rad()
    for which, (box, centre) in enumerate(cols):
        for j in range(3):
            h = np.zeros_like(centre)
            h[:, j] = 1e-7
            args_p = [pos + h, rod, rdg] if which == 0 else [pos, rod + h, rdg]
            args_m = [pos - h, rod, rdg] if which == 0 else [pos, rod - h, rdg]
            d = (_f_float(x, *args_p) - _f_float(x, *args_m)) / 2e-7
            out = out + np.abs(d) * box.rad()[:, j]
    return out


def feasible_extremes(res, leg: int, anchor: np.ndarray, margin: float = 1e-9) -> np.ndarray:
    """An inner estimate of what the data allow for ``leg``'s seven
    parameters: per parameter and side, the extreme of the LP on the
    linearisation of every record ``|f(x, M~) + ∇f·δx| <= Σ |∂f/∂M| rad(M)``
    (the position, orientation and reading errors all in, eliminated
    exactly for the linear model) within the initial box, pulled back toward
    ``anchor`` until every record fits again in the nonlinear model with
    ``margin`` (m², above the second-order terms) to spare. Each returned row
    (14, 7) fits every measurement box, so a sound calibration must hold it;
    how far the certified box reaches beyond them is its overestimation."""
    from scipy.optimize import linprog

    m = res.measurements.boxes(leg)
    mid = m.mid()
    pos, rod, rdg = mid.position.mid(), mid.rodrigues.mid(), mid.reading.mid()
    x0 = initial_box(res.initial_robot, leg, res.radius)

    def fits(x):
        return bool(np.all(np.abs(_f_float(x, pos, rod, rdg)) <= _spread(x, m) - margin)
                    and np.all((x >= x0.lo) & (x <= x0.hi)))

    if not fits(anchor):
        return np.zeros((0, 7))
    f0, s0 = _f_float(anchor, pos, rod, rdg), _spread(anchor, m)
    grad = np.array([(_f_float(anchor + 1e-7 * e, pos, rod, rdg) - _f_float(anchor - 1e-7 * e, pos, rod, rdg)) / 2e-7
                     for e in np.eye(7)]).T
    points = []
    for i in range(7):
        for sign in (1.0, -1.0):
            lp = linprog(-sign * np.eye(7)[i], A_ub=np.vstack([grad, -grad]), b_ub=np.concatenate([s0 - f0, s0 + f0]),
                         bounds=list(zip(x0.lo - anchor, x0.hi - anchor)), method="highs")
            if lp.status != 0:
                continue
            for t in np.linspace(1.0, 0.0, 201):
                if fits(anchor + t * lp.x):
                    points.append(anchor + t * lp.x)
                    break
    return np.array(points)


def tightness(truth, res, rng, n_lm: int = 200) -> dict:
    """Per leg and parameter: the certified half-width (``LegOutcome.box``),
    the half-extent of :func:`feasible_extremes` (an inner estimate of the
    exact set of parameters that fit the data) and the LM half-width (least
    squares on measurements drawn uniformly in their boxes, the issue's
    comparison); and whether every inner point lies in the certified box."""
    from scipy.optimize import least_squares

    cert, inner, lm, held = [], [], [], True
    for o in res.legs:
        m = res.measurements.boxes(o.leg)
        pts = feasible_extremes(res, o.leg, leg_truth(truth, o.leg))
        held &= bool(np.all(o.box.contains(pts)))
        fits = []
        for _ in range(n_lm):
            draw = [rng.uniform(b.lo, b.hi) for b in (m.position, m.rodrigues, m.reading)]
            fits.append(least_squares(lambda x: _f_float(x, *draw), o.box.mid(), method="lm", xtol=1e-15, ftol=1e-15).x)
        fits = np.array(fits)
        cert.append(o.box.rad())
        inner.append((pts.max(axis=0) - pts.min(axis=0)) / 2 if len(pts) else np.full(7, np.nan))
        lm.append((fits.max(axis=0) - fits.min(axis=0)) / 2)
    return {"cert": np.array(cert), "inner": np.array(inner), "lm": np.array(lm), "held": held}


TIGHTNESS_SCENARIOS = ((1, 1e-4), (2, 1e-3), (3, 2e-3))
"""(seed, initial radius) of :func:`scenario` for the tightness table."""


def whole_robot(n_track: int, rng) -> dict:
    m = load_measurements(os.path.join(ROOT, "config", "calibration_example.yaml"))
    truth = load_robot(os.path.join(ROOT, "config", "calibration_example_truth.yaml"))
    t0 = time.thread_time()
    res = calibrate(default_robot(), m, radius=1e-4)
    t_cal = time.thread_time() - t0
    cal = res.robot()
    solver = DKSolver(cal)
    verdicts, inside, times, hw = {}, 0, [], []
    for k in range(n_track):  # a slow circle around home, one certify per pose in a ball that holds the region
        t = 2 * np.pi * k / n_track
        pose = make_pose([0.02 * np.cos(t), 0.02 * np.sin(t), 0.512 + 0.01 * np.sin(2 * t)], [0.02 * np.sin(t), 0.0, 0.0, 1.0])
        lengths = inverse_kinematics(truth, pose) + rng.uniform(-5e-6, 5e-6, 6)
        t0 = time.thread_time()
        r = solver.certify(lengths, center=pose, linear_radius=TRACK_BALL[0], angular_radius=TRACK_BALL[1], budget_s=1.0)
        times.append(time.thread_time() - t0)
        verdicts[r.status.value] = verdicts.get(r.status.value, 0) + 1
        if r.status is Verdict.UNIQUE:
            pb = np.asarray(r.position_bounds)
            inside += bool(np.all((pb[:, 0] <= pose.position) & (pose.position <= pb[:, 1])))
            hw.append(0.5 * (pb[:, 1] - pb[:, 0]))
    covered = all(np.all(np.abs(t_ - n_) <= tol) for t_, n_, tol in (
        (truth.base_points, cal.base_points, cal.base_tolerance), (truth.platform_points, cal.platform_points, cal.platform_tolerance),
        (truth.leg_offsets, cal.leg_offsets, cal.leg_offset_tolerance)))
    return {"res": res, "t_cal": t_cal, "covered": covered, "verdicts": verdicts, "inside": inside, "n": n_track,
            "times": np.array(times), "hw_max": np.max(hw, axis=0) if hw else None}


def measure(quick: bool, rng) -> dict:
    return {"leg": table_leg(rng, 100 if quick else 1000), "cov": coverage(rng, 20 if quick else 100),
            "robot": whole_robot(50 if quick else 200, rng), "down": downstream(1 if quick else 6, 3 if quick else 20),
            "tight": {radius: tightness(*scenario(seed, radius)[:2], np.random.default_rng(seed), 50 if quick else 200)
                      for seed, radius in TIGHTNESS_SCENARIOS}}


def _cm(v) -> str:
    return f"{v / CM:.4f}"


def plot_lm(path: str, leg: dict) -> None:
    """The paper's Fig. 3: the LM solutions' offset l beside x1's interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lm, box = leg["lm"][:, 6] / CM, leg["x1"].box
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(lm, ".", ms=3, color="tab:blue", label="Levenberg–Marquardt solutions")
    for b, lab in ((box.lo[6], "certified x1"), (box.hi[6], None)):
        ax.axhline(b / CM, color="tab:red", lw=1.2, label=lab)
    ax.axhline(TABLE_I[6] / CM, color="k", ls=":", lw=1, label="true l")
    ax.set_xlabel("measurement draw")
    ax.set_ylabel("leg offset l (cm)")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def doc_section(doc, m: dict, failures: list[str], img: tuple[str, str] | None = None) -> None:
    """Section 9 of docs/BENCHMARKS.md."""
    leg, cov, rob = m["leg"], m["cov"], m["robot"]
    doc("## 9. Certified calibration: Daney, Papegay and Neumaier §V")
    doc("Table I's leg (a = (−9.7, 9.1, 0) cm, b = (−3.0, 7.3, 0) cm, l = 52.2496 cm), 21 random configurations "
        "(not given by the paper; ours: x, y ± 5 cm, z = 51.2 ± 4 cm, a random axis and up to 20°), x0 = the truth "
        "perturbed uniformly by ±0.1 cm, ±0.1 cm; noise ±5 µm on the position, the leg reading and each component of "
        "the unit axis, ±10⁻³ degree on the angle. x1: the parametric interval Newton (§IV, Δ = 10⁻⁸ cm); x2: after 4 "
        "boundary-first refinement steps (5 % slabs); x_s: the hull of "
        f"{len(leg['lm'])} Levenberg–Marquardt solutions (scipy `least_squares`, method 'lm') on measurements drawn in "
        "M^r ∩ [M^a − ε, M^a + ε]. mid and rad in cm; the paper's beside ours (their configurations differ, so their "
        "mids differ; radii are comparable).")
    rows = []
    for key, ours in (("x0", leg["x0"]), ("x1", leg["x1"].box), ("x2", leg["x2"].box)):
        rows.append((key, *(f"{_cm(ours.mid()[i])} ± {_cm(ours.rad()[i])}" for i in range(7))))
        rows.append((f"{key} (paper)", *(f"{a:.4f} ± {b:.4f}" for a, b in PAPER[key])))
    lo, hi = leg["lm"].min(0), leg["lm"].max(0)
    rows.append(("x_s", *(f"{_cm((a + b) / 2)} ± {_cm((b - a) / 2)}" for a, b in zip(lo, hi))))
    rows.append(("x_s (paper)", *(f"{a:.4f} ± {b:.4f}" for a, b in PAPER["x_s"])))
    ilo, ihi = leg["inner"].min(0), leg["inner"].max(0)
    rows.append(("inner estimate", *(f"{_cm((a + b) / 2)} ± {_cm((b - a) / 2)}" for a, b in zip(ilo, ihi))))
    rows.append(("truth", *(_cm(v) for v in TABLE_I)))
    doc.table(("", *NAMES), rows)
    ratio = leg["x1"].box.rad() / (np.array([r for _, r in PAPER["x1"]]) * CM)
    doc(f"x1's radii against the paper's: ratio {', '.join(f'{r:.2f}' for r in ratio)} (≤ 1: tighter; the target is ≤ 1.5). "
        f"x1 took {leg['t1']:.2f} s CPU ({leg['x1'].iterations} iterations, 14 LPs each), x1 + x2 {leg['t2']:.2f} s; "
        f"the refinement's volumes per step: {', '.join(f'{v:.3g}' for v in leg['x2'].volumes)} m⁷ "
        f"(x1: {float(np.prod(leg['x1'].box.hi - leg['x1'].box.lo)):.3g}). "
        f"The truth is inside x1 and x2: {bool(leg['x1'].box.contains(TABLE_I).all() and leg['x2'].box.contains(TABLE_I).all())}.")
    held = int(np.sum(np.all((leg["inner"] >= leg["x2"].box.lo) & (leg["inner"] <= leg["x2"].box.hi), axis=1)))
    doc(f"*Inner estimate*: {len(leg['inner'])} parameter vectors that fit every measurement box exactly (the extremes of "
        "the readings' linearisation, pulled back until they fit; positions and orientations held at their true values, so "
        f"the exact solution set is wider still). x2 holds {held} of them; x1's radii are "
        + ", ".join(f"{r:.2f}" for r in leg["x1"].box.rad() / np.maximum((ihi - ilo) / 2, 1e-300))
        + " times this inner estimate's: an upper bound on x1's overestimation.")
    if held != len(leg["inner"]):
        failures.append("calibration: a consistent parameter vector lies outside the certified box")
    doc(f"As in the paper's Fig. 3, {leg['outside']} of {len(leg['lm'])} least-squares solutions lie outside the certified "
        f"x1 ({leg['outside_l']} of them in the offset l). x1 speaks for x0 only (every consistent parameter vector *in x0* "
        f"is in x1): {leg['refuted']} of those solutions lie inside x0, so those are proved wrong (they fit their "
        "measurements best in the least-squares sense, yet no measurements within the error bounds are exactly explained "
        "by them); the others left x0 itself, as the paper's x_s does in z and l, so x1 says nothing about them.")
    if img is not None:
        doc(f"![{img[0]}]({img[1]})")
    t = cov["times"]
    doc(f"**Coverage**: the true parameters were inside x1 in {cov['inside']} of {cov['n']} trials (new configurations, "
        f"noise and x0 each). Time per leg (CPU): p50 {np.median(t):.2f} s, max {t.max():.2f} s (target < 2 s); "
        f"iterations p50 {int(np.median(cov['iters']))}; median radii (cm): "
        + ", ".join(f"{n} {_cm(r)}" for n, r in zip(NAMES, cov["rad_p50"])) + ".")
    if cov["inside"] != cov["n"]:
        failures.append(f"calibration: the truth left the enclosure in {cov['n'] - cov['inside']} trials")
    res = rob["res"]
    doc("**The whole robot, then tracking**: `gough-dk calibrate config/calibration_example.yaml --initial "
        "gough_dk_ros/data/default_robot.yaml --radius 0.0001` (30 records of a true robot that differs from the "
        f"default by up to 0.07 mm): 6 legs in {rob['t_cal']:.2f} s CPU; every true coordinate inside its calibrated "
        f"interval: {rob['covered']}. Radii (µm) per leg, a_x a_y a_z b_x b_y b_z l:")
    doc.table(("leg", *NAMES, "iterations"), [(o.leg + 1, *(f"{1e6 * r:.1f}" for r in o.box.rad()), o.iterations) for o in res.legs])
    tt = rob["times"]
    hw = "—" if rob["hw_max"] is None else ", ".join(f"{1e3 * v:.2f}" for v in rob["hw_max"])
    doc(f"Tracking with the calibrated robot file (interval geometry) along a circle of {rob['n']} poses (±2 cm, "
        f"±0.02 rad), lengths of the true robot plus noise within ±5 µm, certify in a ±{TRACK_BALL[0] * 1e3:g} mm, ±{TRACK_BALL[1]:g} rad ball: verdicts "
        f"{rob['verdicts']}, true position inside the certified bounds in {rob['inside']} of "
        f"{rob['verdicts'].get('unique', 0)} unique verdicts; certify p50 {1e3 * np.median(tt):.1f} ms CPU; largest "
        f"position half-widths {hw} mm (the leg sets' directions that these poses cannot separate, a_z and l "
        "together, dominate them).")
    if not rob["covered"] or rob["inside"] != rob["verdicts"].get("unique", 0):
        failures.append("calibration: the true robot or the true pose left the calibrated bounds")
    down = m["down"]
    doc("**Downstream: certify with the calibrated file.** Random robots (the default one with every point moved by "
        "up to 5 mm and every offset by up to 2 mm), 30 simulated measurements each (the example's poses and error "
        "bounds), calibrated from a design up to 0.7 radius off the truth (`scripts/reproduce_calibration.py`, "
        f"`scenario`); certify with the written file (its leg sets) in a {TRACK_BALL[0] * 1e3:g} mm, {TRACK_BALL[1]:g} rad "
        "ball at poses of the measured workspace, lengths of the truth with noise within ±4 µm. The target: unique "
        "with the truth inside in ≥ 90 %.")
    doc.table(("initial radius", "certify calls", "unique", "truth inside", "certify p50 (ms CPU)", "one leg's calibration p50 (s CPU)"),
              [(f"{1e3 * r:g} mm", d["n"], d["unique"], d["inside"], f"{1e3 * np.median(d['times']):.1f}", f"{d['leg_s']:.2f}")
               for r, d in down.items()])
    for r, d in down.items():
        if d["inside"] < 0.9 * d["n"]:
            failures.append(f"calibration: downstream certify at {1e3 * r:g} mm unique with the truth inside in only "
                            f"{d['inside']} of {d['n']}")
    tight = m["tight"]
    doc("**How tight: the certified boxes against the exact set.** For the same kind of scenario, per parameter of "
        "every leg: the certified half-width (the per-parameter box of the leg set), the half-extent of an inner "
        "estimate of the exact set of parameters that fit every measurement box (`feasible_extremes`: the extremes "
        "of the records' linearisation with the position, orientation and reading errors in, pulled back until "
        "they fit the nonlinear model), and the half-width of Levenberg-Marquardt fits to measurements drawn "
        "uniformly in their boxes. Any sound answer must hold the exact set, so the inner estimate against LM "
        "is a floor for the certified / LM ratio of any method.")
    rows = []
    for r, t in tight.items():
        ci, cl, il = t["cert"] / t["inner"], t["cert"] / t["lm"], t["inner"] / t["lm"]
        rows.append((f"{1e3 * r:g} mm", "yes" if t["held"] else "NO", f"{np.nanmedian(ci):.2f} / {np.nanmax(ci):.2f}",
                     f"{np.median(cl):.2f} / {cl.max():.2f}", f"{np.nanmedian(il):.2f} / {np.nanmax(il):.2f}"))
        if not t["held"]:
            failures.append(f"calibration: a parameter vector that fits the data at {1e3 * r:g} mm left the certified box")
    doc.table(("initial radius", "inner points in the certified boxes", "certified / inner (median / max)",
               "certified / LM (median / max)", "inner / LM (median / max)"), rows)


def stand(m: dict) -> str:
    """The "Where we stand" line of the calibration."""
    leg, cov = m["leg"], m["cov"]
    ratio = leg["x1"].box.rad() / (np.array([r for _, r in PAPER["x1"]]) * CM)
    return (f"Calibration (§V): x1's radii are {', '.join(f'{r:.2f}' for r in ratio)} times the paper's (x y z u v w l; "
            f"target ≤ 1.5); the truth was inside in {cov['inside']} of {cov['n']} trials; one leg takes "
            f"{np.median(cov['times']):.2f} s CPU (p50; target < 2 s); the calibrated default robot tracks with the true pose "
            f"inside its bounds in {m['robot']['inside']} of {m['robot']['verdicts'].get('unique', 0)} unique verdicts; "
            "downstream certify with calibrated files from designs 0.1, 1 and 2 mm off: unique with the truth inside in "
            + ", ".join(f"{d['inside']} of {d['n']}" for d in m["down"].values()) + ".")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from mdoc import Doc

    failures: list[str] = []
    doc_section(Doc(), measure(args.quick, np.random.default_rng(args.seed)), failures)
    if failures:
        print("FAILED: " + "; ".join(failures), file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
