"""Synchronise six per-leg streams into one sample (plain Python).

Many drivers publish one topic per actuator. :class:`LegSynchroniser`
collects one reading per leg and emits a set when the six stamps lie within
``tolerance_s`` of each other. Readings that can no longer be part of any
set (older than a set already emitted, pushed out of a full queue, or out
of reach of the legs' progress) are dropped and counted as unmatched.

A set's stamp is the midpoint of its six stamps; each reading is up to
``skew_s[i]`` seconds away from it. The platform moves meanwhile, so
:func:`skew_inflated_errors` widens each half-width by the leg's largest
length rate times its skew (:func:`gough_dk_ros.tracker.leg_speed_bounds`):
the widened box then contains the six lengths *at the set's stamp*, and the
certificate stays valid under the velocity limits.

Unmatched readings are counted and reported in diagnostics but do not latch
the stop on their own: a dropped message on one leg is routine. A stream
that never matches produces no samples, and the stale-input check stops.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from gough_dk_ros import rounding as rd

from .errors import AdapterError

__all__ = ["SyncedSample", "SyncStats", "LegSynchroniser", "skew_inflated_errors"]


@dataclass(frozen=True, eq=False)
class SyncedSample:
    """Six readings that belong together.

    Attributes
    ----------
    lengths: (6,) readings, robot order, metres.
    stamp_ns: midpoint of the six stamps.
    skew_s: (6,) ``|stamp_i - stamp_ns|`` in seconds.
    """

    lengths: np.ndarray
    stamp_ns: int
    skew_s: np.ndarray


@dataclass(frozen=True)
class SyncStats:
    """Counters of a :class:`LegSynchroniser`.

    matched: sets emitted; unmatched: readings dropped without being used;
    unmatched_by_leg: the same per leg; pending: readings waiting now.
    """

    matched: int
    unmatched: int
    unmatched_by_leg: tuple[int, ...]
    pending: int


class LegSynchroniser:
    """Match one reading per leg by stamp.

    Parameters
    ----------
    tolerance_s: largest spread (s) of the six stamps of a set; > 0.
    n_legs: 6.
    max_pending: readings kept per leg while waiting for the others
        (16: 32 ms at 500 Hz); the oldest is dropped (unmatched) beyond it.
    """

    def __init__(self, tolerance_s: float, n_legs: int = 6, max_pending: int = 16):
        if isinstance(tolerance_s, bool) or not (isinstance(tolerance_s, (int, float)) and math.isfinite(tolerance_s) and tolerance_s > 0):
            raise AdapterError(f"sync_tolerance_s must be a finite number > 0, got {tolerance_s!r}")
        if int(max_pending) < 1:
            raise AdapterError(f"max_pending must be >= 1, got {max_pending!r}")
        self.tolerance_ns = int(round(float(tolerance_s) * 1e9))
        self.n_legs = int(n_legs)
        self.max_pending = int(max_pending)
        self._pending: list[list[tuple[int, float]]] = [[] for _ in range(self.n_legs)]
        self._consumed = [None] * self.n_legs  # stamp of each leg's reading in the last set
        self._matched = 0
        self._unmatched = [0] * self.n_legs

    @property
    def stats(self) -> SyncStats:
        return SyncStats(self._matched, sum(self._unmatched), tuple(self._unmatched), sum(map(len, self._pending)))

    def _drop(self, leg: int, k: int = 1) -> None:
        self._unmatched[leg] += k

    def add(self, leg: int, value: float, stamp_ns: int) -> SyncedSample | None:
        """Add one reading; returns a set when this reading completes one."""
        if not 0 <= leg < self.n_legs:
            raise IndexError(f"leg index {leg} out of range 0..{self.n_legs - 1}")
        t = int(stamp_ns)
        last = self._consumed[leg]
        if last is not None and t <= last:
            self._drop(leg)  # older than a set already emitted: can never match
            return None
        q = self._pending[leg]
        bisect.insort(q, (t, float(value)), key=lambda e: e[0])
        if len(q) > self.max_pending:
            q.pop(0)
            self._drop(leg)
        self._prune()
        chosen: list[tuple[int, float]] = []
        for j in range(self.n_legs):
            qj = self._pending[j]
            if not qj:
                return None
            chosen.append(min(qj, key=lambda e: abs(e[0] - t)))
        stamps = [c[0] for c in chosen]
        if max(stamps) - min(stamps) > self.tolerance_ns:
            return None
        for j, (tj, _) in enumerate(chosen):
            qj = self._pending[j]
            k = next(i for i, e in enumerate(qj) if e[0] == tj)
            self._drop(j, k)  # older readings than the chosen one are now unusable
            del qj[: k + 1]
            self._consumed[j] = tj
        self._matched += 1
        mid = (min(stamps) + max(stamps)) // 2
        skew = np.array([abs(s - mid) for s in stamps], dtype=float) * 1e-9
        return SyncedSample(np.array([c[1] for c in chosen]), mid, skew)

    def _prune(self) -> None:
        """Drop readings that no future set can contain: a reading of leg j
        at ``t`` needs one of leg k after ``consumed[k]``, so within
        tolerance only if ``t > consumed[k] - tolerance``."""
        known = [c for c in self._consumed if c is not None]
        if not known:
            return
        floor = max(known) - self.tolerance_ns
        for j, q in enumerate(self._pending):
            k = 0
            while k < len(q) and q[k][0] <= floor:
                k += 1
            if k:
                self._drop(j, k)
                del q[:k]


def skew_inflated_errors(errors, skew_s, leg_speeds) -> np.ndarray:
    """``errors + leg_speeds * skew_s``, rounded up: half-widths that hold at
    the set's stamp for readings taken ``skew_s`` away from it."""
    e = np.asarray(errors, dtype=float)
    return rd.up(e + rd.mul_up(np.asarray(leg_speeds, dtype=float), np.asarray(skew_s, dtype=float)))
