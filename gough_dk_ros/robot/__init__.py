"""The robot model, its files and the built-in robots.

- :mod:`~gough_dk_ros.robot.model`: :class:`Robot` and its validation;
- :mod:`~gough_dk_ros.robot.files`: the YAML reader and writer;
- :mod:`~gough_dk_ros.robot.catalogue`: the default robot, Grandon et al.'s
  3-2-1 example and generated instances.
"""

from .catalogue import GRANDON_321_READINGS, PLANAR_66_POSE, default_robot, grandon_321, planar_66_instance, random_planar_robot
from .files import load_robot, robot_from_dict, to_dict
from .model import ARCHITECTURES, ATTACHMENT_321, COLLINEARITY_RTOL, DUPLICATE_RTOL, Robot, canonical_triangle

__all__ = [
    "ARCHITECTURES",
    "ATTACHMENT_321",
    "COLLINEARITY_RTOL",
    "DUPLICATE_RTOL",
    "GRANDON_321_READINGS",
    "PLANAR_66_POSE",
    "Robot",
    "canonical_triangle",
    "default_robot",
    "grandon_321",
    "load_robot", "robot_from_dict",
    "planar_66_instance",
    "random_planar_robot",
    "to_dict",
]
