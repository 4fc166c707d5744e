#!/usr/bin/env python3
"""Write the calibration example of the README: ``config/calibration_example.yaml``
(simulated measurements, Daney-Papegay-Neumaier §V's error bounds) and
``config/calibration_example_truth.yaml`` (the robot that produced them: the
default robot with every base point, platform point and offset moved by up to
0.07 mm, fixed seed, so that the default robot file with ``--radius 0.0001``
is an initial box that holds the truth). Deterministic: running it again
writes the same files.

    .venv/bin/python scripts/make_calibration_example.py
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gough_dk_ros.calibration.measurements import MeasurementErrors, measurements_to_dict, simulate  # noqa: E402
from gough_dk_ros.robot import default_robot, to_dict  # noqa: E402

SEED = 2026
RECORDS = 30
ERRORS = MeasurementErrors(position=5.0e-6, reading=5.0e-6, axis=5.0e-6, angle=float(np.radians(1e-3)))


def true_robot(rng: np.random.Generator):
    r = default_robot()
    return dataclasses.replace(
        r, name="calibration_example_truth",
        base_points=np.round(r.base_points + rng.uniform(-0.7e-4, 0.7e-4, (6, 3)), 7),
        platform_points=np.round(r.platform_points + rng.uniform(-0.7e-4, 0.7e-4, (6, 3)) * [1, 1, 0], 7),
        leg_offsets=np.round(rng.uniform(-0.7e-4, 0.7e-4, 6), 7),
    )


def poses(robot, rng: np.random.Generator, n: int) -> list:
    """``n`` random configurations around home (x, y ± 5 cm, z ± 4 cm, a random
    axis and up to 20 deg), each with its legs within the stroke."""
    from gough_dk_ros.kinematics import inverse_kinematics, make_pose

    out = []
    while len(out) < n:
        p = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.512 + rng.uniform(-0.04, 0.04)])
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = float(np.radians(rng.uniform(0.0, 20.0)))
        lengths = inverse_kinematics(robot, make_pose(p, [*(np.sin(angle / 2) * axis), np.cos(angle / 2)])) + robot.leg_offsets
        if np.all((lengths > robot.leg_range[:, 0]) & (lengths < robot.leg_range[:, 1])):
            out.append((p, axis, angle))
    return out


def main() -> None:
    rng = np.random.default_rng(SEED)
    truth = true_robot(rng)
    m = simulate(truth, poses(truth, rng, RECORDS), ERRORS, rng)
    head = ("# Simulated calibration measurements (scripts/make_calibration_example.py): the platform pose from an\n"
            "# external measuring device, the six leg readings, and the error bounds (Daney, Papegay, Neumaier §V).\n"
            "# Units: metres, radians; orientation is a quaternion (x, y, z, w).\n")
    (ROOT / "config" / "calibration_example.yaml").write_text(head + yaml.safe_dump(measurements_to_dict(m), sort_keys=False))
    (ROOT / "config" / "calibration_example_truth.yaml").write_text(
        "# The robot that produced calibration_example.yaml (scripts/make_calibration_example.py).\n"
        + yaml.safe_dump(to_dict(truth), sort_keys=False))
    print(f"wrote {RECORDS} records to config/calibration_example.yaml and the truth to config/calibration_example_truth.yaml")


if __name__ == "__main__":
    main()
