"""``gough-dk calibration-plan``: a workspace file + an initial robot ->
``N`` measurement poses for ``gough-dk calibrate``, with their predicted
(and certified) effect.

First the workspace is checked as ``check-workspace`` does it: the plan
proposes poses only in a workspace proved reachable and singularity-free.
Then :func:`~.plan.plan_calibration`. One JSON object on stdout (the
figures, the check, the output path) or ``{"error": ...}``; progress on
stderr. Exit status: 0 written; 1 the workspace is not proved reachable and
singularity-free (nothing written); 2 bad arguments or files.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any

import numpy as np
import yaml

from ..errors import GoughDKError
from ..textio import answer as write_answer
from ..textio import output_problem
from .command import DEFAULT_RADIUS_M, ERROR_FLAGS

__all__ = ["add_parser", "run"]

DEFAULT_POSES = 30
DEFAULT_CANDIDATES = 3000
DEFAULT_ERRORS = {"position": 5e-6, "reading": 5e-6, "axis": 5e-6, "angle": float(np.radians(1e-3))}
"""Daney, Papegay and Neumaier §V's error bounds (m, m, unit-axis components, rad)."""


def add_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "calibration-plan",
        help="choose the measurement poses of a calibration in a proved workspace, and predict their effect",
        description=(
            "Choose N measurement poses for gough-dk calibrate inside WORKSPACE (a check-workspace file), which\n"
            "is first proved reachable and singularity-free for the initial robot. The poses are chosen for\n"
            "identifiability (a few spread out in the legs' sensitivity space, then each time the worst-covered\n"
            "candidate, from random candidates and the workspace's corners). The figures: per leg, the largest error the\n"
            "calibrated geometry would leave on the leg's length over the workspace, predicted (linear programs\n"
            "on the linearised records) and certified (records simulated within the error bounds, calibrated,\n"
            "and the leg sets' widening bounded), for the plan and for random poses from the same workspace;\n"
            "and (radii) each parameter's radius, predicted and certified, the same way.\n"
            "Units: metres, radians. Exit status: 0 written, 1 workspace not proved, 2 bad input."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common],
    )
    p.add_argument("workspace", metavar="WORKSPACE", help="workspace YAML file (the check-workspace format)")
    p.add_argument("--initial", metavar="ROBOT.yaml", help="initial robot (default: --robot, else the embedded robot)")
    p.add_argument("--poses", type=int, default=DEFAULT_POSES, metavar="N", help=f"poses to plan (default {DEFAULT_POSES})")
    p.add_argument("--radius", type=float, default=DEFAULT_RADIUS_M,
                   help=f"the calibration's --radius [m] the prediction assumes (default {DEFAULT_RADIUS_M})")
    for flag, what in ERROR_FLAGS:
        p.add_argument(f"--{flag}-error", type=float, metavar="E", default=DEFAULT_ERRORS[flag],
                       help=f"error bound of {what} (default {DEFAULT_ERRORS[flag]:.3g})")
    p.add_argument("--candidates", type=int, default=DEFAULT_CANDIDATES, metavar="K",
                   help=f"random candidate poses, besides the 64 corners (default {DEFAULT_CANDIDATES})")
    p.add_argument("--random-designs", type=int, default=3, metavar="K", help="random designs to compare with (default 3)")
    p.add_argument("--no-verify", action="store_true", help="predicted figures only (no simulated certified calibrations)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--budget", type=float, metavar="S", help="the workspace check's deadline [s] (default the file's, else 600)")
    p.add_argument("-o", "--output", metavar="FILE.yaml", required=True, help="plan file to write (the poses)")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")


