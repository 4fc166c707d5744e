"""The one bisection policy: smear with a largest-first fallback.

Merlet §3.4: the smear value of variable ``j`` on box ``X`` is
``s_j = max_e |J_ej(X)| w_j`` (Kearfott and Manuel 1990), the largest
possible change of an equation along ``j``. The variable with the largest
smear is split at its midpoint; every ``rounds``-th split of a box (by
depth) is largest-first instead, so that no variable is starved.
"""

from __future__ import annotations

import numpy as np

from . import native
from .formulation import Formulation
from .interval import Interval

__all__ = ["choose_variable", "bisect"]


def choose_variable(form: Formulation, lo: np.ndarray, hi: np.ndarray, depth: np.ndarray, rounds: int) -> np.ndarray:
    """Index (N,) of the variable to split in each box (N, 9); compiled
    when the extension is built (``native/csrc/fastpath.c``)."""
    ext = native.extension()
    if ext is not None:
        return _choose_compiled(ext, form, lo, hi, depth, rounds)
    return _choose_numpy(form, lo, hi, depth, rounds)


def _choose_compiled(ext, form: Formulation, lo, hi, depth, rounds: int) -> np.ndarray:
    """:func:`_choose_numpy` in the extension."""
    choice = np.empty(len(lo))
    ext.choose_variable(native.constants(form), np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float),
                        np.ascontiguousarray(depth, dtype=float), int(rounds), choice)
    return choice.astype(np.intp)


def _choose_numpy(form: Formulation, lo, hi, depth, rounds: int) -> np.ndarray:
    """:func:`choose_variable` in numpy."""
    w = hi - lo
    jmag = form.jacobian_enclosure(Interval._raw(lo, hi)).mag()  # (N, 9, 9)
    smear = jmag.max(axis=1) * w
    j = np.argmax(smear, axis=1)
    largest = np.argmax(w, axis=1)
    use_largest = (depth % rounds == rounds - 1) | (w[np.arange(len(w)), j] <= 1e-3 * w.max(axis=1))
    return np.where(use_largest, largest, j)


def bisect(form: Formulation, lo: np.ndarray, hi: np.ndarray, depth: np.ndarray, rounds: int):
    """Split each box at the midpoint of its chosen variable.

    Returns ``(left_lo, left_hi, right_lo, right_hi)``; the two halves share
    the midpoint, so their union is the box.
    """
    j = choose_variable(form, lo, hi, depth, rounds)
    rows = np.arange(len(lo))
    m = 0.5 * lo[rows, j] + 0.5 * hi[rows, j]
    left_hi = hi.copy()
    left_hi[rows, j] = m
    right_lo = lo.copy()
    right_lo[rows, j] = m
    return lo, left_hi, right_lo, hi
