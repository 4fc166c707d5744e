"""``check_workspace``: is a box of poses singularity-free and reachable, for
every geometry within the robot's tolerances? (Merlet §5.1.)

The singularity check (§5.1.1): the sign of ``det J⁻¹`` at ``q1`` (the
workspace centre) is proved first; then the branch-and-bound of
:mod:`.search` proves every box regular (``SINGULARITY_FREE``), or finds a
box ``q2`` whose sign is proved opposite (``SINGULAR``: every path from
``q1`` to ``q2`` crosses a singularity, for every geometry of the witness's
geometry box), or leaves boxes unresolved (``UNDECIDED``). A box is proved
regular by the Perron test on the pre-conditioned matrix, the interval
determinant, or the Rex–Rohn vertex test (:mod:`.regularity`); all boxes
regular means ``det J⁻¹`` never vanishes on the (connected) workspace.

Geometry (§5.1.3): ``"intervals"`` (D) keeps the tolerance boxes inside
``J⁻¹``; ``"variables"`` (V) adds the 36 coordinates of the ``A_i``, ``B_i``
to the bisected variables; ``"auto"`` runs D and, if D leaves anything
unresolved, V.

Reachability: every pose of the box has each leg length ``|A_iB_i|`` within
the stroke and, where the robot file gives joint cones, each leg within its
cone, proved by interval inverse kinematics on boxes; or a pose (a box
midpoint) certified unreachable for every geometry in its geometry box.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .. import rounding as rd
from ..errors import InputError
from ..interval import Interval
from ..kinematics import cos_enclosure
from ..robot import Robot
from .jacobian import GEOMETRY_DIMS, POSE_DIMS, PRECONDITIONING, leg_vectors, preconditioned
from .regularity import interval_det, perron_regular, rex_rohn, sign_of
from .search import PROVED, SPLIT, WITNESS, Labels, run

__all__ = ["GEOMETRY_MODES", "SINGULARITY_FREE", "SINGULAR", "UNDECIDED", "Workspace", "WorkspaceResult", "Witness",
           "check_workspace", "verify_witness"]

SINGULARITY_FREE, SINGULAR, UNDECIDED = "SINGULARITY_FREE", "SINGULAR", "UNDECIDED"
GEOMETRY_MODES = ("intervals", "variables", "auto")
POSE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
DEFAULT_BUDGET_S = 600.0
GEOMETRY_WEIGHT = 0.25
"""In the V mode, a geometry coordinate's relative width counts this much
against a pose coordinate's when choosing what to bisect: the poses are
split first, the 36 geometry coordinates once the pose boxes are 4 times
narrower (relative to the workspace) than their tolerance boxes."""
MIN_ABS_DET_FROM = ("the smallest, over the proved boxes, of max(Perron's lower bound of |det(K J⁻¹)|, the interval "
                    "determinant's magnitude) / |det K|, K each box's pre-conditioner: sound, and below the sampled "
                    "minimum by the pre-conditioning's and the box's overestimation (up to a few orders)")
"""How ``min_abs_det`` is bounded (the JSON's ``min_abs_det_from``)."""
AUTO_D_SHARE = 0.5
"""In ``auto`` mode on an uncertain robot, the share of the budget the D mode
may use before V starts (V gets the rest, the part D did not use included)."""
MIN_WIDTH = 1e-7
"""Relative width (of the workspace's own widths) below which a box is not
bisected again but reported unresolved."""


@dataclass(frozen=True)
class Workspace:
    """A box of poses: ``lo``, ``hi`` (6,) over x, y, z [m] and roll, pitch,
    yaw [rad] (``R = Rz(yaw) Ry(pitch) Rx(roll)``, the package's convention),
    each angle within ``[-pi, pi]``."""

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self) -> None:
        lo, hi = (np.asarray(v, float).reshape(-1) for v in (self.lo, self.hi))
        if lo.shape != (6,) or hi.shape != (6,):
            raise InputError(f"workspace: expected 6 lower and 6 upper bounds ({', '.join(POSE_NAMES)})")
        for i, name in enumerate(POSE_NAMES):
            if not (np.isfinite(lo[i]) and np.isfinite(hi[i])):
                raise InputError(f"workspace: {name}: bounds must be finite numbers")
            if lo[i] > hi[i]:
                raise InputError(f"workspace: {name}: lower bound {float(lo[i])!r} above upper bound {float(hi[i])!r}")
            if i >= 3 and not (-np.pi <= lo[i] and hi[i] <= np.pi):
                raise InputError(f"workspace: {name}: angles must lie within [-pi, pi] rad")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)


