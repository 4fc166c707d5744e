"""Public entry points: :func:`certify` (one sample, a ball around the last
pose) and :func:`solve_all` (every solution in the search domain).

Both take sensor readings with per-leg half-widths and prove their verdict
for *every* length vector in that error box. :class:`DKSolver` keeps the
formulation of one robot so repeated calls do no set-up work.
"""

from __future__ import annotations

import functools
import math
import time
import types

import numpy as np

from . import native
from . import rounding as rd
from .calibrated import (Deadline, ball_widening, centre_robot, prove_in_ball, prove_true_solution, tolerance_sets,
                         true_pose_unique)
from .contractors import LinearFilter
from .errors import InputError
from .fastpath import Ball, Decision, ball_relation, certify_fast_path, leg_out_of_range, solution_of
from .formulation import Formulation, check_lengths
from .interval import Interval
from .kinematics import Pose, cos_enclosure, make_pose, orientation_bound
from .native.fastpath import CompiledFastPath, compiled_fast_path
from .results import Certificate, CertifyResult, Proof, RegionStatus, RegionsResult, Solution, SolutionRegion, SolveAllResult, Verdict
from .robot import Robot, default_robot
from .regions import DEFAULT_REGION_PRECISION, Region, continuation_proof, prove_isolated, solution_regions, tighten_region
from .search import Found, SearchSettings, branch_and_prune, check_consistency

__all__ = [
    "DKSolver", "certify", "solve_all", "DEFAULT_CERTIFY_BUDGET_S", "DEFAULT_SOLVE_ALL_BUDGET_S", "DEFAULT_REGION_PRECISION",
]

DEFAULT_CERTIFY_BUDGET_S = 1.0
"""Library default for :func:`certify`: generous, since the node and the CLI
pass their own; a real-time caller should pass its sample period."""

DEFAULT_SOLVE_ALL_BUDGET_S = 60.0
"""Default for :func:`solve_all`: start-up and relocalisation are not
real-time, and the reference instance needs about a second."""


