"""Solution regions under uncertain geometry (Merlet §4.2.4; Grandon, Daney,
Papegay §4): the branch-and-prune loop of :mod:`~gough_dk_ros.search` with
its region strategy (:class:`RegionEnds`), the hulls of the connected
leaves filtered again and proved by Krawczyk or by continuation
(:func:`continuation_proof`), and :func:`tighten_region` for the regions
that continuation proves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from . import native
from .contractors import LinearFilter, box_empty, contract
from .existence import analyse, newton, perron_bound, quadratic_krawczyk
from .formulation import Formulation
from .hulls import hull_groups
from .interval import Interval
from .results import Proof
from .search import (
    Boxes, Ends, SearchSettings, _filter, _krawczyk_batch, check_consistency, prune,
)

__all__ = [
    "Region", "RegionOutcome", "RegionEnds", "solution_regions", "continuation_proof", "tighten_region", "prove_isolated",
    "DEFAULT_REGION_PRECISION",
]

DEFAULT_REGION_PRECISION = 0.05
"""Default ``precision`` (m) of :func:`solution_regions` (and of
:meth:`~gough_dk_ros.solver.DKSolver.solve_regions`): leaves of 5 cm separate
solutions farther apart than that; closer ones merge into one region that is
then not PROVED (never silently). Grandon et al. used 10 mm on a robot twice
as large; at 10 mm the example needs several times more boxes for the same
hulls (splitting "does not enhance the sharpness", §5)."""


@dataclass
class Region:
    """A box enclosing part or all of a solution region (Merlet §4.2.4).

    ``proof`` set (``KRAWCZYK``: ``K(box)`` in the interior of ``box``;
    ``CONTINUATION``: :func:`_prove_by_continuation`): for every geometry
    and length vector in the boxes exactly one solution lies in ``box``, and
    it lies in ``existence``. ``proof`` None: the box only encloses
    solutions (if any): "region enclosed, existence not proved".
    """

    box: Interval
    existence: Interval | None
    leaves: int
    proof: Proof | None = None

    @property
    def proved(self) -> bool:
        return self.proof is not None


@dataclass
class RegionOutcome:
    """``timed_out``: the search itself ran out of time (the remaining boxes
    are regions, so nothing is lost, but coarse); ``unfinished``: the
    search completed but the budget ran out while filtering or proving the
    hulls, so some regions are wider than they could be, or ENCLOSED where
    a proof might have succeeded."""

    regions: list[Region]
    boxes: int = 0
    timed_out: bool = False
    unfinished: bool = False

    @property
    def complete(self) -> bool:
        return not self.timed_out


def solution_regions(
    form: Formulation,
    rhs: Interval,
    domain: Interval,
    *,
    filt: LinearFilter | None = None,
    precision: float = DEFAULT_REGION_PRECISION,
    consistency: str = "3B",
    settings: SearchSettings = SearchSettings(),
    deadline: float = np.inf,
) -> RegionOutcome:
    """Enclose every solution region in ``domain`` (Grandon, Daney,
    Papegay §4.1–4.2, algorithm 4, with our certification on top).

    Branch-and-prune with 2B filtering (:func:`contract`); a box is a leaf
    when parametric Krawczyk proves it holds exactly one solution per
    geometry, or when it is narrower than ``precision`` (the paper used
    10 mm to separate solutions; the hulls below do the sharpening, §5:
    "splitting ... does not enhance the sharpness"). With ``consistency =
    "3B"`` the hulls get 3B (:func:`shave`). Unproved leaves are merged into
    the hulls of their connected components ("convex hull of the connected
    boxes", §4.1), and components whose hulls overlap into one, so that the
    hulls are pairwise disjoint (:func:`~gough_dk_ros.hulls.hull_groups`);
    each hull is filtered again with ``consistency`` and
    gets one more Krawczyk attempt (parametric: ``J`` and ``F`` enclose every
    geometry in the boxes), then :func:`_prove_by_continuation`. No box is dropped
    unless a contractor proved it empty, so the regions enclose every
    solution of every geometry in the boxes; on timeout the remaining boxes
    become unproved regions and the outcome is incomplete.
    """
    check_consistency(consistency)
    with np.errstate(all="ignore"):
        return _solution_regions(form, rhs, domain, filt, float(precision), consistency, settings, deadline)


_REGION_HC4_PASSES = 2
"""HC4 passes in :func:`solution_regions`' loop. Its leaves only make the
hulls, which then get 3B; on Grandon et al.'s example the leaves of 4
passes give a selected hull 1.2 % wider than Table 2's 3B row in y3, those
of 2 passes 1.0 %."""


_POST_S_PER_LEAF = (4e-5, 2e-3)
"""What a leaf costs after the search, at most, compiled and on the numpy
path: grouping (compiled, about 20 µs a leaf at 20,000 leaves) and the
regions' results (numpy: 1-2 ms each). The search stops that much earlier,
so that a time-out keeps the regions it found within the budget."""


class RegionEnds(Ends):
    """:func:`solution_regions`' strategy: 2B filtering, a Krawczyk proof
    makes a region (the boxes stay as they are: parametric Krawczyk only
    proves), a box no wider than ``precision`` is a leaf for the hulls,
    and on timeout the open boxes are kept for one coarse region."""

    krawczyk_contracts = False

    def __init__(self, form, rhs, filt, precision: float, deadline: float):
        self.form, self.rhs, self.filt, self.deadline = form, rhs, filt, deadline
        self.leaf_width = precision
        self.out = RegionOutcome([])
        self.leaf_lo: list[np.ndarray] = []
        self.leaf_hi: list[np.ndarray] = []
        self.rest: list[Boxes] = []

    def filter(self, b: Boxes) -> Boxes:
        lo, hi = contract(self.form, self.rhs, b.lo, b.hi, self.filt, _REGION_HC4_PASSES, deadline=self.deadline)
        return Boxes(lo, hi, b.depth, b.tried)

    def proved(self, lo, hi, k: Interval) -> None:
        for j in range(len(lo)):
            self.out.regions.append(
                Region(Interval._raw(lo[j], hi[j]), Interval._raw(k.lo[j], k.hi[j]), 1, Proof.KRAWCZYK))

    def leaves(self, b: Boxes) -> None:
        self.leaf_lo.append(b.lo)
        self.leaf_hi.append(b.hi)

    def give_up(self, b: Boxes, stack: list[Boxes]) -> None:
        self.out.timed_out = True
        self.rest = [b, *stack]

    def reserve(self) -> float:
        """Time for the hulls and the regions' results of the leaves so far."""
        per_leaf = _POST_S_PER_LEAF[0] if native.extension() is not None else _POST_S_PER_LEAF[1]
        return per_leaf * sum(len(x) for x in self.leaf_lo)


def _solution_regions(form, rhs, domain, filt, precision, consistency, s, deadline) -> RegionOutcome:
    ends = RegionEnds(form, rhs, filt, precision, deadline)
    out = ends.out
    out.boxes = prune(form, rhs, domain, ends, s, deadline)
    leaf_lo, leaf_hi = ends.leaf_lo, ends.leaf_hi
    rest_lo, rest_hi = [b.lo for b in ends.rest], [b.hi for b in ends.rest]
    if leaf_lo:
        lo, hi = np.concatenate(leaf_lo), np.concatenate(leaf_hi)
        labels, hlo, hhi = hull_groups(lo, hi)
        sizes = list(np.bincount(labels))
        proved = np.zeros(len(hlo), bool)
        klo, khi = hlo, hhi
        if not out.timed_out:  # all hulls in one batch
            hlo, hhi = _filter(form, rhs, hlo, hhi, filt, consistency, _REGION_HC4_PASSES, deadline=deadline)
            keep = ~box_empty(hlo, hhi)
            hlo, hhi, sizes = hlo[keep], hhi[keep], [n for n, k in zip(sizes, keep) if k]
            if time.perf_counter() > deadline:
                out.unfinished = True
                klo, khi, proved = hlo, hhi, np.zeros(len(hlo), bool)
            else:
                klo, khi, proved, _ = _krawczyk_batch(form, rhs, hlo, hhi, deadline)
        for j in range(len(hlo)):
            b = Interval._raw(hlo[j], hhi[j])
            e = Interval._raw(klo[j], khi[j]) if proved[j] else None
            out.regions.append(Region(b, e, sizes[j], Proof.KRAWCZYK if proved[j] else None))
    rest = [b for b in rest_lo if len(b)]
    if rest:  # unexplored: one region, their hull (coarse, but it loses nothing and costs no time)
        rlo, rhi = np.concatenate(rest), np.concatenate([b for b in rest_hi if len(b)])
        out.regions.append(Region(Interval._raw(rlo.min(axis=0), rhi.max(axis=0)), None, len(rlo)))
    if not out.timed_out and (filt is None or filt.size == 0):
        if not _prove_by_continuation(form, rhs, out.regions, deadline):
            out.unfinished = True
    return out


def _regular(form: Formulation, box: Interval) -> bool:
    """Every matrix of the interval Jacobian over ``box`` (every geometry in
    the anchor boxes) is nonsingular: ``rho(|I - C J(box)|) < 1``, shown by
    a positive ``v`` with ``|I - C J| v < v`` (Collatz–Wielandt bound of
    the Perron root; ``|I - C A| <= M`` gives ``rho(I - C A) < 1``, so ``C A``
    is regular for every ``A`` in ``J(box)``)."""
    try:
        c = np.linalg.inv(form.jacobian(box.mid()))
    except np.linalg.LinAlgError:
        return False
    if not np.isfinite(c).all():
        return False
    m = (_EYE9 - c @ form.jacobian_enclosure(box)).mag()
    return bool(perron_bound(m) < 1.0)


_EYE9 = np.eye(9)


def tighten_region(form: Formulation, rhs: Interval, box: Interval, deadline: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """A tighter enclosure of the solutions in ``box`` (one (9,) box; every
    member's solution in it, as after :func:`continuation_proof`): 2B to its
    fixed point, then steps ``X := X ∩ Kq(X)`` of
    :func:`~gough_dk_ros.existence.quadratic_krawczyk` (parametric over the
    anchor and right-hand-side boxes; C the float inverse of ``J(mid X)``)
    while they shrink a width by 1 %. Every step keeps every solution, so a
    step cut short by ``deadline`` only leaves the box wider. Returns
    ``(lo, hi)`` (1, 9), empty only if ``box`` holds no solution.

    On the default robot at ±0.1 mm the region comes out within 1.12 times
    the model's linearised inner hull on every coordinate. Krawczyk's own
    operator stalls at 1.5 to 1.8 times there (its ``(I - C J(X)) (X - m)``
    term is four times wider than the expansion's ``Q``), and neither 3B
    nor 49,000 boxes of 1 mm did better than 1.45."""
    lo, hi = contract(form, rhs, box.lo[None], box.hi[None], None, 20, 1e-3, deadline)
    ext = native.extension()
    if ext is not None:  # the steps compiled (native/csrc/regions.c, tighten_steps)
        lo, hi = np.ascontiguousarray(lo[0]), np.ascontiguousarray(hi[0])
        left = deadline - time.perf_counter() if deadline != np.inf else 1e300
        ext.tighten_steps(native.constants(form), _f(rhs.lo), _f(rhs.hi), lo, hi, _TIGHTEN_STEPS, max(left, 0.0))
        return lo[None], hi[None]
    return _tighten_numpy(form, rhs, lo, hi, deadline)


def _tighten_numpy(form: Formulation, rhs: Interval, lo: np.ndarray, hi: np.ndarray, deadline: float):
    """:func:`tighten_region`'s steps, numpy: the reference of ``tighten_steps``."""
    for _ in range(_TIGHTEN_STEPS):
        if box_empty(lo, hi).any() or time.perf_counter() > deadline:
            break
        w = hi - lo
        mid = 0.5 * lo + 0.5 * hi
        try:
            c = np.linalg.inv(form.jacobian(mid))
        except np.linalg.LinAlgError:
            break
        k = quadratic_krawczyk(form, rhs, Interval._raw(lo, hi), mid, np.where(np.isfinite(c), c, 0.0))
        lo, hi = np.maximum(lo, k.lo), np.minimum(hi, k.hi)
        if not ((w - (hi - lo)) > 0.01 * w).any():
            break
    return lo, hi


def _f(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


_TIGHTEN_STEPS = 8
"""At most 8 steps in :func:`tighten_region` (on the ±0.1 mm region they
stop gaining 1 % after 4 or 5)."""


def continuation_proof(form: Formulation, rhs: Interval, box: Interval) -> bool:
    """Conditions 2 and 3 of :func:`_prove_by_continuation` on ``box``: the
    Jacobian is regular on it for every member of the family, and the
    member at the midpoints (anchors and ``rhs``) has a certified solution
    in it. The caller supplies condition 1 (no solution of any member can
    leave the box: the rest of a connected search domain is excluded)."""
    point = _point_member(form)
    t = rhs.mid()
    ext = native.extension()
    if ext is not None:  # compiled (native/csrc/regions.c, continuation_proof)
        return bool(ext.continuation_proof(native.constants(form), native.constants(point), _f(t), _f(box.lo), _f(box.hi)))
    if not _regular(form, box):
        return False
    x, ok = newton(point, t, box.mid())
    if not ok or not box.contains(x).all():
        return False
    an = analyse(point, Interval._raw(t, t), x)
    return an.existence is not None and bool(an.existence.subset(box).all())


def prove_isolated(form: Formulation, rhs: Interval, box: Interval, deadline: float = np.inf) -> Interval | None:
    """An enclosure of exactly one solution of every member of the family
    in ``box`` (one (9,) box), or None. Needs nothing about the rest of the
    search (unlike :func:`_prove_by_continuation`'s condition 1):

    1. :func:`tighten_region` encloses every member's solutions in ``box``
       in ``T``; ``T`` inside the interior of ``box`` puts none on its
       boundary;
    2. :func:`continuation_proof`: the Jacobian is regular on ``box`` for
       every member (at most one solution each) and the midpoint member
       has a certified solution in it.

    The members with a solution in ``box`` then form an open set (the
    implicit function theorem at an interior solution, 1-2) and a closed
    one (``box`` is compact), so, the family's box being connected, every
    member has exactly one solution in ``box``, and it lies in ``T``."""
    if time.perf_counter() > deadline or not continuation_proof(form, rhs, box):
        return None
    lo, hi = tighten_region(form, rhs, box, deadline)
    if box_empty(lo, hi).any() or not bool(((lo[0] > box.lo) & (hi[0] < box.hi)).all()):
        return None
    return Interval._raw(lo[0], hi[0])


def _point_member(form: Formulation) -> Formulation:
    """The member of the family at the anchors' midpoints (exact geometry),
    made once per formulation."""
    point = form.__dict__.get("_point_member")
    if point is None:
        a = form.anchor_iv.mid()
        extra = np.zeros((len(form.hc4_coef) - len(a), 3))
        point = replace(form, anchor=a, anchor_iv=Interval._raw(a, a),
                        hc4_anchor_iv=Interval._raw(np.vstack([a, extra]), np.vstack([a, extra])))
        point = form.__dict__.setdefault("_point_member", point)
    return point


def _prove_by_continuation(form: Formulation, rhs: Interval, regions: list[Region], deadline: float = np.inf) -> bool:
    """Prove unproved regions by continuation (a certificate that needs no
    small box, unlike Krawczyk):

    1. the search was complete, so every solution of every member of the
       family (anchors in their boxes, right-hand sides in ``rhs``) lies in
       some region box, and the boxes are pairwise disjoint;
    2. the Jacobian is regular on the region box for every member
       (:func:`_regular`); for a quadratic system ``F(x) - F(y) =
       J((x + y) / 2)(x - y)``, so each member has at most one solution in it;
    3. one member (anchor midpoints, ``rhs`` midpoint) has a solution in it,
       certified by Kantorovich/Krawczyk.

    By the implicit function theorem (2) the set of members with a solution
    in the box is open, by compactness closed; solutions cannot jump to
    another box (1); the family's box is connected, so with (3) every
    member has exactly one solution in the region box. That solution lies
    in :func:`tighten_region` of the box, which becomes the region's
    existence box (on Grandon et al.'s example up to 20 % narrower in B3).

    Returns False when ``deadline`` passed before every region was tried.
    """
    boxes = [g.box for g in regions]
    for i, g in enumerate(regions):
        if g.proved:
            continue
        if time.perf_counter() > deadline:
            return False
        if any(not bool(g.box.intersect(b).is_empty().any()) for j, b in enumerate(boxes) if j != i):
            continue  # not isolated
        if continuation_proof(form, rhs, g.box):
            lo, hi = tighten_region(form, rhs, g.box, deadline)
            g.existence = g.box if box_empty(lo, hi).any() else Interval._raw(lo[0], hi[0])
            g.proof = Proof.CONTINUATION
    return True
