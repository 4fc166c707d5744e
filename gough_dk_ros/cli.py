"""``gough-dk``: the solver as a JSON-lines filter.

Each non-blank line on stdin is one JSON object; each gives exactly one line
on stdout, flushed at once so the tool works in pipes and interactively::

    $ echo '{"position": [0, 0, 0.5], "orientation": [0, 0, 0, 1]}' | gough-dk ik
    {"lengths": [0.5078..., ...]}

A malformed line gives ``{"error": "<field>: <what is wrong>"}`` and the
stream goes on; the exit status is then 1. Exit status 2 means the command
line or the robot file was bad, and no line was read.

Requests are checked strictly, so that a typo never passes silently:
unknown and duplicated keys, JSON types other than the schema's (``true``
is not a number, ``null`` is not a default: omit the key), wrong array
lengths and non-finite numbers (Python's ``json`` accepts ``NaN`` and
``Infinity``) are all rejected, naming the field. The schemas are in
:data:`COMMANDS` and in ``gough-dk --help``.

Like a ROS node's ``main``, :func:`main` owns the
process: it parses arguments, loads the robot, builds one
:class:`~gough_dk_ros.solver.DKSolver` and runs the loop; the per-line work
is one library call between two adapters (:func:`handle_line`).
"""

from __future__ import annotations

import argparse
import difflib
import io
import json
import math
import os
import sys
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence, TextIO

import numpy as np

from .calibration import command as calibration_command
from .errors import GoughDKError, InputError
from .kinematics import Pose, inverse_kinematics, make_pose
from .workspace import command as workspace_command
from .results import CertifyResult, RegionsResult, SolutionRegion, SolveAllResult, Solution
from .robot import default_robot, load_robot
from .solver import DEFAULT_CERTIFY_BUDGET_S, DEFAULT_REGION_PRECISION, DEFAULT_SOLVE_ALL_BUDGET_S, DKSolver

__all__ = ["Command", "COMMANDS", "EXIT_OK", "EXIT_BAD_LINE", "EXIT_USAGE", "build_parser", "handle_line", "main"]

PROG = "gough-dk"

EXIT_OK = 0
"""Every line was answered."""
EXIT_BAD_LINE = 1
"""At least one line got an ``{"error": ...}`` answer (or stdout was closed)."""
EXIT_USAGE = 2
"""Bad command line or robot file (argparse's own usage status)."""

_JSON_TYPES: tuple[tuple[type, str], ...] = (
    (bool, "boolean"),  # before int: bool is an int subclass
    (int, "number"),
    (float, "number"),
    (str, "string"),
    (list, "array"),
    (dict, "object"),
)


# --------------------------------------------------------------------------- #
# Request validation (JSON values -> Python values, or InputError naming the field)
# --------------------------------------------------------------------------- #
def _describe(value: Any) -> str:
    """JSON type and a short JSON rendering of ``value``, for error messages."""
    if value is None:
        return "null"
    kind = next((name for t, name in _JSON_TYPES if isinstance(value, t)), type(value).__name__)
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return text if kind in ("boolean", "number") else f"{kind} {text}"