@dataclass(frozen=True)
class Witness:
    """A proof of a singularity: ``det J⁻¹`` has the proved sign ``sign_q1`` at
    the pose ``q1`` and the opposite ``sign_q2`` at every pose of the box
    ``q2_lo``..``q2_hi``, for every geometry in ``geometry`` (36 lower and
    upper bounds: the 18 base coordinates, then the 18 platform ones, row by
    row). ``whole_tolerance``: that box is the robot's whole tolerance box
    (the D mode), so every geometry within the tolerances has a singularity
    between q1 and q2; otherwise (V) it is a sub-box of it, so some geometry
    within the tolerances has one, perhaps not the nominal. ``how`` says
    which test proved each sign."""

    q1: np.ndarray
    sign_q1: int
    q2_lo: np.ndarray
    q2_hi: np.ndarray
    sign_q2: int
    geometry: tuple[np.ndarray, np.ndarray]
    how: tuple[str, str]
    whole_tolerance: bool = True

    @property
    def meaning(self) -> str:
        """What the witness proves, in words (the JSON's ``meaning``)."""
        if self.whole_tolerance:
            return ("for every geometry within the tolerances, det J⁻¹ has opposite signs at q1 and on q2: "
                    "every path from q1 to q2 crosses a singularity")
        return ("for every geometry in the witness's geometry box, a sub-box of the tolerances, det J⁻¹ has opposite "
                "signs at q1 and on q2: some geometry within the tolerances has a singularity in the workspace "
                "(not necessarily the nominal one)")

    def as_dict(self) -> dict[str, Any]:
        glo, ghi = (np.asarray(g, float) for g in self.geometry)
        pairs = [[float(a), float(b)] for a, b in zip(glo, ghi)]
        return {"q1": self.q1.tolist(), "sign_q1": self.sign_q1, "q2": [[float(a), float(b)] for a, b in zip(self.q2_lo, self.q2_hi)],
                "sign_q2": self.sign_q2, "proved_by": list(self.how),
                "geometry": {"base_points": [pairs[3 * i:3 * i + 3] for i in range(6)],
                             "platform_points": [pairs[18 + 3 * i:18 + 3 * i + 3] for i in range(6)]},
                "whole_tolerance": self.whole_tolerance, "meaning": self.meaning}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Witness":
        """The witness of :meth:`as_dict`'s JSON, for :func:`verify_witness`."""
        try:
            q2 = np.asarray(d["q2"], float)
            g = np.concatenate([np.asarray(d["geometry"]["base_points"], float).reshape(18, 2),
                                np.asarray(d["geometry"]["platform_points"], float).reshape(18, 2)])
            return cls(np.asarray(d["q1"], float).reshape(POSE_DIMS), int(d["sign_q1"]), q2[:, 0].copy(), q2[:, 1].copy(),
                       int(d["sign_q2"]), (g[:, 0].copy(), g[:, 1].copy()), tuple(d["proved_by"]),
                       bool(d.get("whole_tolerance", False)))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"witness: not a check-workspace witness ({exc})") from None


