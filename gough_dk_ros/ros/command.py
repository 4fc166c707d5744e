"""``gough-dk replay`` and ``gough-dk play``: the bag subcommands.

They are not JSON-lines filters, and they need the ``ros`` extra: the bag
modules (:mod:`gough_dk_ros.ros.bags`, rosbags, rclpy's messages) are
imported only when one runs, so that ``gough-dk`` starts without them and
says which package is missing. Numbers and output paths are checked before
the bag is read.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..errors import GoughDKError
from ..robot import load_robot
from ..textio import EXIT_BAD_LINE, EXIT_OK, EXIT_USAGE, PLOT_FORMATS, PROG, output_problem

__all__ = ["BAG_COMMANDS", "PLAY_CLOCK_NOTE", "add_parser", "run"]


BAG_COMMANDS = ("replay", "play")
"""Subcommands that work on rosbag2 bags (:mod:`gough_dk_ros.ros.bags`)."""


def add_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``replay`` and ``play`` subcommands, on ``gough-dk``'s parser."""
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


def run(args: argparse.Namespace) -> int:
    """``replay`` and ``play``; the bag modules are imported only here."""
    missing = _missing_extra(args.command)
    if missing is not None:
        print(f"{PROG}: {args.command} needs the 'ros' extra ({missing} is not installed): "
              "pip install 'gough_dk_ros[ros]'", file=sys.stderr)
        return EXIT_USAGE
    from . import bags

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
