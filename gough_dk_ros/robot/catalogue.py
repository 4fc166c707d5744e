"""The built-in robots: the embedded default robot, Grandon, Daney and
Papegay's 3-2-1 example, and generated instances for tests and benchmarks."""

from __future__ import annotations

import math
from dataclasses import replace
from importlib import resources

import numpy as np

from ..errors import ModelError
from ..kinematics import quaternion_from_rpy
from .files import _parse_yaml
from .model import N_LEGS, Robot, _as_finite_scalar

__all__ = ["GRANDON_321_READINGS", "PLANAR_66_POSE", "default_robot", "grandon_321", "planar_66_instance", "random_planar_robot"]

_DEFAULT_ROBOT_RESOURCE = "data/default_robot.yaml"
_GRANDON_321_RESOURCE = "data/grandon_321.yaml"

GRANDON_321_READINGS: tuple[float, ...] = (1.105, 0.905, 1.208, 0.860, 0.806, 0.877)
"""Leg readings (m) of the :func:`grandon_321` example: the midpoints of the
measured intervals d11, d21, d31, d42, d52, d63 of Grandon-Daney-Papegay
Table 1 ([1100, 1110], [900, 910], [1203, 1213], [855, 865], [801, 811],
[872, 882] mm), read with the robot's ``sensor_error`` of 0.005 m.
"""


def default_robot() -> Robot:
    """The packaged default robot, ``gough_dk_ros/data/default_robot.yaml``.

    Sized like the INRIA left-hand Gough platform (Daney, Papegay and
    Neumaier, Table I): base radius 0.133 m, platform radius 0.079 m,
    legs of about 0.52 m at the home pose given in the file's comments.

    Returns
    -------
    Robot
        The validated default robot.
    """
    resource = resources.files("gough_dk_ros").joinpath(_DEFAULT_ROBOT_RESOURCE)
    return _parse_yaml(resource.read_text(encoding="utf-8"), f"gough_dk_ros/{_DEFAULT_ROBOT_RESOURCE}")


def grandon_321(*, as_printed: bool = False) -> Robot:
    """The 3-2-1 example of Grandon, Daney, Papegay, Table 1
    (``data/grandon_321.yaml``, metres).

    Base points as intervals 1 mm wide, the platform by its interval
    distances ``|b1b2|, |b1b3|, |b2b3|`` (eq. 2), sensor error 0.005 m; read
    it with :data:`GRANDON_321_READINGS`.

    **The reading of Table 1.** As printed (``as_printed=True``) the example
    has no solution at all: B3's three spheres never meet, for any geometry
    in the boxes (proved by a complete search; ``test/test_uncertain.py``).
    With ``delta_13`` and ``delta_23`` swapped (the default) it has 8 real
    branches, and the sampled hull of the branch with the paper's B1 and B2
    lies at 81-99 % of Table 2's 3B precision vector in every coordinate: this
    is the reading that reproduces the paper, so we take it as the intended
    data (the extracted text of the table is garbled around ``y_A6``).

    Returns
    -------
    Robot
        The validated robot (architecture ``"3-2-1"``).
    """
    resource = resources.files("gough_dk_ros").joinpath(_GRANDON_321_RESOURCE)
    robot = _parse_yaml(resource.read_text(encoding="utf-8"), f"gough_dk_ros/{_GRANDON_321_RESOURCE}")
    if as_printed:
        return robot
    d = np.array(robot.platform_distances)
    return replace(robot, platform_distances=d[[0, 2, 1]], platform_points=None)


# --------------------------------------------------------------------------- #
# Generated instances
# --------------------------------------------------------------------------- #
_BASE_ANGLES_DEG = (-10.0, 10.0, 110.0, 130.0, 230.0, 250.0)
_PLATFORM_ANGLES_DEG = (-50.0, 50.0, 70.0, 170.0, 190.0, 290.0)