def _number(value: Any, path: str, *, minimum: float | None = None, positive: bool = False) -> float:
    """A finite JSON number (not a boolean) as float, optionally bounded below."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{path}: expected a number, got {_describe(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise InputError(f"{path}: number too large: {_describe(value)}") from None
    if not math.isfinite(x):
        raise InputError(f"{path}: must be a finite number, got {json.dumps(x)}")
    if positive and not x > 0:
        raise InputError(f"{path}: must be > 0, got {x!r}")
    if minimum is not None and x < minimum:
        raise InputError(f"{path}: must be >= {minimum:g}, got {x!r}")
    return x


def _vector(value: Any, path: str, n: int, *, minimum: float | None = None) -> list[float]:
    """An array of exactly ``n`` finite numbers."""
    if not isinstance(value, list):
        raise InputError(f"{path}: expected an array of {n} numbers, got {_describe(value)}")
    if len(value) != n:
        raise InputError(f"{path}: expected an array of {n} numbers, got {len(value)} element(s)")
    return [_number(v, f"{path}[{i}]", minimum=minimum) for i, v in enumerate(value)]


def _boolean(value: Any, path: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(f"{path}: expected true or false, got {_describe(value)}")
    return value


def _object(value: Any, path: str, required: Sequence[str], optional: Sequence[str] = ()) -> Mapping[str, Any]:
    """A JSON object whose keys are all in ``required`` + ``optional`` and
    which has every key of ``required``. Unknown keys are reported first, with
    the closest allowed key, since a typo also makes a required key missing."""
    where = path or "request"
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected a JSON object, got {_describe(value)}")
    allowed = (*required, *optional)
    prefix = f"{path}." if path else ""
    for key in value:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f'did you mean "{prefix}{close[0]}"? ' if close else ""
            raise InputError(f'unknown key "{prefix}{key}" ({hint}allowed: {", ".join(allowed)})')
    for key in required:
        if key not in value:
            raise InputError(f'missing required key "{prefix}{key}"')
    return value


def _pose(value: Any, path: str) -> Pose:
    """``{"position": [3], "orientation": [4]}`` (``path`` "" for the top level)."""
    obj = _object(value, path, ("position", "orientation"))
    prefix = f"{path}." if path else ""
    position = _vector(obj["position"], f"{prefix}position", 3)
    orientation = _vector(obj["orientation"], f"{prefix}orientation", 4)
    try:
        return make_pose(position, orientation)
    except InputError as exc:
        raise InputError(f"{path}: {exc}" if path else str(exc)) from None


def _optional(obj: Mapping[str, Any], key: str, check: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``check(obj[key], key, ...)``, or None when the key is absent."""
    return check(obj[key], key, *args, **kwargs) if key in obj else None


# --------------------------------------------------------------------------- #
# Result adapters (library results -> JSON values)
# --------------------------------------------------------------------------- #
def _bounds(b: Any) -> list[list[float]] | None:
    return None if b is None else [[float(lo), float(hi)] for lo, hi in b]


def _solution(sol: Solution) -> dict[str, Any]:
    """The schema's three keys of :meth:`Solution.to_dict`."""
    d = sol.to_dict()
    return {"pose": d["pose"], "position_bounds": d["position_bounds"], "orientation_bound": float(d["orientation_bound"])}


def _certify_out(res: CertifyResult) -> dict[str, Any]:
    return {
        "status": res.status.value,
        "pose": None if res.pose is None else res.pose.to_dict(),
        "position_bounds": _bounds(res.position_bounds),
        "orientation_bound": None if res.orientation_bound is None else float(res.orientation_bound),
        "solutions": [_solution(s) for s in res.solutions],
        "reason": res.reason,
        "time_s": float(res.time_s),
        "boxes": int(res.boxes),
        "complete": bool(res.complete),
    }


def _solve_all_out(res: SolveAllResult) -> dict[str, Any]:
    return {
        "solutions": [_solution(s) for s in res.solutions],
        "complete": bool(res.complete),
        "time_s": float(res.time_s),
        "unresolved": int(res.unresolved),
        "boxes": int(res.boxes),
        "reason": res.reason,
    }


def _region(reg: SolutionRegion) -> dict[str, Any]:
    b = reg.bpoints
    return {
        "status": reg.status.value,
        "bpoints": [[[float(lo), float(hi)] for lo, hi in zip(b.lo[k], b.hi[k])] for k in range(3)],
        "precision": [float(v) for v in reg.precision],
        "position_bounds": _bounds(reg.position_bounds),
        "pose": None if reg.pose is None else reg.pose.to_dict(),
        "leaves": int(reg.leaves),
    }


