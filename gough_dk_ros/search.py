"""Branch-and-prune over batches of boxes (Merlet §3, §4.2).

Each round takes a batch of boxes and applies, vectorised:

1. cutting by the uniqueness regions of the solutions already certified
   (Merlet §3.3): a box inside one is dropped, a box that sticks out of one
   along a single axis is cut to the part outside, and a box that holds the
   solution's point is carved into the slabs outside the region;
2. HC4 (2B) contraction and the linear filters; an empty box holds no
   solution;
3. the Krawczyk operator on boxes narrower than ``krawczyk_width``:
   ``X ∩ K(X)`` empty excludes the box (interval Newton exclusion),
   ``K(X)`` inside ``X`` proves exactly one solution in ``X``, which is then
   polished and certified (existence box, inflated uniqueness cube);
4. bisection of the rest (:mod:`gough_dk_ros.bisection`); a box narrower
   than ``min_width`` is left unresolved, and so the search is incomplete.

Between 2 and 3, boxes narrower than ``newton_width`` run batched Newton
probes, whose converged points go to the existence tests. HC4, Krawczyk,
the probes and the bisection choice run compiled when the extension is
built (:mod:`~gough_dk_ros.native`); the functions here are their numpy
references.

A box without a certificate is never reported as a solution.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from . import native
from . import rounding as rd
from .bisection import bisect
from .contractors import LinearFilter, box_empty, contract, shave
from .existence import analyse, krawczyk, newton, tighten
from .formulation import Formulation
from .hulls import hull_groups
from .interval import Interval
from .results import Certificate, Proof

__all__ = [
    "SearchSettings", "Found", "SearchOutcome", "branch_and_prune", "Region", "RegionOutcome", "solution_regions",
    "continuation_proof", "tighten_region", "check_consistency", "CONSISTENCIES", "DEFAULT_REGION_PRECISION",
]

CONSISTENCIES = ("2B", "3B")
"""The filtering levels: HC4 with the shared-point equations, or 3B on top."""

DEFAULT_REGION_PRECISION = 0.05
"""Default ``precision`` (m) of :func:`solution_regions` (and of
:meth:`~gough_dk_ros.solver.DKSolver.solve_regions`): leaves of 5 cm separate
solutions farther apart than that; closer ones merge into one region that is
then not PROVED (never silently). Grandon et al. used 10 mm on a robot twice
as large; at 10 mm the example needs several times more boxes for the same
hulls (splitting "does not enhance the sharpness", §5)."""


def check_consistency(value, error: type[Exception] = ValueError) -> str:
    """``value`` if it is one of :data:`CONSISTENCIES`, else raise ``error``."""
    if value not in CONSISTENCIES:
        raise error(f"consistency must be '2B' or '3B', got {value!r}")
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
    hc4_passes, hc4_tol: at most 8 passes for point problems
        (:func:`branch_and_prune`), a box stopping once no width shrank by
        3 % in a pass. Compiled, a pass costs about 6 µs a box, and the
        planar 6-6 ``solve_all`` takes 2,055 boxes against 4,837 with 2
        passes, in less time (with numpy a pass cost 50 µs and 2 paid
        best). :func:`solution_regions` keeps 2 (``_REGION_HC4_PASSES``).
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
        (:func:`~gough_dk_ros.contractors.shave`, coarse inside the loop,
        see ``_SHAVE_IN_LOOP``). Default 2B: for point problems Krawczyk and
        the Newton probes do the work, and 3B makes the planar 6-6
        ``solve_all`` 4 times slower for 16 times fewer boxes; 3B pays on
        the hulls of wide solution regions (Grandon et al. Table 2).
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
    hc4_passes: int = 8
    hc4_tol: float = 0.03
    krawczyk_width: float = 0.02
    min_width: float = 1e-9
    min_width_error_ratio: float = 0.1
    smear_rounds: int = 4
    newton_width: float = 0.1
    newton_ratio: float = 8.0
    consistency: str = "2B"

    def __post_init__(self):
        check_consistency(self.consistency)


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
    unresolved: list[Interval] = field(default_factory=list)
    boxes: int = 0
    timed_out: bool = False
    ambiguous: int = 0  # certified boxes that could not be told apart from a known solution
    unproved: list[Unproved] = field(default_factory=list)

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
    solution (Merlet §3.3). Returns ``(lo, hi, *extra)``, the rows of
    ``extra`` (per-box data) repeated for the slabs."""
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
        return (lo, hi, *extra)
    keep = np.flatnonzero(~hit)
    rows = np.array(rows, int)
    new_lo = np.array([s[0] for s in slabs]).reshape(-1, 9)
    new_hi = np.array([s[1] for s in slabs]).reshape(-1, 9)
    return (np.concatenate([lo[keep], new_lo]), np.concatenate([hi[keep], new_hi]),
            *(np.concatenate([e[keep], e[rows]]) for e in extra))


