"""Robot model of a Gough-Stewart platform: geometry, leg ranges, sensor errors.

A Gough-Stewart platform has six legs; leg ``i`` joins the base point ``A_i``
(base frame) to the platform point ``B_i`` (platform frame point ``b_i``,
mapped to the base frame by the pose). The geometric leg length ``|A_i B_i|``
is the sensor reading plus a per-leg offset, and the reading is known up to a
per-leg half-width ``sensor_error``.

The direct-kinematics formulation used by this project takes three platform
points as unknowns and writes the other three as fixed combinations of them
(Merlet 2004, "Interval analysis for certified numerical solution of problems
in robotics", §4.2.1). That requires a *planar* platform whose points span a
triangle, so both are checked here, at the boundary, with named tolerances.

Every validation failure raises :class:`~gough_dk_ros.errors.ModelError`
whose ``field`` is the offending key: the dataclass field for a
:class:`Robot` built in code, the YAML key for :func:`Robot.from_dict` and
:func:`load_robot` (``leg_range`` is spelled ``leg_length_range`` in YAML),
and ``robot_file`` for file-level problems.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass, field, fields
from importlib import resources
from typing import Any, Mapping

import numpy as np
import yaml

from .errors import ModelError

__all__ = [
    "COLLINEARITY_RTOL",
    "DUPLICATE_RTOL",
    "PLANAR_66_POSE",
    "Robot",
    "default_robot",
    "load_robot",
    "planar_66_instance",
    "random_planar_robot",
    "to_dict",
]

N_LEGS = 6

COLLINEARITY_RTOL: float = 1e-6
"""Relative tolerance of the collinearity test of the platform points.

The platform points are collinear when no triple spans a triangle whose area
exceeds ``COLLINEARITY_RTOL * D**2``, where ``D`` is the largest distance
between two platform points. Unit-free, so it works at any robot scale. A
triangle that thin (height about ``2e-6 * D``) would make the three reference
points of the DK formulation (Merlet 2004, §4.2.1) numerically useless.
"""

DUPLICATE_RTOL: float = 1e-9
"""Relative tolerance of the duplicate-point test.

Two base (or platform) points are duplicates when their distance is at most
``DUPLICATE_RTOL * D``, ``D`` being the largest distance within the set.
"""

_AXIS_MIN_NORM = 1e-12
"""Norm below which a base joint axis counts as zero length (unit-free)."""

_DEFAULT_ROBOT_RESOURCE = "data/default_robot.yaml"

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
}
_FIELD_TO_KEY = {v: k for k, v in _KEY_TO_FIELD.items()}
_REQUIRED_KEYS = ("base_points", "platform_points", "leg_length_range", "sensor_error")


# --------------------------------------------------------------------------- #
# Element and array checks
# --------------------------------------------------------------------------- #
def _describe(value: Any) -> str:
    """Short description of a bad value for error messages."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def _string_hint(value: Any) -> str:
    """Hint for a string where a number was expected (a classic PyYAML pitfall)."""
    if not isinstance(value, str):
        return ""
    return (
        " (PyYAML reads an exponent without a decimal point, such as 5e-6,"
        " as a string: write 5.0e-6)"
    )


def _is_real(value: Any) -> bool:
    """True for int/float (and numpy equivalents), False for bool and the rest."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _check_real(value: Any, name: str, where: str) -> float:
    """Return ``value`` as float, or raise ModelError if it is not a real number."""
    if _is_real(value):
        return float(value)
    raise ModelError(name, f"{where}expected a number, got {_describe(value)}{_string_hint(value)}")


def _nested_reals(value: Any, name: str, index: tuple[int, ...]) -> Any:
    """Check a nested list/tuple of real numbers element by element."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_nested_reals(v, name, index + (i,)) for i, v in enumerate(value)]
    where = "".join(f"[{i}]" for i in index)
    return _check_real(value, name, f"entry {where}: " if where else "")


