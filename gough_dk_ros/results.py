"""Result types: statuses are Enums, certificates are data, results are
frozen dataclasses."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from . import rounding as rd
from .interval import Interval
from .kinematics import Pose

__all__ = [
    "Verdict", "Proof", "Certificate", "Solution", "CertifyResult", "SolveAllResult",
    "RegionStatus", "SolutionRegion", "RegionsResult",
]


class Verdict(enum.Enum):
    """What :func:`~gough_dk_ros.certify` proved about the ball (position
    within ``linear_radius``, rotation within ``angular_radius`` of the
    centre; not the box that encloses it)."""

    UNIQUE = "unique"  #: exactly one solution in the ball, for every length in the error box
    MULTIPLE = "multiple"  #: at least two disjoint certified solutions in the ball
    NONE = "none"  #: proved: no solution in the ball
    UNDECIDED = "undecided"  #: budget exhausted or an unresolved box: stop


class Proof(enum.Enum):
    """Which test established a property."""

    KANTOROVICH = "kantorovich"  #: Merlet §3.3 (existence and a uniqueness ball)
    KRAWCZYK = "krawczyk"  #: K(X) in the interior of X (existence and uniqueness in X)
    INFLATION = "inflation"  #: regular interval Jacobian, Merlet §4.2.2 eq. (6)-(7)
    BRANCH_AND_PRUNE = "branch_and_prune"  #: HC4 / Krawczyk exclusion of the rest of the ball
    LEG_RANGE = "leg_range"  #: a reading outside the leg's stroke, beyond its error bound
    SOLVE_ALL = "solve_all"  #: a complete search of the whole domain found exactly one solution
    CONTINUATION = "continuation"  #: regular Jacobian on a region isolated by a complete search or its own enclosure, one member certified
    TRUE_POSE = "true_pose"  #: the true robot's Jacobian in pose coordinates regular over the enclosure (one true pose)


@dataclass(frozen=True, eq=False)
class Certificate:
    """Proof that a solution exists and is isolated, for every length vector
    in the error box.

    Attributes
    ----------
    existence: (9,) box of reference-point coordinates that contains the
        solution for every length vector in the error box.
    uniqueness: (9,) box, containing ``existence``, in which that solution is
        the only one.
    existence_proof, uniqueness_proof: the tests that proved each.
    """

    existence: Interval
    uniqueness: Interval
    existence_proof: Proof
    uniqueness_proof: Proof


@dataclass(frozen=True, eq=False)
class Solution:
    """One certified solution.

    Attributes
    ----------
    pose: the pose at the midpoint estimate.
    bpoints: (3, 3) interval enclosure of the reference points (rows), base
        frame, metres.
    position_bounds: (3, 2) ``[lo, hi]`` of the platform origin, metres.
    orientation_bound: largest rotation angle (rad) between ``pose`` and any
        pose in the enclosure.
    certificate: how it was proved.
    """

    pose: Pose
    bpoints: Interval
    position_bounds: np.ndarray
    orientation_bound: float
    certificate: Certificate

    def to_dict(self) -> dict:
        return {
            "pose": self.pose.to_dict(),
            "position_bounds": self.position_bounds.tolist(),
            "orientation_bound": self.orientation_bound,
            "existence_proof": self.certificate.existence_proof.value,
            "uniqueness_proof": self.certificate.uniqueness_proof.value,
        }


@dataclass(frozen=True, eq=False)
class CertifyResult:
    """Verdict of :func:`~gough_dk_ros.certify` on one sample.

    Attributes
    ----------
    status: the verdict.
    solutions: for UNIQUE exactly one, for MULTIPLE two or more, else empty.
    reason: a sentence saying why (what was proved, or what ran out).
    proofs: the tests used, in order, e.g. ``(Proof.KANTOROVICH, Proof.INFLATION)``.
    time_s: wall time of the call.
    boxes: boxes processed by branch-and-prune (0 when the fast path decided).
    complete: True when every part of the ball was resolved.
    timed_out: True when the verdict is UNDECIDED because the time budget
        ran out: the same call with more time could decide. The tracker
        treats it as a pause (a soft stop), not as a fault.
    """

    status: Verdict
    solutions: tuple[Solution, ...]
    reason: str
    proofs: tuple[Proof, ...]
    time_s: float
    boxes: int
    complete: bool
    timed_out: bool = False

    @property
    def pose(self) -> Pose | None:
        return self.solutions[0].pose if self.status is Verdict.UNIQUE else None

    @property
    def position_bounds(self) -> np.ndarray | None:
        return self.solutions[0].position_bounds if self.status is Verdict.UNIQUE else None

    @property
    def orientation_bound(self) -> float | None:
        return self.solutions[0].orientation_bound if self.status is Verdict.UNIQUE else None


@dataclass(frozen=True, eq=False)
class SolveAllResult:
    """All certified solutions in the search domain (:func:`~gough_dk_ros.solve_all`).

    Attributes
    ----------
    solutions: every certified solution found.
    complete: True when every box was resolved, so no solution is missing.
    unresolved: number of boxes left undecided (0 when complete).
    time_s, boxes: wall time and boxes processed.
    reason: why the search is incomplete (or "all boxes resolved").
    timed_out: True when it is incomplete because the time budget ran out.
    """

    solutions: tuple[Solution, ...]
    complete: bool
    unresolved: int
    time_s: float
    boxes: int
    reason: str = field(default="")
    timed_out: bool = False


class RegionStatus(enum.Enum):
    """What is proved about a solution region under uncertain geometry."""

    PROVED = "proved"  #: K(X) inside X: for every geometry and length exactly one solution in X
    ENCLOSED = "enclosed"  #: region enclosed, existence not proved (maybe empty, maybe several)


@dataclass(frozen=True, eq=False)
class SolutionRegion:
    """One solution region of :meth:`~gough_dk_ros.DKSolver.solve_regions`
    (Merlet §4.2.4; Grandon, Daney, Papegay §4).

    Attributes
    ----------
    status: PROVED or ENCLOSED (never "unique" without a proof).
    bpoints: (3, 3) outer enclosure of the reference points (rows B_r1..B_r3)
        over every geometry and length vector in the boxes.
    uniqueness: (3, 3) for PROVED, the box in which each geometry has exactly
        one solution; None otherwise.
    position_bounds: (3, 2) ``[lo, hi]`` of the platform origin.
    rotation: (3, 3) interval enclosure of the rotation matrix.
    pose: float pose at the midpoint of ``bpoints`` (an estimate), or None
        when that midpoint is no triangle (a coarse region).
    leaves: branch-and-prune boxes merged into this region.
    proof: for PROVED, ``Proof.KRAWCZYK`` or ``Proof.CONTINUATION``; None
        otherwise.
    """

    status: RegionStatus
    bpoints: Interval
    uniqueness: Interval | None
    position_bounds: np.ndarray
    rotation: Interval
    pose: Pose | None
    leaves: int
    proof: Proof | None = None

    @property
    def precision(self) -> np.ndarray:
        """(9,) half-widths of the B-point coordinates (Grandon et al.'s
        "precision vector")."""
        return rd.up(0.5 * rd.up(self.bpoints.hi - self.bpoints.lo)).ravel()  # rounded up


@dataclass(frozen=True, eq=False)
class RegionsResult:
    """Result of :meth:`~gough_dk_ros.DKSolver.solve_regions`.

    Attributes
    ----------
    regions: the solution regions; their union holds every solution of every
        geometry in the boxes when ``complete``.
    complete: False when the time budget ran out (the remaining boxes are
        then ENCLOSED regions, so nothing is lost, but they are coarse).
    consistency: "2B" or "3B".
    time_s, boxes, reason: as in :class:`SolveAllResult`.
    """

    regions: tuple[SolutionRegion, ...]
    complete: bool
    consistency: str
    time_s: float
    boxes: int
    reason: str = ""
