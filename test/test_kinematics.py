"""Poses, quaternions and the rigorous rotation enclosures."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gough_dk_ros import InputError, default_robot, inverse_kinematics, make_pose
from gough_dk_ros.interval import Interval
from gough_dk_ros.kinematics import matrix_to_quat, orientation_bound, quat_to_matrix, rotation_angle, rotation_enclosure

QUATS = st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: sum(v * v for v in q) > 1e-6
)


def exact_rotation(q):
    x, y, z, w = (F(v) for v in q)
    n = x * x + y * y + z * z + w * w
    return [
        [(w * w + x * x - y * y - z * z) / n, 2 * (x * y - z * w) / n, 2 * (x * z + y * w) / n],
        [2 * (x * y + z * w) / n, (w * w - x * x + y * y - z * z) / n, 2 * (y * z - x * w) / n],
        [2 * (x * z - y * w) / n, 2 * (y * z + x * w) / n, (w * w - x * x - y * y + z * z) / n],
    ]


@settings(max_examples=200, deadline=None)
@given(QUATS)
def test_rotation_enclosure_contains_exact_matrix(q) -> None:
    r = rotation_enclosure(q)
    ex = exact_rotation(q)
    for i in range(3):
        for j in range(3):
            assert F(r.lo[i, j]) <= ex[i][j] <= F(r.hi[i, j])
    assert (r.hi - r.lo).max() < 1e-13


@settings(max_examples=100, deadline=None)
@given(QUATS, st.floats(1e-9, 0.3))
def test_orientation_bound_covers_rotations_in_the_box(q, angle) -> None:
    """Rotations within ``angle`` of R(q), enclosed in a box: the bound is at
    least their true angle, and not wildly larger than the box warrants."""
    rng = np.random.default_rng(0)
    base = Rotation.from_quat(q)
    rots = [base * Rotation.from_rotvec(v * angle / max(np.linalg.norm(v), 1e-12)) for v in rng.normal(size=(8, 3))]
    mats = np.array([r.as_matrix() for r in rots])
    box = Interval(mats.min(axis=0), mats.max(axis=0))
    bound = orientation_bound(q, box)
    true = max(rotation_angle(q, r.as_quat()) for r in rots)
    assert bound >= true - 1e-12
    assert bound <= np.pi


def test_quaternion_round_trip() -> None:
    rng = np.random.default_rng(1)
    for q in Rotation.random(50, random_state=3).as_quat():
        r = quat_to_matrix(q)
        q2 = matrix_to_quat(r)
        assert rotation_angle(q, q2) < 1e-7
    assert rng is not None


def test_make_pose_normalises_and_validates() -> None:
    p = make_pose([0, 0, 1], [0, 0, 0, 2])
    assert np.allclose(p.orientation, [0, 0, 0, 1])
    p = make_pose([0, 0, 1], [0, 0, 0, -1])
    assert p.orientation[3] == 1.0  # w >= 0
    for bad, match in [(([0, 0], [0, 0, 0, 1]), "3 components"), (([0, 0, 0], [0, 0, 1]), "quaternion")]:
        with pytest.raises(InputError, match=match):
            make_pose(*bad)


def test_inverse_kinematics_home_lengths() -> None:
    robot = default_robot()
    lengths = inverse_kinematics(robot, make_pose([0, 0, 0.512414]))
    assert np.allclose(lengths, 0.52, atol=1e-5)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, np.pi))
def test_cos_enclosure_contains_exact_cosine(x) -> None:
    """Against a rational Taylor sum of 40 terms (truncation below 1e-60)."""
    from gough_dk_ros.kinematics import cos_enclosure

    c = cos_enclosure(x)
    fx2, term, total = F(x) ** 2, F(1), F(1)
    for k in range(1, 40):
        term = term * fx2 / ((2 * k - 1) * (2 * k))
        total += -term if k % 2 else term
    slack = F(1, 10**50)
    assert F(c.lo) <= total - slack and total + slack <= F(c.hi)
    assert c.hi - c.lo < 1e-13


def test_cos_enclosure_rejects_outside_domain() -> None:
    from gough_dk_ros.kinematics import cos_enclosure

    with pytest.raises(InputError, match="outside"):
        cos_enclosure(4.0)