def _solve_regions_out(res: RegionsResult) -> dict[str, Any]:
    return {
        "regions": [_region(g) for g in res.regions],
        "complete": bool(res.complete),
        "consistency": res.consistency,
        "time_s": float(res.time_s),
        "boxes": int(res.boxes),
        "reason": res.reason,
    }


# --------------------------------------------------------------------------- #
# Commands
# --------------------------------------------------------------------------- #
def _run_ik(solver: DKSolver, req: Mapping[str, Any]) -> dict[str, Any]:
    pose = _pose(req, "")
    lengths = inverse_kinematics(solver.robot, pose)
    if not np.isfinite(lengths).all():
        raise InputError("position: the leg lengths overflow (the platform is too far from the base)")
    return {"lengths": [float(v) for v in lengths]}


def _run_certify(solver: DKSolver, req: Mapping[str, Any]) -> dict[str, Any]:
    lengths = _vector(req["lengths"], "lengths", 6)
    errors = _optional(req, "errors", _vector, 6, minimum=0.0)
    center = _pose(req["center"], "center")
    linear = _number(req["linear_radius"], "linear_radius", minimum=0.0)
    angular = _number(req["angular_radius"], "angular_radius", minimum=0.0)
    budget = _optional(req, "budget_s", _number, positive=True)
    res = solver.certify(
        lengths, errors, center=center, linear_radius=linear, angular_radius=angular, budget_s=budget
    )
    return _certify_out(res)


def _run_solve_all(solver: DKSolver, req: Mapping[str, Any]) -> dict[str, Any]:
    lengths = _vector(req["lengths"], "lengths", 6)
    errors = _optional(req, "errors", _vector, 6, minimum=0.0)
    above = _optional(req, "above_base", _boolean)
    budget = _optional(req, "budget_s", _number, positive=True)
    res = solver.solve_all(lengths, errors, above_base=bool(above), budget_s=budget)
    return _solve_all_out(res)


def _run_solve_regions(solver: DKSolver, req: Mapping[str, Any]) -> dict[str, Any]:
    lengths = _vector(req["lengths"], "lengths", 6)
    errors = _optional(req, "errors", _vector, 6, minimum=0.0)
    precision = _optional(req, "precision", _number, positive=True)
    consistency = req.get("consistency", "3B")  # checked by solve_regions (InputError)
    above = _optional(req, "above_base", _boolean)
    budget = _optional(req, "budget_s", _number, positive=True)
    res = solver.solve_regions(
        lengths, errors, precision=DEFAULT_REGION_PRECISION if precision is None else precision,
        consistency=consistency, above_base=bool(above), budget_s=budget,
    )
    return _solve_regions_out(res)


@dataclass(frozen=True)
class Command:
    """One subcommand: its request keys, its handler and its help.

    Attributes
    ----------
    name: the subcommand.
    summary: one line for the command list.
    schema: request and answer, for ``--help``.
    required, optional: the request's keys; any other key is an error.
    run: ``run(solver, request) -> answer``; the request's keys are checked,
        its values are not (the handler checks them, naming the field).
    """

    name: str
    summary: str
    schema: str
    required: tuple[str, ...]
    optional: tuple[str, ...]
    run: Callable[[DKSolver, Mapping[str, Any]], dict[str, Any]]


_SOLUTION_SCHEMA = (
    'POSE is {"position": [3], "orientation": [qx, qy, qz, qw]};\n'
    'a solution is {"pose": POSE, "position_bounds": [[lo, hi] x 3] (m),\n'
    '  "orientation_bound": rad}: certified bounds on the platform origin and\n'
    "  on the rotation from POSE, for every length vector in the error box"
)

