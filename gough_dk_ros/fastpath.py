"""The small-ball path of :meth:`~gough_dk_ros.solver.DKSolver.certify`, as
one function: the numpy reference of the compiled kernel.

Most samples of a tracker are decided without a search (Merlet §4.1, the
tracking use of the certified solver): Newton from the last pose, the
existence and uniqueness tests around the estimate (Kantorovich §3.3,
inflation §4.2.2 eq. 6–7, Krawczyk), and the uniqueness region covers the
ball. :func:`certify_fast_path` is that path, step by step:

1. the right-hand sides (:meth:`Formulation.rhs`) and the leg-range test;
2. the ball's box (:meth:`Formulation.x_box_of_pose`);
3. Newton from the centre, then :func:`~gough_dk_ros.existence.analyse`;
4. the uniqueness-region test: the ball's box inside the uniqueness cube
   decides ``unique`` (existence box inside the ball), ``none`` (outside
   it) or ``undecided`` (straddling its boundary); anything else needs the
   search;
5. for ``unique``, the solution's enclosures (:func:`solution_of`).

This module is the executable specification. ``gough_dk_ros/native/csrc/fastpath.c``
holds its compiled twin (one C function per Python function, same names,
same rounding lemmas), built as the extension ``gough_dk_ros.native._kernel``;
:mod:`gough_dk_ros.native.fastpath` binds it, and a cross-check test keeps the two
equal on thousands of random cases.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

import numpy as np

from . import native
from . import rounding as rd
from .existence import analyse, newton
from .formulation import Formulation
from .interval import Interval
from .kinematics import Pose, orientation_bound
from .results import Solution
from .search import Found, found_from_analysis

__all__ = ["Decision", "FastPath", "certify_fast_path", "leg_out_of_range", "solution_of"]


class Decision(enum.IntEnum):
    """What the fast path decided (the kernel returns the same codes)."""

    UNIQUE = 0  #: one certified solution; its uniqueness cube covers the ball and it lies inside
    OUTSIDE = 1  #: the only solution near the ball lies outside it: none
    BOUNDARY = 2  #: the only solution near the ball straddles its boundary: undecided
    SEARCH = 3  #: not decided here: branch-and-prune over the ball (with ``found``, if any)
    LEG_RANGE = 4  #: a reading outside its leg's stroke beyond its error: none


class FastPath(NamedTuple):
    """Outcome of :func:`certify_fast_path`.

    Attributes
    ----------
    decision: see :class:`Decision`.
    rhs: (9,) the right-hand sides (the compiled path leaves it None for
        UNIQUE: no search follows).
    box: (9,) the ball's box of reference-point coordinates (None for
        LEG_RANGE, and from the compiled path for UNIQUE).
    found: the solution certified around the Newton estimate, or None.
    solution: for UNIQUE, the solution with its enclosures.
    leg: for LEG_RANGE, the leg out of range.
    """

    decision: Decision
    rhs: Interval | None
    box: Interval | None
    found: Found | None
    solution: Solution | None = None
    leg: int = -1


def leg_out_of_range(robot, readings: np.ndarray, errors: np.ndarray) -> int:
    """The first leg whose length (reading + offset) lies outside its stroke
    by more than its half-width, or -1. Rounded outward (Lemma 1), so that a
    leg reported is out of range for the exact reals too: such a reading
    has no pose of this robot."""
    up, down = rd.up1, rd.down1
    legs = zip(readings.tolist(), errors.tolist(), robot.leg_offsets.tolist(), robot.leg_range.tolist())
    for i, (r, e, off, (lo, hi)) in enumerate(legs):
        if up(up(r + off) + e) < lo or down(down(r + off) - e) > hi:
            return i
    return -1


def solution_of(form: Formulation, f: Found) -> Solution:
    """A :class:`Solution` of a certified :class:`Found`: the pose estimate
    (at the Newton point when it lies in the existence box, else at the
    box's midpoint), the position and rotation enclosures of every pose in
    the existence box (:meth:`Formulation.pose_enclosure`) and the
    orientation bound around the estimate. Compiled when the extension is
    built (``native/csrc/fastpath.c``, ``solution_of``, which hands the cases its
    pose enclosure cannot take back to :func:`_solution_numpy`)."""
    ext = native.extension()
    if ext is not None:
        out = np.empty(14)
        e = f.existence
        if ext.solution_of(native.constants(form), np.ascontiguousarray(e.lo, dtype=float),
                           np.ascontiguousarray(e.hi, dtype=float), np.ascontiguousarray(f.x, dtype=float), out):
            return Solution(Pose(out[:3], out[3:7]), e.reshape(3, 3), np.column_stack([out[7:10], out[10:13]]),
                            float(out[13]), f.certificate())
    return _solution_numpy(form, f)


def _solution_numpy(form: Formulation, f: Found) -> Solution:
    """:func:`solution_of` in numpy."""
    e = f.existence
    x = f.x if e.contains(f.x).all() else e.mid()
    pose = form.x_to_pose(x)
    pos, rot = form.pose_enclosure(e)
    bounds = np.column_stack([pos.lo, pos.hi])
    return Solution(pose, e.reshape(3, 3), bounds, orientation_bound(pose.orientation, rot), f.certificate())


def certify_fast_path(
    form: Formulation,
    readings: np.ndarray,
    errors: np.ndarray,
    center: Pose,
    linear_radius: float,
    angular_radius: float,
    krawczyk_steps: int,
) -> FastPath:
    """Steps 1–5 of the module docstring on validated inputs (6 finite
    readings with ``reading + offset > 0``, 6 finite half-widths >= 0, a
    normalised centre, finite radii >= 0). Raises :class:`InputError` when a
    length exceeds the model's bound (:meth:`Formulation.rhs`)."""
    rhs = form.rhs(readings, errors)
    leg = leg_out_of_range(form.robot, readings, errors)
    if leg >= 0:
        return FastPath(Decision.LEG_RANGE, rhs, None, None, leg=leg)
    box = form.x_box_of_pose(center, linear_radius, angular_radius)
    x, ok = newton(form, rhs.mid(), form.pose_to_x(center))
    f = None
    if ok:
        f = found_from_analysis(analyse(form, rhs, x, krawczyk_steps=krawczyk_steps))
        if f is not None and f.regions and box.subset(f.regions[0]).all():
            if f.existence.subset(box).all():
                return FastPath(Decision.UNIQUE, rhs, box, f, solution_of(form, f))
            if f.existence.intersect(box).is_empty().any():
                return FastPath(Decision.OUTSIDE, rhs, box, f)
            return FastPath(Decision.BOUNDARY, rhs, box, f)
    return FastPath(Decision.SEARCH, rhs, box, f)
