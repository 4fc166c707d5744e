"""Branch-and-prune over batches of boxes (Merlet §3, §4.2).

One loop, :func:`prune`, serves both searches; what ends a box is the
search's strategy (:class:`Ends`): :class:`PointEnds` here for
:func:`branch_and_prune` (certify and solve_all), and
:class:`~gough_dk_ros.regions.RegionEnds` for the solution regions. For the
point search each round takes a batch of boxes and applies, vectorised:

1. cutting by the uniqueness regions of the solutions already certified
   (Merlet §3.3): a box inside one is dropped, a box that sticks out of one
   along a single axis is cut to the part outside, and a box that holds the
   solution's point is carved into the slabs outside the region;
2. contraction: on boxes no wider than ``gauss_seidel_width`` interval
   Newton (Gauss-Seidel on the preconditioned system, Hansen), then HC4
   (2B) with the linear filters, then interval Newton again while it
   shrinks the box; an empty box holds no solution;
3. batched Newton probes on boxes narrower than ``newton_width``, whose
   converged points go to the existence tests;
4. the Krawczyk operator on boxes narrower than ``krawczyk_width``:
   ``X ∩ K(X)`` empty excludes the box (interval Newton exclusion),
   ``K(X)`` inside ``X`` proves exactly one solution in ``X``, which is then
   polished and certified (existence box, inflated uniqueness cube);
5. bisection of the rest (:mod:`gough_dk_ros.bisection`); a box narrower
   than ``min_width`` is left unresolved, and so the search is incomplete.

When the extension is built (:mod:`~gough_dk_ros.native`), a point
search, 2B or 3B, is one call of ``native/csrc/search.c`` (``point_search``),
which runs the same phases on the same boxes in the same order;
:func:`prune` with :class:`PointEnds` is its numpy reference, and runs for
the regions and with ``GOUGH_DK_KERNEL=0``. The two agree on the verdicts,
the solutions and (but for float noise in a probe) the box counts
(``test/test_kernel.py``).

A box without a certificate is never reported as a solution.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np

from . import native
from . import rounding as rd
from .bisection import bisect
from .contractors import LinearFilter, _hc4_system, box_empty, contract, shave, shared_table
from .existence import analyse, gauss_seidel, krawczyk, newton, tighten
from .formulation import Formulation
from .interval import Interval
from .results import Certificate, Proof

__all__ = [
    "SearchSettings", "Found", "Unproved", "SearchOutcome", "Boxes", "Ends", "PointEnds", "prune", "branch_and_prune",
    "check_consistency", "CONSISTENCIES",
]

CONSISTENCIES = ("2B", "3B")
"""The filtering levels: HC4 with the shared-point equations, or 3B on top."""

def json_repr(value) -> str:
    """``value`` as JSON writes it, when it can (else Python's repr)."""
    import json

    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def check_consistency(value, error: type[Exception] = ValueError) -> str:
    """``value`` if it is one of :data:`CONSISTENCIES`, else raise ``error``."""
    if not isinstance(value, str) or value not in CONSISTENCIES:
        # as the JSON lines and the YAML files write them: null, true, false, "3b"
        shown = {"None": "null", "True": "true", "False": "false"}.get(repr(value), json_repr(value))
        raise error(f"consistency must be \"2B\" or \"3B\", got {shown}")
    return value


@dataclass(frozen=True)
class SearchSettings:
    """Branch-and-prune settings; each default has its reason.

    Attributes
    ----------
    max_boxes: 2_000_000, a memory-safe ceiling; the time budget usually
        binds first.
    batch: 2048 boxes a round: large enough that numpy's per-call overhead is
        amortised, small enough to stay in cache.
    hc4_passes, hc4_tol: at most 2 passes for point problems
        (:func:`branch_and_prune`), a box stopping once no width shrank by
        3 % in a pass. Interval Newton does the rest near a solution: with
        it, 2 passes cost the least on the searched certify balls (12 to
        50 mm) and the planar 6-6 ``solve_all``, by 5-10 % against 4
        (instruction counts); 4 save boxes but not time, except on the
        default robot's ``solve_all`` (6 % less). ``scripts/bench_core.py``
        prints the comparison.
    gauss_seidel_width: 0.3 m. After 2B, a box no wider than this runs
        interval Newton (:func:`~gough_dk_ros.existence.gauss_seidel`),
        once before 2B and then while each step shrinks it to at most 0.7
        of its width (at most 6 steps). The gap's 12 mm / 0.012 rad ball of
        the default robot then takes 1 box instead of 15, and the planar
        6-6 ``solve_all`` 1,547 boxes instead of 2,811, in less time. On
        wider boxes ``J(X)`` is too wide for it to contract: it only costs
        time. 0 turns it off.
    krawczyk_width: 0.02 m; above it ``C J(X)`` is too far from the identity
        for Krawczyk to prove anything, so it would only cost time.
    min_width, min_width_error_ratio: 1e-9 m and 0.1. A box narrower than
        ``max(min_width, min_width_error_ratio * e)``, ``e`` the largest
        half-width of the right-hand sides' leg lengths, stays unresolved:
        the solution set itself is about ``e`` wide, so a smaller box that
        touches it can neither be excluded nor pass Krawczyk, and splitting
        it further only multiplies boxes (near singular solution branches).
    smear_rounds: 4; bisection uses the smear function (Kearfott; Merlet
        §3.4) except every ``smear_rounds``-th split of a box, which is
        largest-first, so that every variable is eventually split.
    consistency: "2B" (HC4 and the shared-point equations) or "3B"
        (:func:`~gough_dk_ros.contractors.shave` on the boxes wider than
        ``shave_width``, coarse inside the loop, see ``_SHAVE_IN_LOOP``;
        compiled too) for certify's search. Default 2B: in a ball Krawczyk
        and the Newton probes do the work, and 3B costs 2-4 times the time
        for fewer boxes (``scripts/bench_core.py``).
    solve_all_consistency, solve_all_hc4_passes: "3B" and 3, for
        ``solve_all`` (:meth:`global_search`). Compiled, the planar 6-6
        ``solve_all`` then takes 85 boxes in 33 ms (IBEX's ACID: 83 cells
        in 80 ms), against 1,557 boxes in 18 ms with 2B; the default
        robot's takes 92 ms (2B: 71 ms, 5,693 boxes). 3B also pays on the
        hulls of wide solution regions (Grandon et al. Table 2).
    shave_width: 0.1 m. Under 3B a box no wider than this gets 2B only:
        near a solution interval Newton contracts it for less (on the
        planar ``solve_all`` with two HC4 passes, 0.1 gives 123 boxes in
        30 ms against 103 in 35 ms for every box).
    newton_width, newton_ratio: 0.1 m and 8. A box narrower than
        ``newton_width`` runs a batched Newton from its midpoint, and again
        each time it has shrunk ``newton_ratio`` times since. A converged
        point is handed to the existence tests (Merlet §3.3): with an
        interval right-hand side no box smaller than the solution's own
        spread can pass Krawczyk, so the solutions must be found this way
        and their uniqueness regions then cut the boxes around them.
    """

    max_boxes: int = 2_000_000
    batch: int = 2048
    hc4_passes: int = 2
    hc4_tol: float = 0.03
    krawczyk_width: float = 0.02
    min_width: float = 1e-9
    min_width_error_ratio: float = 0.1
    smear_rounds: int = 4
    newton_width: float = 0.1
    newton_ratio: float = 8.0
    consistency: str = "2B"
    gauss_seidel_width: float = 0.3
    solve_all_consistency: str = "3B"
    solve_all_hc4_passes: int = 3
    shave_width: float = 0.1

    def __post_init__(self):
        check_consistency(self.consistency)
        check_consistency(self.solve_all_consistency)

    def global_search(self) -> "SearchSettings":
        """The settings of ``solve_all``: ``solve_all_consistency`` and
        ``solve_all_hc4_passes`` in place of ``consistency`` and ``hc4_passes``."""
        return replace(self, consistency=self.solve_all_consistency, hc4_passes=self.solve_all_hc4_passes)


@dataclass
class Found:
    """A certified solution during the search: its existence box, its
    uniqueness regions (boxes) and the proofs."""

    existence: Interval
    regions: list[Interval]
    existence_proof: Proof
    uniqueness_proof: Proof
    x: np.ndarray

    def certificate(self) -> Certificate:
        big = max(self.regions, key=lambda r: float(np.min(r.hi - r.lo)))
        return Certificate(self.existence, big, self.existence_proof, self.uniqueness_proof)


@dataclass
class Unproved:
    """A cube around a Newton point that holds at most one solution for each
    length vector (inflation), but where existence could not be proved for
    the whole error box (typically near a singularity). Its boxes are cut
    from the search, and the search is then incomplete."""

    regions: list[Interval]
    x: np.ndarray


@dataclass
class SearchOutcome:
    found: list[Found]
    unresolved: list[Interval] = field(default_factory=list)  # batches of boxes (n, 9), none empty
    boxes: int = 0
    timed_out: bool = False
    ambiguous: int = 0  # certified boxes that could not be told apart from a known solution
    unproved: list[Unproved] = field(default_factory=list)
    unlisted: int = 0  # unresolved boxes counted but not listed (the compiled search keeps a bounded list)

    @property
    def n_unresolved(self) -> int:
        return sum(len(b.lo) for b in self.unresolved) + self.unlisted

    @property
    def complete(self) -> bool:
        return not self.unresolved and not self.timed_out and self.ambiguous == 0 and not self.unproved


def register(form: Formulation, rhs: Interval, found: list[Found], f: Found) -> str:
    """Add ``f`` unless it is a solution already known. Returns "new",
    "known" or "ambiguous" (overlapping existence boxes of two solutions not
    proved equal)."""
    for g in found:
        for reg in g.regions:
            if f.existence.subset(reg).all():
                return "known"
        for reg in f.regions:
            if g.existence.subset(reg).all():
                return "known"
    for g in found:
        if not f.existence.intersect(g.existence).is_empty().any():
            return "ambiguous"
    found.append(f)
    return "new"


def found_from_analysis(a) -> Found | None:
    """A :class:`Found` from an :class:`~gough_dk_ros.existence.Analysis`."""
    if a.existence is None or a.uniqueness_proof is None:
        return None
    r = a.uniqueness_radius
    cube = Interval._raw(rd.up(a.x - r), rd.down(a.x + r))  # inside the proved cube
    if not a.existence.subset(cube).all():
        # The existence box is not known to lie in the uniqueness cube.
        return Found(a.existence, [], a.existence_proof, a.uniqueness_proof, a.x)
    return Found(a.existence, [cube], a.existence_proof, a.uniqueness_proof, a.x)


def _certify_box(form: Formulation, rhs: Interval, box: Interval, kbox: Interval) -> Found:
    """``kbox = K(box)`` lies inside ``box``: one solution in ``box``.
    Tighten its enclosure and try to inflate its uniqueness region."""
    e = tighten(form, rhs, kbox, steps=3)
    x, ok = newton(form, rhs.mid(), e.mid(), max_iter=4)
    if not (ok and e.contains(x).all()):
        x = e.mid()
    a = analyse(form, rhs, x)
    regions = [box]
    u_proof = Proof.KRAWCZYK
    if a.existence is not None and a.uniqueness_radius > 0:
        r = a.uniqueness_radius
        cube = Interval._raw(rd.up(x - r), rd.down(x + r))
        if e.subset(cube).all():
            regions.append(cube)
            if float(r) * 2 > float(np.min(box.hi - box.lo)):
                u_proof = a.uniqueness_proof
            ee = e.intersect(a.existence)
            if not ee.is_empty().any():
                e = ee
    return Found(e, regions, Proof.KRAWCZYK, u_proof, x)


def _cut(found: list, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Cut, in place, the boxes sticking out of a uniqueness region along a
    single axis to the part outside, and return the mask of the boxes not
    inside a region (Merlet §3.3)."""
    keep = np.ones(len(lo), bool)
    for f in found:
        for reg in f.regions:
            inside = (lo >= reg.lo) & (hi <= reg.hi)  # (N, 9) per-axis coverage
            n_in = inside.sum(axis=1)
            keep &= n_in < 9
            one = (n_in == 8) & keep
            if one.any():
                rows = np.flatnonzero(one)
                ax = np.argmin(inside[rows], axis=1)
                blo, bhi = lo[rows, ax], hi[rows, ax]
                rlo, rhi = reg.lo[ax], reg.hi[ax]
                up_cut = (blo >= rlo) & (blo <= rhi) & (bhi > rhi)
                dn_cut = (bhi <= rhi) & (bhi >= rlo) & (blo < rlo)
                lo[rows[up_cut], ax[up_cut]] = rhi[up_cut]
                hi[rows[dn_cut], ax[dn_cut]] = rlo[dn_cut]
    return keep


def _carve(found: list, lo: np.ndarray, hi: np.ndarray, *extra: np.ndarray):
    """Replace each box that holds a known solution's point by the slabs of
    the box outside that solution's largest uniqueness region, at most two
    an axis: along axis ``i`` the parts below and above the region, within
    the region's range on the axes before ``i``. Such a box can never be
    excluded, and bisection would otherwise split it about nine times before
    :func:`_cut` removes it; the part inside the region holds no other
    solution (Merlet §3.3). Returns ``(n, lo, hi, *extra)``: the ``n``
    boxes not carved, then the slabs, with the rows of ``extra`` (per-box
    data) repeated for the slabs."""
    hit = np.zeros(len(lo), bool)
    slabs, rows = [], []
    for f in found:
        reg = max(f.regions, key=lambda r: float(np.min(r.hi - r.lo)))
        if not ((reg.lo <= f.x) & (f.x <= reg.hi)).all():
            continue
        inside = ((lo <= f.x) & (f.x <= hi)).all(axis=1) & ~hit
        for b in np.flatnonzero(inside):  # the box meets the region (at f.x) on every axis
            hit[b] = True
            blo, bhi = lo[b].copy(), hi[b].copy()
            for i in range(9):
                if blo[i] < reg.lo[i]:
                    s_hi = bhi.copy()
                    s_hi[i] = reg.lo[i]
                    slabs.append((blo.copy(), s_hi))
                if bhi[i] > reg.hi[i]:
                    s_lo = blo.copy()
                    s_lo[i] = reg.hi[i]
                    slabs.append((s_lo, bhi.copy()))
                blo[i], bhi[i] = max(blo[i], reg.lo[i]), min(bhi[i], reg.hi[i])
            rows += [b] * (len(slabs) - len(rows))
    if not hit.any():
        return (len(lo), lo, hi, *extra)
    keep = np.flatnonzero(~hit)
    rows = np.array(rows, int)
    new_lo = np.array([s[0] for s in slabs]).reshape(-1, 9)
    new_hi = np.array([s[1] for s in slabs]).reshape(-1, 9)
    return (len(keep), np.concatenate([lo[keep], new_lo]), np.concatenate([hi[keep], new_hi]),
            *(np.concatenate([e[keep], e[rows]]) for e in extra))


def _newton_probe(form, rhs, target, found, lo, hi, out, iters: int = 6, deadline: float = np.inf) -> None:
    """Batched Newton from the box midpoints; each converged point that lies
    in its box and in no known uniqueness region goes to the existence tests
    (:func:`~gough_dk_ros.existence.analyse`) and, when certified, joins
    ``found``. No point is analysed after ``deadline`` (the search then
    stops as timed out, so nothing is missed)."""
    ext = native.extension()
    if ext is not None:
        x, conv = _probe_compiled(ext, form, target, lo, hi, iters, deadline)
    else:
        x, conv = _probe_numpy(form, target, lo, hi, iters)
    pad = hi - lo
    conv &= ((x >= lo - pad) & (x <= hi + pad)).all(axis=1)
    pts = x[conv]
    if not len(pts):
        return
    pts = np.unique(np.round(pts, 9), axis=0)
    for p in pts:
        if time.perf_counter() > deadline:
            return
        if any(((p >= r.lo) & (p <= r.hi)).all() for f in found + out.unproved for r in f.regions):
            continue
        xp, ok = newton(form, target, p, max_iter=4)
        if not ok:
            continue
        a = analyse(form, rhs, xp)
        f = found_from_analysis(a)
        if f is not None and f.regions:
            if register(form, rhs, found, f) == "ambiguous":
                out.ambiguous += 1
        elif a.existence is None and a.uniqueness_radius > 0:
            # The solution set spreads over about |C| rad(rhs) (linearised);
            # cut a cube a few times that wide, so the search does not split
            # the unprovable region into ever smaller boxes. Nothing is
            # claimed about the cut boxes: the outcome is incomplete.
            # Under uncertain geometry the spread is that of F(xp) over the
            # anchor boxes too, and the cube is kept that tight (inside the
            # regular cube), so that a continuation proof can use it.
            try:
                f_rad = form.g_enclosure(Interval._raw(xp, xp, True)).rad() + 0.5 * (rhs.hi - rhs.lo)
                spread = float(np.max(np.abs(np.linalg.inv(form.jacobian(xp))) @ f_rad))
            except np.linalg.LinAlgError:
                spread = 0.0
            r = max(a.uniqueness_radius, 4.0 * spread)
            if form.uncertain_geometry and 0.0 < _REGION_CUBE * spread < a.uniqueness_radius:
                r = _REGION_CUBE * spread
            out.unproved.append(Unproved([Interval._raw(xp - r, xp + r)], xp))


def _probe_numpy(form, target, lo, hi, iters: int):
    """Newton from the box midpoints, ``iters`` steps: ``(x, conv)``, conv
    where every step had a finite Jacobian with ``|det| > 1e-12`` and the
    last moved no coordinate by more than 1e-10 (float estimates)."""
    with np.errstate(all="ignore"):
        x = 0.5 * lo + 0.5 * hi
        for _ in range(iters):
            jac = form.jacobian(x)
            ok = np.isfinite(jac).all(axis=(1, 2)) & (np.abs(np.linalg.det(jac)) > 1e-12)
            if not ok.any():
                return x, np.zeros(len(x), bool)
            dx = np.zeros_like(x)
            dx[ok] = np.linalg.solve(jac[ok], (form.g(x[ok]) - target)[..., None])[..., 0]
            x = np.where(ok[:, None], x - dx, np.nan)
        return x, np.isfinite(x).all(axis=1) & (np.abs(dx).max(axis=1) <= 1e-10)


def _probe_compiled(ext, form, target, lo, hi, iters: int, deadline: float = np.inf):
    """:func:`_probe_numpy` in the extension (``native/csrc/fastpath.c``,
    ``newton_probe``; Gaussian elimination where numpy calls LAPACK, so the
    points agree to the float noise of the solve). A box reached after
    ``deadline`` is not probed."""
    lo, hi = np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float)
    x, conv = np.empty_like(lo), np.empty(len(lo), np.uint8)
    left = deadline - time.perf_counter() if deadline != np.inf else np.inf
    ext.newton_probe(native.constants(form), np.ascontiguousarray(target, dtype=float), lo, hi, int(iters), x, conv,
                     float(left))
    return x, conv.astype(bool)


_REGION_CUBE = 1.5
"""Under uncertain geometry an unprovable solution region is cut as the cube
of 1.5 times its linearised spread (``|J^-1| rad F`` at the Newton point,
over the anchor and right-hand-side boxes), when that stays inside the
regular cube: tight enough for the continuation proof of
:meth:`DKSolver.certify`, wide enough to hold the region (on the default
robot at ±0.1 mm the spread, 2.8 mm, is within 10 % of the sampled one)."""


def _krawczyk_batch(form: Formulation, rhs: Interval, lo: np.ndarray, hi: np.ndarray, deadline: float = np.inf):
    """Returns contracted ``(lo, hi)`` and a mask of boxes proved to hold
    exactly one solution (with their ``K(X)``). Compiled when the extension
    is built (``native/csrc/fastpath.c``, ``krawczyk_batch``, which leaves the boxes
    it reaches after ``deadline`` as they are)."""
    ext = native.extension()
    if ext is not None:
        return _krawczyk_compiled(ext, form, rhs, lo, hi, deadline)
    return _krawczyk_numpy(form, rhs, lo, hi)


def _krawczyk_compiled(ext, form: Formulation, rhs: Interval, lo, hi, deadline: float = np.inf):
    """:func:`_krawczyk_numpy` in the extension."""
    lo, hi = np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float)
    klo, khi, unique = np.empty_like(lo), np.empty_like(hi), np.empty(len(lo), np.uint8)
    left = deadline - time.perf_counter() if deadline != np.inf else np.inf
    ext.krawczyk_batch(native.constants(form), np.ascontiguousarray(rhs.lo, dtype=float),
                       np.ascontiguousarray(rhs.hi, dtype=float), lo, hi, klo, khi, unique, float(left))
    return np.maximum(lo, klo), np.minimum(hi, khi), unique.astype(bool), Interval._raw(klo, khi)


def _krawczyk_numpy(form: Formulation, rhs: Interval, lo: np.ndarray, hi: np.ndarray):
    """:func:`_krawczyk_batch` in numpy."""
    box = Interval._raw(lo, hi)
    mid = box.mid()
    jac = form.jacobian(mid)
    c = np.zeros_like(jac)
    ok = np.isfinite(jac).all(axis=(1, 2))
    det_ok = ok & (np.abs(np.linalg.det(np.where(ok[:, None, None], jac, np.eye(9)))) > 1e-300)
    if det_ok.any():
        try:
            c[det_ok] = np.linalg.inv(jac[det_ok])
        except np.linalg.LinAlgError:
            for i in np.flatnonzero(det_ok):
                try:
                    c[i] = np.linalg.inv(jac[i])
                except np.linalg.LinAlgError:
                    c[i] = 0.0
    c = np.where(np.isfinite(c), c, 0.0)
    k = krawczyk(form, rhs, box, mid, c)
    unique = k.interior(box).all(axis=1) & det_ok
    nlo = np.maximum(lo, k.lo)
    nhi = np.minimum(hi, k.hi)
    return nlo, nhi, unique, k


_SHAVE_IN_LOOP = dict(restarts=0, min_slice_ratio=1.0 / 16, max_rounds=8, slices_on_system=True)
"""3B inside the branch-and-prune loop: one pass of coarse slices (1/16 of
the width, 8 rounds) with the loop's HC4 passes, the slices on the system's
own nine equations; bisection does the rest.
On the planar 6-6 instance, in numpy before the loop was compiled, full 3B
per box cost 16 s for 15 boxes, this 3.5 s for about 300, plain 2B 0.9 s
for about 4,800."""


def _filter(form, rhs, lo, hi, filt, consistency, passes, in_loop=False, deadline=np.inf, tol=0.0):
    if consistency == "3B":
        kw = dict(_SHAVE_IN_LOOP, passes=passes) if in_loop else {}
        return shave(form, rhs, lo, hi, filt, deadline=deadline, **kw)
    return contract(form, rhs, lo, hi, filt, passes, tol, deadline)



@dataclass
class Boxes:
    """A batch of boxes ``[lo, hi]`` (N, 9) with what the loop keeps per
    box: ``depth`` (bisections so far, for the bisection rule) and
    ``tried`` (the width at the last Newton probe)."""

    lo: np.ndarray
    hi: np.ndarray
    depth: np.ndarray
    tried: np.ndarray

    def __len__(self) -> int:
        return len(self.lo)

    def take(self, rows) -> "Boxes":
        return Boxes(self.lo[rows], self.hi[rows], self.depth[rows], self.tried[rows])

    def width(self) -> np.ndarray:
        return (self.hi - self.lo).max(axis=1)


class Ends:
    """What ends a box in :func:`prune`: the search's strategy. The point
    search (:class:`PointEnds`) and the region search
    (:class:`~gough_dk_ros.regions.RegionEnds`) fill these in."""

    krawczyk_contracts = True
    """Whether ``X ∩ K(X)`` replaces each box Krawczyk is tried on."""

    leaf_width = 0.0
    """Boxes no wider than this are leaves (:meth:`leaves`)."""

    def filter(self, b: Boxes) -> Boxes:
        """Contract the boxes (a box may come out empty)."""
        raise NotImplementedError

    def probe(self, b: Boxes) -> Boxes:
        """Look for solutions in the filtered boxes; return those still open."""
        return b

    def proved(self, lo: np.ndarray, hi: np.ndarray, k: Interval) -> None:
        """Boxes ``[lo, hi]`` that hold exactly one solution, in ``k = K(X)``."""
        raise NotImplementedError

    def leaves(self, b: Boxes) -> None:
        """Boxes no wider than :attr:`leaf_width`."""
        raise NotImplementedError

    def give_up(self, b: Boxes, stack: list[Boxes]) -> None:
        """The deadline passed (or the box limit was reached) with these
        boxes open."""
        raise NotImplementedError

    def reserve(self) -> float:
        """Seconds the strategy needs after the loop to make its result from
        what the loop found (the loop stops that much before its deadline)."""
        return 0.0


_GS_STEPS = 6  # Gauss-Seidel steps on a box after 2B (native/csrc/search.c GS_ITERS), while each
_GS_PROGRESS = 0.7  # shrinks it to at most this share of its width (GS_PROGRESS)

_ROUND_S_PER_BOX = 2e-5
"""Prior estimate of one branch-and-prune round's cost per box (s); the
search then measures it. With the time left and this estimate the batch is
cut so that a round started before the deadline ends near it."""


def _batch_size(batch: int, deadline: float, now: float, per_box: float) -> int:
    """``batch``, or fewer boxes when the time left is shorter than that
    many boxes take (at least one)."""
    if deadline == np.inf:
        return batch
    return int(min(batch, max(1, (deadline - now) / per_box)))


def prune(form: Formulation, rhs: Interval, domain: Interval, ends: Ends, s: SearchSettings, deadline: float) -> int:
    """The branch-and-prune loop of both searches (Merlet §3; Grandon,
    Daney, Papegay algorithm 4), on batches of boxes, depth first. A round
    filters its batch (``ends.filter``), drops the empty boxes, probes
    (``ends.probe``), tries Krawczyk on the boxes narrower than
    ``s.krawczyk_width`` (proofs go to ``ends.proved``), hands the boxes no
    wider than ``ends.leaf_width`` to ``ends.leaves`` and bisects the rest.
    Past ``deadline`` less ``ends.reserve()`` (checked between phases; each
    phase is sound to skip) or ``s.max_boxes`` the open boxes go to
    ``ends.give_up``. Returns the
    number of boxes processed."""
    stack = [Boxes(domain.lo[None].copy(), domain.hi[None].copy(), np.zeros(1, int), np.full(1, np.inf))]
    boxes = 0
    per_box = _ROUND_S_PER_BOX
    late = lambda: time.perf_counter() > deadline - ends.reserve()  # noqa: E731
    while stack:
        b = stack.pop()
        t_round = time.perf_counter()
        batch = _batch_size(s.batch, deadline - ends.reserve(), t_round, per_box)
        if len(b) > batch:  # split the batch, keep the rest for later
            stack.append(b.take(slice(batch, None)))
            b = b.take(slice(batch))
        if t_round > deadline - ends.reserve() or boxes >= s.max_boxes:
            ends.give_up(b, stack)
            break
        boxes += len(b)
        b = ends.filter(Boxes(b.lo.copy(), b.hi.copy(), b.depth, b.tried))
        b = b.take(~box_empty(b.lo, b.hi))
        if not len(b):
            continue
        if late():
            ends.give_up(b, stack)
            break
        b = ends.probe(b)
        if not len(b):
            continue
        if late():
            ends.give_up(b, stack)
            break
        small = b.width() <= s.krawczyk_width
        if small.any():
            idx = np.flatnonzero(small)
            klo, khi, unique, k = _krawczyk_batch(form, rhs, b.lo[idx], b.hi[idx], deadline)
            if unique.any():
                ends.proved(b.lo[idx[unique]], b.hi[idx[unique]], Interval._raw(k.lo[unique], k.hi[unique]))
            done = np.zeros(len(b), bool)
            done[idx[unique]] = True
            if ends.krawczyk_contracts:
                b.lo[idx], b.hi[idx] = klo, khi
                done |= box_empty(b.lo, b.hi)
            b = b.take(~done)
            if not len(b):
                continue
        leaf = b.width() <= ends.leaf_width
        if leaf.any():
            ends.leaves(b.take(leaf))
            b = b.take(~leaf)
            if not len(b):
                continue
        llo, lhi, rlo, rhi = bisect(form, b.lo, b.hi, b.depth, s.smear_rounds)
        stack.append(Boxes(np.concatenate([llo, rlo]), np.concatenate([lhi, rhi]),
                           np.concatenate([b.depth + 1, b.depth + 1]), np.concatenate([b.tried, b.tried])))
        # the measured cost per box of this round (the round's fixed cost included)
        per_box = max(_ROUND_S_PER_BOX, (time.perf_counter() - t_round) / max(1, len(llo)))
    return boxes


class PointEnds(Ends):
    """:func:`branch_and_prune`'s strategy: known solutions cut and carve
    the boxes, Newton probes find the solutions, a Krawczyk proof certifies
    one (:func:`register`), and a box narrower than the settings' minimum
    width is left unresolved."""

    def __init__(self, form, rhs, found, filt, s: SearchSettings, deadline):
        self.form, self.rhs, self.filt, self.s, self.deadline = form, rhs, filt, s, deadline
        self.out = SearchOutcome(list(found or []))
        self.target = rhs.mid()
        leg_rad = float(np.max(rd.sqrt_up(rhs.hi[:6]) - np.sqrt(np.maximum(rhs.lo[:6], 0.0)))) / 2
        self.leaf_width = max(s.min_width, s.min_width_error_ratio * leg_rad)

    def _known(self) -> list:
        return self.out.found + self.out.unproved

    def filter(self, b: Boxes) -> Boxes:
        """The cuts by the known regions, :meth:`contract`, the cuts again
        (a box may have shrunk into a region), the small boxes around a
        known point that Krawczyk proves (:meth:`_proved_known`), then the
        carving, whose slabs are contracted in their turn. Contracting
        before carving lets interval Newton shrink a box onto its solution
        instead of carving it into slabs."""
        if self._known():
            b = b.take(_cut(self._known(), b.lo, b.hi))
        b = self.contract(b)
        if self._known() and len(b):
            b = b.take(_cut(self._known(), b.lo, b.hi))
            b = b.take(~self._proved_known(b))
            n_kept, lo, hi, depth, tried = _carve(self._known(), b.lo, b.hi, b.depth, b.tried)
            b = Boxes(lo, hi, depth, tried)
            if n_kept < len(b):
                slabs = self.contract(b.take(slice(n_kept, None)))
                b = b.take(slice(n_kept))
                b = Boxes(*(np.concatenate([x, y]) for x, y in zip((b.lo, b.hi, b.depth, b.tried),
                                                                      (slabs.lo, slabs.hi, slabs.depth, slabs.tried))))
        return b

    def contract(self, b: Boxes) -> Boxes:
        """2B, with interval Newton (:func:`~gough_dk_ros.existence.gauss_seidel`)
        on the boxes no wider than ``gauss_seidel_width``: once before 2B,
        then again while each step shrinks a box to at most
        ``_GS_PROGRESS`` of its width (at most ``_GS_STEPS``). The empty
        boxes are dropped."""
        s = self.s
        gs = s.gauss_seidel_width
        b = self._newton(b, b.width() <= gs)
        lo, hi = b.lo.copy(), b.hi.copy()
        wide = (b.width() > s.shave_width) if s.consistency == "3B" else np.zeros(len(b), bool)
        for rows, consistency in ((wide, "3B"), (~wide, "2B")):
            if rows.any():
                lo[rows], hi[rows] = _filter(self.form, self.rhs, b.lo[rows], b.hi[rows], self.filt, consistency,
                                             s.hc4_passes, in_loop=True, deadline=self.deadline, tol=s.hc4_tol)
        b = Boxes(lo, hi, b.depth, b.tried)
        b = b.take(~box_empty(b.lo, b.hi))
        w = b.width()
        on = w <= gs
        for _ in range(_GS_STEPS):
            if not on.any():
                break
            b = self._newton(b, on, keep=True)
            w2 = b.width()
            on &= ~box_empty(b.lo, b.hi) & (w2 <= _GS_PROGRESS * w)
            w = np.where(on, w2, w)
        return b.take(~box_empty(b.lo, b.hi))

    def _newton(self, b: Boxes, rows: np.ndarray, keep: bool = False) -> Boxes:
        """One Gauss-Seidel step on the boxes ``rows``; the empty ones are
        dropped (or, with ``keep``, left empty)."""
        if rows.any():
            b.lo[rows], b.hi[rows] = gauss_seidel(self.form, self.rhs, b.lo[rows], b.hi[rows])
        return b if keep else b.take(~box_empty(b.lo, b.hi))

    def _proved_known(self, b: Boxes) -> np.ndarray:
        """The mask of the boxes no wider than ``krawczyk_width`` that hold
        a found solution's point and in which Krawczyk proves exactly one
        solution: that one is the known solution (it is registered, and
        found known), so nothing else is in the box."""
        done = np.zeros(len(b), bool)
        xs = [f.x for f in self.out.found]
        if not xs or not len(b):
            return done
        holds = np.zeros(len(b), bool)
        for x in xs:
            holds |= ((b.lo <= x) & (x <= b.hi)).all(axis=1)
        idx = np.flatnonzero(holds & (b.width() <= self.s.krawczyk_width))
        if len(idx):
            _, _, unique, k = _krawczyk_batch(self.form, self.rhs, b.lo[idx], b.hi[idx], self.deadline)
            if unique.any():
                self.proved(b.lo[idx[unique]], b.hi[idx[unique]], Interval._raw(k.lo[unique], k.hi[unique]))
                done[idx[unique]] = True
        return done

    def probe(self, b: Boxes) -> Boxes:
        s, out = self.s, self.out
        width = b.width()
        probe = (width <= s.newton_width) & (width * s.newton_ratio <= b.tried)
        if not probe.any():
            return b
        n_before = len(self._known())
        _newton_probe(self.form, self.rhs, self.target, out.found, b.lo[probe], b.hi[probe], out,
                      deadline=self.deadline)
        b.tried[probe] = width[probe]
        known = self._known()
        if len(known) > n_before:
            b = b.take(_cut(known, b.lo, b.hi))
        return b

    def proved(self, lo, hi, k: Interval) -> None:
        for j in range(len(lo)):
            f = _certify_box(self.form, self.rhs, Interval._raw(lo[j], hi[j]), Interval._raw(k.lo[j], k.hi[j]))
            if register(self.form, self.rhs, self.out.found, f) == "ambiguous":
                self.out.ambiguous += 1

    def leaves(self, b: Boxes) -> None:
        if len(b):  # one batch, not one object a box: a timeout may leave thousands
            self.out.unresolved.append(Interval._raw(b.lo, b.hi))

    def give_up(self, b: Boxes, stack: list[Boxes]) -> None:
        self.out.timed_out = True
        for x in [b, *stack]:
            self.leaves(x)


def branch_and_prune(
    form: Formulation,
    rhs: Interval,
    domain: Interval,
    *,
    found: list[Found] | None = None,
    filt: LinearFilter | None = None,
    settings: SearchSettings = SearchSettings(),
    deadline: float = np.inf,
) -> SearchOutcome:
    """Find and certify every solution of the system in ``domain`` (9,).

    ``found`` may hold solutions certified beforehand (their regions cut
    the search). ``deadline`` is a ``time.perf_counter()`` value; when it
    passes, the remaining boxes are unresolved and ``timed_out`` is set.
    """
    ext = native.extension()
    if ext is not None:
        return _branch_and_prune_compiled(ext, form, rhs, domain, found, filt, settings, deadline)
    ends = PointEnds(form, rhs, found, filt, settings, deadline)
    with np.errstate(all="ignore"):  # inf bounds are handled explicitly
        ends.out.boxes = prune(form, rhs, domain, ends, settings, deadline)
    return ends.out


# The compiled point search (native/csrc/search.h): its buffers, and its known rows.
_STACK_BOXES = 1 << 18  # the open batches (pages are touched only as the stack grows)
_STACK_BATCHES = 1 << 14
_KNOWN_ROWS = 256  # found solutions and unprovable cubes (a Gough platform has at most 40 real solutions)
_LISTED_UNRESOLVED = 4096  # unresolved boxes listed (all are counted)
_KNOWN_WIDTH = 67  # SEARCH_KNOWN: kind, existence (18), n_regions, 2 regions (36), x (9), 2 proofs
_PROOF_CODE = {Proof.KANTOROVICH: 1.0, Proof.KRAWCZYK: 2.0, Proof.INFLATION: 3.0}
_CODE_PROOF = {v: k for k, v in _PROOF_CODE.items()}


def _known_row(row: np.ndarray, f: "Found | Unproved") -> None:
    row[:] = 0.0
    if isinstance(f, Found):
        row[1:10], row[10:19] = f.existence.lo, f.existence.hi
        row[65], row[66] = _PROOF_CODE[f.existence_proof], _PROOF_CODE[f.uniqueness_proof]
    else:
        row[0] = 1.0
    regions = f.regions[:2]  # every Found of the searches has at most two
    row[19] = len(regions)
    for r, reg in enumerate(regions):
        row[20 + 18 * r: 29 + 18 * r], row[29 + 18 * r: 38 + 18 * r] = reg.lo, reg.hi
    row[56:65] = f.x


def _known_of(row: np.ndarray) -> "Found | Unproved":
    regions = [Interval._raw(row[20 + 18 * r: 29 + 18 * r].copy(), row[29 + 18 * r: 38 + 18 * r].copy())
               for r in range(int(row[19]))]
    x = row[56:65].copy()
    if row[0] != 0.0:
        return Unproved(regions, x)
    return Found(Interval._raw(row[1:10].copy(), row[10:19].copy()), regions, _CODE_PROOF[row[65]], _CODE_PROOF[row[66]], x)


class _Buffers(threading.local):
    """The compiled search's work buffers, per thread and batch size, made
    once (a search at controller rate would otherwise spend a third of its
    time allocating them)."""

    def get(self, batch: int) -> tuple:
        got = self.__dict__.get(batch)
        if got is None:
            work = np.empty((19 * batch, 20))  # a batch and the carving's slabs (at most 18 a box)
            got = self.__dict__.setdefault(batch, (
                np.empty((_STACK_BOXES, 20)), np.empty(_STACK_BATCHES), work, np.empty((2 * len(work), 20)),
                np.empty((_LISTED_UNRESOLVED, 18)), np.zeros(6)))
        return got


_BUFFERS = _Buffers()
_EMPTY = (np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((6, 3)), np.zeros((6, 3)))  # no shared-point pairs
_NO_FILTERS = (np.zeros((0, 9)), np.zeros(0))


def _compiled_tables(form) -> tuple:
    """What the compiled search reads of a formulation, once per formulation:
    the kernel constants, the HC4 system and the shared-point table (whose
    right-hand sides come with each search)."""
    t = form.__dict__.get("_search_tables")
    if t is None:
        coef, alo, ahi, unit = _hc4_system(form)
        t = form.__dict__.setdefault("_search_tables", (native.constants(form), coef, alo, ahi, float(unit)))
    return t


def _branch_and_prune_compiled(ext, form, rhs, domain, found, filt, s: SearchSettings, deadline) -> SearchOutcome:
    """:func:`branch_and_prune` in one call of the extension
    (``native/csrc/search.c``, ``point_search``): the same steps as
    :func:`prune` with :class:`PointEnds`, box by box, in the same order.
    The verdicts, the solutions and the box counts are the numpy loop's
    (but for float noise in the probes' points), for 2B and 3B."""
    f = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    consts, coef, alo, ahi, unit = _compiled_tables(form)
    r_all = form.hc4_rhs(rhs)
    if form.shared_pairs:
        rows = form.shared_rows(rhs)
        idx, s_alo, s_ahi = shared_table(form, rows)
        s_rlo, s_rhi = f(rows[3].lo), f(rows[3].hi)
    else:
        idx, s_rlo, s_rhi, s_alo, s_ahi = _EMPTY
    fa, fb = (f(filt.a), f(filt.b_prune)) if filt is not None and filt.size else _NO_FILTERS
    pre = list(found or [])
    known = np.zeros((max(_KNOWN_ROWS, 2 * len(pre)), _KNOWN_WIDTH))
    for i, g in enumerate(pre):
        _known_row(known[i], g)
    leg_rad = float(np.max(rd.sqrt_up(rhs.hi[:6]) - np.sqrt(np.maximum(rhs.lo[:6], 0.0)))) / 2
    left = deadline - time.perf_counter() if deadline != np.inf else 1e300
    settings = np.array([s.hc4_passes, s.hc4_tol, s.krawczyk_width, s.newton_width, s.newton_ratio,
                         max(s.min_width, s.min_width_error_ratio * leg_rad), s.smear_rounds, s.max_boxes,
                         float(form.uncertain_geometry), max(left, 0.0), unit, len(pre), s.batch,
                         s.gauss_seidel_width, float(s.consistency == "3B"), s.shave_width])
    stack, batch_sizes, work, children, unresolved, result = _BUFFERS.get(int(s.batch))
    ext.point_search(consts, coef, alo, ahi, f(r_all.lo), f(r_all.hi), idx, s_rlo, s_rhi, s_alo, s_ahi,
                     fa, fb, f(rhs.lo), f(rhs.hi), f(rhs.mid()), f(domain.lo), f(domain.hi), settings, stack,
                     batch_sizes, work, children, known, unresolved, result)
    boxes, n_unres, timed_out, ambiguous, n_known = (int(v) for v in result[:5])
    out = SearchOutcome([], boxes=boxes, timed_out=bool(timed_out), ambiguous=ambiguous)
    for i in range(n_known):
        k = _known_of(known[i])
        (out.found if isinstance(k, Found) else out.unproved).append(k)
    listed = min(n_unres, _LISTED_UNRESOLVED)
    if listed:
        out.unresolved.append(Interval._raw(unresolved[:listed, :9].copy(), unresolved[:listed, 9:].copy()))
    out.unlisted = n_unres - listed
    return out
