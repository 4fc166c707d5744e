"""The certified bounds of a unique verdict as plain numbers (no rclpy):
the half-widths around the published pose and the covariance diagonal that
carries them. The message builders (:mod:`.outputs`) and the serialized
fast path (:mod:`.cdr`) both take them from here."""

from __future__ import annotations

import numpy as np

from gough_dk_ros import rounding as rd
from gough_dk_ros.results import CertifyResult, Verdict

__all__ = ["unique_solution", "position_half_widths", "bounds_diagonal", "bounds_covariance"]


def unique_solution(result: CertifyResult):
    """The one solution of a unique verdict; ValueError otherwise."""
    if result is None or result.status is not Verdict.UNIQUE:
        raise ValueError("only a unique verdict has a pose to publish")
    return result.solutions[0]


def position_half_widths(result: CertifyResult) -> list[float]:
    """The 3 half-widths (m) of the certified position bounds *around the
    published pose*: ``max(p - lo, hi - p)`` per axis, rounded up (the pose
    need not be the box centre)."""
    sol = unique_solution(result)
    up = rd.up1
    return [max(up(p - lo), up(hi - p)) for p, (lo, hi) in zip(sol.pose.position.tolist(), sol.position_bounds.tolist())]


def bounds_diagonal(result: CertifyResult) -> list[float]:
    """The 6 diagonal entries of :func:`bounds_covariance`: ``h_x^2, h_y^2,
    h_z^2`` then ``theta^2`` three times, each rounded up."""
    th = float(unique_solution(result).orientation_bound)
    return [rd.up1(v * v) for v in (*position_half_widths(result), th, th, th)]


def bounds_covariance(result: CertifyResult) -> np.ndarray:
    """Row-major 6x6 ``covariance`` (36 values) of
    ``PoseWithCovarianceStamped`` (x, y, z, rot-x, rot-y, rot-z) carrying
    **certified bounds, not probabilities**.

    The diagonal holds squared half-widths: ``h_x^2, h_y^2, h_z^2`` from
    :func:`position_half_widths`, then ``theta^2`` three times, ``theta`` the
    certified orientation bound (largest rotation angle, rad, between the
    published orientation and any orientation consistent with the readings).
    The true pose satisfies ``|x - x_pub| <= sqrt(cov[0])`` etc. for every
    length vector in the error box; off-diagonal terms are 0. A consumer
    that reads this as a Gaussian covariance gets a very conservative one.
    """
    cov = np.zeros(36)
    cov[::7] = bounds_diagonal(result)
    return cov
