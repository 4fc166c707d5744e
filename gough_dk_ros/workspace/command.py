"""``gough-dk check-workspace WORKSPACE.yaml``: one JSON result on stdout.

Progress (boxes done and left, volume proved) on stderr while it runs;
``--plot FILE.png`` draws a cross-section of the proved-regular, singular and
unresolved boxes. ``--workers N`` runs the rounds on a Dask ``LocalCluster``
of N processes, ``--scheduler tcp://HOST:PORT`` on a running cluster; the
verdict is the same either way. Exit status: 0 singularity-free (and
reachable, unless ``--no-reach``), 1 anything else (a singularity, an
unreachable pose, or unresolved boxes), 2 bad input (``{"error": ...}``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import Any

import numpy as np

from ..errors import GoughDKError
from ..textio import PLOT_FORMATS, output_problem
from ..textio import answer as write_answer

__all__ = ["add_parser", "run"]

SECTIONS = ("x", "y", "z", "roll", "pitch", "yaw")


def add_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "check-workspace",
        help="prove a box of poses singularity-free and reachable for every geometry within the tolerances",
        description=(
            "Certified workspace check (Merlet §5.1): det J⁻¹ keeps one sign over the whole workspace box for\n"
            "every geometry within the robot's tolerances (SINGULARITY_FREE), or a pose q1 and a box q2 of\n"
            "opposite proved signs (SINGULAR), or the unresolved boxes (UNDECIDED); and whether every pose\n"
            "has its legs within the stroke and the joint cones. The workspace file: see docs in\n"
            "gough_dk_ros/workspace/files.py or the README. Exit status: 0 singularity-free and reachable,\n"
            "1 otherwise, 2 bad input."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common],
    )
    p.add_argument("workspace", metavar="WORKSPACE.yaml", help="the workspace file")
    p.add_argument("--geometry", choices=("intervals", "variables", "auto"), help="D, V or auto (default: the file's, else auto)")
    p.add_argument("--tolerance", type=float, metavar="M", help="± on every base and platform coordinate [m] (overrides the file)")
    p.add_argument("--budget", type=float, metavar="S", help="deadline for the whole check [s] (default: the file's, else 600)")
    p.add_argument("--rex-rohn", action="store_true", help="add the Rex-Rohn vertex test after a failed Perron test")
    p.add_argument("--no-reach", action="store_true", help="skip the reachability check")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="run on a Dask LocalCluster of N worker processes")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on a running Dask cluster")
    p.add_argument("--plot", metavar="FILE.png", help="draw a cross-section of the boxes")
    p.add_argument("--section", default="x,y", help="the two coordinates of the --plot section (default x,y)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


class _Progress:
    """tqdm on stderr: boxes done and left, volume proved (when stderr is a
    terminal, as for ``replay``; ``--no-progress`` switches it off)."""

    def __init__(self, enabled: bool):
        self.bar = None
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm
            except ImportError:
                return
            self.bar = tqdm(total=0, unit="box", file=sys.stderr, desc="check-workspace", leave=False)

    def __call__(self, done: int, left: int, volume: float) -> None:
        if self.bar is not None:
            self.bar.total = done + left
            self.bar.n = done
            self.bar.set_postfix(left=left, proved=f"{100 * min(volume, 1.0):.1f}%")
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _check_arguments(args: argparse.Namespace) -> str | None:
    import math

    if args.tolerance is not None and not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        return f"--tolerance: expected a finite number >= 0 (metres), got {args.tolerance!r}"
    if args.budget is not None and not (math.isfinite(args.budget) and args.budget > 0):
        return f"--budget: expected a finite number > 0 (seconds), got {args.budget!r}"
    if args.workers is not None and args.workers < 1:
        return f"--workers: expected >= 1, got {args.workers}"
    axes = args.section.split(",")
    if len(axes) != 2 or any(a not in SECTIONS for a in axes) or axes[0] == axes[1]:
        return f"--section: expected two different names of {', '.join(SECTIONS)}, like x,y; got {args.section!r}"
    return output_problem(args.plot, "--plot", endings=PLOT_FORMATS, needs="matplotlib")


def run(args: argparse.Namespace, out=None) -> int:
    from ..robot import default_robot, load_robot
    from .check import SINGULARITY_FREE, check_workspace
    from .files import load_workspace

    out = sys.stdout if out is None else out

    def answer(obj: dict[str, Any], status: int) -> int:
        return write_answer(out, obj, status)

    why = _check_arguments(args)
    if why is not None:
        return answer({"error": why}, 2)
    progress = _Progress(not args.no_progress)
    try:
        robot = load_robot(args.robot) if getattr(args, "robot", None) is not None else default_robot()
        wf = load_workspace(args.workspace)
        tol = args.tolerance if args.tolerance is not None else wf.tolerance
        if tol is not None:
            robot = dataclasses.replace(robot, base_tolerance=np.full((6, 3), tol), platform_tolerance=np.full((6, 3), tol))
        kwargs = dict(geometry=args.geometry or wf.geometry or "auto", budget_s=args.budget or wf.budget_s or 600.0,
                      rex_rohn=args.rex_rohn, reach=not args.no_reach, keep_leaves=args.plot is not None, progress=progress)
        if args.workers is not None or args.scheduler is not None:
            from .distributed import cluster, dask_mapper

            with cluster(workers=args.workers, scheduler=args.scheduler) as client:
                result = check_workspace(robot, wf.workspace, mapper=dask_mapper(client), **kwargs)
        else:
            result = check_workspace(robot, wf.workspace, **kwargs)
    except (GoughDKError, ImportError, OSError) as exc:
        progress.close()
        return answer({"error": str(exc)}, 2)
    except KeyboardInterrupt:
        progress.close()
        return 130
    progress.close()
    payload = result.as_dict()
    if args.plot is not None:
        plot_section(args.plot, result, wf.workspace, tuple(args.section.split(",")))
        payload["plot"] = args.plot
    ok = result.status == SINGULARITY_FREE and (args.no_reach or result.reachable is True)
    return answer(payload, 0 if ok else 1)


def plot_section(path: str, result, workspace, axes: tuple[str, str]) -> None:
    """Write :func:`section_figure` to ``path``."""
    import matplotlib.pyplot as plt

    fig = section_figure(result, workspace, axes)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section_figure(result, workspace, axes: tuple[str, str]):
    """The leaves that meet the section through the workspace centre, or
    through the witness box's centre (the other four coordinates at those
    values, written under the title), coloured by verdict, as in the paper's
    figures; with the witness's ``q1`` and the certified unreachable pose
    marked where there are ones (each projected on the section)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    i, j = SECTIONS.index(axes[0]), SECTIONS.index(axes[1])
    w = result.witness
    centre = workspace.centre if w is None else 0.5 * (w.q2_lo + w.q2_hi)  # through the witness when there is one
    others = [k for k in range(6) if k not in (i, j)]
    colours = {"proved": ("tab:green", "proved regular"), "witness": ("tab:red", "singular witness q2"),
               "undecided": ("0.45", "unresolved"), "pending": ("0.85", "not explored (stopped at the witness)")}
    scale = [1e3 if k < 3 else 180 / np.pi for k in range(6)]
    unit = lambda k: "mm" if k < 3 else "deg"  # noqa: E731
    fig, ax = plt.subplots(figsize=(5.5, 5.4))
    seen = set()
    for kind, lo, hi in result.leaves:
        if not all(lo[k] <= centre[k] <= hi[k] for k in others):
            continue
        colour, label = colours[kind]
        ax.add_patch(Rectangle((lo[i] * scale[i], lo[j] * scale[j]), (hi[i] - lo[i]) * scale[i], (hi[j] - lo[j]) * scale[j],
                               facecolor=colour, edgecolor="k", lw=0.3, alpha=0.8, label=None if kind in seen else label))
        seen.add(kind)
    marks = []
    if w is not None:
        marks.append((w.q1, dict(marker="o", color="tab:blue", label="q1 (the other sign; projected)")))
    if result.unreachable_pose is not None:
        marks.append((result.unreachable_pose, dict(marker="X", color="tab:purple", label="unreachable pose (projected)")))
    for q, style in marks:
        ax.plot([q[i] * scale[i]], [q[j] * scale[j]], ls="none", ms=9, mec="k", clip_on=False, zorder=5, **style)
    ax.set_xlim(workspace.lo[i] * scale[i], workspace.hi[i] * scale[i])
    ax.set_ylim(workspace.lo[j] * scale[j], workspace.hi[j] * scale[j])
    ax.set_xlabel(f"{axes[0]} ({unit(i)})")
    ax.set_ylabel(f"{axes[1]} ({unit(j)})")
    fixed = ", ".join(f"{SECTIONS[k]} = {centre[k] * scale[k]:.4g} {unit(k)}" for k in others)
    where = "workspace centre" if w is None else "witness box q2"
    reach = {True: ", reachable", False: ", not reachable"}.get(result.reachable, "")  # None: not checked, or undecided
    ax.set_title(f"{result.status}{reach}: section through the {where}\n{fixed}", fontsize=8)
    if seen or marks:  # below the axes, so that it covers no box
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.tight_layout()
    return fig
