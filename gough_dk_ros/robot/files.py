"""Robot files: the YAML reader and writer.

Every entry of a robot file is read rigorously: a number is exact, an
interval ``[lo, hi]`` or a string ``"v ± h"`` is read outward (the decimal
text reached the parser rounded to the nearest double), and every error
names the key (:class:`~gough_dk_ros.errors.ModelError`).
"""

from __future__ import annotations

import math
import os
from typing import Any, Mapping

import numpy as np

from .. import rounding as rd
from .. import yaml12
from ..errors import ModelError
from .leg_sets import leg_sets_to_yaml
from .model import (
    ATTACHMENT_321, N_LEGS, Robot, _DISTANCE_KEYS, _FIRST_LEG_321, _as_finite_scalar, _as_float_array,
    _check_architecture, _describe, _half_widths, _is_real, _string_hint,
)

__all__ = ["load_robot", "robot_from_dict", "to_dict"]

# YAML key -> dataclass field; used to map error fields in both directions.
_KEY_TO_FIELD = {
    "name": "name",
    "base_points": "base_points",
    "platform_points": "platform_points",
    "leg_length_range": "leg_range",
    "sensor_error": "sensor_error",
    "leg_offsets": "leg_offsets",
    "planarity_tolerance": "planarity_tolerance",
    "base_joint_axes": "base_joint_axes",
    "base_joint_max_angle": "base_joint_max_angle",
    "architecture": "architecture",
    "base_tolerance": "base_tolerance",
    "platform_tolerance": "platform_tolerance",
    "leg_offset_tolerance": "leg_offset_tolerance",
    "platform_distances": "platform_distances",
    "leg_sets": "leg_sets",
}
_FIELD_TO_KEY = {v: k for k, v in _KEY_TO_FIELD.items()}
PROVENANCE_KEY = "provenance"
"""An optional mapping recording where the geometry came from (a
calibration writes its method, date, measurements and error bounds); read
as a mapping and otherwise not used."""
# platform_points is required too, except for a 3-2-1 robot given by platform_distances.
_REQUIRED_KEYS = ("base_points", "leg_length_range", "sensor_error")


# --------------------------------------------------------------------------- #
# YAML entries: numbers, [lo, hi] and "v ± h", read rigorously
# --------------------------------------------------------------------------- #
# Decimal text reaches us rounded to the nearest double, so the written number
# may lie up to half an ulp from the double we see (rounding Lemma 1: it lies
# between rd.down and rd.up of it). Every conversion below widens by that.
_PLUS_MINUS = ("±", "+/-", "+-")
_ENTRY_FORMS = "a number, an interval [lo, hi] or a string 'v ± h'"


def _where(index: tuple[int, ...]) -> str:
    return "".join(f"[{i}]" for i in index)


def _bad_entry(value: Any, name: str, where: str) -> ModelError:
    hint = _string_hint(value) if isinstance(value, str) else ""
    return ModelError(name, f"entry {where}: expected {_ENTRY_FORMS}, got {_describe(value)}{hint}")


def _read_interval(value: Any, name: str, where: str) -> tuple[float, float] | None:
    """``(lo, hi)`` of a 2-list ``[lo, hi]`` of finite reals with ``lo <= hi``; None if not a 2-list."""
    if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(_is_real(v) for v in value)):
        return None
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ModelError(name, f"entry {where}: interval [{lo!r}, {hi!r}] must have finite bounds")
    if lo > hi:
        raise ModelError(name, f"entry {where}: interval [{lo!r}, {hi!r}] has lo > hi")
    return lo, hi


