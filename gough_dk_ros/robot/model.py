"""The robot model: a Gough-Stewart platform or a 3-2-1 robot, its
geometry, leg ranges and sensor errors, validated on construction.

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
:class:`Robot` built in code, the YAML key for :func:`~gough_dk_ros.robot.files.robot_from_dict` and
:func:`load_robot` (``leg_range`` is spelled ``leg_length_range`` in YAML),
and ``robot_file`` for file-level problems.

Uncertain geometry (Merlet, same paper, §4.2.4: "bounded errors on the
location of A_i on the base, on the location of B_i on the end-effector"):
``base_points``, ``platform_points`` and ``leg_offsets`` are nominal values
and ``base_tolerance``, ``platform_tolerance``, ``leg_offset_tolerance`` the
componentwise half-widths of the boxes known to hold the true values.

The 3-2-1 architecture (Grandon, Daney and Papegay, "Combining CP and
Interval Methods for solving the Direct Kinematic of a Parallel Robot under
Uncertainties", §2-3): legs 0, 1, 2 meet at the platform point B1, legs 3, 4
at B2, leg 5 at B3 (their eq. 1), and the platform may be known only through
interval distances ``|B_i B_j|`` (their eq. 2, :attr:`Robot.platform_distances`).
The base frame is attached to A1, A2, A3 (their §3).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from .. import rounding as rd
from ..errors import ModelError
from .leg_sets import LegSet, check_leg_set, leg_sets_from_yaml

__all__ = ["ARCHITECTURES", "ATTACHMENT_321", "COLLINEARITY_RTOL", "DUPLICATE_RTOL", "N_LEGS", "Robot", "canonical_triangle"]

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

ARCHITECTURES: tuple[str, ...] = ("gough", "3-2-1")
"""Allowed values of :attr:`Robot.architecture`.

``"gough"``: six legs to six platform points (shared points allowed), planar
platform (Merlet §4.2.1). ``"3-2-1"``: legs 0, 1, 2 to B1, legs 3, 4 to B2,
leg 5 to B3, base frame on A1, A2, A3 (Grandon-Daney-Papegay §2-3).
"""

ATTACHMENT_321: tuple[int, ...] = (0, 0, 0, 1, 1, 2)
"""Platform point (0 = B1, 1 = B2, 2 = B3) of each leg of a 3-2-1 robot.

Grandon-Daney-Papegay eq. (1): ``(i, j) in {(1,1), (2,1), (3,1), (4,2),
(5,2), (6,3)}``, counted from 0 here.
"""

_FIRST_LEG_321 = (0, 3, 5)  # the first leg at B1, B2, B3

# The six base coordinates fixed to 0 by the 3-2-1 frame (Grandon-Daney-Papegay §3).
_BASE_FRAME_321 = (
    (0, 0, "x_A1"), (0, 1, "y_A1"), (0, 2, "z_A1"), (1, 1, "y_A2"), (1, 2, "z_A2"), (2, 2, "z_A3"),
)
_BASE_FRAME_TEXT = (
    "the 3-2-1 base frame is A1, A2, A3: A1 at the origin, A2 on the x axis, A3 in the "
    "xy plane, i.e. x_A1 = y_A1 = z_A1 = y_A2 = z_A2 = z_A3 = 0 exactly, with zero "
    "base_tolerance (Grandon-Daney-Papegay §3)"
)

_DISTANCE_KEYS = ("b1b2", "b1b3", "b2b3")  # order of the rows of platform_distances


# --------------------------------------------------------------------------- #
# Element and array checks
# --------------------------------------------------------------------------- #
def _describe(value: Any) -> str:
    """Short description of a bad value for error messages."""
    try:
        text = repr(value)
    except ValueError:  # an integer too long for repr (sys.get_int_max_str_digits)
        text = "<a very long integer>"
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def _string_hint(value: Any) -> str:
    """Hint for a string where a number was expected: a quoted number."""
    if not isinstance(value, str):
        return ""
    try:
        float(value)
    except ValueError:
        return ""
    return " (a quoted number is text in YAML: remove the quotes)"


def _is_real(value: Any) -> bool:
    """True for int/float (and numpy equivalents), False for bool and the rest."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _check_real(value: Any, name: str, where: str) -> float:
    """Return ``value`` as float, or raise ModelError if it is not a real
    number or lies beyond the range of doubles (a very long integer)."""
    if _is_real(value):
        try:
            return float(value)
        except OverflowError:
            digits = len(str(abs(int(value))))
            raise ModelError(
                name, f"{where}an integer of {digits} digits is beyond the range of doubles (about ±1.8e308)"
            ) from None
    raise ModelError(name, f"{where}expected a number, got {_describe(value)}{_string_hint(value)}")