def _check_arguments(args: argparse.Namespace) -> str | None:
    if args.poses < 7:
        return f"--poses: expected at least 7 (a leg has seven parameters), got {args.poses}"
    if not (math.isfinite(args.radius) and 0 < args.radius <= 1.0):
        return f"--radius: expected a number > 0 and at most 1 m, got {args.radius!r}"
    for flag, _ in ERROR_FLAGS:
        v = getattr(args, f"{flag}_error")
        if not (math.isfinite(v) and v >= 0):
            return f"--{flag}-error: expected a finite number >= 0, got {v!r}"
    if args.candidates < args.poses:
        return f"--candidates: expected at least --poses ({args.poses}), got {args.candidates}"
    if args.random_designs < 1:
        return f"--random-designs: expected at least 1, got {args.random_designs}"
    if args.budget is not None and not (math.isfinite(args.budget) and args.budget > 0):
        return f"--budget: expected a finite number > 0 (seconds), got {args.budget!r}"
    return output_problem(args.output, "--output")


def run(args: argparse.Namespace, out=None) -> int:
    """Run the subcommand; returns the exit status."""
    import importlib.util

    from ..robot import default_robot, load_robot
    from ..workspace.check import SINGULARITY_FREE, check_workspace
    from ..workspace.files import load_workspace
    from .measurements import MeasurementErrors
    from .plan import plan_calibration

    out = sys.stdout if out is None else out

    def answer(obj: dict[str, Any], status: int) -> int:
        return write_answer(out, obj, status)

    def say(text: str) -> None:
        if not args.no_progress:
            print(text, file=sys.stderr, flush=True)

    if importlib.util.find_spec("scipy") is None:
        return answer({"error": "calibration-plan needs scipy: pip install 'gough_dk_ros[calibrate]'"}, 2)
    why = _check_arguments(args)
    if why is not None:
        return answer({"error": why}, 2)
    try:
        path = args.initial or getattr(args, "robot", None)
        robot = load_robot(path) if path is not None else default_robot()
        wf = load_workspace(args.workspace)
        checked = robot if wf.tolerance is None else dataclasses.replace(
            robot, base_tolerance=np.full((6, 3), wf.tolerance), platform_tolerance=np.full((6, 3), wf.tolerance))
        say(f"checking the workspace of {args.workspace} (reachable and singularity-free)")
        check = check_workspace(checked, wf.workspace, geometry=wf.geometry or "auto",
                                budget_s=args.budget or wf.budget_s or 600.0)
        summary = {"status": check.status, "reachable": check.reachable, "reason": check.reason}
        if not (check.status == SINGULARITY_FREE and check.reachable is True):
            return answer({"error": f"{args.workspace}: the workspace is not proved reachable and singularity-free "
                                    f"({check.status}, reachable {check.reachable}): {check.reason}; plan in a "
                                    "smaller workspace", "workspace_check": summary}, 1)
        errors = MeasurementErrors(position=args.position_error, reading=args.reading_error, axis=args.axis_error,
                                   angle=args.angle_error)
        plan = plan_calibration(robot, wf.workspace.lo, wf.workspace.hi, args.poses, errors, args.radius,
                                candidates=args.candidates, random_designs=args.random_designs,
                                verify=not args.no_verify, seed=args.seed, progress=say)
        doc = {"plan": {"workspace": args.workspace, "initial_robot": robot.name, "radius_m": args.radius,
                        "errors": errors.as_dict(), "predicted_length_error": plan.predicted,
                        "certified_length_error": plan.certified},
               "poses": plan.pose_list(robot)}
        header = ("# Measurement poses planned by gough-dk calibration-plan: drive the robot to each pose (legs: the\n"
                  "# initial robot's readings there), measure the pose and the six readings, then gough-dk calibrate.\n")
        with open(args.output, "w", encoding="utf-8") as fh:
            fh.write(header + yaml.safe_dump(doc, sort_keys=False))
    except GoughDKError as exc:
        return answer({"error": str(exc)}, 2)
    except KeyboardInterrupt:
        return 130
    return answer({"output": args.output, "poses": len(plan.poses), "workspace_check": summary,
                   "predicted_length_error": plan.predicted, "certified_length_error": plan.certified,
                   **({"notes": plan.notes} if plan.notes else {})}, 0)
