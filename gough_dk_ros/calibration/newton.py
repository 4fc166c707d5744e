"""The certified calibration of one leg: parametric interval Newton with a
linear-programming solution of the linear inclusion.

Daney, Papegay and Neumaier §IV. For a box ``𝐱_j`` of the seven parameters
and ``x~ = mid(𝐱_j)``, every ``x ∈ 𝐱_j`` with ``F(x, M) = 0`` for some
``M ∈ 𝐌`` satisfies ``S (x - x~) = -F(x~, M)`` with ``S`` in the slope matrix
and ``F(x~, M)`` in the residual enclosure (:mod:`.model`, eq. 6–7). With
``A0 = mid(S)`` the Krawczyk-type split ``A0 d = -F - (S - A0) d`` puts every
such ``d = x - x~`` in the polyhedron

    A0 d <= sup(r),  -A0 d <= -inf(r),   r = -F(x~, 𝐌) - (𝐒 - A0)(𝐱_j - x~)

(§IV-B), whose extreme coordinates the 14 linear programs of
:func:`~.safe_lp.box_bounds` bound rigorously. Then ``𝐱_{j+1} = 𝐱_j ∩ N``
(eq. 8), until ``‖rad 𝐱_j‖₁ - ‖rad 𝐱_{j+1}‖₁ < Δ`` (§IV-A).

No solution in the initial box is ever lost ([11] of the paper; here each
step is an enclosure), so an empty step proves that **no parameters in the
initial box fit the measurements**: inconsistent data, an initial box that
misses the truth, or a wrong model.

:func:`refine` is §V's optional refinement, boundary first: slabs of 5 % of
a component's width at its lower, then its upper bound, are run through the
same operator and cut off when proved empty (each step reports the volume).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..interval import Interval, matvec
from .model import MeasurementBoxes, N_PARAMS, residual, slope
from .safe_lp import box_bounds

__all__ = ["NewtonSettings", "LegOutcome", "calibrate_leg", "newton_step", "refine"]


@dataclass(frozen=True)
class NewtonSettings:
    """``delta`` [m]: stop when an iteration shrinks ``‖rad‖₁`` by less
    (§IV-A; the paper's 1e-8 cm is 1e-10 m); ``max_iterations`` per
    contraction; ``refine_steps``: §V's boundary-first refinement steps
    (0: none); ``slab``: the refinement's slab, a fraction of the width;
    ``budget_s``: a deadline for the whole leg (None: none), checked before
    each Newton step (one step, 14 LPs, takes tens of milliseconds). A box
    cut short by the budget is still a certified enclosure, only wider."""

    delta: float = 1e-10
    max_iterations: int = 100
    refine_steps: int = 0
    slab: float = 0.05
    budget_s: float | None = None


@dataclass
class LegOutcome:
    """One leg's result. ``box`` (7: a, b, l) is None when the data were
    proved inconsistent with the initial box (``consistent`` False).
    ``norms``: ``‖rad‖₁`` after each Newton iteration; ``volumes``: the box
    volume after each refinement step; ``converged``: the stop criterion was
    met (False: the iteration limit or the budget ended it)."""

    leg: int
    initial: Interval
    box: Interval | None
    iterations: int
    time_s: float
    converged: bool
    norms: list[float] = field(default_factory=list)
    volumes: list[float] = field(default_factory=list)
    refined_from: Interval | None = None
    leg_set: object | None = None  #: the certified affine set (:mod:`.leg_sets`), when computed

    @property
    def consistent(self) -> bool:
        return self.box is not None


def newton_step(box: Interval, m: MeasurementBoxes) -> Interval | None:
    """``𝐱 ∩ N(𝐱)`` (eq. 8), or None when it is proved empty."""
    centre = box.mid()
    f = residual(centre, m)
    s = slope(box, centre, m)
    d = box - centre
    g = f + matvec(s, d)  # the centred form of F over the box: a row without 0 has no solution
    if ((g.lo > 0) | (g.hi < 0)).any():
        return None
    a0 = s.mid()
    r = -f - matvec(s - a0, d)
    new_d = box_bounds(np.vstack([a0, -a0]), np.concatenate([r.hi, -r.lo]), d)
    if new_d is None:
        return None
    out = (new_d + centre).intersect(box)
    return None if out.is_empty().any() else out


def _norm1(box: Interval) -> float:
    return float(np.sum(box.hi - box.lo) / 2.0)


def contract(box: Interval, m: MeasurementBoxes, settings: NewtonSettings, deadline: float | None,
             norms: list[float] | None = None, max_iterations: int | None = None) -> tuple[Interval | None, int, bool]:
    """Iterate :func:`newton_step` from ``box`` (§IV-A's stop criterion);
    returns the box (None: empty), the iteration count and whether the
    criterion (not a limit) ended it."""
    limit = settings.max_iterations if max_iterations is None else max_iterations
    prev = _norm1(box)
    for k in range(1, limit + 1):
        if deadline is not None and time.monotonic() >= deadline:
            return box, k - 1, False
        new = newton_step(box, m)
        if new is None:
            return None, k, True
        now = _norm1(new)
        if norms is not None:
            norms.append(now)
        box = new
        if prev - now < settings.delta:
            return box, k, True
        prev = now
    return box, limit, False


def _volume(box: Interval) -> float:
    return float(np.prod(box.hi - box.lo))


def refine(box: Interval, m: MeasurementBoxes, settings: NewtonSettings, deadline: float | None) -> tuple[Interval | None, list[float]]:
    """§V's refinement: for each component, the slab of ``settings.slab`` of
    its width at the lower bound, then at the upper bound, is contracted
    (a few iterations); a slab proved empty is cut off, and otherwise the
    bound moves to the slab's contracted bound (every solution in the slab
    lies inside it). Then the whole box is contracted again. Returns the box
    and the volume after each step."""
    volumes = []
    for _ in range(settings.refine_steps):
        for i in range(N_PARAMS):
            for low_side in (True, False):
                if deadline is not None and time.monotonic() >= deadline:
                    return box, volumes
                lo, hi = box.lo.copy(), box.hi.copy()
                cut = lo[i] + settings.slab * (hi[i] - lo[i]) if low_side else hi[i] - settings.slab * (hi[i] - lo[i])
                slab = Interval(np.where(np.arange(N_PARAMS) == i, lo if low_side else cut, lo),
                                np.where(np.arange(N_PARAMS) == i, cut if low_side else hi, hi))
                got, _, _ = contract(slab, m, settings, deadline, max_iterations=3)
                if low_side:
                    lo[i] = cut if got is None else got.lo[i]
                else:
                    hi[i] = cut if got is None else got.hi[i]
                if lo[i] > hi[i]:
                    return None, volumes
                box = Interval(lo, hi)
        got, _, _ = contract(box, m, settings, deadline)
        if got is None:
            return None, volumes
        box = got
        volumes.append(_volume(box))
    return box, volumes


def calibrate_leg(leg: int, initial: Interval, m: MeasurementBoxes, settings: NewtonSettings = NewtonSettings()) -> LegOutcome:
    """Certified enclosure of every ``(a, b, l)`` in ``initial`` that fits all
    the measurement boxes ``m`` of ``leg`` (§IV), then the optional
    refinement (§V)."""
    t0 = time.monotonic()
    deadline = None if settings.budget_s is None else t0 + settings.budget_s
    norms: list[float] = []
    box, iterations, converged = contract(initial, m, settings, deadline, norms)
    out = LegOutcome(leg, initial, box, iterations, 0.0, converged, norms)
    if box is not None and settings.refine_steps > 0:
        out.refined_from = box
        out.box, out.volumes = refine(box, m, settings, deadline)
    out.time_s = time.monotonic() - t0
    return out