def _quiet(method):
    """Run ``method`` with numpy's floating-point warnings off (infinite
    bounds and ``0 * inf`` are handled explicitly by the interval layer),
    and on the numpy reference throughout for ``DKSolver(compiled=False)``."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with np.errstate(all="ignore"), native.reference_only(self._reference):
            return method(self, *args, **kwargs)

    return wrapper


class DKSolver:
    """Certified direct kinematics of one robot.

    Parameters
    ----------
    robot: the model; default the embedded robot.
    settings: branch-and-prune settings (:class:`SearchSettings`).
    compiled: run the compiled kernel (:mod:`gough_dk_ros.native`): certify's
        fast path and the search's contractors. None (default): when it is
        built and not disabled by ``GOUGH_DK_KERNEL=0``; False: the numpy
        reference throughout; True: the kernel, or :class:`RuntimeError`
        when it is not built.
    """

    def __init__(self, robot: Robot | None = None, settings: SearchSettings = SearchSettings(), *,
                 compiled: bool | None = None):
        self.robot = robot if robot is not None else default_robot()
        self.form = Formulation.build(self.robot)
        self.settings = settings
        # Krawczyk steps after an existence proof: one brings the box to the
        # error box's own spread for exact geometry; a region under uncertain
        # geometry keeps shrinking for a few more (default robot, ±50 µm:
        # 2.3 mm after one step, 1.6 mm after four).
        self._krawczyk_steps = 4 if self.form.uncertain_geometry else 1
        self._offsets = self.robot.leg_offsets.tolist()
        self._sensor_error = np.asarray(self.robot.sensor_error, dtype=float)
        self._compiled = None
        self._reference = compiled is False  # the searches too run numpy
        if compiled is None:
            self._compiled = compiled_fast_path(self.form, self._krawczyk_steps)
        elif compiled:
            if native._kernel is None:
                raise RuntimeError(native.status())
            self._compiled = CompiledFastPath(self.form, self._krawczyk_steps)
        # a calibrated robot's leg sets: certify decides on the centre robot, widened (calibrated.py)
        self._centre = None if self.robot.leg_sets is None else DKSolver(centre_robot(self.robot), settings, compiled=compiled)
        # the model moves the platform tolerances and the residual (pose-dependent) into the leg
        # lengths: a unique verdict then needs one true pose, proved in pose coordinates
        self._true_sets = None
        if self._centre is None and bool(np.any(self.form.residual > 0)):
            self._true_sets = tolerance_sets(self.robot)

    def _kernel_constants(self):
        """The formulation's kernel constants when the compiled path runs
        for this solver (for :func:`~gough_dk_ros.calibrated.true_pose_unique`), else None."""
        return native.constants(self.form) if native.extension() is not None and not self._reference else None

    @property
    def compiled(self) -> bool:
        """True when certify's fast path runs in the compiled kernel."""
        return self._compiled is not None

    # -- inputs -----------------------------------------------------------
    def _readings(self, lengths, errors) -> tuple[np.ndarray, np.ndarray]:
        """Validated readings and half-widths (default: the robot's)."""
        errs = self.robot.sensor_error if errors is None else errors
        r, e = check_lengths(lengths, errs)
        bad = [i for i, (v, o) in enumerate(zip(r.tolist(), self._offsets)) if not v + o > 0]
        if bad:
            i = bad[0]
            raise InputError(
                f"leg {i + 1}: reading {float(r[i]):g} m gives a non-positive length with offset {float(self.robot.leg_offsets[i]):g} m"
            )
        return r, e

    def _rhs(self, lengths, errors) -> tuple[Interval, np.ndarray, np.ndarray]:
        r, e = self._readings(lengths, errors)
        return self.form.rhs(r, e), r, e

    def out_of_range(self, readings: np.ndarray, errors: np.ndarray) -> str | None:
        """The reason why some leg's length (reading + offset) lies outside
        its stroke by more than its error half-width, or None. Such a
        reading has no pose of this robot: certify answers "none"
        (:func:`~gough_dk_ros.fastpath.leg_out_of_range`)."""
        r, e = np.asarray(readings, float), np.asarray(errors, float)
        i = leg_out_of_range(self.robot, r, e)
        if i < 0:
            return None
        geo, lr = r[i] + self.robot.leg_offsets[i], self.robot.leg_range[i]
        return f"leg {i + 1} length {geo:.6f} m ± {e[i]:.2g} m is outside its range [{lr[0]}, {lr[1]}] m"

    # -- certify ------------------------------------------------------------
    def certify(
        self,
        lengths,
        errors=None,
        *,
        center: Pose,
        linear_radius: float,
        angular_radius: float,
        budget_s: float | None = None,
    ) -> CertifyResult:
        """Prove how many poses within the ball around ``center`` match the
        readings, for every length vector in the error box (Merlet §4.1).

        The ball: the position within ``linear_radius`` m of the centre's
        (Euclidean) and the rotation within ``angular_radius`` rad of its.
        It is enclosed in a box of reference-point coordinates (a rotation by
        at most ``a`` moves ``R b`` by at most ``a |b|``), where the search
        runs; each certified solution is then placed against the ball itself
        (:func:`~gough_dk_ros.fastpath.ball_relation`), so that the verdict
        is about the ball: a solution in the box but outside the ball counts
        for nothing, one that straddles its boundary leaves it undecided.

        Method: Newton from ``center``, then Kantorovich, inflation and
        Krawczyk around the estimate; when the uniqueness region does not
        cover the box, branch-and-prune over it. A unique verdict of a robot
        whose model widens the leg lengths by a pose-dependent amount
        (platform tolerances, the model residual) is then confirmed in pose
        coordinates (:meth:`_one_true_pose`).
        """
        res = self._certify(lengths, errors, center=center, linear_radius=linear_radius,
                            angular_radius=angular_radius, budget_s=budget_s)
        if res.status is not Verdict.UNIQUE or self._true_sets is None:
            return res
        return self._one_true_pose(res, lengths, errors, budget_s)

    def _one_true_pose(self, res: CertifyResult, lengths, errors, budget_s) -> CertifyResult:
        """A unique verdict proved in reference-point coordinates, with the
        platform tolerances or the model residual moved into the leg lengths,
        holds for the true robot once :func:`~gough_dk_ros.calibrated.true_pose_unique`
        proves one true pose in the solution's enclosure; otherwise it
        becomes undecided (timed out when the budget is already spent)."""
        t_check = time.perf_counter()
        if res.time_s > _budget(budget_s, DEFAULT_CERTIFY_BUDGET_S):
            return CertifyResult(Verdict.UNDECIDED, (), "time budget exhausted before one true pose was proved",
                                 res.proofs, res.time_s, res.boxes, False, True)
        e = self._sensor_error if errors is None else errors
        if true_pose_unique(self._true_sets, lengths, e, res.solutions[0], self._kernel_constants()):
            return CertifyResult(Verdict.UNIQUE, res.solutions, res.reason, res.proofs + (Proof.TRUE_POSE,),
                                 res.time_s + time.perf_counter() - t_check, res.boxes, res.complete)
        return CertifyResult(Verdict.UNDECIDED, (), res.reason + "; but one true pose is not proved in pose coordinates "
                             "(the model moves the platform tolerances and its residual into the leg lengths)",
                             res.proofs, res.time_s, res.boxes, False)

    def _certify(
        self,
        lengths,
        errors=None,
        *,
        center: Pose,
        linear_radius: float,
        angular_radius: float,
        budget_s: float | None = None,
    ) -> CertifyResult:
        """:meth:`certify` before the one-true-pose check."""
        t0 = time.perf_counter()
        budget = _budget(budget_s, DEFAULT_CERTIFY_BUDGET_S)
        for name, v in (("linear_radius", linear_radius), ("angular_radius", angular_radius)):
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a finite number >= 0, got {v!r}")
        if angular_radius > math.pi:
            raise InputError("angular_radius must be at most pi rad")
        lin, ang = float(linear_radius), float(angular_radius)
        if self._centre is not None:
            return self._certify_sets(lengths, errors, center, lin, ang, budget, t0)
        fp = None
        if self._compiled is not None:  # the kernel checks the numbers as the lines below do
            r, e, c = _six(lengths), self._sensor_error if errors is None else _six(errors), _centre(center)
            if r is not None and e is not None and c is not None:
                fp = self._compiled(r, e, c, lin, ang)
        if fp is None:
            if _centre(center) is None:
                raise InputError(f"center must be a Pose (position (3,), orientation (4,)), got {type(center).__name__}")
            center = make_pose(center.position, center.orientation)
            r, e = self._readings(lengths, errors)
            with np.errstate(all="ignore"):  # the interval layer handles inf and 0 * inf
                fp = certify_fast_path(self.form, r, e, center, lin, ang, self._krawczyk_steps)

        def done(status, found, reason, proofs, boxes=0, complete=True, timed_out=False):
            """found: certified solutions, as Found or as their Solution (already computed)."""
            sols = tuple(f if isinstance(f, Solution) else solution_of(self.form, f, rhs) for f in found)
            return CertifyResult(status, sols, reason, tuple(proofs), time.perf_counter() - t0, boxes, complete, timed_out)

        if fp.decision is Decision.LEG_RANGE:
            return done(Verdict.NONE, [], self.out_of_range(r, e), [Proof.LEG_RANGE])
        rhs, box, f = fp.rhs, fp.box, fp.found
        if fp.decision is Decision.UNIQUE:
            return CertifyResult(
                Verdict.UNIQUE, (fp.solution,), "one solution, and its uniqueness region covers the ball",
                (f.existence_proof, f.uniqueness_proof, Proof.KRAWCZYK), time.perf_counter() - t0, 0, True,
            )
        proofs: list[Proof] = []
        pre: list[Found] = []
        if f is not None:
            proofs += [f.existence_proof, f.uniqueness_proof, Proof.KRAWCZYK]
            pre.append(f)
        if fp.decision is Decision.OUTSIDE:
            return done(Verdict.NONE, [], "the only solution near the ball lies outside it", proofs)
        if fp.decision is Decision.BOUNDARY:
            return done(Verdict.UNDECIDED, [], _ON_BOUNDARY, proofs, complete=False)
        if f is None and self.form.uncertain_geometry:
            got = self._isolated(t0, budget, rhs, box, (center, lin, ang), done)
            if got is not None:
                return got
        with np.errstate(all="ignore"):
            return self._search(t0, budget, rhs, box, (center, lin, ang), pre, proofs, done)

    @_quiet
    def _isolated(self, t0, budget, rhs, box, ball, done) -> CertifyResult | None:
        """Uncertain geometry's fast path: :func:`~gough_dk_ros.regions.prove_isolated`
        on the ball's box itself (a regular Jacobian on it for every geometry
        and length, every member's solutions enclosed strictly inside it, one
        member certified) proves exactly one solution of every member in the
        box, so no search is needed; then that solution against the ball.
        None when it does not decide: the search follows."""
        e = prove_isolated(self.form, rhs, box, _search_deadline(t0, budget))
        if e is None:
            return None
        w, sol = self._in_ball(Found(e, [box], Proof.CONTINUATION, Proof.CONTINUATION, e.mid()), rhs, box, ball)
        proofs = [Proof.CONTINUATION]
        if w is Ball.INSIDE:
            return done(Verdict.UNIQUE, [sol], "one solution region: regular Jacobian on the ball's box for every geometry "
                        "and length, every solution enclosed inside it, one member certified (continuation)", proofs)
        if w is Ball.OUTSIDE:
            return done(Verdict.NONE, [], "the one solution region in the ball's box lies outside the ball (continuation)",
                        proofs)
        return done(Verdict.UNDECIDED, [], _ON_BOUNDARY, proofs, complete=False)

    @_quiet
    def _certify_sets(self, lengths, errors, center, lin: float, ang: float, budget: float, t0: float) -> CertifyResult:
        """certify for a calibrated robot's leg sets (:mod:`.calibrated`):
        the centre robot with each error widened by the sets' effect over
        the ball decides; a unique solution is then proved for the true
        robot, for every geometry in the sets."""
        if _centre(center) is None:
            raise InputError(f"center must be a Pose (position (3,), orientation (4,)), got {type(center).__name__}")
        center = make_pose(center.position, center.orientation)
        r, e = self._readings(lengths, errors)
        c = self._centre
        left = lambda: budget - (time.perf_counter() - t0)  # noqa: E731
        sets = _SETS

        def result(res: CertifyResult, status: Verdict | None = None, reason: str | None = None, sols=None) -> CertifyResult:
            return CertifyResult(status or res.status, res.solutions if sols is None else sols, reason or f"{res.reason} ({sets})",
                                 res.proofs, time.perf_counter() - t0, res.boxes, res.complete, res.timed_out)

        with np.errstate(all="ignore"):
            w = ball_widening(self.robot, center, lin, ang)
        if not np.isfinite(w).all():
            return CertifyResult(Verdict.UNDECIDED, (), "the leg sets' effect on the lengths cannot be bounded over the ball",
                                 (), time.perf_counter() - t0, 0, False)
        if left() <= 0:
            return CertifyResult(Verdict.UNDECIDED, (), f"time budget of {budget:g} s exhausted", (),
                                 time.perf_counter() - t0, 0, False, True)
        first = c.certify(r, rd.up(e + w), center=center, linear_radius=lin, angular_radius=ang, budget_s=left())
        if first.status is Verdict.MULTIPLE:
            return result(first, Verdict.UNDECIDED, f"the centre robot has {len(first.solutions)} solutions in the ball, "
                          f"which is not proved {sets}", ())
        if first.status is Verdict.UNDECIDED and not first.timed_out:
            return self._sets_in_ball(first, first.reason, r, e, center, lin, ang, t0, budget, result)
        if first.status is not Verdict.UNIQUE:
            return result(first)
        # every true solution in the ball lies in sol's bounds: prove exactly one there, for the true robot
        sol = first.solutions[0]
        pose0, pb = sol.pose, np.asarray(sol.position_bounds)
        h = rd.up(rd.mul_up(0.25, pb[:, 1] - pb[:, 0]) + 1e-9)  # room enough that one Krawczyk step usually proves it
        t = min(0.5, rd.up1(rd.mul_up(1.5, float(sol.orientation_bound)) + 1e-9))  # a norm bound: room for its largest axis
        try:
            got = prove_true_solution(self.robot, r, e, pose0, Interval._raw(rd.down(pb[:, 0] - h), rd.up(pb[:, 1] + h)),
                                      Interval._raw(np.full(3, -t), np.full(3, t)), deadline=t0 + budget)
        except Deadline:
            return self._sets_timed_out(first, budget, t0)
        if got is None:
            return self._sets_in_ball(first, "the centre robot's solution is not proved for the true robot", r, e, center, lin,
                                      ang, t0, budget, result)
        pos, w = got
        bound = float(rd.sqrt_up(float(w.sqr().sum().hi)))  # the angle of exp([w]x) is |w|
        tight = Solution(pose0, sol.bpoints, np.column_stack([np.maximum(pos.lo, pb[:, 0]), np.minimum(pos.hi, pb[:, 1])]),
                         min(bound, float(sol.orientation_bound)), sol.certificate)
        if ball_relation(c.form, Solution(pose0, sol.bpoints, np.column_stack([pos.lo, pos.hi]), bound, sol.certificate),
                         center, lin, ang) is not Ball.INSIDE:
            return result(first, Verdict.UNDECIDED, f"the solution, proved {sets}, is not proved inside the ball", ())
        return CertifyResult(Verdict.UNIQUE, (tight,), f"one solution {sets}, and the rest of the ball excluded",
                             first.proofs + (Proof.KRAWCZYK,), time.perf_counter() - t0, first.boxes, True)

    def _sets_in_ball(self, first: CertifyResult, why: str, r, e, center: Pose, lin: float, ang: float, t0: float,
                      budget: float, result) -> CertifyResult:
        """The leg sets' proof on the ball itself (:func:`~.calibrated.prove_in_ball`),
        when the centre robot did not decide it (``why``)."""
        sets = _SETS
        try:
            got = prove_in_ball(self.robot, r, e, center, lin, ang, deadline=t0 + budget)
        except Deadline:
            return self._sets_timed_out(first, budget, t0)
        if got is None:
            timed_out = time.perf_counter() > t0 + budget
            reason = f"time budget of {budget:g} s exhausted" if timed_out else f"{why}; the ball is not proved {sets} either"
            return CertifyResult(Verdict.UNDECIDED, (), reason, first.proofs, time.perf_counter() - t0, first.boxes, False,
                                 timed_out or first.timed_out)
        pos, w = got
        bound = float(rd.sqrt_up(float(w.sqr().sum().hi)))
        u = self._centre.form.x_box_of_pose(center, rd.up1(float(np.linalg.norm(np.maximum(np.abs(pos.lo - center.position),
                                                                                         np.abs(pos.hi - center.position))))), bound)
        sol = Solution(center, u.reshape(3, 3), np.column_stack([pos.lo, pos.hi]), bound,
                       Certificate(u, u, Proof.KRAWCZYK, Proof.KRAWCZYK))
        if ball_relation(self._centre.form, sol, center, lin, ang) is not Ball.INSIDE:
            return result(first, Verdict.UNDECIDED, f"the solution, proved {sets}, is not proved inside the ball", ())
        return CertifyResult(Verdict.UNIQUE, (sol,), f"one solution {sets}: regular Jacobian over the ball, one member "
                             "certified", first.proofs + (Proof.KRAWCZYK,), time.perf_counter() - t0, first.boxes, True)

    @staticmethod
    def _sets_timed_out(first: CertifyResult, budget: float, t0: float) -> CertifyResult:
        """The budget ran out in the true robot's proof: time alone (a soft stop)."""
        return CertifyResult(Verdict.UNDECIDED, (), f"time budget of {budget:g} s exhausted (the proof {_SETS})",
                             first.proofs, time.perf_counter() - t0, first.boxes, False, True)

    def _in_ball(self, found: Found, rhs: Interval, box: Interval,
                 ball: tuple[Pose, float, float]) -> tuple[Ball, Solution | None]:
        """Where a certified solution lies against the ball itself (not its
        box), and its Solution (None outside the ball's box)."""
        if found.existence.intersect(box).is_empty().any():
            return Ball.OUTSIDE, None  # outside the ball's box
        sol = solution_of(self.form, found, rhs)
        return ball_relation(self.form, sol, *ball), sol

    @_quiet
    def _search(self, t0, budget, rhs, box, ball, pre, proofs, done) -> CertifyResult:
        """certify's branch-and-prune over the ball's box, when the fast path
        did not decide; then each certified solution against the ball."""
        deadline = _search_deadline(t0, budget)
        out = branch_and_prune(self.form, rhs, box, found=pre, settings=self.settings, deadline=deadline)
        proofs.append(Proof.BRANCH_AND_PRUNE)
        rel = [self._in_ball(f, rhs, box, ball) for f in out.found]
        inside = [sol for w, sol in rel if w is Ball.INSIDE]
        straddle = sum(w is Ball.BOUNDARY for w, _ in rel)
        complete = out.complete and straddle == 0
        if len(inside) >= 2:
            return done(Verdict.MULTIPLE, inside, f"{len(inside)} disjoint certified solutions in the ball", proofs, out.boxes, complete)
        if complete and len(inside) == 1:
            return done(Verdict.UNIQUE, inside, "one certified solution; the rest of the ball is excluded", proofs, out.boxes)
        if complete:
            reason = "every box of the ball was excluded"
            if out.found:
                reason = f"{len(out.found)} certified solution(s) near the ball, all outside it; the rest excluded"
            return done(Verdict.NONE, [], reason, proofs, out.boxes)
        # continuation needs the ball's box free of other solutions, wherever they lie against the ball
        touching = [f for f in out.found if not f.existence.intersect(box).is_empty().any()]
        f, late = self._by_continuation(rhs, box, out, touching, straddle, deadline)
        if f is not None:
            w, sol = self._in_ball(f, rhs, box, ball)
            proofs = proofs + [Proof.CONTINUATION]
            if w is Ball.INSIDE:
                return done(
                    Verdict.UNIQUE, [sol], "one solution region: regular Jacobian on it for every geometry and length, "
                    "the rest of the ball excluded, one member certified (continuation)", proofs, out.boxes,
                )
            if w is Ball.OUTSIDE:
                return done(Verdict.NONE, [], "the one solution region near the ball lies outside it (continuation)",
                            proofs, out.boxes)
            straddle += 1
        timed_out = out.timed_out or late
        if timed_out:  # also a continuation proof the budget left no time for: time alone, not the robot
            reason = f"time budget of {budget:g} s exhausted ({out.boxes} boxes)"
        elif straddle:
            reason = "a solution lies on the boundary of the ball"
        elif out.ambiguous:
            reason = "two certified boxes could not be told apart"
        elif out.unproved:
            where = (
                "over the error and geometry boxes (too wide a region for Kantorovich/Krawczyk, or a singularity)"
                if self.form.uncertain_geometry else "over the error box (near a singularity)"
            )
            reason = f"{len(out.unproved)} solution region(s) whose existence is not provable {where}"
        else:
            reason = f"{out.n_unresolved} boxes unresolved at the minimum width (near a singularity)"
        return done(Verdict.UNDECIDED, [], reason, proofs, out.boxes, False, timed_out)

    def _by_continuation(self, rhs: Interval, box: Interval, out, inside, straddle,
                         deadline: float = math.inf) -> tuple[Found | None, bool]:
        """UNIQUE when the search left exactly one unproved cube ``U``
        strictly inside the ball's box and excluded everything else: no
        solution of any member can leave ``U`` (the rest of the connected box
        is empty), so :func:`~gough_dk_ros.regions.continuation_proof` (a
        regular Jacobian on ``U``, one member certified in it) gives exactly
        one solution in ``U`` for every geometry and length vector. Its
        enclosure is ``U`` tightened by :func:`~gough_dk_ros.regions.tighten_region`.
        Returns the solution or None, and whether the budget left no time to
        try."""
        if not self._continuable(box, out, inside, straddle):
            return None, False
        if time.perf_counter() > deadline:  # the proof below takes milliseconds: none after the deadline
            return None, True
        (u,) = out.unproved[0].regions
        if not continuation_proof(self.form, rhs, u):
            return None, False
        lo, hi = tighten_region(self.form, rhs, u, deadline)
        if bool((lo > hi).any()):
            return None, False  # cannot happen after a certified member solution; refuse rather than guess
        e = Interval._raw(lo[0], hi[0])
        return Found(e, [u], Proof.CONTINUATION, Proof.CONTINUATION, out.unproved[0].x), False

    @staticmethod
    def _continuable(box: Interval, out, inside, straddle) -> bool:
        """The search left what :meth:`_by_continuation` can decide: one
        unproved cube, strictly inside the ball's box, and nothing else."""
        if out.timed_out or out.unresolved or out.ambiguous or straddle or inside or len(out.unproved) != 1:
            return False
        regions = out.unproved[0].regions
        return len(regions) == 1 and bool(regions[0].interior(box).all())

    # -- solve_all ----------------------------------------------------------
    def filters(self, rhs: Interval, *, above_base: bool, joint_limits: bool) -> LinearFilter:
        """Linear constraints ``a . x >= b`` on the reference points.

        - ``above_base``: every platform point higher than the highest base
          point, ``sum_k alpha_ik z_k >= max_j z_Aj``;
        - ``joint_limits``: the leg within ``lambda`` of the base joint's
          major direction ``t`` (Merlet §4.2.3, eq. 8, as
          ``A_i B_i . t >= rho_i cos(lambda)``).

        The model residual ``delta_i`` moves ``B_i`` by at most
        ``delta_i``, so the pruning bound is lowered and the acceptance
        bound raised by it; uncertain base points enter as their boxes.
        """
        rows, bp, bk, names = [], [], [], []
        alpha, delta = self.form.alpha, self.form.residual
        if above_base:
            zmax = float(np.max(self.form.anchor_iv.hi[:6, 2]))
            for i in range(6):
                a = np.zeros(9)
                a[2::3] = alpha[i]
                rows.append(a)
                bp.append(rd.down(zmax - delta[i]))
                bk.append(rd.up(zmax + delta[i]))
                names.append(f"platform point {i} above the base")
        if joint_limits and self.robot.base_joint_axes is not None:
            lam = float(self.robot.base_joint_max_angle)
            cos_l = cos_enclosure(lam)  # rigorous, no libm accuracy assumed
            rho = rhs[:6]
            rho = Interval._raw(rd.sqrt_down(np.maximum(rho.lo, 0)), rd.sqrt_up(rho.hi))
            for i in range(6):
                t = self.robot.base_joint_axes[i]
                a = np.zeros(9)
                for k in range(3):
                    a[3 * k : 3 * k + 3] = alpha[i, k] * t
                # alpha_ik t_c is rounded: bound the row error into b
                err = rd.up(float(np.sum(np.abs(a))) * 4 * rd.U * 10.0)
                at = (self.form.anchor_iv[i] * t).sum()  # the base point's box
                rhs_b = at + rho[i] * cos_l
                # the rounded row changes a . x by at most err * |x|_inf
                xmax = float(np.max(np.abs(self.form.search_domain(rhs).mag())))
                slack = rd.up(delta[i] + rd.up(err * xmax))
                bp.append(rd.down(float(rhs_b.lo) - slack))
                bk.append(rd.up(float(rhs_b.hi) + slack))
                rows.append(a)
                names.append(f"joint {i} within {lam:.3g} rad")
        if not rows:
            return LinearFilter(np.zeros((0, 9)), np.zeros(0), np.zeros(0), ())
        return LinearFilter(np.array(rows), np.array(bp), np.array(bk), tuple(names))

    @_quiet
    def solve_all(
        self,
        lengths,
        errors=None,
        *,
        above_base: bool = False,
        joint_limits: bool = False,
        budget_s: float | None = None,
    ) -> SolveAllResult:
        """All certified solutions in the search domain bounded by the leg
        lengths (Merlet §4.2.1), optionally filtered.

        ``complete`` is True only when every box was resolved, so that no
        solution can be missing. A solution whose existence box straddles a
        filter's boundary cannot be classified and makes the result
        incomplete.
        """
        t0 = time.perf_counter()
        budget = _budget(budget_s, DEFAULT_SOLVE_ALL_BUDGET_S)
        rhs, r, e = self._rhs(lengths, errors)
        why = self.out_of_range(r, e)
        if why:
            return SolveAllResult((), True, 0, time.perf_counter() - t0, 0, why)
        filt = self.filters(rhs, above_base=above_base, joint_limits=joint_limits)
        domain = self.form.search_domain(rhs)
        deadline = _search_deadline(t0, budget)
        out = branch_and_prune(self.form, rhs, domain, filt=filt, settings=self.settings.global_search(), deadline=deadline)
        self._prove_unproved(rhs, out, deadline)
        kept, straddle = [], 0
        for f in out.found:
            v = filt.evaluate(f.existence) if filt.size else None
            if v is None or (v.lo >= filt.b_keep).all():
                kept.append(f)
            elif (v.hi < filt.b_prune).any():
                continue
            else:
                straddle += 1
        sols = sorted((solution_of(self.form, f, rhs) for f in kept), key=lambda s: tuple(-s.pose.position[::-1]))
        doubtful = 0  # solutions whose region may hold two true poses (see certify)
        if self._true_sets is not None:
            constants = self._kernel_constants()
            doubtful = sum(not true_pose_unique(self._true_sets, r, e, s, constants) for s in sols)
        complete = out.complete and straddle == 0 and doubtful == 0
        if complete:
            reason = "all boxes resolved"
        elif out.timed_out:
            reason = f"time budget of {budget:g} s exhausted"
        elif out.complete and straddle == 0:
            reason = (f"{doubtful} solution(s) without a proof of one true pose in pose coordinates (the model moves "
                      "the platform tolerances and its residual into the leg lengths)")
        else:
            why = ("too wide for the existence tests over the geometry, or near a singularity"
                   if self.form.uncertain_geometry else "near a singularity")
            reason = (
                f"{out.n_unresolved} unresolved boxes, {len(out.unproved)} solution regions whose existence "
                f"could not be proved ({why}), {straddle} on a filter boundary, {out.ambiguous} ambiguous"
            )
        unresolved = out.n_unresolved + len(out.unproved) + straddle + out.ambiguous + doubtful
        timed_out = not complete and out.timed_out
        return SolveAllResult(tuple(sols), complete, unresolved, time.perf_counter() - t0, out.boxes, reason, timed_out)

    def _prove_unproved(self, rhs: Interval, out, deadline: float) -> None:
        """The search's unproved cubes that hold exactly one solution of every
        member, by :func:`~gough_dk_ros.regions.prove_isolated`, become
        solutions (proof: continuation). A cube that meets another known box
        stays unproved (its solution may be that one)."""
        keep = []
        for u in out.unproved:
            boxes = [g.existence for g in out.found] + [r for v in out.unproved if v is not u for r in v.regions]
            e = None
            if len(u.regions) == 1 and all(u.regions[0].intersect(b).is_empty().any() for b in boxes):
                e = prove_isolated(self.form, rhs, u.regions[0], deadline)
            if e is None:
                keep.append(u)
            else:
                out.found.append(Found(e, list(u.regions), Proof.CONTINUATION, Proof.CONTINUATION, u.x))
        out.unproved[:] = keep

    @_quiet
    def solve_regions(
        self,
        lengths,
        errors=None,
        *,
        precision: float = DEFAULT_REGION_PRECISION,
        consistency: str = "3B",
        above_base: bool = False,
        joint_limits: bool = False,
        budget_s: float | None = None,
    ) -> RegionsResult:
        """Enclose every solution region when the geometry is uncertain
        (Merlet §4.2.4; Grandon, Daney, Papegay §4.1–4.2).

        Branch-and-prune with 2B filtering down to ``precision`` (m), then
        the hulls of connected boxes, filtered with ``consistency`` ("2B" or
        "3B"), then parametric Krawczyk on each: PROVED regions hold exactly
        one solution for every geometry and length in the boxes, the others
        are "region enclosed, existence not proved". Works for exact
        geometry too (the regions are then the solutions' spreads over the
        error box).
        """
        t0 = time.perf_counter()
        budget = _budget(budget_s, DEFAULT_SOLVE_ALL_BUDGET_S)
        if not (isinstance(precision, (int, float, np.floating)) and math.isfinite(precision) and precision > 0):
            raise InputError(f"precision must be a finite number > 0, got {precision!r}")
        check_consistency(consistency, InputError)
        rhs, r, e = self._rhs(lengths, errors)
        why = self.out_of_range(r, e)
        if why:
            return RegionsResult((), True, consistency, time.perf_counter() - t0, 0, why)
        filt = self.filters(rhs, above_base=above_base, joint_limits=joint_limits)
        domain = self.form.search_domain(rhs)
        out = solution_regions(
            self.form, rhs, domain, filt=filt, precision=float(precision), consistency=consistency,
            settings=self.settings, deadline=_search_deadline(t0, budget, _REGION_RESERVE_S),
        )
        regions, left, cost = [], list(out.regions), 0.5 * _REGION_RESERVE_S
        while left:
            t = time.perf_counter()
            if len(left) > 1 and t + 2 * cost > t0 + budget:
                # no time for them all: the regions left become one, their hull (it loses nothing)
                hull = Interval._raw(np.min([g.box.lo for g in left], axis=0), np.max([g.box.hi for g in left], axis=0))
                left = [Region(hull, None, sum(g.leaves for g in left))]
                out.unfinished = True
            regions.append(self._region_result(left.pop(0), r, e))
            cost = time.perf_counter() - t
        regions.sort(key=lambda g: tuple(g.bpoints.mid().ravel()))
        n_p = sum(g.status is RegionStatus.PROVED for g in regions)
        if not out.complete:
            reason = f"time budget of {budget:g} s exhausted; the remaining boxes are enclosed regions"
        elif out.unfinished:
            reason = (f"{len(regions)} regions, {n_p} proved; the time budget of {budget:g} s ran out while filtering "
                      "and proving the regions, so some are wider than they could be or only enclosed")
        else:
            reason = f"{len(regions)} regions, {n_p} with existence and uniqueness proved for every geometry"
        return RegionsResult(tuple(regions), out.complete, consistency, time.perf_counter() - t0, out.boxes, reason)


    def _region_result(self, reg: Region, readings: np.ndarray, errors: np.ndarray) -> SolutionRegion:
        """A search region as the caller sees it: B points, position and
        rotation enclosures, and a pose estimate. A proved region of a robot
        whose model widens the lengths by a pose-dependent amount stays
        proved only with one true pose proved in pose coordinates (as in
        :meth:`certify`); otherwise it is enclosed."""
        box = reg.existence if reg.proved else reg.box
        pos, rot = self.form.pose_enclosure(box)
        pose = self.form.x_to_pose(box.mid())
        if not (np.isfinite(pose.position).all() and np.isfinite(pose.orientation).all()):
            pose = None  # the box's midpoint is no triangle: no estimate
        proved = reg.proved
        if proved and self._true_sets is not None:
            view = types.SimpleNamespace(position_bounds=np.column_stack([pos.lo, pos.hi]), pose=pose,
                                         orientation_bound=math.pi if pose is None else orientation_bound(pose.orientation, rot))
            proved = pose is not None and true_pose_unique(self._true_sets, readings, errors, view, self._kernel_constants())
        if reg.proved and not proved:
            box = reg.box
            pos, rot = self.form.pose_enclosure(box)
        return SolutionRegion(
            RegionStatus.PROVED if proved else RegionStatus.ENCLOSED,
            box.reshape(3, 3),
            reg.box.reshape(3, 3) if proved else None,
            np.column_stack([pos.lo, pos.hi]),
            rot,
            pose,
            reg.leaves,
            reg.proof if proved else None,
        )