COMMANDS: dict[str, Command] = {
    c.name: c
    for c in (
        Command(
            "ik",
            "inverse kinematics: pose -> the 6 sensor readings",
            'in:  {"position": [x, y, z], "orientation": [qx, qy, qz, qw]}\n'
            'out: {"lengths": [6 readings, m]}',
            ("position", "orientation"),
            (),
            _run_ik,
        ),
        Command(
            "certify",
            "how many poses near a centre match the readings (unique|multiple|none|undecided)",
            'in:  {"lengths": [6], "errors": [6] (optional; default the robot\'s sensor_error),\n'
            '      "center": POSE, "linear_radius": m, "angular_radius": rad,\n'
            f'      "budget_s": s (optional, > 0; default {DEFAULT_CERTIFY_BUDGET_S:g})}}\n'
            'out: {"status": "unique"|"multiple"|"none"|"undecided",\n'
            '      "pose": POSE|null, "position_bounds": [[lo, hi] x 3]|null,\n'
            '      "orientation_bound": rad|null  (non-null only when unique),\n'
            '      "solutions": [solution, ...] (1 when unique, >= 2 when multiple, else []),\n'
            '      "reason": str, "time_s": s, "boxes": int, "complete": bool}\n'
            + _SOLUTION_SCHEMA,
            ("lengths", "center", "linear_radius", "angular_radius"),
            ("errors", "budget_s"),
            _run_certify,
        ),
        Command(
            "solve-all",
            "every certified pose matching the readings (the search domain of the legs)",
            'in:  {"lengths": [6], "errors": [6] (optional; default the robot\'s sensor_error),\n'
            '      "above_base": bool (optional, default false),\n'
            f'      "budget_s": s (optional, > 0; default {DEFAULT_SOLVE_ALL_BUDGET_S:g})}}\n'
            'out: {"solutions": [solution, ...], "complete": bool (true: none is missing),\n'
            '      "time_s": s, "unresolved": int, "boxes": int, "reason": str}\n'
            + _SOLUTION_SCHEMA,
            ("lengths",),
            ("errors", "above_base", "budget_s"),
            _run_solve_all,
        ),
        Command(
            "solve-regions",
            "enclosures of every solution region under uncertain geometry (2B/3B, hulls of connected boxes)",
            'in:  {"lengths": [6], "errors": [6] (optional), "precision": m (optional, > 0;\n'
            f'      default {DEFAULT_REGION_PRECISION:g}), "consistency": "2B"|"3B" (optional, default "3B"),\n'
            '      "above_base": bool (optional), "budget_s": s (optional, > 0)}\n'
            'out: {"regions": [region, ...], "complete": bool, "consistency": str,\n'
            '      "time_s": s, "boxes": int, "reason": str}\n'
            'a region is {"status": "proved"|"enclosed", "bpoints": [[[lo, hi] x 3] x 3] (m, rows B_r1..B_r3),\n'
            '  "precision": [9 half-widths, m], "position_bounds": [[lo, hi] x 3], "pose": POSE (estimate) or null,\n'
            '  "leaves": int}; "proved": exactly one solution in the box for every geometry and length;\n'
            '  "enclosed": region enclosed, existence not proved',
            ("lengths",),
            ("errors", "precision", "consistency", "above_base", "budget_s"),
            _run_solve_regions,
        ),
    )
}
"""The subcommands, by name."""


# --------------------------------------------------------------------------- #
# One line
# --------------------------------------------------------------------------- #
def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook`` rejecting duplicated keys (``json`` keeps the
    last one silently, which would hide a pasted-twice key like a typo)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise InputError(f'duplicate key "{key}"')
        out[key] = value
    return out


def _parse(line: str) -> Any:
    try:
        return json.loads(line, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg} at column {exc.colno}") from None
    except RecursionError:
        raise InputError("invalid JSON: nested too deeply") from None
    except GoughDKError:  # a duplicated key (_no_duplicates)
        raise
    except ValueError:  # an integer longer than Python converts (sys.get_int_max_str_digits())
        raise InputError(f"invalid JSON: a number with more than {sys.get_int_max_str_digits()} digits") from None


