"""The branch-and-bound of the workspace checks, in deterministic rounds.

Merlet §5.1.1–5.1.2 and §6.4. A *box* is a row of pose coordinates (and,
in the V mode, geometry coordinates, :mod:`.jacobian`). A classifier labels
each box of a batch:

- ``PROVED``: the property holds on the whole box (regular inverse Jacobian;
  legs within stroke and cones);
- ``WITNESS``: a certified counter-example (a box of poses whose determinant
  sign is opposite to the one at ``q1``; an unreachable pose);
- ``SPLIT``: bisect it (the widest coordinate relative to the workspace's own
  widths); ``UNDECIDED`` once every relative width is below ``min_width``.

:func:`explore` runs the loop on a few boxes for at most ``max_boxes``
classifications and returns what is left; it is a pure function of its
arguments, so a cluster can run it anywhere, and rerun it after a lost
worker with the same result. :func:`run` is the master (§6.4's scheme): it
keeps the box list ordered by the classifier's key (the paper's rule: the
box likeliest to hold a sign change first) and, every round, hands the first
boxes, in fixed chunks, to :func:`explore` tasks through any ``map``
(in-process, or Dask's). Every ``swap_every``-th round takes the
*last* boxes instead (the paper swaps the top and the bottom of the list,
for singularities on the border). The rounds
do not depend on how many workers run them, so the verdict, the witness and
the proof are the same for any split.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["PROVED", "WITNESS", "SPLIT", "UNDECIDED", "Explored", "RunOutcome", "explore", "run"]

PROVED, WITNESS, SPLIT, UNDECIDED = 0, 1, 2, 3

Classifier = Callable[[Any, np.ndarray, np.ndarray], "Labels"]


@dataclass
class Labels:
    """A classifier's answer for a batch: ``state`` (n,) of the constants
    above, ``key`` (n,) the ordering key of the children (low first),
    ``bound`` (n,) a certified figure of the proved boxes (the smallest
    ``|det|`` lower bound; ``inf`` when not applicable) and ``info``: per
    box, what a witness needs (signs, ...), or None."""

    state: np.ndarray
    key: np.ndarray
    bound: np.ndarray
    info: list


@dataclass
class Explored:
    """What one :func:`explore` task returns."""

    proved: int = 0
    proved_volume: float = 0.0
    bound: float = np.inf
    witness: tuple | None = None
    undecided: list = field(default_factory=list)
    pending: tuple = (np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0))
    classified: int = 0
    leaves: list = field(default_factory=list)
    timed_out: bool = False


def _volume(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Volume of each box relative to the workspace (dimensions of zero width ignored)."""
    use = scale > 0
    return np.prod((hi[:, use] - lo[:, use]) / scale[use], axis=1)


