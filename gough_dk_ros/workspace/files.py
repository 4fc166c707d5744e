"""Workspace files (YAML) for ``gough-dk check-workspace``::

    # x, y, z in metres; roll, pitch, yaw in radians (or degrees with
    # angle_unit: deg), R = Rz(yaw) Ry(pitch) Rx(roll)
    workspace:
      x: [-0.05, 0.05]
      y: [-0.05, 0.05]
      z: [0.45, 0.50]
      roll: [-5, 5]
      pitch: [-5, 5]
      yaw: [-5, 5]
    angle_unit: deg        # optional: rad (default) or deg
    tolerance: 0.0005      # optional: ± on every base and platform coordinate [m],
                           # replacing the robot file's tolerances
    geometry: auto         # optional: intervals (D), variables (V) or auto
    budget_s: 600          # optional: a deadline for the whole check [s]

Every error is an :class:`~gough_dk_ros.errors.InputError` naming the file
and the key.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..textio import finite_number, read_yaml
from .check import GEOMETRY_MODES, POSE_NAMES, Workspace

__all__ = ["WorkspaceFile", "load_workspace"]

_KEYS = ("workspace", "angle_unit", "tolerance", "geometry", "budget_s")


@dataclass(frozen=True)
class WorkspaceFile:
    """What a workspace file holds."""

    workspace: Workspace
    tolerance: float | None
    geometry: str | None
    budget_s: float | None


def _number(value: Any, where: str) -> float:
    return finite_number(value, where, InputError)


def workspace_from_dict(data: Any, source: str = "<workspace>") -> WorkspaceFile:
    """:class:`WorkspaceFile` from the YAML structure (module docstring)."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a mapping with the key 'workspace'")
    unknown = [k for k in data if k not in _KEYS]
    if unknown:
        raise InputError(f"{source}: unknown key(s) {unknown} (keys: {', '.join(_KEYS)})")
    box = data.get("workspace")
    if not isinstance(box, dict):
        raise InputError(f"{source}: 'workspace' must be a mapping of {', '.join(POSE_NAMES)} to [lo, hi]")
    bad = [k for k in box if k not in POSE_NAMES]
    missing = [k for k in POSE_NAMES if k not in box]
    if bad or missing:
        parts = ([f"unknown {bad}"] if bad else []) + ([f"missing {missing}"] if missing else [])
        raise InputError(f"{source}: workspace: {'; '.join(parts)} (keys: {', '.join(POSE_NAMES)})")
    unit = data.get("angle_unit", "rad")
    if unit not in ("rad", "deg"):
        raise InputError(f"{source}: angle_unit: expected 'rad' or 'deg', got {unit!r}")
    lo, hi = np.zeros(6), np.zeros(6)
    for i, name in enumerate(POSE_NAMES):
        pair = box[name]
        if not isinstance(pair, list) or len(pair) != 2:
            raise InputError(f"{source}: workspace.{name}: expected [lo, hi], got {pair!r}")
        lo[i], hi[i] = (_number(v, f"{source}: workspace.{name}") for v in pair)
        if i >= 3 and unit == "deg":
            if not (-180.0 <= lo[i] and hi[i] <= 180.0):
                raise InputError(f"{source}: workspace.{name}: angles must lie within [-180, 180] deg, got "
                                 f"[{float(lo[i])!r}, {float(hi[i])!r}]")
            lo[i], hi[i] = math.radians(lo[i]), math.radians(hi[i])
    try:
        ws = Workspace(lo, hi)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    tol = data.get("tolerance")
    if tol is not None:
        tol = _number(tol, f"{source}: tolerance")
        if tol < 0:
            raise InputError(f"{source}: tolerance: expected >= 0 metres, got {tol!r}")
    geometry = data.get("geometry")
    if geometry is not None and geometry not in GEOMETRY_MODES:
        raise InputError(f"{source}: geometry: expected one of {', '.join(GEOMETRY_MODES)}, got {geometry!r}")
    budget = data.get("budget_s")
    if budget is not None:
        budget = _number(budget, f"{source}: budget_s")
        if budget <= 0:
            raise InputError(f"{source}: budget_s: expected > 0 seconds, got {budget!r}")
    return WorkspaceFile(ws, tol, geometry, budget)


def load_workspace(path: str | os.PathLike[str]) -> WorkspaceFile:
    """Read a workspace file; raises InputError naming the file and key."""
    data, source = read_yaml(path, InputError)
    return workspace_from_dict(data, source)