def _read_plus_minus(value: Any, name: str, where: str) -> tuple[float, float] | None:
    """``(v, t)`` of a string ``"v ± h"`` (or ``+-``, ``+/-``), ``t`` a sound half-width.

    ``t = up(up(h) + |v| 2**-52)``: ``up(h)`` bounds the written ``h``, and
    ``|v| 2**-52`` is at least the half-ulp between the written ``v`` and its
    double (for a subnormal ``v`` the final ``up`` covers it). None if
    ``value`` is not a string with a ``±``.
    """
    if not isinstance(value, str):
        return None
    sep = next((s for s in _PLUS_MINUS if s in value), None)
    if sep is None:
        return None
    parts = value.split(sep)
    try:
        v, h = (float(p) for p in parts) if len(parts) == 2 else (math.nan, math.nan)
    except ValueError:
        v = h = math.nan
    if not (math.isfinite(v) and math.isfinite(h) and h >= 0.0):
        raise ModelError(
            name,
            f"entry {where}: cannot read {value!r} as 'v ± h' (two finite numbers, h >= 0)",
        )
    return v, float(rd.up(rd.up(h) + abs(v) * 2.0**-52))


def _read_entry(value: Any, name: str, where: str) -> tuple[Any, float]:
    """``(nominal, half-width)`` whose box contains the written entry.

    A number stays exact (half-width 0; its type is checked later, with the
    others). ``[lo, hi]``: ``lo_f = down(lo)``, ``hi_f = up(hi)``,
    ``m = lo_f / 2 + hi_f / 2``, half-width ``up(max(m - lo_f, hi_f - m))``.
    """
    if _is_real(value):
        return value, 0.0
    interval = _read_interval(value, name, where)
    if interval is not None:
        lo_f, hi_f = float(rd.down(interval[0])), float(rd.up(interval[1]))
        m = 0.5 * lo_f + 0.5 * hi_f
        return m, float(rd.up(max(m - lo_f, hi_f - m)))
    plus_minus = _read_plus_minus(value, name, where)
    if plus_minus is not None:
        return plus_minus
    raise _bad_entry(value, name, where)


def _read_distance(value: Any, name: str, where: str) -> list[Any]:
    """Outward-rounded ``[lo, hi]`` of a distance entry (a number stays exact)."""
    if _is_real(value):
        return [value, value]
    interval = _read_interval(value, name, where)
    if interval is not None:
        return [float(rd.down(interval[0])), float(rd.up(interval[1]))]
    plus_minus = _read_plus_minus(value, name, where)
    if plus_minus is not None:
        v, t = plus_minus
        return [float(rd.down(v - t)), float(rd.up(v + t))]
    raise _bad_entry(value, name, where)


