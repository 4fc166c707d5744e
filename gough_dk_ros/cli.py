"""``gough-dk``: the command line. Most subcommands are JSON-lines filters.

Each non-blank line on stdin is one JSON object; each gives exactly one line
on stdout, flushed at once so the tool works in pipes and interactively::

    $ echo '{"position": [0, 0, 0.5], "orientation": [0, 0, 0, 1]}' | gough-dk ik
    {"lengths": [0.5078..., ...]}

A malformed line gives ``{"error": "<field>: <what is wrong>"}`` and the
stream goes on; the exit status is then 1. Exit status 2 means the command
line or the robot file was bad, and no line was read.

Like a ROS node's ``main``, :func:`main` owns the process: it parses
arguments, loads the robot, builds one :class:`~gough_dk_ros.solver.DKSolver`
and runs the loop. The rooms it dispatches to:

- :mod:`gough_dk_ros.jsonlines`: the JSON-lines commands (``ik``,
  ``certify``, ``solve-all``, ``solve-regions``): schemas, strict request
  checks, answers;
- :mod:`gough_dk_ros.calibration.command`: ``calibrate``;
- :mod:`gough_dk_ros.calibration.plan_command`: ``calibration-plan``;
- :mod:`gough_dk_ros.workspace.command`: ``check-workspace``;
- :mod:`gough_dk_ros.ros.command`: ``replay`` and ``play``.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
from typing import Sequence, TextIO

from .calibration import command as calibration_command
from .calibration import plan_command
from .errors import GoughDKError
from .jsonlines import COMMANDS, Command, handle_line
from .robot import default_robot, load_robot
from .ros import command as bag_command
from .solver import DKSolver
from .textio import EXIT_BAD_LINE, EXIT_OK, EXIT_USAGE, PROG
from .workspace import command as workspace_command

__all__ = ["Command", "COMMANDS", "EXIT_OK", "EXIT_BAD_LINE", "EXIT_USAGE", "build_parser", "handle_line", "main"]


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
    bag_command.add_parser(sub, common)
    calibration_command.add_parser(sub, common)
    plan_command.add_parser(sub, common)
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
    if args.command in bag_command.BAG_COMMANDS:
        return bag_command.run(args)
    if args.command == "calibrate":
        return calibration_command.run(args, stdout)
    if args.command == "calibration-plan":
        return plan_command.run(args, stdout)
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
