"""gough_dk_ros: certified forward kinematics of parallel robots.

The numeric core (this package) never imports rclpy; the ROS node lives in
``gough_dk_ros.ros.node`` and the message conversions in ``msg_adapters``.
"""

from .errors import GoughDKError, InputError, ModelError
from .interval import Interval
from .kinematics import Pose, inverse_kinematics, make_pose
from .results import (
    Certificate, CertifyResult, Proof, RegionStatus, RegionsResult, SolutionRegion, SolveAllResult, Solution, Verdict,
)
from .robot import Robot, default_robot, load_robot

__all__ = [
    "GoughDKError",
    "InputError",
    "ModelError",
    "Interval",
    "Pose",
    "make_pose",
    "inverse_kinematics",
    "Robot",
    "default_robot",
    "load_robot",
    "Verdict",
    "Proof",
    "Certificate",
    "Solution",
    "CertifyResult",
    "SolveAllResult",
    "RegionStatus",
    "SolutionRegion",
    "RegionsResult",
]