def handle_line(command: Command, solver: DKSolver, line: str, *, show_traceback: bool = False) -> tuple[str, bool]:
    """Answer one request line.

    Returns
    -------
    (text, ok): the answer as one line of JSON (no newline), and False when
    it is an ``{"error": ...}`` answer. Never raises for a bad line: a
    :class:`GoughDKError` gives its message; any other exception is a bug
    and gives ``"internal error: <type>: <message>"`` (with the traceback on
    stderr when ``show_traceback``).
    """
    try:
        req = _object(_parse(line), "", command.required, command.optional)
        with np.errstate(all="ignore"):  # overflows are reported as errors, not as warnings on stderr
            answer = command.run(solver, req)
        return json.dumps(answer, allow_nan=False), True
    except GoughDKError as exc:
        message = str(exc)
    except Exception as exc:  # a bug: report it on the line, keep the stream alive
        if show_traceback:
            traceback.print_exc(file=sys.stderr)
        message = f"internal error: {type(exc).__name__}: {exc}"
    return json.dumps({"error": message}), False


# --------------------------------------------------------------------------- #
# Process
# --------------------------------------------------------------------------- #
def build_parser() -> argparse.ArgumentParser:
    """The argument parser; each subcommand's help holds its schema."""
    epilog = "\n\n".join(f"{c.name}:\n{c.schema}" for c in COMMANDS.values())
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Certified direct kinematics of a Gough-Stewart platform as a JSON-lines filter:\n"
            "one JSON object per stdin line, one JSON line per answer on stdout (blank lines\n"
            'are skipped). A malformed line is answered {"error": "..."} and the stream goes\n'
            "on. Units: metres, radians, seconds; quaternions (x, y, z, w).\n"
            "Exit status: 0 all lines answered, 1 some line failed, 2 bad arguments or robot."
        ),
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_common_options(parser)
    common = argparse.ArgumentParser(add_help=False)
    _add_common_options(common, after_command=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for c in COMMANDS.values():
        sub.add_parser(
            c.name,
            help=c.summary,
            description=f"{c.summary}\n\n{c.schema}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
            parents=[common],
        )
    _add_bag_commands(sub, common)
    calibration_command.add_parser(sub, common)
    workspace_command.add_parser(sub, common)
    return parser


def _add_common_options(parser: argparse.ArgumentParser, after_command: bool = False) -> None:
    """``--robot`` and ``--traceback``, accepted before or after the
    subcommand: after it (``after_command``) their default is SUPPRESS, so
    that a value given before the subcommand is not overwritten."""
    default = {"default": argparse.SUPPRESS} if after_command else {}
    parser.add_argument("--robot", metavar="FILE", help="robot model (YAML); default: the embedded robot", **default)
    parser.add_argument(
        "--traceback", action="store_true", help="print the traceback of internal errors to stderr", **default
    )


# --------------------------------------------------------------------------- #
# Bag subcommands (not JSON-lines filters; they need the `ros` extra)
# --------------------------------------------------------------------------- #
BAG_COMMANDS = ("replay", "play")
"""Subcommands that work on rosbag2 bags (:mod:`gough_dk_ros.ros.bags`)."""


def _add_bag_commands(sub: Any, common: argparse.ArgumentParser) -> None:
    replay = sub.add_parser(
        "replay",
        help="run a bag's legs messages through the node's logic offline; summary, output bag, plot",
        description=(
            "Read a rosbag2 bag (MCAP or sqlite3), run every legs message (sensor_msgs/JointState)\n"
            "through the node's per-sample logic (no DDS), and print: samples, verdict counts,\n"
            "stops, solve time p50/p99 and, when the bag has ground_truth at the same stamps, the\n"
            "largest error of the certified poses and whether the truth was always inside the bounds.\n"
            "Exit status: 0 done, 1 the truth was outside the certified bounds, 2 bad arguments or bag."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common],
    )
    replay.add_argument("bag", metavar="BAG", help="bag folder, or a bare .mcap / .db3 file")
    replay.add_argument("--out", metavar="OUT_BAG", help="write pose, pose_with_bounds and stop to this new bag")
    replay.add_argument("--out-storage", choices=("mcap", "sqlite3"), default="mcap", help="storage of --out (default mcap)")
    replay.add_argument("--plot", metavar="FILE.png", help="draw enclosure size, verdicts and solve time against time")
    replay.add_argument(
        "--params", metavar="FILE.yaml",
        help="the node's parameter file (as for --ros-args --params-file): tracker settings, initial_pose, ...",
    )
    replay.add_argument("--legs-topic", default="legs", help="input topic (default legs, in any namespace)")
    replay.add_argument("--truth-topic", default="ground_truth", help="truth topic (default ground_truth)")
    replay.add_argument("--no-progress", action="store_true", help="no progress bar")
    resets = replay.add_mutually_exclusive_group()
    resets.add_argument(
        "--reset-after", type=float, metavar="SECONDS",
        help="analysis mode: relocalise SECONDS after each stop, as an operator would, and list every episode "
             "(default: the node's own behaviour, the stop stays latched)",
    )
    resets.add_argument("--auto-reset", action="store_true", help="--reset-after 0: relocalise at the next sample")
    play = sub.add_parser(
        "play",
        help="republish a bag's raw messages into the live ROS graph at the recorded rate",
        description=(
            "Republish the raw CDR of a rosbag2 bag at the recorded rate (times --rate), for a\n"
            "live node to consume. Publishers are reliable; a topic recorded as transient-local\n"
            "(the latched stop) is offered transient-local. Exit status: 0 done, 2 bad arguments or bag."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common],
    )
    play.add_argument("bag", metavar="BAG", help="bag folder, or a bare .mcap / .db3 file")
    play.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1: the recorded rate)")
    play.add_argument("--topics", nargs="+", metavar="TOPIC", help="topics to play (default all)")
    play.add_argument("--wait", type=float, default=2.0, metavar="S", help="wait up to S s for a subscriber (default 2)")
    play.add_argument("--clock", action="store_true", help="also publish the bag time on /clock (for use_sim_time:=true)")