_RESULT_RESERVE_S = 2e-4
"""The part of a certify or solve_all budget kept for turning the search's
solutions into results (:func:`~gough_dk_ros.fastpath.solution_of`: about
20 µs a solution compiled, 0.5 ms in numpy)."""

_REGION_RESERVE_S = 1e-3
"""The same for :meth:`DKSolver.solve_regions`, whose regions cost about
0.6 ms each (numpy pose and rotation enclosures); the regions it has no time
left for become one, their hull."""


def _search_deadline(t0: float, budget: float, reserve: float = _RESULT_RESERVE_S) -> float:
    """The search's deadline: the budget less the results' reserve (at most
    a quarter of the budget)."""
    return t0 + budget - min(reserve, 0.25 * budget)


_ON_BOUNDARY = "the solution lies on the boundary of the ball"
"""Why a certified solution straddling the ball is undecided (the fast path's and the box proof's)."""

_SETS = "for every geometry in the calibrated leg sets"
"""What a calibrated robot's certify verdicts are about (:mod:`.calibrated`)."""


def _budget(budget_s, default: float) -> float:
    """``budget_s`` (seconds) checked, or ``default`` for None."""
    if budget_s is None:
        return default
    if isinstance(budget_s, bool) or not isinstance(budget_s, (int, float, np.integer, np.floating)):
        raise InputError(f"budget_s must be a number of seconds, got {budget_s!r}")
    if not (math.isfinite(budget_s) and budget_s > 0):
        raise InputError(f"budget_s must be a finite positive number of seconds, got {budget_s!r}")
    return float(budget_s)


def _six(values) -> np.ndarray | None:
    """``values`` as 6 float64s, or None (certify's checks then say why)."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return None
    return a if a.shape == (6,) else None


def _centre(center) -> Pose | None:
    """``center`` as a Pose of float arrays (not yet checked or normalised), or None."""
    try:
        p, q = np.asarray(center.position, dtype=float), np.asarray(center.orientation, dtype=float)
    except (AttributeError, TypeError, ValueError, OverflowError):
        return None
    return Pose(p, q) if p.shape == (3,) and q.shape == (4,) else None


def certify(robot: Robot | None, lengths, errors=None, **kwargs) -> CertifyResult:
    """One-shot :meth:`DKSolver.certify` (builds the formulation each call)."""
    return DKSolver(robot).certify(lengths, errors, **kwargs)


def solve_all(robot: Robot | None, lengths, errors=None, **kwargs) -> SolveAllResult:
    """One-shot :meth:`DKSolver.solve_all`."""
    return DKSolver(robot).solve_all(lengths, errors, **kwargs)