def _split_entries(value: Any, name: str, ndim: int, index: tuple[int, ...] = ()) -> tuple[Any, Any]:
    """Nested lists of nominals and half-widths of a nested list of entries, ``ndim`` deep.

    A value that is not nested as expected is passed through, so that
    :func:`_as_float_array` reports its shape.
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if len(index) == ndim:
        return _read_entry(value, name, _where(index))
    if not isinstance(value, (list, tuple)):
        return value, 0.0
    pairs = [_split_entries(v, name, ndim, index + (i,)) for i, v in enumerate(value)]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def _yaml_uncertain(
    value: Any, name: str, tol_value: Any, tol_name: str, shape: tuple[int, ...], what: str
) -> tuple[np.ndarray, np.ndarray]:
    """Nominal array and total half-widths of a YAML key and its tolerance key.

    The tolerance key (a number for every entry, or the full shape) is added
    to the entries' own half-widths, rounded up where both are non-zero.
    """
    nominal, own = _split_entries(value, name, len(shape))
    nom = _as_float_array(nominal, name, shape, what)
    own_arr = np.array(own, dtype=np.float64)
    if _is_real(tol_value):
        x = _as_finite_scalar(tol_value, tol_name)
        if x < 0.0:
            raise ModelError(tol_name, f"must be >= 0 m (a half-width), got {x!r}")
        tol_value = np.full(shape, x)
    dims = "x".join(map(str, shape))
    extra = _half_widths(tol_value, tol_name, shape, f"a number or {dims} half-widths")
    total = own_arr + extra
    return nom, np.where((own_arr > 0.0) & (extra > 0.0), rd.up(total), total)


def _yaml_distances(value: Any) -> list[list[Any]]:
    """``platform_distances`` from a list of 3 entries or a mapping b1b2, b1b3, b2b3."""
    name = "platform_distances"
    if isinstance(value, Mapping):
        if set(value) != set(_DISTANCE_KEYS):
            raise ModelError(
                name,
                f"a mapping must have exactly the keys {', '.join(_DISTANCE_KEYS)}, "
                f"got {', '.join(map(str, value))}",
            )
        value = [value[k] for k in _DISTANCE_KEYS]
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ModelError(
            name,
            f"expected 3 distances ({', '.join(_DISTANCE_KEYS)}), each {_ENTRY_FORMS}, "
            f"or a mapping of those keys; got {_describe(value)}",
        )
    return [
        _read_distance(v, name, f"[{i}] ({k})") for i, (k, v) in enumerate(zip(_DISTANCE_KEYS, value))
    ]


def _distance_to_yaml(lo: float, hi: float) -> Any:
    """The entry that :func:`_read_distance` maps back to exactly ``[lo, hi]``.

    A plain number for ``lo == hi``; otherwise ``[up(lo), down(hi)]``, one ulp
    inside, which the outward rounding undoes (``down(up(x)) == x``). An
    interval exactly one ulp wide cannot shrink; it is written ``[hi, hi]``
    and comes back one ulp wider above (still an enclosure).
    """
    if lo == hi:
        return lo
    a, b = float(rd.up(lo)), float(rd.down(hi))
    return [a, b] if a <= b else [hi, hi]


def robot_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Robot:
    """Build a robot from a mapping with the YAML keys.

    Parameters
    ----------
    data : Mapping
        Keys: ``base_points`` (6x3), ``platform_points`` (6x3),
        ``leg_length_range`` (``[lo, hi]`` for every leg, or 6x2) and
        ``sensor_error`` (a number for every leg, or 6 numbers) are
        required; ``name``, ``leg_offsets`` (6), ``planarity_tolerance``,
        ``base_joint_axes`` (6x3) and ``base_joint_max_angle`` (radians)
        are optional, and so is ``provenance`` (a mapping, not used). Lengths are in metres (any consistent length unit
        works, but the solver defaults are tuned for metres).

        Uncertain geometry (Merlet §4.2.4), all optional:

        - every coordinate of ``base_points`` / ``platform_points``, every
          ``leg_offsets`` entry and every ``platform_distances`` entry is a
          number (exact), an interval ``[lo, hi]`` (``lo <= hi``; a row
          ``[[1.000, 1.001], 0.0, 0.0]`` is a point whose x is an
          interval) or a string ``"v ± h"`` / ``"v +- h"`` (``h >= 0``);
        - ``base_tolerance`` / ``platform_tolerance``: a number for every
          coordinate, or 6x3 (3x3 for a 3-2-1 platform); ``leg_offset_tolerance``:
          a number or 6. These half-widths are added to the entries' own;
        - ``architecture``: ``"gough"`` (default) or ``"3-2-1"``
          (Grandon-Daney-Papegay §2-3). A 3-2-1 ``platform_points`` lists
          the 3 points b1, b2, b3 (expanded to the rows of
          :data:`ATTACHMENT_321`), or is omitted when
          ``platform_distances`` is given;
        - ``platform_distances`` (3-2-1 only): ``|b1b2|, |b1b3|, |b2b3|`` as
          a list of 3 entries, or a mapping with exactly the keys ``b1b2``,
          ``b1b3``, ``b2b3`` (Grandon-Daney-Papegay eq. 2).

        The decimal text was rounded to the nearest double by the YAML
        parser, so the conversion is outward: ``[lo, hi]`` becomes the
        nominal ``m = down(lo)/2 + up(hi)/2`` and the half-width
        ``up(max(m - down(lo), up(hi) - m))``; ``"v ± h"`` becomes ``v`` and
        ``up(up(h) + |v| 2**-52)``; a distance ``[lo, hi]`` becomes
        ``[down(lo), up(hi)]`` (``down``, ``up``: one ulp, see
        :mod:`gough_dk_ros.rounding`). A plain number is taken as exact.
    source : str, default ``"<dict>"``
        Where ``data`` came from (a file path); appended to error messages.

    Returns
    -------
    Robot
        The validated robot.

    Raises
    ------
    ModelError
        On an unknown or missing key, or on any invalid value; ``field`` is
        the YAML key.
    """
    where = f" (in {source})"
    if not isinstance(data, Mapping):
        raise ModelError("robot", f"expected a mapping of keys, got {_describe(data)}{where}")
    if PROVENANCE_KEY in data:
        if not isinstance(data[PROVENANCE_KEY], Mapping):
            raise ModelError(PROVENANCE_KEY, f"expected a mapping, got {_describe(data[PROVENANCE_KEY])}{where}")
        data = {k: v for k, v in data.items() if k != PROVENANCE_KEY}
    for key in data:
        if key not in _KEY_TO_FIELD:
            raise ModelError(
                str(key),
                f"unknown key{where}; allowed keys: {', '.join(_KEY_TO_FIELD)}, {PROVENANCE_KEY}",
            )
    for key in _REQUIRED_KEYS:
        if key not in data:
            raise ModelError(key, f"required key is missing{where}")
    try:
        three = _check_architecture(data.get("architecture", "gough")) == "3-2-1"
    except ModelError as exc:
        raise ModelError(exc.field, str(exc)[len(exc.field) + 2:] + where) from None
    if "platform_points" not in data and not (three and "platform_distances" in data):
        raise ModelError(
            "platform_points",
            f"required key is missing{where} (a 3-2-1 robot may give platform_distances instead)",
        )

    kwargs: dict[str, Any] = {_KEY_TO_FIELD[k]: v for k, v in data.items()}
    legs = kwargs["leg_range"]
    if isinstance(legs, (list, tuple, np.ndarray)) and len(legs) == 2 and all(
        _is_real(v) for v in legs
    ):
        kwargs["leg_range"] = [list(legs)] * N_LEGS
    if _is_real(kwargs["sensor_error"]):
        kwargs["sensor_error"] = [kwargs["sensor_error"]] * N_LEGS
    try:
        kwargs["base_points"], kwargs["base_tolerance"] = _yaml_uncertain(
            kwargs["base_points"], "base_points", kwargs.get("base_tolerance", 0.0),
            "base_tolerance", (6, 3), "6 points of 3 coordinates",
        )
        rows = (3, 3) if three else (6, 3)
        what = "3 points b1, b2, b3 of 3 coordinates (architecture '3-2-1')" if three else (
            "6 points of 3 coordinates"
        )
        plat, plat_tol = _yaml_uncertain(
            kwargs.get("platform_points", np.zeros(rows)), "platform_points",
            kwargs.get("platform_tolerance", 0.0), "platform_tolerance", rows, what,
        )
        if three:
            plat, plat_tol = plat[list(ATTACHMENT_321)], plat_tol[list(ATTACHMENT_321)]
        kwargs["platform_points"] = plat if "platform_points" in kwargs else None
        kwargs["platform_tolerance"] = plat_tol
        kwargs["leg_offsets"], kwargs["leg_offset_tolerance"] = _yaml_uncertain(
            kwargs.get("leg_offsets", np.zeros(N_LEGS)), "leg_offsets",
            kwargs.get("leg_offset_tolerance", 0.0), "leg_offset_tolerance", (6,), "6 values",
        )
        if "platform_distances" in kwargs:
            kwargs["platform_distances"] = _yaml_distances(kwargs["platform_distances"])
        return Robot(**kwargs)
    except ModelError as exc:
        key = _FIELD_TO_KEY.get(exc.field, exc.field)
        message = str(exc)
        prefix = f"{exc.field}: "
        if message.startswith(prefix):
            message = message[len(prefix):]
        raise ModelError(key, message + where) from None


def to_dict(robot: Robot) -> dict[str, Any]:
    """Plain-data form of ``robot`` with the YAML keys; inverse of :func:`robot_from_dict`.

    Parameters
    ----------
    robot : Robot
        The robot to convert.

    Returns
    -------
    dict
        Lists of floats and plain scalars, ready for ``yaml.safe_dump``.
        ``leg_length_range`` and ``sensor_error`` are always given per leg;
        the base joint keys only when the robot has them; ``architecture``
        only when not ``"gough"``; the tolerance keys only when non-zero,
        next to the nominal coordinates. A 3-2-1 platform is written as its
        3 points b1, b2, b3, or as ``platform_distances`` (without
        ``platform_points``) when it has them: each ``[lo, hi]`` one ulp
        inside, which the outward reading of :func:`robot_from_dict` maps
        back exactly (an interval one ulp wide comes back one ulp wider).
    """
    three = robot.architecture == "3-2-1"
    rows = list(_FIRST_LEG_321) if three else slice(None)
    out: dict[str, Any] = {
        "name": robot.name,
        "base_points": robot.base_points.tolist(),
        "leg_length_range": robot.leg_range.tolist(),
        "sensor_error": robot.sensor_error.tolist(),
        "leg_offsets": robot.leg_offsets.tolist(),
        "planarity_tolerance": robot.planarity_tolerance,
    }
    if robot.architecture != "gough":
        out["architecture"] = robot.architecture
    if robot.platform_distances is None:
        out["platform_points"] = robot.platform_points[rows].tolist()
    else:
        out["platform_distances"] = [
            _distance_to_yaml(lo, hi) for lo, hi in robot.platform_distances.tolist()
        ]
    if np.any(robot.base_tolerance != 0.0):
        out["base_tolerance"] = robot.base_tolerance.tolist()
    if np.any(robot.platform_tolerance != 0.0):
        out["platform_tolerance"] = robot.platform_tolerance[rows].tolist()
    if np.any(robot.leg_offset_tolerance != 0.0):
        out["leg_offset_tolerance"] = robot.leg_offset_tolerance.tolist()
    if robot.leg_sets is not None:
        out["leg_sets"] = leg_sets_to_yaml(robot.leg_sets)
    if robot.base_joint_axes is not None:
        out["base_joint_axes"] = robot.base_joint_axes.tolist()
        out["base_joint_max_angle"] = robot.base_joint_max_angle
    return out


# --------------------------------------------------------------------------- #
# YAML
# --------------------------------------------------------------------------- #
def _parse_yaml(text: str, source: str) -> Robot:
    """Parse YAML ``text`` (from ``source``) into a robot."""
    data = yaml12.parse(text, source, lambda message: ModelError("robot_file", message))
    if data is None:
        raise ModelError("robot_file", f"{source} is empty; expected a mapping of robot keys")
    if not isinstance(data, dict):
        raise ModelError(
            "robot_file",
            f"top level of {source} must be a mapping of robot keys, got {type(data).__name__}",
        )
    return robot_from_dict(data, source=source)


def load_robot(path: str | os.PathLike[str]) -> Robot:
    """Read a robot from a YAML file.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file; keys as in :func:`robot_from_dict`, read by the
        project's YAML 1.2 reader (:mod:`gough_dk_ros.yaml12`).

    Returns
    -------
    Robot
        The validated robot.

    Raises
    ------
    ModelError
        ``field == "robot_file"`` when the file is missing or unreadable, is
        not valid YAML (line and column given), is empty or its top level is
        not a mapping; otherwise the offending key, as in
        :func:`robot_from_dict`.
    """
    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise ModelError("robot_file", f"no such file: {source}") from None
    except UnicodeDecodeError as exc:
        raise ModelError("robot_file", f"{source} is not UTF-8 text: {exc.reason}") from None
    except OSError as exc:
        raise ModelError("robot_file", f"cannot read {source}: {exc.strerror or exc}") from None
    return _parse_yaml(text, source)