def _as_float_array(value: Any, name: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    """Convert ``value`` into a fresh float64 array of ``shape``, finite everywhere.

    Parameters
    ----------
    value
        Nested lists/tuples of numbers, or a numeric numpy array.
    name
        Field named in errors.
    shape
        Required shape.
    what
        Human description of the shape, e.g. ``"6 points of 3 coordinates"``.

    Raises
    ------
    ModelError
        On a non-numeric entry (strings and bools included), a wrong shape or
        a non-finite entry.
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        arr = np.array(value, dtype=np.float64)
    else:
        if value is None or isinstance(value, (str, bytes, Mapping)):
            raise ModelError(name, f"expected {what}, got {_describe(value)}{_string_hint(value)}")
        checked = _nested_reals(value, name, ())
        try:
            arr = np.array(checked, dtype=np.float64)
        except ValueError:  # ragged nesting
            raise ModelError(
                name, f"expected {what}, got a ragged nested list {_describe(value)}"
            ) from None
    if arr.shape != shape:
        raise ModelError(name, f"expected {what} (shape {shape}), got shape {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        idx = tuple(int(i) for i in bad[0])
        raise ModelError(
            name,
            f"entry {''.join(f'[{i}]' for i in idx)} is {float(arr[idx])!r}; "
            "every value must be finite",
        )
    return arr


def _as_finite_scalar(value: Any, name: str) -> float:
    """A finite real number (not a bool, not a string) as float."""
    x = _check_real(value, name, "")
    if not math.isfinite(x):
        raise ModelError(name, f"must be finite, got {x!r}")
    return x


def _read_only(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _diameter(points: np.ndarray) -> float:
    diffs = points[:, None, :] - points[None, :, :]
    return float(np.max(np.linalg.norm(diffs, axis=-1)))


def _check_no_duplicate_legs(base: np.ndarray, plat: np.ndarray) -> None:
    """Raise if two legs join the same base point to the same platform point.

    Shared joints alone are legal (3-3, 6-3 and 3-2-1 robots share them); a
    leg repeated twice adds no equation and leaves the pose undetermined.
    Points coincide within ``DUPLICATE_RTOL`` times their set's diameter.
    """
    lb, lp = DUPLICATE_RTOL * _diameter(base), DUPLICATE_RTOL * _diameter(plat)
    for i in range(len(base)):
        for j in range(i + 1, len(base)):
            if np.linalg.norm(base[i] - base[j]) <= lb and np.linalg.norm(plat[i] - plat[j]) <= lp:
                raise ModelError(
                    "base_points",
                    f"legs {i} and {j} join the same base and platform points "
                    f"(within {DUPLICATE_RTOL:g} x point-set diameter); every leg must differ",
                )


def _check_not_collinear(points: np.ndarray, name: str) -> None:
    """Raise unless some triple of points spans a triangle (relative tolerance)."""
    diam = _diameter(points)
    best = 0.0
    n = len(points)
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                area = 0.5 * float(
                    np.linalg.norm(np.cross(points[j] - points[i], points[k] - points[i]))
                )
                best = max(best, area)
    if best <= COLLINEARITY_RTOL * diam**2:
        raise ModelError(
            name,
            "platform points are (nearly) collinear: the largest triangle they span has "
            f"area {best:.3g} m^2 <= {COLLINEARITY_RTOL:g} x diameter^2 "
            f"({COLLINEARITY_RTOL * diam**2:.3g} m^2, relative tolerance COLLINEARITY_RTOL); "
            "the DK formulation needs three non-collinear reference points",
        )


def _plane_distances(points: np.ndarray) -> np.ndarray:
    """Distances of ``points`` to their least-squares plane (through the centroid)."""
    centred = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centred)
    return np.abs(centred @ vt[-1])


def _check_planar(points: np.ndarray, tol: float, name: str) -> None:
    """Raise if some point is farther than ``tol`` from the least-squares plane."""
    dist = _plane_distances(points)
    worst = int(np.argmax(dist))
    if dist[worst] > tol:
        raise ModelError(
            name,
            f"platform is not planar: point {worst} is {dist[worst]:.6g} m from the "
            f"least-squares plane of the platform points, above the planarity tolerance "
            f"{tol:.6g} m (planarity_tolerance); the DK formulation (Merlet 2004, §4.2.1) "
            "requires a planar platform",
        )


# --------------------------------------------------------------------------- #
# Robot
# --------------------------------------------------------------------------- #
def _zeros6() -> np.ndarray:
    return np.zeros(N_LEGS)


@dataclass(frozen=True, eq=False)
class Robot:
    """A 6-6 Gough-Stewart platform with a planar mobile platform.

    Construction validates everything (a Robot built in code is checked exactly
    like one read from YAML), copies the arrays to float64 and makes them
    read-only. Two robots are equal when all fields are equal; robots are
    hashable, so they can key caches.

    Parameters
    ----------
    base_points : numpy.ndarray, shape (6, 3)
        Base joint centres ``A_i`` in the base frame, metres. No two may coincide.
    platform_points : numpy.ndarray, shape (6, 3)
        Platform joint centres ``b_i`` in the platform frame, metres. No two may
        coincide; they must span a triangle (:data:`COLLINEARITY_RTOL`) and lie
        in a plane within ``planarity_tolerance``.
    leg_range : numpy.ndarray, shape (6, 2)
        ``[min, max]`` of the geometric leg length ``|A_i B_i|``
        (= sensor reading + offset), metres, with ``0 < min < max``.
        The YAML key is ``leg_length_range``.
    sensor_error : numpy.ndarray, shape (6,)
        Half-width of each leg reading's error, metres, ``>= 0``.
    leg_offsets : numpy.ndarray, shape (6,), default zeros
        ``|A_i B_i| = reading_i + leg_offsets[i]``, metres.
    name : str, default ``"robot"``
        Label used in messages and logs.
    planarity_tolerance : float, default 1e-9
        Largest allowed distance (metres, ``> 0``) of a platform point to the
        least-squares plane of the platform points. The default accepts
        platforms that are planar up to rounding of coordinates given to a
        nanometre.
    base_joint_axes : numpy.ndarray or None, shape (6, 3), default None
        Major direction ``t_i`` of each base spherical joint, base frame;
        normalised to unit length on construction. Given with
        ``base_joint_max_angle`` or not at all.
    base_joint_max_angle : float or None, default None
        Largest angle (radians, in ``(0, pi]``) between a leg and its base
        joint axis.

    Raises
    ------
    ModelError
        On any invalid field; ``field`` names it.
    """

    base_points: np.ndarray
    platform_points: np.ndarray
    leg_range: np.ndarray
    sensor_error: np.ndarray
    leg_offsets: np.ndarray = field(default_factory=_zeros6)
    name: str = "robot"
    planarity_tolerance: float = 1e-9
    base_joint_axes: np.ndarray | None = None
    base_joint_max_angle: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # the dataclass is frozen
        if not isinstance(self.name, str) or not self.name:
            raise ModelError("name", f"expected a non-empty string, got {_describe(self.name)}")

        base = _as_float_array(self.base_points, "base_points", (6, 3), "6 points of 3 coordinates")
        plat = _as_float_array(
            self.platform_points, "platform_points", (6, 3), "6 points of 3 coordinates"
        )
        legs = _as_float_array(self.leg_range, "leg_range", (6, 2), "6 [min, max] pairs")
        err = _as_float_array(self.sensor_error, "sensor_error", (6,), "6 values")
        offs = _as_float_array(self.leg_offsets, "leg_offsets", (6,), "6 values")
        tol = _as_finite_scalar(self.planarity_tolerance, "planarity_tolerance")
        if tol <= 0.0:
            raise ModelError("planarity_tolerance", f"must be > 0 metres, got {tol!r}")

        for i, (lo, hi) in enumerate(legs.tolist()):
            if lo <= 0.0:
                raise ModelError(
                    "leg_range", f"leg {i} (counting from 0): min {lo!r} m must be > 0"
                )
            if lo >= hi:
                raise ModelError(
                    "leg_range",
                    f"leg {i} (counting from 0): min {lo!r} m must be < max {hi!r} m",
                )
        negative = np.flatnonzero(err < 0.0)
        if negative.size:
            i = int(negative[0])
            raise ModelError(
                "sensor_error", f"leg {i} (counting from 0): {float(err[i])!r} m must be >= 0"
            )

        _check_no_duplicate_legs(base, plat)
        _check_not_collinear(plat, "platform_points")
        _check_planar(plat, tol, "platform_points")

        axes_given = self.base_joint_axes is not None
        angle_given = self.base_joint_max_angle is not None
        if axes_given != angle_given:
            missing = "base_joint_max_angle" if axes_given else "base_joint_axes"
            other = "base_joint_axes" if axes_given else "base_joint_max_angle"
            raise ModelError(missing, f"must be given together with {other} (both or neither)")
        axes: np.ndarray | None = None
        angle: float | None = None
        if axes_given:
            axes = _as_float_array(
                self.base_joint_axes, "base_joint_axes", (6, 3), "6 vectors of 3 components"
            )
            norms = np.linalg.norm(axes, axis=1)
            short = np.flatnonzero(norms < _AXIS_MIN_NORM)
            if short.size:
                i = int(short[0])
                raise ModelError(
                    "base_joint_axes",
                    f"axis {i} (counting from 0) has zero length (norm {norms[i]:.3g} < "
                    f"{_AXIS_MIN_NORM:g}); it must give a direction",
                )
            axes = axes / norms[:, None]
            angle = _as_finite_scalar(self.base_joint_max_angle, "base_joint_max_angle")
            if not 0.0 < angle <= math.pi:
                raise ModelError(
                    "base_joint_max_angle", f"must be in (0, pi] radians, got {angle!r}"
                )

        set_(self, "base_points", _read_only(base))
        set_(self, "platform_points", _read_only(plat))
        set_(self, "leg_range", _read_only(legs))
        set_(self, "sensor_error", _read_only(err))
        set_(self, "leg_offsets", _read_only(offs))
        set_(self, "planarity_tolerance", tol)
        set_(self, "base_joint_axes", None if axes is None else _read_only(axes))
        set_(self, "base_joint_max_angle", angle)

    def _key(self) -> tuple[Any, ...]:
        axes = None if self.base_joint_axes is None else tuple(self.base_joint_axes.ravel().tolist())
        return (
            self.name,
            tuple(self.base_points.ravel().tolist()),
            tuple(self.platform_points.ravel().tolist()),
            tuple(self.leg_range.ravel().tolist()),
            tuple(self.sensor_error.tolist()),
            tuple(self.leg_offsets.tolist()),
            self.planarity_tolerance,
            axes,
            self.base_joint_max_angle,
        )

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle (and copy) by re-running the constructor, so copies stay validated and read-only."""
        return (self.__class__, tuple(getattr(self, f.name) for f in fields(self)))

    def __eq__(self, other: object) -> bool:
        """Field-wise equality (arrays compared exactly)."""
        if not isinstance(other, Robot):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        """Hash consistent with :meth:`__eq__` (the arrays are read-only)."""
        return hash(self._key())

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> Robot:
        """Build a robot from a mapping with the YAML keys.

        Parameters
        ----------
        data : Mapping
            Keys: ``base_points`` (6x3), ``platform_points`` (6x3),
            ``leg_length_range`` (``[lo, hi]`` for every leg, or 6x2) and
            ``sensor_error`` (a number for every leg, or 6 numbers) are
            required; ``name``, ``leg_offsets`` (6), ``planarity_tolerance``,
            ``base_joint_axes`` (6x3) and ``base_joint_max_angle`` (radians)
            are optional. Lengths are in metres.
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
        for key in data:
            if key not in _KEY_TO_FIELD:
                raise ModelError(
                    str(key),
                    f"unknown key{where}; allowed keys: {', '.join(_KEY_TO_FIELD)}",
                )
        for key in _REQUIRED_KEYS:
            if key not in data:
                raise ModelError(key, f"required key is missing{where}")

        kwargs: dict[str, Any] = {_KEY_TO_FIELD[k]: v for k, v in data.items()}
        legs = kwargs["leg_range"]
        if isinstance(legs, (list, tuple, np.ndarray)) and len(legs) == 2 and all(
            _is_real(v) for v in legs
        ):
            kwargs["leg_range"] = [list(legs)] * N_LEGS
        if _is_real(kwargs["sensor_error"]):
            kwargs["sensor_error"] = [kwargs["sensor_error"]] * N_LEGS
        try:
            return cls(**kwargs)
        except ModelError as exc:
            key = _FIELD_TO_KEY.get(exc.field, exc.field)
            message = str(exc)
            prefix = f"{exc.field}: "
            if message.startswith(prefix):
                message = message[len(prefix):]
            raise ModelError(key, message + where) from None


def to_dict(robot: Robot) -> dict[str, Any]:
    """Plain-data form of ``robot`` with the YAML keys; inverse of :meth:`Robot.from_dict`.

    Parameters
    ----------
    robot : Robot
        The robot to convert.

    Returns
    -------
    dict
        Lists of floats and plain scalars, ready for ``yaml.safe_dump``.
        ``leg_length_range`` and ``sensor_error`` are always given per leg;
        the base joint keys only when the robot has them.
    """
    out: dict[str, Any] = {
        "name": robot.name,
        "base_points": robot.base_points.tolist(),
        "platform_points": robot.platform_points.tolist(),
        "leg_length_range": robot.leg_range.tolist(),
        "sensor_error": robot.sensor_error.tolist(),
        "leg_offsets": robot.leg_offsets.tolist(),
        "planarity_tolerance": robot.planarity_tolerance,
    }
    if robot.base_joint_axes is not None:
        out["base_joint_axes"] = robot.base_joint_axes.tolist()
        out["base_joint_max_angle"] = robot.base_joint_max_angle
    return out


# --------------------------------------------------------------------------- #
# YAML
# --------------------------------------------------------------------------- #
class _UniqueKeySafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects duplicated mapping keys.

    Plain ``yaml.safe_load`` keeps the last of two equal keys silently, which
    would hide a pasted-twice ``sensor_error`` just like a typo would.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # '<<' merges may override
                continue
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:  # unhashable key; let the base class report it
                break
            if duplicate:
                mark = key_node.start_mark
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _parse_yaml(text: str, source: str) -> Robot:
    """Parse YAML ``text`` (from ``source``) into a robot."""
    try:
        data = yaml.load(text, Loader=_UniqueKeySafeLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ModelError("robot_file", f"invalid YAML in {source}{at}: {problem}") from None
    if data is None:
        raise ModelError("robot_file", f"{source} is empty; expected a mapping of robot keys")
    if not isinstance(data, dict):
        raise ModelError(
            "robot_file",
            f"top level of {source} must be a mapping of robot keys, got {type(data).__name__}",
        )
    return Robot.from_dict(data, source=source)


def load_robot(path: str | os.PathLike[str]) -> Robot:
    """Read a robot from a YAML file.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file; keys as in :meth:`Robot.from_dict`. It is parsed with
        PyYAML's safe loader, extended to reject duplicated keys.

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
        :meth:`Robot.from_dict`.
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


def default_robot() -> Robot:
    """The packaged default robot, ``gough_dk_ros/data/default_robot.yaml``.

    Sized like the INRIA left-hand Gough platform (Daney, Papegay and
    Neumaier, Table I): base radius 0.133 m, platform radius 0.079 m,
    legs of about 0.52 m at the home pose given in the file's comments.

    Returns
    -------
    Robot
        The validated default robot.
    """
    resource = resources.files("gough_dk_ros").joinpath(_DEFAULT_ROBOT_RESOURCE)
    return _parse_yaml(resource.read_text(encoding="utf-8"), f"gough_dk_ros/{_DEFAULT_ROBOT_RESOURCE}")


# --------------------------------------------------------------------------- #
# Generated instances
# --------------------------------------------------------------------------- #
_BASE_ANGLES_DEG = (-10.0, 10.0, 110.0, 130.0, 230.0, 250.0)
_PLATFORM_ANGLES_DEG = (-50.0, 50.0, 70.0, 170.0, 190.0, 290.0)


def _semi_regular_hexagons(base_radius: float, platform_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Base and platform anchors of the semi-regular hexagon layout, z = 0.

    Base anchors sit at ``120 k +- 10`` degrees, platform anchors at
    ``60 + 120 k +- 10`` degrees. Leg ``i`` joins base anchor ``i`` to the
    nearest platform anchor of the *neighbouring* platform pair, the classic
    layout whose home pose (platform parallel above the base) is not singular.
    """
    ba = np.deg2rad(_BASE_ANGLES_DEG)
    pa = np.deg2rad(_PLATFORM_ANGLES_DEG)
    base = np.column_stack([base_radius * np.cos(ba), base_radius * np.sin(ba), np.zeros(6)])
    plat = np.column_stack(
        [platform_radius * np.cos(pa), platform_radius * np.sin(pa), np.zeros(6)]
    )
    return base, plat


def random_planar_robot(
    rng: np.random.Generator,
    *,
    base_radius: float = 0.5,
    platform_radius: float = 0.3,
    jitter: float = 0.01,
    leg_range: tuple[float, float] = (0.3, 1.2),
    sensor_error: float = 5e-6,
    name: str = "random",
) -> Robot:
    """A random robot: the semi-regular hexagon layout with jittered anchors.

    Base anchors at ``120 k +- 10`` degrees on a circle of ``base_radius``,
    platform anchors at ``60 + 120 k +- 10`` degrees on a circle of
    ``platform_radius`` (leg ``i`` pairs with the neighbouring platform pair,
    as in the default robot). Each anchor's x and y get an independent uniform
    jitter in ``[-jitter, jitter]``: first the 6x2 base draws, then the 6x2
    platform draws. z stays 0, so the platform is exactly planar.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the jitter.
    base_radius, platform_radius : float
        Circle radii, metres, > 0.
    jitter : float
        Half-width of the uniform x/y jitter, metres, >= 0.
    leg_range : tuple of float
        ``(min, max)`` leg length for every leg, metres.
    sensor_error : float
        Reading half-width for every leg, metres.
    name : str
        Robot name.

    Returns
    -------
    Robot
        The validated robot.

    Raises
    ------
    ModelError
        On a non-positive radius, a negative jitter, or an invalid robot.
    """
    for arg, value in (("base_radius", base_radius), ("platform_radius", platform_radius)):
        if not _as_finite_scalar(value, arg) > 0.0:
            raise ModelError(arg, f"must be > 0 metres, got {value!r}")
    if not _as_finite_scalar(jitter, "jitter") >= 0.0:
        raise ModelError("jitter", f"must be >= 0 metres, got {jitter!r}")
    base, plat = _semi_regular_hexagons(base_radius, platform_radius)
    base[:, :2] += rng.uniform(-jitter, jitter, size=(6, 2))
    plat[:, :2] += rng.uniform(-jitter, jitter, size=(6, 2))
    return Robot(
        base_points=base,
        platform_points=plat,
        leg_range=[list(leg_range)] * N_LEGS,
        sensor_error=[sensor_error] * N_LEGS,
        name=name,
    )


def _quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``, radians."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


PLANAR_66_POSE: tuple[tuple[float, float, float], tuple[float, float, float, float]] = (
    (0.02, -0.01, 0.6),
    _quaternion_from_rpy(math.radians(5.0), math.radians(-3.0), math.radians(8.0)),
)
"""Benchmark pose of :func:`planar_66_instance`: ``(position, quaternion)``.

Position ``(0.02, -0.01, 0.6)`` m of the platform frame origin in the base
frame; orientation roll/pitch/yaw ``(5, -3, 8)`` degrees as the quaternion
``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
"""


def planar_66_instance() -> Robot:
    """The planar 6-6 benchmark robot.

    :func:`random_planar_robot` with ``np.random.default_rng(1788)``, base
    radius 0.5 m, platform radius 0.3 m, 1 cm jitter, leg range
    (0.3, 1.2) m and sensor error 5e-6 m. Its benchmark pose is
    :data:`PLANAR_66_POSE`.

    Returns
    -------
    Robot
        The same robot on every call.
    """
    return random_planar_robot(
        np.random.default_rng(1788),
        base_radius=0.5,
        platform_radius=0.3,
        jitter=0.01,
        leg_range=(0.3, 1.2),
        sensor_error=5e-6,
        name="planar_66",
    )
