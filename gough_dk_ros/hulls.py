"""Regions from the leaves of a search: the hulls of the connected boxes,
merged until they are pairwise disjoint.

Grandon, Daney and Papegay (§4.1) enclose each solution region by the
"convex hull of the connected boxes". Hulls of two components can overlap;
such regions cannot be told apart, and the proof by continuation
(:func:`~gough_dk_ros.regions.continuation_proof`) needs isolated boxes. So
two components whose hulls overlap are merged, until no two hulls overlap.
The result is unique (the finest grouping of the components with pairwise
disjoint hulls); where the component hulls are disjoint it is the
components themselves.

One pass, then a fixed point: each box joins every group whose hull it
meets (merging them), or starts a group; then groups whose hulls meet are
merged until none do. A box that touches another meets the hull of the
other's group, so components are never split; and every merge is one the
grouping above must make. O(n k) comparisons for n boxes and k groups,
where a k-d tree over the components would compare about 30 candidate
pairs per box on Grandon et al.'s example.

:func:`hull_groups` runs compiled (``native/csrc/hulls.c``, the same steps in the
same order) when the extension is built; :func:`_hull_groups` is its
specification.
"""

from __future__ import annotations

import numpy as np

from . import native

__all__ = ["hull_groups"]


def hull_groups(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group the closed boxes ``[lo, hi]`` (N, d) as above.

    Returns ``(labels, glo, ghi)``: the group of each box (N,), numbered in
    order of first appearance, and the groups' hulls (G, d).
    """
    lo = np.ascontiguousarray(lo, dtype=float)
    hi = np.ascontiguousarray(hi, dtype=float)
    ext = native.extension()
    if ext is not None and len(lo):
        labels = np.empty(len(lo), dtype=np.int64)
        g = ext.hull_groups(lo, hi, labels)
        return (labels, *_hulls(lo, hi, labels, g))
    return _hull_groups(lo, hi)


def _hulls(lo, hi, labels, g):
    glo = np.full((g, lo.shape[1]), np.inf)
    ghi = np.full((g, lo.shape[1]), -np.inf)
    np.minimum.at(glo, labels, lo)
    np.maximum.at(ghi, labels, hi)
    return glo, ghi


def _hull_groups(lo: np.ndarray, hi: np.ndarray):
    """:func:`hull_groups` in numpy."""
    n = len(lo)
    glo, ghi = lo.copy(), hi.copy()  # group hulls; group k starts as box k
    alive = np.zeros(n, bool)
    parent = np.arange(n)  # the group a dead group merged into
    owner = np.empty(n, dtype=np.int64)  # the group each box joined
    count = 0

    def absorb(k, others):
        glo[k] = np.minimum(glo[k], glo[others].min(axis=0))
        ghi[k] = np.maximum(ghi[k], ghi[others].max(axis=0))
        alive[others] = False
        parent[others] = k

    for i in range(n):
        hit = np.flatnonzero(alive[:count] & (glo[:count] <= hi[i]).all(axis=1) & (lo[i] <= ghi[:count]).all(axis=1))
        if not len(hit):
            glo[count], ghi[count], alive[count] = lo[i], hi[i], True
            owner[i] = count
            count += 1
            continue
        k = hit[0]
        if len(hit) > 1:
            absorb(k, hit[1:])
        glo[k] = np.minimum(glo[k], lo[i])
        ghi[k] = np.maximum(ghi[k], hi[i])
        owner[i] = k
    changed = True
    while changed:  # merge groups whose hulls meet, until none do
        changed = False
        for k in range(count):
            if not alive[k]:
                continue
            hit = alive[:count] & (glo[:count] <= ghi[k]).all(axis=1) & (glo[k] <= ghi[:count]).all(axis=1)
            hit[k] = False
            if hit.any():
                absorb(k, np.flatnonzero(hit))
                changed = True
    root = parent[:count].copy()
    while (root != parent[root]).any():
        root = parent[root]
    final = root[owner]
    # number the groups in order of first appearance
    _, first = np.unique(final, return_index=True)
    order = np.argsort(first)
    rank = np.empty(count, dtype=np.int64)
    rank[np.unique(final)[order]] = np.arange(len(order))
    labels = rank[final]
    return (labels, *_hulls(lo, hi, labels, len(order)))
