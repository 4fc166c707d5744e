"""Regions from a search's leaves (gough_dk_ros.hulls): the grouping is the
finest one of the connected components into pairwise disjoint hulls, and
the compiled twin numbers the groups exactly as the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from gough_dk_ros import native
from gough_dk_ros.hulls import _hull_groups, hull_groups

pytestmark = pytest.mark.numerics  # the second pass runs it on the numpy path too

built = pytest.mark.skipif(native._kernel is None, reason="the compiled kernel is not built")


def _meet(alo, ahi, blo, bhi) -> bool:
    return bool(((alo <= bhi) & (blo <= ahi)).all())


def _brute_force(lo, hi) -> set[frozenset[int]]:
    """Connected components by all pairs, then the hulls that meet merged
    until none do: the definition, in O(n^2) and more."""
    groups = [{i} for i in range(len(lo))]
    hull = lambda g: (lo[list(g)].min(axis=0), hi[list(g)].max(axis=0))  # noqa: E731

    def touching(a, b):
        return any(_meet(lo[i], hi[i], lo[j], hi[j]) for i in a for j in b)

    for test in (touching, lambda a, b: _meet(*hull(a), *hull(b))):
        merged = True
        while merged:
            merged = False
            for x in range(len(groups)):
                for y in range(x + 1, len(groups)):
                    if test(groups[x], groups[y]):
                        groups[x] |= groups.pop(y)
                        merged = True
                        break
                if merged:
                    break
    return {frozenset(g) for g in groups}


def _random_boxes(rng, n: int, d: int):
    """Boxes on a coarse grid (so that faces and corners touch exactly) with
    random sizes."""
    c = rng.integers(0, 8, (n, d)) * rng.choice([0.5, 1.0])
    return c, c + rng.choice([0.25, 0.5, 1.0, 2.0], (n, d))


def _partition(labels) -> set[frozenset[int]]:
    return {frozenset(np.flatnonzero(labels == g).tolist()) for g in np.unique(labels)}


def test_the_grouping_is_the_definition_on_random_boxes() -> None:
    rng = np.random.default_rng(5)
    sizes = []
    for _ in range(150):
        lo, hi = _random_boxes(rng, int(rng.integers(1, 40)), int(rng.integers(1, 4)))
        labels, glo, ghi = _hull_groups(lo, hi)
        assert _partition(labels) == _brute_force(lo, hi)
        for g in range(len(glo)):  # the hulls are the groups' hulls, pairwise disjoint
            assert np.array_equal(glo[g], lo[labels == g].min(axis=0)) and np.array_equal(ghi[g], hi[labels == g].max(axis=0))
            assert not any(_meet(glo[g], ghi[g], glo[h], ghi[h]) for h in range(g + 1, len(glo)))
        assert labels[0] == 0 and (np.diff(np.maximum.accumulate(labels)) <= 1).all()  # numbered by first appearance
        sizes.append(len(glo))
    assert min(sizes) == 1 and max(sizes) > 5  # both merged and separate groups occurred


@built
def test_compiled_grouping_equals_the_numpy_reference() -> None:
    """The compiled grouping (a sweep and union-find) and the reference (box
    by box) find the same groups, numbered alike, on 2,000 random sets."""
    rng = np.random.default_rng(6)
    for _ in range(2000):
        n, d = int(rng.integers(1, 200)), int(rng.integers(1, 10))
        lo, hi = _random_boxes(rng, n, d)
        if rng.random() < 0.3:  # also continuous sizes, as contracted leaves have
            lo, hi = lo + rng.uniform(0, 0.3, lo.shape), hi - rng.uniform(0, 0.3, hi.shape)
        want, got = _hull_groups(lo, hi), hull_groups(lo, hi)
        for a, b in zip(want, got):
            assert np.array_equal(a, b)


def test_no_boxes_no_groups() -> None:
    labels, glo, ghi = hull_groups(np.zeros((0, 9)), np.zeros((0, 9)))
    assert labels.shape == (0,) and glo.shape == (0, 9) and ghi.shape == (0, 9)