PLAY_CLOCK_NOTE = (
    "\nnote: without --clock the messages carry their recorded stamps while a live node judges them on its\n"
    "own clock: to dk_node they are old (stale input) or, once it has stopped, only kept for a reset. To\n"
    "drive a node with a bag, play with --clock and start the node with -p use_sim_time:=true; to run the\n"
    "node's logic on a bag, use `gough-dk replay` instead."
)
"""What ``gough-dk play`` adds after its count when ``--clock`` is off."""

_BAG_NEEDS = {"replay": ("rosbags", "rclpy", "sensor_msgs"), "play": ("rosbags", "rclpy")}
"""The packages of the ``ros`` extra each bag subcommand imports."""


def _missing_extra(command: str) -> str | None:
    """The first package of the ``ros`` extra that ``command`` needs and
    that is not installed, or None."""
    import importlib.util

    for name in _BAG_NEEDS[command]:
        try:
            if importlib.util.find_spec(name) is None:
                return name
        except (ImportError, ValueError):
            return name
    return None


def _check_bag_arguments(args: argparse.Namespace) -> str | None:
    """Why the numbers or output paths of ``replay`` or ``play`` cannot be
    used, or None: checked before the run, so that a typo does not cost a
    whole replay."""
    from .textio import PLOT_FORMATS, output_problem

    def non_negative(option: str, value: float | None) -> str | None:
        if value is not None and not (math.isfinite(value) and value >= 0):
            return f"{option}: expected a finite number >= 0 (seconds), got {value!r}"
        return None

    if args.command == "play":
        if not (math.isfinite(args.rate) and args.rate > 0):
            return f"--rate: expected a finite number > 0, got {args.rate!r}"
        return non_negative("--wait", args.wait)
    return (non_negative("--reset-after", args.reset_after)
            or output_problem(args.plot, "--plot", endings=PLOT_FORMATS, needs="matplotlib")
            or output_problem(args.out, "--out", new_folder=True))