def _nested_reals(value: Any, name: str, index: tuple[int, ...]) -> Any:
    """Check a nested list/tuple of real numbers element by element."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_nested_reals(v, name, index + (i,)) for i, v in enumerate(value)]
    where = "".join(f"[{i}]" for i in index)
    return _check_real(value, name, f"entry {where}: " if where else "")


MAX_MAGNITUDE = 1e3
"""The largest magnitude of a robot file's number (m, or rad): a kilometre is
beyond any parallel robot, and far larger numbers overflow the interval
computations (a 1e308 coordinate squared), whose errors would then blame
the pose instead of the file."""


def _as_float_array(value: Any, name: str, shape: tuple[int, ...], what: str, bounded: bool = True) -> np.ndarray:
    """Convert ``value`` into a fresh float64 array of ``shape``, finite
    everywhere and (``bounded``: not a direction) within ±:data:`MAX_MAGNITUDE`.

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
    _refuse_first(arr, ~np.isfinite(arr), name, "; every value must be finite")
    if bounded:
        _refuse_first(arr, np.abs(arr) > MAX_MAGNITUDE, name, f"; every value must be within ±{MAX_MAGNITUDE:g} (metres or radians)")
    return arr


def _refuse_first(arr: np.ndarray, bad: np.ndarray, name: str, rule: str) -> None:
    """Raise ModelError naming the first entry of ``arr`` where ``bad`` holds:
    ``entry [i][j] is <value><rule>``."""
    where = np.argwhere(bad)
    if where.size:
        idx = tuple(int(i) for i in where[0])
        raise ModelError(name, f"entry {''.join(f'[{i}]' for i in idx)} is {float(arr[idx])!r}{rule}")


def _as_finite_scalar(value: Any, name: str) -> float:
    """A finite real number (not a bool, not a string) as float."""
    x = _check_real(value, name, "")
    if not math.isfinite(x):
        raise ModelError(name, f"must be finite, got {x!r}")
    if abs(x) > MAX_MAGNITUDE:
        raise ModelError(name, f"must be within ±{MAX_MAGNITUDE:g} (metres or radians), got {x!r}")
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


