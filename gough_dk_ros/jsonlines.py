"""The JSON-lines commands of ``gough-dk`` (``ik``, ``certify``, ``solve-all``,
``solve-regions``): each request line checked strictly, one library call,
one JSON answer line.

Requests are checked strictly, so that a typo never passes silently:
unknown and duplicated keys, JSON types other than the schema's (``true``
is not a number, ``null`` is not a default: omit the key), wrong array
lengths and non-finite numbers (Python's ``json`` accepts ``NaN`` and
``Infinity``) are all rejected, naming the field. The schemas are in
:data:`COMMANDS` and in ``gough-dk --help``. :func:`handle_line` is the
per-line work, between the two adapters; the process around it is
:mod:`gough_dk_ros.cli`.
"""

from __future__ import annotations

import difflib
import json
import sys
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .errors import GoughDKError, InputError
from .kinematics import Pose, inverse_kinematics, make_pose
from .results import CertifyResult, RegionsResult, SolutionRegion, SolveAllResult, Solution
from .solver import DEFAULT_CERTIFY_BUDGET_S, DEFAULT_REGION_PRECISION, DEFAULT_SOLVE_ALL_BUDGET_S, DKSolver
from .textio import finite_number

__all__ = ["Command", "COMMANDS", "handle_line"]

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
    x = finite_number(value, path, InputError, _describe)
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