def _run_bag_command(args: argparse.Namespace) -> int:
    """``replay`` and ``play``; the bag modules are imported only here."""
    missing = _missing_extra(args.command)
    if missing is not None:
        print(f"{PROG}: {args.command} needs the 'ros' extra ({missing} is not installed): "
              "pip install 'gough_dk_ros[ros]'", file=sys.stderr)
        return EXIT_USAGE
    from .ros import bags

    why = _check_bag_arguments(args)
    if why is not None:
        print(f"{PROG}: {why}", file=sys.stderr)
        return EXIT_USAGE
    try:
        if args.command == "play":
            n = bags.play(args.bag, rate=args.rate, topics=args.topics, wait_s=args.wait, clock=args.clock)
            print(f"published {n} messages" + ("" if args.clock else PLAY_CLOCK_NOTE))
            return EXIT_OK
        robot_file = getattr(args, "robot", None)
        robot = load_robot(robot_file) if robot_file is not None else None
        summary = bags.replay(
            args.bag, out_bag=args.out, out_storage=args.out_storage, plot=args.plot, robot=robot,
            params=bags.load_params(args.params) if args.params else None,
            legs_topic=args.legs_topic, truth_topic=args.truth_topic, progress=not args.no_progress,
            reset_after_s=0.0 if args.auto_reset else args.reset_after,
        )
    except GoughDKError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    print(summary.format())
    return EXIT_BAD_LINE if summary.truth_inside is False else EXIT_OK


def _default_stdin() -> TextIO:
    """stdin as UTF-8 text in which an undecodable byte becomes U+FFFD, so
    that it fails as its own line instead of ending the stream. Lines end at
    ``\n`` only: a stray ``\r`` inside a request stays in it (and fails it)
    instead of splitting it in two."""
    buffer = getattr(sys.stdin, "buffer", None)
    if buffer is None:
        return sys.stdin
    return io.TextIOWrapper(buffer, encoding="utf-8", errors="replace", newline="\n")


def main(argv: Sequence[str] | None = None, stdin: TextIO | None = None, stdout: TextIO | None = None) -> int:
    """Run ``gough-dk``; returns the exit status (see the module docstring).

    ``argv`` defaults to ``sys.argv[1:]``, ``stdin`` and ``stdout`` to the
    process's streams. When the reader of the output goes away (``| head``)
    every command stops quietly, with status 1.
    """
    try:
        return _run(argv, stdin, stdout)
    except BrokenPipeError:
        if stdout is None:  # keep the interpreter's final flush from failing again
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BAD_LINE


def _run(argv: Sequence[str] | None, stdin: TextIO | None, stdout: TextIO | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help or a usage error, already printed
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if args.command in BAG_COMMANDS:
        return _run_bag_command(args)
    if args.command == "calibrate":
        return calibration_command.run(args, stdout)
    if args.command == "check-workspace":
        return workspace_command.run(args, stdout)
    try:
        robot = load_robot(args.robot) if getattr(args, "robot", None) is not None else default_robot()
        solver = DKSolver(robot)
    except GoughDKError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    command = COMMANDS[args.command]
    src = _default_stdin() if stdin is None else stdin
    out = sys.stdout if stdout is None else stdout
    status = EXIT_OK
    try:
        for line in iter(src.readline, ""):
            if not line.strip():
                continue
            text, ok = handle_line(command, solver, line, show_traceback=getattr(args, "traceback", False))
            if not ok:
                status = EXIT_BAD_LINE
            out.write(text + "\n")
            out.flush()
    except KeyboardInterrupt:
        return 130
    return status