def least_squares_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The least-squares plane ``n·x = offset`` of ``points`` (through their
    centroid, ``n`` the unit normal; floats)."""
    mean = points.mean(axis=0)
    n = np.linalg.svd(points - mean)[2][-1]
    return n, float(n @ mean)


def _plane_distances(points: np.ndarray) -> np.ndarray:
    """Distances of ``points`` to their least-squares plane."""
    n, _ = least_squares_plane(points)
    return np.abs((points - points.mean(axis=0)) @ n)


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


def _check_architecture(arch: Any) -> str:
    """``arch`` if it is one of :data:`ARCHITECTURES`."""
    if not isinstance(arch, str) or arch not in ARCHITECTURES:
        raise ModelError(
            "architecture",
            f"must be one of {', '.join(repr(a) for a in ARCHITECTURES)}, got {_describe(arch)}",
        )
    return arch


def _half_widths(value: Any, name: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    """A finite float array of ``shape`` with every entry ``>= 0`` (a tolerance)."""
    arr = _as_float_array(value, name, shape, what)
    _refuse_first(arr, arr < 0.0, name, " m; a tolerance is a half-width and must be >= 0")
    return arr


def _check_distances(value: Any) -> np.ndarray:
    """Validate ``platform_distances``: 3 rows ``0 < lo <= hi`` of non-degenerate triangles.

    Every triangle with sides in the three intervals is non-degenerate when, for
    each side ``c`` and the other two ``a``, ``b``: ``lo_a + lo_b > hi_c``. The sum
    is rounded down (rounding Lemma 1), so the test is exact-arithmetic sound.
    """
    dist = _as_float_array(value, "platform_distances", (3, 2), "3 [lo, hi] pairs (b1b2, b1b3, b2b3)")
    for key, (lo, hi) in zip(_DISTANCE_KEYS, dist.tolist()):
        if not 0.0 < lo <= hi:
            raise ModelError(
                "platform_distances", f"{key}: [{lo!r}, {hi!r}] m must satisfy 0 < lo <= hi"
            )
    for c in range(3):
        a, b = (k for k in range(3) if k != c)
        if not float(rd.down(dist[a, 0] + dist[b, 0])) > dist[c, 1]:
            raise ModelError(
                "platform_distances",
                f"degenerate triangle: {_DISTANCE_KEYS[a]} lo + {_DISTANCE_KEYS[b]} lo "
                f"({dist[a, 0]!r} + {dist[b, 0]!r} m) must exceed {_DISTANCE_KEYS[c]} hi "
                f"({dist[c, 1]!r} m), so that every triangle with sides in the intervals "
                "spans a plane",
            )
    return dist


def canonical_triangle(d12: float, d13: float, d23: float) -> np.ndarray:
    """The platform points b1, b2, b3 of a triangle with sides ``|b1b2|, |b1b3|, |b2b3|``.

    ``b1 = (0, 0, 0)``, ``b2 = (d12, 0, 0)``, ``b3 = (u, v, 0)`` with
    ``u = (d12^2 + d13^2 - d23^2) / (2 d12)`` and ``v = +sqrt(d13^2 - u^2)``.
    This is the platform frame of a 3-2-1 robot given by its distances
    (Grandon-Daney-Papegay eq. 2). Computed in floating point: the nominal
    platform, an estimate, not an enclosure.

    Parameters
    ----------
    d12, d13, d23 : float
        Side lengths, metres, > 0.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        Rows b1, b2, b3.

    Raises
    ------
    ModelError
        ``field == "platform_distances"`` on a non-positive or non-finite side,
        or sides that do not span a triangle (``v`` would not be > 0).
    """
    sides = [_as_finite_scalar(d, "platform_distances") for d in (d12, d13, d23)]
    if min(sides) <= 0.0:
        raise ModelError("platform_distances", f"sides {sides!r} m must all be > 0")
    a, b, c = sides
    u = (a * a + b * b - c * c) / (2.0 * a)
    v2 = b * b - u * u
    if not v2 > 0.0:
        raise ModelError(
            "platform_distances",
            f"sides b1b2 = {a!r}, b1b3 = {b!r}, b2b3 = {c!r} m do not span a triangle",
        )
    return np.array([[0.0, 0.0, 0.0], [a, 0.0, 0.0], [u, math.sqrt(v2), 0.0]])


def _check_321(base: np.ndarray, base_tol: np.ndarray, plat: np.ndarray, plat_tol: np.ndarray) -> None:
    """The 3-2-1 attachment pattern and base frame (Grandon-Daney-Papegay eq. 1, §3)."""
    for arr, name in ((plat, "platform_points"), (plat_tol, "platform_tolerance")):
        for row, point in enumerate(ATTACHMENT_321):
            first = _FIRST_LEG_321[point]
            if not np.array_equal(arr[row], arr[first]):
                raise ModelError(
                    name,
                    "architecture '3-2-1' attaches legs 0, 1, 2 to b1, legs 3, 4 to b2 and "
                    f"leg 5 to b3, so the rows must be [b1, b1, b1, b2, b2, b3]: row {row} "
                    f"{arr[row].tolist()} differs from row {first} {arr[first].tolist()} "
                    f"(b{point + 1})",
                )
    for i, j, label in _BASE_FRAME_321:
        if base[i, j] != 0.0:
            raise ModelError(
                "base_points", f"{_BASE_FRAME_TEXT}; {label} (base_points[{i}][{j}]) is {float(base[i, j])!r}"
            )
        if base_tol[i, j] != 0.0:
            raise ModelError(
                "base_tolerance",
                f"{_BASE_FRAME_TEXT}; {label} has half-width {float(base_tol[i, j])!r} m "
                f"(base_tolerance[{i}][{j}], or an interval written in base_points)",
            )


# --------------------------------------------------------------------------- #
# Robot
# --------------------------------------------------------------------------- #
def _zeros6() -> np.ndarray:
    return np.zeros(N_LEGS)


def _zeros63() -> np.ndarray:
    return np.zeros((N_LEGS, 3))


def _check_leg_sets(sets: Any, arch: str, dist: np.ndarray | None) -> tuple | None:
    """``leg_sets`` as a tuple of six validated :class:`~.leg_sets.LegSet`."""
    if sets is None:
        return None
    if arch != "gough" or dist is not None:
        raise ModelError("leg_sets", "only a Gough-Stewart robot given by platform points has calibrated leg sets")
    if not isinstance(sets, (list, tuple)) or len(sets) != N_LEGS or not all(isinstance(s, LegSet) for s in sets):
        return leg_sets_from_yaml(sets)
    return tuple(check_leg_set(s.centre, s.basis, s.coefficients, f"leg {i + 1}") for i, s in enumerate(sets))


@dataclass(frozen=True, eq=False)
class Robot:
    """A Gough-Stewart platform (planar mobile platform) or a 3-2-1 robot.

    Construction validates everything (a Robot built in code is checked exactly
    like one read from YAML), copies the arrays to float64 and makes them
    read-only. Two robots are equal when all fields are equal; robots are
    hashable, so they can key caches.

    Parameters
    ----------
    base_points : numpy.ndarray, shape (6, 3)
        Base joint centres ``A_i`` in the base frame, metres. No two may coincide.
    platform_points : numpy.ndarray, shape (6, 3), or None
        Platform joint centres ``b_i`` in the platform frame, metres. They must
        span a triangle (:data:`COLLINEARITY_RTOL`) and lie in a plane within
        ``planarity_tolerance`` (nominal points; the formulation bounds the
        tolerance separately). For ``"3-2-1"`` the rows are
        ``[b1, b1, b1, b2, b2, b3]`` (:data:`ATTACHMENT_321`). None only with
        ``platform_distances``: then built by :func:`canonical_triangle`.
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
    base_tolerance : numpy.ndarray, shape (6, 3), default zeros
        Half-widths (metres, ``>= 0``): the true ``A_i`` lies in
        ``[base_points - base_tolerance, base_points + base_tolerance]``
        componentwise (Merlet §4.2.4, uncertain geometry).
    platform_tolerance : numpy.ndarray, shape (6, 3), default zeros
        The same for the platform points ``b_i``; zero with ``platform_distances``.
    leg_offset_tolerance : numpy.ndarray, shape (6,), default zeros
        The same for ``leg_offsets``.
    architecture : str, default ``"gough"``
        One of :data:`ARCHITECTURES`. ``"3-2-1"`` (Grandon-Daney-Papegay §2-3)
        requires the attachment pattern above and the base frame
        ``x_A1 = y_A1 = z_A1 = y_A2 = z_A2 = z_A3 = 0`` exactly, with zero
        ``base_tolerance`` on those six coordinates.
    leg_sets : tuple of six :class:`~.leg_sets.LegSet`, or None
        A calibration's affine set per leg (:mod:`.leg_sets`): the leg's
        geometry is that set intersected with the tolerance box. ``certify``
        uses it; every other tool reads the box.
    platform_distances : numpy.ndarray or None, shape (3, 2), default None
        3-2-1 only: ``[lo, hi]`` of ``|b1b2|, |b1b3|, |b2b3|`` (metres), the
        "distance form" of Grandon-Daney-Papegay eq. (2). ``0 < lo <= hi``, and
        every triangle with sides in the intervals is non-degenerate
        (``lo_a + lo_b > hi_c`` for each side ``c``). ``platform_points`` is then
        the :func:`canonical_triangle` of the midpoints, only an estimate: the
        distances carry the uncertainty, so ``platform_tolerance`` is zero.

    Raises
    ------
    ModelError
        On any invalid field; ``field`` names it.
    """

    base_points: np.ndarray
    platform_points: np.ndarray  # None accepted with platform_distances; always an array after
    leg_range: np.ndarray
    sensor_error: np.ndarray
    leg_offsets: np.ndarray = field(default_factory=_zeros6)
    name: str = "robot"
    planarity_tolerance: float = 1e-9
    base_joint_axes: np.ndarray | None = None
    base_joint_max_angle: float | None = None
    base_tolerance: np.ndarray = field(default_factory=_zeros63)
    platform_tolerance: np.ndarray = field(default_factory=_zeros63)
    leg_offset_tolerance: np.ndarray = field(default_factory=_zeros6)
    architecture: str = "gough"
    platform_distances: np.ndarray | None = None
    leg_sets: tuple | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # the dataclass is frozen
        if not isinstance(self.name, str) or not self.name:
            raise ModelError("name", f"expected a non-empty string, got {_describe(self.name)}")

        arch = _check_architecture(self.architecture)
        base = _as_float_array(self.base_points, "base_points", (6, 3), "6 points of 3 coordinates")
        dist: np.ndarray | None = None
        plat_in = self.platform_points
        if self.platform_distances is not None:
            if arch != "3-2-1":
                raise ModelError(
                    "platform_distances",
                    f"only a 3-2-1 robot (architecture '3-2-1') is given by platform distances; "
                    f"this one is {arch!r}: give platform_points instead",
                )
            dist = _check_distances(self.platform_distances)
            mid = 0.5 * dist[:, 0] + 0.5 * dist[:, 1]
            canonical = canonical_triangle(*mid.tolist())[list(ATTACHMENT_321)]
            plat_in = canonical if plat_in is None else plat_in
        elif plat_in is None:
            raise ModelError(
                "platform_points",
                "is required (only a 3-2-1 robot with platform_distances may omit it)",
            )
        plat = _as_float_array(plat_in, "platform_points", (6, 3), "6 points of 3 coordinates")
        if dist is not None and not np.array_equal(plat, canonical):
            raise ModelError(
                "platform_points",
                "with platform_distances, platform_points must be the canonical triangle of "
                "the midpoint distances (canonical_triangle), in rows [b1, b1, b1, b2, b2, b3]; "
                "pass None to have it built",
            )
        base_tol = _half_widths(self.base_tolerance, "base_tolerance", (6, 3), "6x3 half-widths")
        plat_tol = _half_widths(
            self.platform_tolerance, "platform_tolerance", (6, 3), "6x3 half-widths"
        )
        offs_tol = _half_widths(
            self.leg_offset_tolerance, "leg_offset_tolerance", (6,), "6 half-widths"
        )
        if dist is not None and np.any(plat_tol != 0.0):
            raise ModelError(
                "platform_tolerance",
                "must be zero with platform_distances: the distances carry the platform's "
                "uncertainty (Grandon-Daney-Papegay eq. 2)",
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
                    "leg_range", f"leg {i + 1}: min {lo!r} m must be > 0"
                )
            if lo >= hi:
                raise ModelError(
                    "leg_range",
                    f"leg {i + 1}: min {lo!r} m must be < max {hi!r} m",
                )
        negative = np.flatnonzero(err < 0.0)
        if negative.size:
            i = int(negative[0])
            raise ModelError(
                "sensor_error", f"leg {i + 1}: {float(err[i])!r} m must be >= 0"
            )

        if arch == "3-2-1":
            _check_321(base, base_tol, plat, plat_tol)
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
                self.base_joint_axes, "base_joint_axes", (6, 3), "6 vectors of 3 components", bounded=False
            )
            # scaled by the largest component first: a component near the
            # largest double would overflow the plain norm to inf and turn the
            # axis into zeros, silently switching its cone off
            scale = np.max(np.abs(axes), axis=1, keepdims=True)
            unit = np.divide(axes, scale, out=np.zeros_like(axes), where=scale > 0)
            norms = np.linalg.norm(unit, axis=1) * scale[:, 0]
            short = np.flatnonzero(norms < _AXIS_MIN_NORM)
            if short.size:
                i = int(short[0])
                raise ModelError(
                    "base_joint_axes",
                    f"axis {i} (counting from 0) has zero length (norm {norms[i]:.3g} < "
                    f"{_AXIS_MIN_NORM:g}); it must give a direction",
                )
            axes = unit / np.linalg.norm(unit, axis=1)[:, None]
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
        set_(self, "base_tolerance", _read_only(base_tol))
        set_(self, "platform_tolerance", _read_only(plat_tol))
        set_(self, "leg_offset_tolerance", _read_only(offs_tol))
        set_(self, "platform_distances", None if dist is None else _read_only(dist))
        set_(self, "leg_sets", _check_leg_sets(self.leg_sets, arch, dist))

    def _key(self) -> tuple[Any, ...]:
        axes = None if self.base_joint_axes is None else tuple(self.base_joint_axes.ravel().tolist())
        dist = self.platform_distances
        dist_key = None if dist is None else tuple(dist.ravel().tolist())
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
            tuple(self.base_tolerance.ravel().tolist()),
            tuple(self.platform_tolerance.ravel().tolist()),
            tuple(self.leg_offset_tolerance.tolist()),
            self.architecture,
            dist_key,
            None if self.leg_sets is None else tuple(ls.key() for ls in self.leg_sets),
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
