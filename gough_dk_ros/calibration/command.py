"""``gough-dk calibrate``: measurements + an initial robot -> a calibrated
robot file with interval geometry.

One JSON object on stdout: the per-leg summary (``legs[i].rad``: the
certified radius of each parameter, metres) and the output path, or
``{"error": ...}`` naming the file and record. Progress and a per-leg table
go to stderr. Exit status: 0 written; 1 the data were proved inconsistent
(the legs named, nothing written); 2 bad arguments, robot or measurements.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

import numpy as np
import yaml

from ..errors import GoughDKError
from ..textio import answer as write_answer
from ..textio import output_problem

__all__ = ["add_parser", "run"]

DEFAULT_RADIUS_M = 0.001
DEFAULT_SYNC_TOLERANCE_S = 0.001
ERROR_FLAGS = (("position", "each position coordinate [m]"), ("reading", "each leg reading [m]"),
               ("axis", "each component of the unit rotation axis"), ("angle", "the rotation angle [rad]"))
"""The error bounds' command-line flags (``--position-error`` …) and what each bounds."""


def add_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "calibrate",
        help="certified calibration: measured poses + leg readings -> robot file with interval geometry",
        description=(
            "Certified kinematic calibration (Daney, Papegay, Neumaier): for each leg, every base point,\n"
            "platform point and offset within the initial box (the initial robot's values ± --radius)\n"
            "that fits every measurement within its error bounds is enclosed; the enclosures become the\n"
            "interval geometry of the output robot file, which dk_node (robot_file) and gough-dk load.\n"
            "MEASUREMENTS: a YAML file (errors + measurements), a CSV file (x,y,z,qx,qy,qz,qw,leg1..leg6;\n"
            "errors on the command line) or a rosbag2 bag (PoseStamped poses + JointState legs).\n"
            "Units: metres, radians. Exit status: 0 written, 1 data proved inconsistent, 2 bad input."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common],
    )
    p.add_argument("measurements", metavar="MEASUREMENTS", help="YAML or CSV measurement file, or a bag folder / .mcap / .db3")
    p.add_argument("--initial", metavar="ROBOT.yaml", help="initial robot (default: --robot, else the embedded robot)")
    p.add_argument("--radius", type=float, default=DEFAULT_RADIUS_M,
                   help=f"half-width of the initial box around each initial value [m] (default {DEFAULT_RADIUS_M})")
    p.add_argument("-o", "--output", metavar="FILE.yaml", required=True, help="calibrated robot file to write")
    p.add_argument("--name", help="robot name in the output (default: <initial name>_calibrated)")
    for flag, what in ERROR_FLAGS:
        p.add_argument(f"--{flag}-error", type=float, metavar="E", help=f"error bound of {what} (overrides the file's)")
    p.add_argument("--refine-steps", type=int, default=0, metavar="N",
                   help="boundary-first refinement steps after the Newton iteration (default 0)")
    p.add_argument("--budget", type=float, metavar="S",
                   help="time budget per leg [s] (a cut-short box is still certified; default none, "
                        f"or {REFINE_BUDGET_S:g} s with --refine-steps)")
    p.add_argument("--pose-topic", default="measured_pose", help="bag: PoseStamped topic of the measuring device (default measured_pose)")
    p.add_argument("--legs-topic", default="legs", help="bag: JointState legs topic (default legs)")
    p.add_argument("--sync-tolerance", type=float, default=DEFAULT_SYNC_TOLERANCE_S, metavar="S",
                   help=f"bag: largest stamp difference of a pose and its legs [s] (default {DEFAULT_SYNC_TOLERANCE_S})")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")


def _is_bag(path: str) -> bool:
    return os.path.isdir(path) or path.lower().endswith((".mcap", ".db3"))


def _check_arguments(args: argparse.Namespace) -> str | None:
    import math

    if not (math.isfinite(args.radius) and 0 < args.radius <= 1.0):
        return f"--radius: expected a number > 0 and at most 1 m (a wider box proves nothing), got {args.radius!r}"
    if args.refine_steps < 0:
        return f"--refine-steps: expected >= 0, got {args.refine_steps}"
    if args.budget is not None and not (math.isfinite(args.budget) and args.budget > 0):
        return f"--budget: expected a finite number > 0 (seconds), got {args.budget!r}"
    return output_problem(args.output, "--output")


def _load(args: argparse.Namespace):
    from .measurements import CalibrationDataError, load_measurements

    if _is_bag(args.measurements):
        import importlib.util

        if importlib.util.find_spec("rosbags") is None:
            raise CalibrationDataError(f"{args.measurements}: reading a bag needs the 'ros' extra (rosbags): "
                                       "pip install 'gough_dk_ros[ros]'")
        from .bag import read_bag

        m = read_bag(args.measurements, pose_topic=args.pose_topic, legs_topic=args.legs_topic,
                     tolerance_s=args.sync_tolerance).measurements
    else:
        m = load_measurements(args.measurements)
    return m.with_errors(position=args.position_error, reading=args.reading_error, axis=args.axis_error,
                         angle=args.angle_error)