@dataclass
class WorkspaceResult:
    """The verdicts and their figures (module docstring)."""

    status: str
    witness: Witness | None
    unresolved: list
    reachable: bool | None
    unreachable_pose: np.ndarray | None
    reach_unresolved: list
    geometry: str
    time_s: float
    boxes: int
    min_abs_det: float | None
    proved_volume: float
    reason: str
    leaves: list = field(default_factory=list)
    reach_boxes: int = 0
    phases: list = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "status": self.status, "reachable": self.reachable, "geometry": self.geometry, "time_s": round(self.time_s, 4),
            "boxes": self.boxes, "reach_boxes": self.reach_boxes, "min_abs_det": self.min_abs_det,
            "min_abs_det_from": None if self.min_abs_det is None else MIN_ABS_DET_FROM, "proved_volume": self.proved_volume,
            "phases": self.phases,
            "witness": None if self.witness is None else self.witness.as_dict(),
            "unreachable_pose": None if self.unreachable_pose is None else self.unreachable_pose.tolist(),
            "unresolved": [[[float(a), float(b)] for a, b in zip(lo[:6], hi[:6])] for lo, hi in self.unresolved[:20]],
            "n_unresolved": len(self.unresolved), "n_reach_unresolved": len(self.reach_unresolved), "reason": self.reason,
        }


@dataclass(frozen=True)
class Problem:
    """Everything a worker needs (picklable): the fixed geometry (D) or None
    (V), the nominal geometry, the sign at ``q1`` (D), the widths that
    normalise bisection, the stroke and cones, the tests to run."""

    fixed: tuple | None
    nominal: tuple
    q1: np.ndarray
    sign_q1: int
    scale: np.ndarray
    min_width: float
    use_rex_rohn: bool
    leg_lo: np.ndarray
    leg_hi: np.ndarray
    axes: np.ndarray | None
    cos_max: tuple[float, float]
    precondition: str = "symbolic"


def _signs(problem: Problem, lo: np.ndarray, hi: np.ndarray, rex: bool) -> tuple[np.ndarray, np.ndarray, list, np.ndarray]:
    """Proved sign of ``det J⁻¹`` on each box (0: unproved), a lower bound of
    ``|det J⁻¹|`` there, which test proved it, and the float determinant at
    the box midpoint (the ordering key)."""
    km, k, det_mid = preconditioned(lo, hi, problem.fixed, problem.nominal, problem.precondition)
    k_det = interval_det(Interval._raw(k, k, True), pivot=True)
    sk = sign_of(k_det)
    regular, low_perron = perron_regular(km)
    if problem.precondition == "none":  # no pre-conditioner: only the determinant's sign says anything
        regular, low_perron = np.zeros(len(lo), bool), np.zeros(len(lo))
    d = interval_det(km)
    s_km = np.where(regular | (d.lo > 0), 1, np.where(d.hi < 0, -1, 0))
    how = np.where(regular, "perron", np.where(s_km != 0, "interval determinant", "")).astype(object)
    if rex and (s_km == 0).any():
        idx = np.flatnonzero(s_km == 0)
        rr = rex_rohn(Interval(km.lo[idx], km.hi[idx]))
        s_km[idx] = rr
        how[idx[rr != 0]] = "rex-rohn"
    sign = s_km * sk
    mig = np.where(d.lo > 0, d.lo, np.where(d.hi < 0, -d.hi, 0.0))
    bound = np.maximum(rd.down(np.maximum(low_perron, mig) / rd.up(k_det.mag())), 0.0)
    return sign, np.where(sign != 0, bound, 0.0), list(how), det_mid


