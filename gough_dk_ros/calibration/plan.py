"""Plan the calibration's measurements: ``gough-dk calibration-plan``.

Which poses to measure decides what the certified calibration can determine
(Daney, Papegay and Neumaier §V: the parameters along a near-vertical leg
are told apart only by the legs' change of direction). The plan chooses
``N`` poses from a workspace that ``check-workspace`` proves reachable and
singularity-free, for identifiability, and predicts what they give.

**What is measured.** What a calibrated file costs the tracker is the error
its undetermined parameters put on each leg's length over the workspace
(:mod:`gough_dk_ros.calibrated`, the widening ``W``). Linearised at the
initial robot, a record at pose ``z`` constrains the leg's parameter change
``δ`` by ``|s_z · δ| <= ε_z``, with ``s_z = ∂(|P + R b - a| - l)/∂(a, b, l) =
(-u, Rᵀ u, -1)`` (``u`` the unit leg vector) and ``ε_z`` the record's error
bound in length (reading, plus position times ``|u|_1``, plus the rotation
error times ``|R b × u|``). The certified set is then about the polytope
``{δ : |S δ| <= ε} ∩ [-r, r]⁷``, and the length error it allows at a pose
``t`` is ``max |s_t · δ|`` over it: one linear program per test pose
(:func:`length_error`). That is the *predicted* figure, for the plan and
for random poses from the same workspace.

**The choice** (:func:`choose`): the errors are bounded, not random, so a
record bounds the length error along its own row, and a pose whose row lies
between measured rows is bounded by interpolation; averaging many records
helps little. So a few poses are first spread out in the legs' sensitivity
space (maximin), and then each next pose is the *worst-covered* candidate:
the one whose length error over the current polytope is largest, which a
record there bounds by its own error bound. Candidates: random poses of
the workspace and its 64 corners (where the legs' tilt, which tells the
base height from the offset, is largest). Measured on the default robot in
x, y ± 2 cm, z 0.50–0.53 m, ±5°, 30 poses, predicted figure: worst-covered
2.1 times less length error than random poses, maximin alone 1.7, the
A-optimal design of least squares (which suits random errors) 1.4 to 1.8,
E-optimal 1.1 to 1.3.

**The certified figure** (:func:`certified_length_error`): simulate the
records at the chosen poses from the initial robot with errors inside the
stated bounds, run the certified calibration, and bound ``W`` at the test
poses from the written leg sets; the same for random poses.

**Each parameter's radius** is given too, predicted (:func:`parameter_radii`,
the polytope's extent along the parameter) and certified (the calibrated
boxes). It is a weaker guide: in a workspace of small tilts the legs'
directions change little, so a base point and the platform point or the
offset move together along the leg, and single parameters stay near the
initial radius for the plan and random poses alike (on the example
workspace, 30 poses, 2 mm: a_z and l at the initial radius for both, the
others 1.3-2 times smaller with the plan), while their combined effect on
the length, which tracking needs, is what the plan reduces.

**The limit** (``predicted["limit"]``): the predicted figures with every
candidate measured. A record only adds constraints to the polytope, so no
choice among the candidates beats it. On the example workspace it is 2.2
times less length error than random poses (the plan reaches 1.8), but
only 1.4 times smaller radii at the median: a plan cannot make single
parameters much narrower there, however it chooses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..kinematics import inverse_kinematics, make_pose, quaternion_from_rpy, rpy_matrices
from ..robot import Robot
from .measurements import MeasurementErrors, simulate

__all__ = ["CalibrationPlan", "choose", "length_error", "parameter_radii", "plan_calibration", "sensitivities"]


def sensitivities(robot: Robot, poses: np.ndarray, errors: MeasurementErrors) -> tuple[np.ndarray, np.ndarray]:
    """Per leg, the rows ``s_z`` (6, n, 7) and the error bounds ``ε_z`` (6, n)
    of the records at ``poses`` (n, 6) (module docstring)."""
    rot = rpy_matrices(poses[:, 3:6])
    s, eps = np.empty((6, len(poses), 7)), np.empty((6, len(poses)))
    for i in range(6):
        rb = rot @ robot.platform_points[i]
        v = poses[:, :3] + rb - robot.base_points[i]
        u = v / np.linalg.norm(v, axis=1)[:, None]
        s[i] = np.column_stack([-u, np.einsum("nji,nj->ni", rot, u), -np.ones(len(poses))])
        eps[i] = errors.reading + errors.position * np.abs(u).sum(1) + (errors.angle + 2 * errors.axis) * np.linalg.norm(np.cross(rb, u), axis=1)
    return s, eps


def _spread(s: np.ndarray, eps: np.ndarray, n: int) -> list[int]:
    """``n`` candidates spread out (maximin) in the legs' sensitivity space:
    the one farthest from the origin first, then each time the one farthest
    from those chosen, on the rows ``s_z / ε_z`` of the six legs, each
    feature standardised over the candidates."""
    f = (s / eps[:, :, None]).transpose(1, 0, 2).reshape(s.shape[1], -1)
    f = (f - f.mean(0)) / np.maximum(f.std(0), 1e-300)
    chosen = [int(np.argmax(np.linalg.norm(f, axis=1)))]
    dist = np.linalg.norm(f - f[chosen[0]], axis=1)
    for _ in range(min(n, len(f)) - 1):
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, np.linalg.norm(f - f[k], axis=1))
    return chosen


def choose(s: np.ndarray, eps: np.ndarray, n: int, radius: float, rng: np.random.Generator, *, spread: int = 8,
           probes: int = 60) -> list[int]:
    """``n`` distinct candidate indices (module docstring): ``spread``
    first by :func:`_spread`, then each time the worst-covered candidate,
    the one whose length error over the current polytope is largest
    relative to its own error bound, summed over the legs. A record there
    bounds it by that bound. The error is estimated on extreme points of
    each leg's polytope, found by linear programs along the rows of
    ``probes`` random candidates."""
    from scipy.optimize import linprog

    chosen = _spread(s, eps, min(spread, n))
    while len(chosen) < min(n, s.shape[1]):
        score = np.zeros(s.shape[1])
        for leg in range(s.shape[0]):
            a = np.vstack([s[leg, chosen], -s[leg, chosen]])
            b = np.concatenate([eps[leg, chosen], eps[leg, chosen]])
            points = []
            for k in rng.choice(s.shape[1], min(probes, s.shape[1]), replace=False):
                res = linprog(-s[leg, k], A_ub=a, b_ub=b, bounds=[(-radius, radius)] * 7, method="highs")
                if res.status == 0:
                    points.append(res.x)
            if points:
                score += np.abs(s[leg] @ np.array(points).T).max(1) / eps[leg]
        score[chosen] = -np.inf
        chosen.append(int(np.argmax(score)))
    return chosen


def _extent(s: np.ndarray, eps: np.ndarray, radius: float, rows: np.ndarray) -> np.ndarray:
    """Per leg and row (6, n): ``max |row · δ|`` over ``{|S δ| <= ε} ∩
    [-r, r]⁷`` (the polytope is symmetric; linear programs, HiGHS; a
    prediction, not a proof)."""
    from scipy.optimize import linprog

    out = np.zeros(rows.shape[:2])
    for leg in range(s.shape[0]):
        a = np.vstack([s[leg], -s[leg]])
        b = np.concatenate([eps[leg], eps[leg]])
        for k, row in enumerate(rows[leg]):
            res = linprog(-row, A_ub=a, b_ub=b, bounds=[(-radius, radius)] * 7, method="highs")
            if res.status == 0:
                out[leg, k] = -float(res.fun)
    return out


def length_error(s: np.ndarray, eps: np.ndarray, radius: float, s_test: np.ndarray) -> np.ndarray:
    """Per leg (6,): ``max_t max |s_t · δ|`` over ``{|S δ| <= ε} ∩ [-r, r]⁷``
    (:func:`_extent` on the test poses' rows)."""
    return _extent(s, eps, radius, s_test).max(axis=1)


def parameter_radii(s: np.ndarray, eps: np.ndarray, radius: float) -> np.ndarray:
    """Per leg and parameter (6, 7): the predicted radius ``max |δ_i|`` over
    the same polytope (:func:`_extent` on the unit rows)."""
    return _extent(s, eps, radius, np.broadcast_to(np.eye(7), (s.shape[0], 7, 7)))


def _as_records(poses: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(position, unit axis, angle) of each row, for :func:`~.measurements.simulate`."""
    out = []
    for row in poses:
        q = np.array(quaternion_from_rpy(*row[3:6]))
        s = float(np.linalg.norm(q[:3]))
        axis = q[:3] / s if s > 0 else np.array([0.0, 0.0, 1.0])
        out.append((row[:3].copy(), axis, 2.0 * math.atan2(s, q[3])))
    return out


def certified_length_error(robot: Robot, poses: np.ndarray, errors: MeasurementErrors, radius: float,
                           test: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
    """Per leg (6,): the largest certified widening ``W`` at the test poses
    of the leg sets calibrated from records simulated at ``poses`` (module
    docstring), and the certified parameter radii (6, 7); None when the
    calibration is inconsistent."""
    from ..calibrated import ball_widening
    from .calibrate import calibrate

    m = simulate(robot, _as_records(poses), errors, rng)
    res = calibrate(robot, m, radius=radius)
    if not res.consistent:
        return None
    cal = res.robot()
    worst = np.zeros(6)
    for row in test:
        pose = make_pose(row[:3], quaternion_from_rpy(*row[3:6]))
        worst = np.maximum(worst, ball_widening(cal, pose, 0.0, 0.0))
    return worst, np.array([o.box.rad() for o in res.legs])


@dataclass
class CalibrationPlan:
    """``poses`` (n, 6): x, y, z, roll, pitch, yaw; ``predicted`` and
    ``certified``: per leg, the length error the plan and the median of
    random designs leave over the workspace, and (``radii``) each
    parameter's radius (``certified`` None when not run)."""

    poses: np.ndarray
    predicted: dict[str, Any]
    certified: dict[str, Any] | None = None
    candidates: int = 0
    notes: list[str] = field(default_factory=list)

    def pose_list(self, robot: Robot) -> list[dict[str, Any]]:
        """The poses as ``{position, orientation, legs}`` (the initial robot's
        readings there, to drive the robot to them)."""
        out = []
        for row in self.poses:
            q = quaternion_from_rpy(*row[3:6])
            legs = inverse_kinematics(robot, make_pose(row[:3], q))  # readings: |A B| - offset
            out.append({"position": row[:3].tolist(), "orientation": list(q), "legs": legs.tolist()})
        return out


def _figures(plan_err: np.ndarray, random_err: np.ndarray, plan_radii: np.ndarray, random_radii: np.ndarray) -> dict[str, Any]:
    """The length errors per leg (µm) and their ratio random / plan, and the
    parameters' radii per leg (µm, a_x a_y a_z b_x b_y b_z l) with their
    median ratio."""
    ratio = random_err / np.maximum(plan_err, 1e-300)
    radii_ratio = random_radii / np.maximum(plan_radii, 1e-300)
    return {"plan_um": np.round(1e6 * plan_err, 2).tolist(), "random_um": np.round(1e6 * random_err, 2).tolist(),
            "ratio": np.round(ratio, 2).tolist(), "median_ratio": round(float(np.median(ratio)), 2),
            "radii": {"plan_um": np.round(1e6 * plan_radii, 2).tolist(), "random_um": np.round(1e6 * random_radii, 2).tolist(),
                      "median_ratio": round(float(np.median(radii_ratio)), 2),
                      "median_ratio_per_parameter": np.round(np.median(radii_ratio, axis=0), 2).tolist()}}


def _limit(s: np.ndarray, eps: np.ndarray, radius: float, s_test: np.ndarray, random_err: np.ndarray,
           random_radii: np.ndarray) -> dict[str, Any]:
    """:func:`_figures` with every candidate measured in place of the plan:
    a record only adds constraints to the polytope, so no choice among the
    candidates leaves less length error, or smaller radii, than this."""
    return {"poses": int(s.shape[1]), **_figures(length_error(s, eps, radius, s_test), random_err,
                                                 parameter_radii(s, eps, radius), random_radii)}


def plan_calibration(robot: Robot, lo: np.ndarray, hi: np.ndarray, n: int, errors: MeasurementErrors, radius: float, *,
                     candidates: int = 3000, test_poses: int = 60, random_designs: int = 3, verify: bool = True,
                     seed: int = 0, probes: int = 60, progress: Callable[[str], None] | None = None) -> CalibrationPlan:
    """``n`` poses in the box ``lo``..``hi`` (x, y, z, roll, pitch, yaw),
    chosen by :func:`choose`, with the predicted (and, with ``verify``, the
    certified) length errors against ``random_designs`` random designs of
    the same size (module docstring)."""
    rng = np.random.default_rng(seed)
    corners = np.array([[lo[i] if (k >> i) & 1 == 0 else hi[i] for i in range(6)] for k in range(64)])
    pool = np.vstack([lo + rng.uniform(size=(candidates, 6)) * (hi - lo), corners])
    test = lo + rng.uniform(size=(test_poses, 6)) * (hi - lo)
    s, eps = sensitivities(robot, pool, errors)
    s_test, _ = sensitivities(robot, test, errors)
    say = progress or (lambda _: None)
    say(f"choosing {n} of {len(pool)} candidate poses")
    picks = choose(s, eps, n, radius, rng, probes=probes)
    designs = [rng.choice(candidates, n, replace=False) for _ in range(random_designs)]
    say(f"chose {len(picks)} of {len(pool)} candidate poses; predicting the length errors over {test_poses} test poses")
    plan_err = length_error(s[:, picks], eps[:, picks], radius, s_test)
    random_err = np.median([length_error(s[:, d], eps[:, d], radius, s_test) for d in designs], axis=0)
    plan_radii = parameter_radii(s[:, picks], eps[:, picks], radius)
    random_radii = np.median([parameter_radii(s[:, d], eps[:, d], radius) for d in designs], axis=0)
    out = CalibrationPlan(pool[picks], _figures(plan_err, random_err, plan_radii, random_radii), candidates=len(pool))
    say(f"the limit: every one of the {len(pool)} candidates measured")
    out.predicted["limit"] = _limit(s, eps, radius, s_test, random_err, random_radii)
    if verify:
        say("certified check: simulating the records, calibrating the plan and each random design")
        got = certified_length_error(robot, pool[picks], errors, radius, test, rng)
        rand = [certified_length_error(robot, pool[d], errors, radius, test, rng) for d in designs]
        rand = [r for r in rand if r is not None]
        if got is not None and rand:
            out.certified = _figures(got[0], np.median([r[0] for r in rand], axis=0),
                                     got[1], np.median([r[1] for r in rand], axis=0))
        else:
            out.notes.append("a simulated calibration was inconsistent: no certified figures")
    return out