REFINE_BUDGET_S = 60.0
"""Each leg's budget when ``--refine-steps`` is given without ``--budget``:
§V's refinement of a leg can run for minutes, without a word between legs."""

def _header(names) -> str:
    """The per-leg table's header: the certified radius of each parameter
    [µm], and on a second line its share of the initial radius."""
    return " " * 18 + " ".join(f"{n:>8}" for n in names) + "   iterations, time"


def _row(o, share, set_share=None) -> str:
    """A leg's rows: the certified radii [µm], their shares of the initial
    radius, and (with a leg set) each coefficient's share of the initial
    box along its direction, best-determined first."""
    if o.box is None:
        return f"  leg {o.leg + 1}: INCONSISTENT after {o.iterations} iterations ({o.time_s:.2f} s)"
    rad = " ".join(f"{1e6 * r:8.1f}" for r in o.box.rad())
    of = " ".join(f"{100 * r:7.0f}%" for r in share)
    out = f"  leg {o.leg + 1}: rad [um] {rad}   {o.iterations:3d} it  {o.time_s:6.2f} s\n   of the radius {of}"
    if set_share is not None:
        out += "\n   leg set c1-c7 " + " ".join(f"{100 * r:7.0f}%" for r in set_share)
    return out


def run(args: argparse.Namespace, out=None) -> int:
    """Run the subcommand; returns the exit status."""
    from ..robot import default_robot, load_robot
    from .calibrate import PARAMETER_NAMES, calibrate, initial_box
    from .newton import NewtonSettings

    out = sys.stdout if out is None else out

    def answer(obj: dict[str, Any], status: int) -> int:
        return write_answer(out, obj, status)

    import importlib.util

    if importlib.util.find_spec("scipy") is None:
        return answer({"error": "calibrate needs scipy: pip install 'gough_dk_ros[calibrate]'"}, 2)
    why = _check_arguments(args)
    if why is not None:
        return answer({"error": why}, 2)
    try:
        path = args.initial or getattr(args, "robot", None)
        robot = load_robot(path) if path is not None else default_robot()
        m = _load(args)
        budget = args.budget
        if budget is None and args.refine_steps > 0:  # refinement can run for minutes a leg: bounded by default
            budget = REFINE_BUDGET_S
            if not args.no_progress:
                print(f"refinement: {args.refine_steps} steps, at most {budget:g} s a leg (--budget to change)",
                      file=sys.stderr, flush=True)
        settings = NewtonSettings(refine_steps=args.refine_steps, budget_s=budget)

        def progress(i, o):
            if not args.no_progress:
                initial = initial_box(robot, o.leg, args.radius).rad()
                sets = None if o.leg_set is None else o.leg_set.coefficient_box().rad() / (np.abs(o.leg_set.basis).T @ initial)
                print(_row(o, o.box.rad() / initial if o.box is not None else None, sets), file=sys.stderr, flush=True)

        if not args.no_progress:
            print(f"calibrating {robot.name!r} from {len(m)} records of {m.source}", file=sys.stderr)
            print(_header(PARAMETER_NAMES), file=sys.stderr, flush=True)
        result = calibrate(robot, m, radius=args.radius, settings=settings, progress=progress)
        summary = result.summary()
        if "advice" in summary and not args.no_progress:
            loose = summary["undetermined_directions"] or summary["undetermined"]
            print(f"note: {summary['advice']}" + (f" Not determined: {'; '.join(loose)}." if loose else ""), file=sys.stderr)
        if not result.consistent:
            return answer({"error": result.inconsistent_message(), **summary}, 1)
        text = yaml.safe_dump(result.to_yaml_dict(args.name), sort_keys=False)
        header = (f"# Calibrated by gough-dk calibrate from {len(m)} records ({m.source}).\n"
                  "# Each coordinate is nominal ± tolerance: the certified enclosure of every geometry\n"
                  "# within the initial box that fits the measurements within their error bounds;\n"
                  "# leg_sets holds the same enclosure per leg as an affine set (centre + basis c, c in the\n"
                  "# coefficient box), which keeps the combinations the data fixed: certify uses it.\n")
        with open(args.output, "w", encoding="utf-8") as fh:
            fh.write(header + text)
        load_robot(args.output)  # what we wrote loads (the node reads it the same way)
    except GoughDKError as exc:
        return answer({"error": str(exc)}, 2)
    except KeyboardInterrupt:
        return 130
    return answer({"output": args.output, **summary}, 0)