def bisect(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both halves of each box along its widest coordinate relative to
    ``scale`` (ties: the lowest index), stacked ``[first halves; second]``."""
    rel = np.where(scale > 0, (hi - lo) / np.where(scale > 0, scale, 1.0), 0.0)
    dim = np.argmax(rel, axis=1)
    rows = np.arange(len(lo))
    m = 0.5 * (lo[rows, dim] + hi[rows, dim])
    lo1, hi1, lo2, hi2 = lo.copy(), hi.copy(), lo.copy(), hi.copy()
    hi1[rows, dim] = m
    lo2[rows, dim] = m
    return np.vstack([lo1, lo2]), np.vstack([hi1, hi2])


def relative_width(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray) -> np.ndarray:
    return np.max(np.where(scale > 0, (hi - lo) / np.where(scale > 0, scale, 1.0), 0.0), axis=1)


def explore(classify: Classifier, problem: Any, lo: np.ndarray, hi: np.ndarray, key: np.ndarray, *, max_boxes: int,
            batch: int, seconds: float | None, keep_leaves: bool = False) -> Explored:
    """Branch and bound from the boxes ``lo``, ``hi`` (keys ``key``) for at
    most ``max_boxes`` classifications, or until ``seconds`` (an absolute
    ``time.time()``: the wall clock, which a cluster's machines share); stops
    at the first witness. Deterministic until the deadline."""
    deadline = seconds  # an absolute time.time(): the tasks of a round may run one after the other
    out = Explored()
    scale, min_width = problem.scale, problem.min_width
    plo, phi, pkey = lo.copy(), hi.copy(), key.copy()
    while len(plo) and out.classified < max_boxes:
        if deadline is not None and time.time() >= deadline:
            out.timed_out = True
            break
        order = np.argsort(pkey, kind="stable")
        take = order[: min(batch, max_boxes - out.classified)]
        rest = order[len(take):]
        blo, bhi = plo[take], phi[take]
        plo, phi, pkey = plo[rest], phi[rest], pkey[rest]
        labels = classify(problem, blo, bhi)
        out.classified += len(take)
        state = labels.state.copy()
        state[(state == SPLIT) & (relative_width(blo, bhi, scale) < min_width)] = UNDECIDED
        proved = state == PROVED
        if proved.any():
            out.proved += int(proved.sum())
            out.proved_volume += float(_volume(blo[proved], bhi[proved], scale).sum())
            out.bound = min(out.bound, float(np.min(labels.bound[proved])))
            if keep_leaves:
                out.leaves += [("proved", l_, h_) for l_, h_ in zip(blo[proved], bhi[proved])]
        und = np.flatnonzero(state == UNDECIDED)
        out.undecided += [(blo[i].copy(), bhi[i].copy()) for i in und]
        if keep_leaves:
            out.leaves += [("undecided", blo[i], bhi[i]) for i in und]
        split = state == SPLIT
        if split.any():
            clo, chi = bisect(blo[split], bhi[split], scale)
            ckey = np.concatenate([labels.key[split]] * 2)
            plo, phi, pkey = np.vstack([plo, clo]), np.vstack([phi, chi]), np.concatenate([pkey, ckey])
        wit = np.flatnonzero(state == WITNESS)
        if len(wit):  # the first one in the batch's order; the other witnesses stay pending
            i = int(wit[0])
            out.witness = (blo[i].copy(), bhi[i].copy(), labels.info[i])
            if keep_leaves:
                out.leaves.append(("witness", blo[i], bhi[i]))
            rest = wit[1:]
            plo, phi = np.vstack([plo, blo[rest]]), np.vstack([phi, bhi[rest]])
            pkey = np.concatenate([pkey, labels.key[rest]])
            break
    out.pending = (plo, phi, pkey)
    return out


@dataclass
class RunOutcome:
    """The master's result: ``status`` ``"proved"``, ``"witness"`` or
    ``"undecided"``; the witness; the unresolved boxes (undecided leaves and
    what the budget left); counts and the certified bound."""

    status: str
    witness: tuple | None
    unresolved: list
    classified: int
    proved: int
    proved_volume: float
    bound: float
    time_s: float
    rounds: int
    leaves: list


def run(classify: Classifier, problem: Any, lo: np.ndarray, hi: np.ndarray, *, mapper: Callable[..., Sequence[Explored]] | None = None,
        budget_s: float | None = None, round_tasks: int = 16, task_boxes: int = 400, chunk: int = 16, batch: int = 32,
        swap_every: int = 8, keep_leaves: bool = False, progress: Callable[[int, int, float], None] | None = None) -> RunOutcome:
    """The master loop (module docstring). Each round takes up to
    ``round_tasks * chunk`` boxes from the ordered list and makes tasks of
    ``chunk`` consecutive boxes, each exploring at most ``task_boxes`` boxes.
    ``mapper(fn, args_list)`` runs the tasks and returns their results in
    order (default: in this process). ``progress(classified, left,
    proved_volume)`` is called after each round."""
    t0 = time.monotonic()
    deadline = None if budget_s is None else time.time() + budget_s
    mapper = mapper or (lambda fn, args: [fn(*a) for a in args])
    plo, phi, pkey = lo[None].astype(float).copy(), hi[None].astype(float).copy(), np.zeros(1)
    total = Explored()
    witness, rounds = None, 0
    while len(plo):
        if deadline is not None and time.time() >= deadline:
            break
        order = np.argsort(pkey, kind="stable")
        if rounds % swap_every == swap_every - 1:
            order = order[::-1]
        take = order[:round_tasks * chunk]
        keep = np.sort(order[round_tasks * chunk:])
        parts = [take[s:s + chunk] for s in range(0, len(take), chunk)]
        args = [(classify, problem, plo[t], phi[t], pkey[t], task_boxes, batch, deadline, keep_leaves) for t in parts]
        plo, phi, pkey = plo[keep], phi[keep], pkey[keep]
        results = mapper(_explore_task, args)
        rounds += 1
        for r in results:
            total.classified += r.classified
            total.proved += r.proved
            total.proved_volume += r.proved_volume
            total.bound = min(total.bound, r.bound)
            total.undecided += r.undecided
            total.leaves += r.leaves
            if r.witness is not None and witness is None:
                witness = r.witness
            rlo, rhi, rkey = r.pending
            if len(rlo):
                plo, phi, pkey = np.vstack([plo, rlo]), np.vstack([phi, rhi]), np.concatenate([pkey, rkey])
        if progress is not None:
            progress(total.classified, len(plo), total.proved_volume)
        if witness is not None:
            break
    if witness is not None:
        status = "witness"
    elif len(plo) or total.undecided:
        status = "undecided"
    else:
        status = "proved"
    unresolved = total.undecided + [(a, b) for a, b in zip(plo, phi)]
    if keep_leaves:
        total.leaves += [("pending", a, b) for a, b in zip(plo, phi)]
    return RunOutcome(status, witness, unresolved if status == "undecided" else [], total.classified, total.proved,
                      total.proved_volume, total.bound, time.monotonic() - t0, rounds, total.leaves)


def _explore_task(classify, problem, lo, hi, key, max_boxes, batch, seconds, keep_leaves) -> Explored:
    """:func:`explore` with positional arguments (what the mappers call)."""
    return explore(classify, problem, lo, hi, key, max_boxes=max_boxes, batch=batch, seconds=seconds, keep_leaves=keep_leaves)