def _q1_boxes(problem: Problem, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point pose ``q1`` with each box's own geometry (V mode)."""
    qlo = np.hstack([np.broadcast_to(problem.q1, (len(lo), POSE_DIMS)), lo[:, POSE_DIMS:]])
    qhi = np.hstack([np.broadcast_to(problem.q1, (len(lo), POSE_DIMS)), hi[:, POSE_DIMS:]])
    return qlo, qhi


def classify_singularity(problem: Problem, lo: np.ndarray, hi: np.ndarray) -> Labels:
    """Labels of the singularity check (module docstring)."""
    sign, bound, how, det_mid = _signs(problem, lo, hi, problem.use_rex_rohn)
    if problem.fixed is None and problem.sign_q1 == 0:  # V mode, q1's sign unproved for the whole geometry box
        tau, _, how1, _ = _signs(problem, *_q1_boxes(problem, lo, hi), problem.use_rex_rohn)
    else:  # proved for every geometry, so for each box's part of it
        tau, how1 = np.full(len(lo), problem.sign_q1), ["(at the start)"] * len(lo)
    state = np.where(sign == 0, SPLIT, np.where((tau != 0) & (sign != tau), WITNESS, PROVED))
    ref = np.where(tau != 0, tau, np.where(problem.sign_q1 != 0, problem.sign_q1, 1))
    info = [(int(tau[i]), int(sign[i]), how1[i], how[i]) for i in range(len(lo))]
    return Labels(state, ref * det_mid, np.where(state == PROVED, bound, np.inf), info)


def classify_reach(problem: Problem, lo: np.ndarray, hi: np.ndarray) -> Labels:
    """Labels of the reachability check (module docstring)."""
    def margins(vlo, vhi):
        v = leg_vectors(vlo, vhi, problem.fixed)
        rho = v.norm(-1)
        ok = (rho.lo >= problem.leg_lo) & (rho.hi <= problem.leg_hi)
        bad = (rho.hi < problem.leg_lo) | (rho.lo > problem.leg_hi)
        if problem.axes is not None:  # angle <= max  <=>  t·v >= cos(max) |v|
            tv = (v * Interval(problem.axes)).sum(-1)
            ok &= (tv - rho * problem.cos_max[1]).lo >= 0  # the largest cos(max): stricter, so a proof holds
            bad |= (tv - rho * problem.cos_max[0]).hi < 0  # the smallest: a violation for the true cone too
        return ok, bad

    ok, _ = margins(lo, hi)
    mid = 0.5 * (lo + hi)
    plo, phi = mid.copy(), mid.copy()
    plo[:, POSE_DIMS:], phi[:, POSE_DIMS:] = lo[:, POSE_DIMS:], hi[:, POSE_DIMS:]
    _, bad = margins(plo, phi)
    proved = ok.all(axis=1)
    witness = ~proved & bad.any(axis=1)
    state = np.where(proved, PROVED, np.where(witness, WITNESS, SPLIT))
    return Labels(state, np.zeros(len(lo)), np.full(len(lo), np.inf), [mid[i, :POSE_DIMS] for i in range(len(lo))])


def _problem(robot: Robot, ws: Workspace, mode: str, use_rex_rohn: bool, precondition: str = "symbolic") -> tuple[Problem, np.ndarray, np.ndarray]:
    a_lo = rd.down(robot.base_points - robot.base_tolerance)
    a_hi = rd.up(robot.base_points + robot.base_tolerance)
    b_lo = rd.down(robot.platform_points - robot.platform_tolerance)
    b_hi = rd.up(robot.platform_points + robot.platform_tolerance)
    lo, hi = ws.lo.copy(), ws.hi.copy()
    scale = hi - lo
    fixed = (Interval(a_lo[None], a_hi[None]), Interval(b_lo[None], b_hi[None]))
    if mode == "variables":
        lo = np.concatenate([lo, a_lo.ravel(), b_lo.ravel()])
        hi = np.concatenate([hi, a_hi.ravel(), b_hi.ravel()])
        scale = np.concatenate([scale, (hi - lo)[POSE_DIMS:] / GEOMETRY_WEIGHT])
        fixed = None
    axes, cos_max = None, (1.0, 1.0)
    if robot.base_joint_axes is not None:
        axes = np.asarray(robot.base_joint_axes, float)
        c = cos_enclosure(float(robot.base_joint_max_angle))
        cos_max = (float(c.lo), float(c.hi))  # an enclosure of cos(base_joint_max_angle)
    problem = Problem(fixed, (robot.base_points[None], robot.platform_points[None]), ws.centre, 0, scale, MIN_WIDTH,
                      use_rex_rohn, robot.leg_range[:, 0], robot.leg_range[:, 1], axes, cos_max, precondition)
    return problem, lo, hi


def _choose_q1(problem: Problem, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, int, str]:
    """``q1``: the workspace centre, or, when its sign cannot be proved for
    every geometry (it may be singular itself), the first of the 64 pose
    corners whose sign can; sign 0 when none can (no witness is then
    possible, only a proof)."""
    centre = 0.5 * (lo[:POSE_DIMS] + hi[:POSE_DIMS])
    corners = np.array([[hi[d] if (c >> d) & 1 else lo[d] for d in range(POSE_DIMS)] for c in range(2 ** POSE_DIMS)])
    for candidates in (centre[None], corners):
        glo = np.broadcast_to(lo[POSE_DIMS:], (len(candidates), len(lo) - POSE_DIMS))
        ghi = np.broadcast_to(hi[POSE_DIMS:], (len(candidates), len(lo) - POSE_DIMS))
        sign, _, how, _ = _signs(problem, np.hstack([candidates, glo]), np.hstack([candidates, ghi]), problem.use_rex_rohn)
        ok = np.flatnonzero(sign != 0)
        if len(ok):
            return candidates[ok[0]], int(sign[ok[0]]), how[ok[0]]
    return centre, 0, ""


def check_workspace(robot: Robot, workspace: Workspace, *, geometry: str = "auto", budget_s: float | None = DEFAULT_BUDGET_S,
                    rex_rohn: bool = False, reach: bool = True, mapper: Callable | None = None, keep_leaves: bool = False,
                    progress: Callable[[int, int, float], None] | None = None, round_tasks: int = 16,
                    task_boxes: int = 1000, precondition: str = "symbolic") -> WorkspaceResult:
    """Check ``workspace`` for ``robot`` (module docstring). ``mapper`` runs
    the tasks (default in-process; :mod:`.distributed` gives Dask's);
    ``budget_s`` is a deadline for the whole check; ``keep_leaves`` keeps
    every leaf box (for plots); ``rex_rohn`` adds the vertex test after a
    failed Perron test (2048 determinants a box: worth it only on wide
    tolerances); ``precondition`` is one of
    :data:`~.jacobian.PRECONDITIONING` (§5.1.4's variants)."""
    if precondition not in PRECONDITIONING:
        raise InputError(f"precondition: expected one of {', '.join(PRECONDITIONING)}, got {precondition!r}")
    if geometry not in GEOMETRY_MODES:
        raise InputError(f"geometry: expected one of {', '.join(GEOMETRY_MODES)}, got {geometry!r}")
    if robot.platform_distances is not None:
        raise InputError("check_workspace: a platform given by interval distances has no platform point tolerances to check")
    if budget_s is not None and not (np.isfinite(budget_s) and budget_s > 0):
        raise InputError(f"budget_s: expected a finite number > 0, got {budget_s!r}")
    t0 = time.monotonic()
    deadline = None if budget_s is None else t0 + budget_s
    uncertain = bool(np.any(robot.base_tolerance) or np.any(robot.platform_tolerance))
    modes = ["intervals", "variables"] if geometry == "auto" and uncertain else ["intervals" if geometry == "auto" else geometry]
    out, phases = None, []
    for n, mode in enumerate(modes):
        left = None if deadline is None else max(deadline - time.monotonic(), 1e-3)
        if deadline is not None and n + 1 < len(modes):  # keep V's share: D cannot take the whole budget
            left = max(AUTO_D_SHARE * left, 1e-3)
        t_phase = time.monotonic()
        problem, lo, hi = _problem(robot, workspace, mode, rex_rohn, precondition)
        q1, sign1, how1 = _choose_q1(problem, lo, hi)
        problem = dataclasses.replace(problem, q1=q1, sign_q1=sign1)
        r = run(classify_singularity, problem, lo, hi, mapper=mapper, budget_s=left, keep_leaves=keep_leaves,
                progress=progress, round_tasks=round_tasks, task_boxes=task_boxes)
        phases.append({"geometry": mode, "status": {"proved": SINGULARITY_FREE, "witness": SINGULAR, "undecided": UNDECIDED}[r.status],
                       "boxes": r.classified, "proved_volume": r.proved_volume, "n_unresolved": len(r.unresolved),
                       "time_s": round(time.monotonic() - t_phase, 4)})
        out = (mode, problem, r, sign1, how1)
        if r.status != "undecided":
            break
    mode, problem, r, sign1, how1 = out
    witness = None
    if r.status == "witness":
        wlo, whi, (tau, sigma, how_q1, how_q2) = r.witness
        geo = (wlo[POSE_DIMS:], whi[POSE_DIMS:]) if problem.fixed is None else (
            np.concatenate([problem.fixed[0].lo.ravel(), problem.fixed[1].lo.ravel()]),
            np.concatenate([problem.fixed[0].hi.ravel(), problem.fixed[1].hi.ravel()]))
        witness = Witness(problem.q1.copy(), tau, wlo[:POSE_DIMS], whi[:POSE_DIMS], sigma, geo,
                          (how1 if problem.sign_q1 != 0 else how_q1, how_q2), problem.fixed is not None)
    status = {"proved": SINGULARITY_FREE, "witness": SINGULAR, "undecided": UNDECIDED}[r.status]
    reason = {
        SINGULARITY_FREE: f"every one of {r.proved} boxes has a regular inverse Jacobian for every geometry",
        SINGULAR: None if witness is None else witness.meaning,
        UNDECIDED: f"{len(r.unresolved)} box(es) unresolved" + (" (the budget ran out)" if deadline is not None and time.monotonic() >= deadline else ""),
    }[status]
    result = WorkspaceResult(status, witness, r.unresolved, None, None, [], mode, 0.0, r.classified,
                             None if status != SINGULARITY_FREE else float(r.bound), r.proved_volume, reason, r.leaves,
                             phases=phases)
    if reach:
        left = None if deadline is None else max(deadline - time.monotonic(), 1e-3)
        rp, rlo, rhi = _problem(robot, workspace, "intervals", rex_rohn)
        rr = run(classify_reach, rp, rlo, rhi, mapper=mapper, budget_s=left, round_tasks=round_tasks, task_boxes=task_boxes)
        result.reachable = {"proved": True, "witness": False, "undecided": None}[rr.status]
        result.unreachable_pose = None if rr.witness is None else rr.witness[2]
        result.reach_unresolved = rr.unresolved
        result.reach_boxes = rr.classified
    result.time_s = time.monotonic() - t0
    return result


def verify_witness(robot: Robot, witness: Witness) -> bool:
    """Re-prove both signs of ``witness`` from scratch (V-mode boxes with the
    witness's geometry box): True when ``det J⁻¹`` has the proved sign
    ``sign_q1`` at ``q1`` and ``sign_q2 = -sign_q1`` on the box ``q2``."""
    glo, ghi = witness.geometry
    lo1, hi1 = np.concatenate([witness.q1, glo]), np.concatenate([witness.q1, ghi])
    lo2, hi2 = np.concatenate([witness.q2_lo, glo]), np.concatenate([witness.q2_hi, ghi])
    problem = Problem(None, (robot.base_points[None], robot.platform_points[None]), witness.q1, 0,
                      np.ones(POSE_DIMS + GEOMETRY_DIMS), MIN_WIDTH, True, robot.leg_range[:, 0], robot.leg_range[:, 1], None, (1.0, 1.0))
    s, _, _, _ = _signs(problem, np.vstack([lo1, lo2]), np.vstack([hi1, hi2]), True)
    return bool(s[0] != 0 and s[1] == -s[0] and s[0] == witness.sign_q1 and s[1] == witness.sign_q2)