def _newton_probe(form, rhs, target, found, lo, hi, out, iters: int = 6, deadline: float = np.inf) -> None:
    """Batched Newton from the box midpoints; each converged point that lies
    in its box and in no known uniqueness region goes to the existence tests
    (:func:`~gough_dk_ros.existence.analyse`) and, when certified, joins
    ``found``. No point is analysed after ``deadline`` (the search then
    stops as timed out, so nothing is missed)."""
    ext = native.extension()
    x, conv = _probe_compiled(ext, form, target, lo, hi, iters) if ext is not None else _probe_numpy(form, target, lo, hi, iters)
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


def _probe_compiled(ext, form, target, lo, hi, iters: int):
    """:func:`_probe_numpy` in the extension (``csrc/fastpath.c``,
    ``newton_probe``; Gaussian elimination where numpy calls LAPACK, so the
    points agree to the float noise of the solve)."""
    lo, hi = np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float)
    x, conv = np.empty_like(lo), np.empty(len(lo), np.uint8)
    ext.newton_probe(native.constants(form), np.ascontiguousarray(target, dtype=float), lo, hi, int(iters), x, conv)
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
    is built (``csrc/fastpath.c``, ``krawczyk_batch``, which leaves the boxes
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
    with np.errstate(all="ignore"):  # inf bounds are handled explicitly
        return _branch_and_prune(form, rhs, domain, found, filt, settings, deadline)


def _give_up(out: SearchOutcome, lo, hi, stack_lo, stack_hi) -> None:
    """The deadline passed: every box not yet resolved is unresolved."""
    out.timed_out = True
    out.unresolved.extend(Interval._raw(l_, h_) for l_, h_ in zip(lo, hi))
    for l2, h2 in zip(stack_lo, stack_hi):
        out.unresolved.extend(Interval._raw(l_, h_) for l_, h_ in zip(l2, h2))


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


def _branch_and_prune(form, rhs, domain, found, filt, settings, deadline) -> SearchOutcome:
    found = list(found or [])
    out = SearchOutcome(found)
    lo = domain.lo[None].copy()
    hi = domain.hi[None].copy()
    depth = np.zeros(1, int)
    tried = np.full(1, np.inf)  # width at the last Newton attempt
    stack_lo, stack_hi, stack_d, stack_t = [lo], [hi], [depth], [tried]
    s = settings
    target = rhs.mid()
    leg_rad = float(np.max(rd.sqrt_up(rhs.hi[:6]) - np.sqrt(np.maximum(rhs.lo[:6], 0.0)))) / 2
    min_width = max(s.min_width, s.min_width_error_ratio * leg_rad)
    per_box = _ROUND_S_PER_BOX
    late = lambda: time.perf_counter() > deadline  # noqa: E731
    while stack_lo:
        lo, hi, depth, tried = stack_lo.pop(), stack_hi.pop(), stack_d.pop(), stack_t.pop()
        t_round = time.perf_counter()
        batch = _batch_size(s.batch, deadline, t_round, per_box)
        if len(lo) > batch:  # split the batch, keep the rest for later
            stack_lo.append(lo[batch:])
            stack_hi.append(hi[batch:])
            stack_d.append(depth[batch:])
            stack_t.append(tried[batch:])
            lo, hi, depth, tried = lo[:batch], hi[:batch], depth[:batch], tried[:batch]
        if t_round > deadline or out.boxes >= s.max_boxes:
            _give_up(out, lo, hi, stack_lo, stack_hi)
            break
        out.boxes += len(lo)
        lo, hi = lo.copy(), hi.copy()
        if found or out.unproved:
            keep = _cut(found + out.unproved, lo, hi)
            lo, hi, depth, tried = lo[keep], hi[keep], depth[keep], tried[keep]
            lo, hi, depth, tried = _carve(found + out.unproved, lo, hi, depth, tried)
        lo, hi = _filter(form, rhs, lo, hi, filt, s.consistency, s.hc4_passes, in_loop=True, deadline=deadline, tol=s.hc4_tol)
        keep = ~box_empty(lo, hi)
        lo, hi, depth, tried = lo[keep], hi[keep], depth[keep], tried[keep]
        if not len(lo):
            continue
        if late():  # each phase below is sound to skip: the boxes are then unresolved
            _give_up(out, lo, hi, stack_lo, stack_hi)
            break
        width = (hi - lo).max(axis=1)
        probe = (width <= s.newton_width) & (width * s.newton_ratio <= tried)
        if probe.any():
            n_before = len(found) + len(out.unproved)
            _newton_probe(form, rhs, target, found, lo[probe], hi[probe], out, deadline=deadline)
            tried[probe] = width[probe]
            if len(found) + len(out.unproved) > n_before:
                keep = _cut(found + out.unproved, lo, hi)
                lo, hi, depth, tried, width = lo[keep], hi[keep], depth[keep], tried[keep], width[keep]
                if not len(lo):
                    continue
            if late():
                _give_up(out, lo, hi, stack_lo, stack_hi)
                break
        small = width <= s.krawczyk_width
        if small.any():
            klo, khi, unique, kb = _krawczyk_batch(form, rhs, lo[small], hi[small], deadline)
            idx = np.flatnonzero(small)
            for j in np.flatnonzero(unique):
                b = Interval._raw(lo[idx[j]], hi[idx[j]])
                f = _certify_box(form, rhs, b, kb[j])
                status = register(form, rhs, found, f)
                if status == "ambiguous":
                    out.ambiguous += 1
            done = np.zeros(len(lo), bool)
            done[idx[unique]] = True
            lo[idx], hi[idx] = klo, khi
            done |= box_empty(lo, hi)
            lo, hi, depth, tried = lo[~done], hi[~done], depth[~done], tried[~done]
            if not len(lo):
                continue
        width = (hi - lo).max(axis=1)
        tiny = width <= min_width
        if tiny.any():
            out.unresolved.extend(Interval._raw(l_, h_) for l_, h_ in zip(lo[tiny], hi[tiny]))
            lo, hi, depth, tried = lo[~tiny], hi[~tiny], depth[~tiny], tried[~tiny]
            if not len(lo):
                continue
        llo, lhi, rlo, rhi = bisect(form, lo, hi, depth, s.smear_rounds)
        stack_lo.append(np.concatenate([llo, rlo]))
        stack_hi.append(np.concatenate([lhi, rhi]))
        stack_d.append(np.concatenate([depth + 1, depth + 1]))
        stack_t.append(np.concatenate([tried, tried]))
        # the measured cost per box of this round (the round's fixed cost included)
        per_box = max(_ROUND_S_PER_BOX, (time.perf_counter() - t_round) / max(1, len(llo)))
    out.found = found
    return out



# --------------------------------------------------------------------------- #
# Solution regions under uncertain geometry
# --------------------------------------------------------------------------- #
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


_SHAVE_IN_LOOP = dict(restarts=0, min_slice_ratio=1.0 / 16, max_rounds=8)
"""3B inside the branch-and-prune loop: one pass of coarse slices (1/16 of
the width, 8 rounds) with the loop's HC4 passes; bisection does the rest.
On the planar 6-6 instance full 3B per box costs 16 s for 15 boxes, this
3.5 s for about 300, plain 2B 0.9 s for about 4,800."""


_REGION_HC4_PASSES = 2
"""HC4 passes in :func:`solution_regions`' loop. Its leaves only make the
hulls, which then get 3B; on Grandon et al.'s example the leaves of 4
passes give a selected hull 1.2 % wider than Table 2's 3B row in y3, those
of 2 passes 1.0 %."""


def _filter(form, rhs, lo, hi, filt, consistency, passes, in_loop=False, deadline=np.inf, tol=0.0):
    if consistency == "3B":
        kw = dict(_SHAVE_IN_LOOP, passes=passes) if in_loop else {}
        return shave(form, rhs, lo, hi, filt, deadline=deadline, **kw)
    return contract(form, rhs, lo, hi, filt, passes, tol, deadline)


def _solution_regions(form, rhs, domain, filt, precision, consistency, s, deadline) -> RegionOutcome:
    out = RegionOutcome([])
    stack_lo, stack_hi, stack_d = [domain.lo[None].copy()], [domain.hi[None].copy()], [np.zeros(1, int)]
    leaf_lo, leaf_hi = [], []
    rest_lo, rest_hi = [], []  # boxes left unexplored by a timeout
    per_box = _ROUND_S_PER_BOX
    while stack_lo:
        lo, hi, depth = stack_lo.pop(), stack_hi.pop(), stack_d.pop()
        t_round = time.perf_counter()
        batch = _batch_size(s.batch, deadline, t_round, per_box)
        if len(lo) > batch:
            stack_lo.append(lo[batch:])
            stack_hi.append(hi[batch:])
            stack_d.append(depth[batch:])
            lo, hi, depth = lo[:batch], hi[:batch], depth[:batch]
        if t_round > deadline or out.boxes >= s.max_boxes:
            out.timed_out = True
            rest_lo, rest_hi = [lo] + stack_lo, [hi] + stack_hi
            break
        out.boxes += len(lo)
        lo, hi = contract(form, rhs, lo, hi, filt, _REGION_HC4_PASSES, deadline=deadline)
        keep = ~box_empty(lo, hi)
        lo, hi, depth = lo[keep], hi[keep], depth[keep]
        if not len(lo):
            continue
        width = (hi - lo).max(axis=1)
        small = width <= s.krawczyk_width
        if small.any():
            idx = np.flatnonzero(small)
            klo, khi, ok, _ = _krawczyk_batch(form, rhs, lo[idx], hi[idx], deadline)
            for j in np.flatnonzero(ok):
                b = Interval._raw(lo[idx[j]], hi[idx[j]])
                out.regions.append(Region(b, Interval._raw(klo[j], khi[j]), 1, Proof.KRAWCZYK))
            done = np.zeros(len(lo), bool)
            done[idx[ok]] = True
            lo, hi, depth, width = lo[~done], hi[~done], depth[~done], width[~done]
        leaf = width <= precision
        if leaf.any():
            leaf_lo.append(lo[leaf])
            leaf_hi.append(hi[leaf])
            lo, hi, depth = lo[~leaf], hi[~leaf], depth[~leaf]
        if not len(lo):
            continue
        llo, lhi, rlo, rhi = bisect(form, lo, hi, depth, s.smear_rounds)
        stack_lo.append(np.concatenate([llo, rlo]))
        stack_hi.append(np.concatenate([lhi, rhi]))
        stack_d.append(np.concatenate([depth + 1, depth + 1]))
        per_box = max(_ROUND_S_PER_BOX, (time.perf_counter() - t_round) / max(1, len(llo)))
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
    if not np.isfinite(m).all():
        return False
    w, vecs = np.linalg.eig(m)
    v = np.abs(np.real(vecs[:, int(np.argmax(np.abs(w)))])) + 1e-3  # Perron vector estimate, kept > 0
    v = v / v.max()
    mv = rd.upper_bound(rd.mul_up(m, v[None, :]), axis=-1)
    return bool((mv < v).all())


_EYE9 = np.eye(9)


def tighten_region(form: Formulation, rhs: Interval, box: Interval, deadline: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """A tighter enclosure of the solutions in ``box`` (one (9,) box; every
    member's solution in it, as after :func:`continuation_proof`): 2B to its
    fixed point, then Krawczyk steps ``X := X ∩ K(X)`` (parametric over the
    anchor and right-hand-side boxes: every solution in ``X`` lies in
    ``K(X)`` for any matrix C, Neumaier 1990 Thm. 5.1.7) while they shrink
    a width by 1 %, then coarse 3B (:data:`_SHAVE_IN_LOOP`). Every step
    keeps every solution, so a step cut short by ``deadline`` only leaves
    the box wider. Returns ``(lo, hi)`` (1, 9), empty only if ``box`` holds
    no solution.

    On the default robot at ±0.1 mm this takes about 4 ms and narrows the
    z-coordinates of the continuation cube 2.5-fold (to 1.35 times the
    model's linearised inner hull); x and y stay at about 1.5 times, where
    2B, Krawczyk and 3B on one box all stall (49,000 boxes of 1 mm still
    leave 1.45 times)."""
    lo, hi = contract(form, rhs, box.lo[None], box.hi[None], None, 20, 1e-3, deadline)
    for _ in range(_TIGHTEN_KRAWCZYK_STEPS):
        if box_empty(lo, hi).any() or time.perf_counter() > deadline:
            return lo, hi
        w = hi - lo
        lo, hi, _, _ = _krawczyk_batch(form, rhs, lo, hi, deadline)
        if not ((w - (hi - lo)) > 0.01 * w).any():
            break
    if box_empty(lo, hi).any():
        return lo, hi
    return shave(form, rhs, lo, hi, None, deadline=deadline, passes=8, **_SHAVE_IN_LOOP)


_TIGHTEN_KRAWCZYK_STEPS = 8
"""At most 8 Krawczyk steps in :func:`tighten_region` (on the ±0.1 mm region
they stop gaining 1 % after 4)."""


def continuation_proof(form: Formulation, rhs: Interval, box: Interval) -> bool:
    """Conditions 2 and 3 of :func:`_prove_by_continuation` on ``box``: the
    Jacobian is regular on it for every member of the family, and the
    member at the midpoints (anchors and ``rhs``) has a certified solution
    in it. The caller supplies condition 1 (no solution of any member can
    leave the box: the rest of a connected search domain is excluded)."""
    if not _regular(form, box):
        return False
    a = form.anchor_iv.mid()
    extra = np.zeros((len(form.hc4_coef) - len(a), 3))
    point = replace(
        form, anchor=a, anchor_iv=Interval._raw(a, a), hc4_anchor_iv=Interval._raw(np.vstack([a, extra]), np.vstack([a, extra]))
    )
    t = rhs.mid()
    x, ok = newton(point, t, box.mid())
    if not ok or not box.contains(x).all():
        return False
    an = analyse(point, Interval._raw(t, t), x)
    return an.existence is not None and bool(an.existence.subset(box).all())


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
    member has exactly one solution in the region box.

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
            g.existence, g.proof = g.box, Proof.CONTINUATION
    return True