def _semi_regular_hexagons(base_radius: float, platform_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Base and platform anchors of the semi-regular hexagon layout, z = 0.

    Base anchors sit at ``120 k +- 10`` degrees, platform anchors at
    ``60 + 120 k +- 10`` degrees. Leg ``i`` joins base anchor ``i`` to the
    nearest platform anchor of the *neighbouring* platform pair, the classic
    layout whose home pose (platform parallel above the base) is not singular.
    """
    ba = np.deg2rad(_BASE_ANGLES_DEG)
    pa = np.deg2rad(_PLATFORM_ANGLES_DEG)
    base = np.column_stack([base_radius * np.cos(ba), base_radius * np.sin(ba), np.zeros(6)])
    plat = np.column_stack(
        [platform_radius * np.cos(pa), platform_radius * np.sin(pa), np.zeros(6)]
    )
    return base, plat


def random_planar_robot(
    rng: np.random.Generator,
    *,
    base_radius: float = 0.5,
    platform_radius: float = 0.3,
    jitter: float = 0.01,
    leg_range: tuple[float, float] = (0.3, 1.2),
    sensor_error: float = 5e-6,
    name: str = "random",
) -> Robot:
    """A random robot: the semi-regular hexagon layout with jittered anchors.

    Base anchors at ``120 k +- 10`` degrees on a circle of ``base_radius``,
    platform anchors at ``60 + 120 k +- 10`` degrees on a circle of
    ``platform_radius`` (leg ``i`` pairs with the neighbouring platform pair,
    as in the default robot). Each anchor's x and y get an independent uniform
    jitter in ``[-jitter, jitter]``: first the 6x2 base draws, then the 6x2
    platform draws. z stays 0, so the platform is exactly planar.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the jitter.
    base_radius, platform_radius : float
        Circle radii, metres, > 0.
    jitter : float
        Half-width of the uniform x/y jitter, metres, >= 0.
    leg_range : tuple of float
        ``(min, max)`` leg length for every leg, metres.
    sensor_error : float
        Reading half-width for every leg, metres.
    name : str
        Robot name.

    Returns
    -------
    Robot
        The validated robot.

    Raises
    ------
    ModelError
        On a non-positive radius, a negative jitter, or an invalid robot.
    """
    for arg, value in (("base_radius", base_radius), ("platform_radius", platform_radius)):
        if not _as_finite_scalar(value, arg) > 0.0:
            raise ModelError(arg, f"must be > 0 metres, got {value!r}")
    if not _as_finite_scalar(jitter, "jitter") >= 0.0:
        raise ModelError("jitter", f"must be >= 0 metres, got {jitter!r}")
    base, plat = _semi_regular_hexagons(base_radius, platform_radius)
    base[:, :2] += rng.uniform(-jitter, jitter, size=(6, 2))
    plat[:, :2] += rng.uniform(-jitter, jitter, size=(6, 2))
    return Robot(
        base_points=base,
        platform_points=plat,
        leg_range=[list(leg_range)] * N_LEGS,
        sensor_error=[sensor_error] * N_LEGS,
        name=name,
    )


PLANAR_66_POSE: tuple[tuple[float, float, float], tuple[float, float, float, float]] = (
    (0.02, -0.01, 0.6),
    quaternion_from_rpy(math.radians(5.0), math.radians(-3.0), math.radians(8.0)),
)
"""Benchmark pose of :func:`planar_66_instance`: ``(position, quaternion)``.

Position ``(0.02, -0.01, 0.6)`` m of the platform frame origin in the base
frame; orientation roll/pitch/yaw ``(5, -3, 8)`` degrees as the quaternion
``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
"""


def planar_66_instance() -> Robot:
    """The planar 6-6 benchmark robot.

    :func:`random_planar_robot` with ``np.random.default_rng(1788)``, base
    radius 0.5 m, platform radius 0.3 m, 1 cm jitter, leg range
    (0.3, 1.2) m and sensor error 5e-6 m. Its benchmark pose is
    :data:`PLANAR_66_POSE`.

    Returns
    -------
    Robot
        The same robot on every call.
    """
    return random_planar_robot(
        np.random.default_rng(1788),
        base_radius=0.5,
        platform_radius=0.3,
        jitter=0.01,
        leg_range=(0.3, 1.2),
        sensor_error=5e-6,
        name="planar_66",
    )
