"""Calibration measurements: poses from an external measuring device, leg
readings, and the bounds of their errors.

A record is one configuration of the robot: the platform position ``P``
(metres, base frame) and orientation (a quaternion ``x, y, z, w``, the
package's convention) from the measuring device, and the six leg readings
``L`` (metres) of the robot's own sensors. The error model is Daney,
Papegay and Neumaier's (§V): each position coordinate and each reading is
within ``± position`` / ``± reading`` of the truth, and the orientation is
an axis (each component of the unit vector within ``± axis``) and an angle
(within ``± angle`` radians). :func:`rodrigues_boxes` turns that into boxes
of the Rodrigues parameters ``q = u tan(θ/2)`` that :mod:`.model` uses.

Files (:func:`load_measurements`):

- YAML: ``errors: {position, reading, axis, angle}`` (all four, or given on
  the command line) and ``measurements:``, a list of
  ``{position: [x, y, z], orientation: [x, y, z, w], legs: [6 readings]}``;
- CSV: a header ``x,y,z,qx,qy,qz,qw,leg1,leg2,leg3,leg4,leg5,leg6`` and one
  record a row (the errors on the command line).

Every error is a :class:`CalibrationDataError` that names the file and the
record.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from .. import rounding as rd
from ..errors import InputError
from ..interval import Interval
from ..textio import finite_number, read_yaml
from .model import N_PARAMS, MeasurementBoxes

__all__ = [
    "CSV_COLUMNS", "CalibrationDataError", "MeasurementErrors", "Measurements", "load_measurements",
    "rodrigues_boxes",
]

N_LEGS = 6
CSV_COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw", *(f"leg{i}" for i in range(1, N_LEGS + 1)))
QUATERNION_NORM_TOLERANCE = 1e-3
"""A record's quaternion norm must be within this of 1 (a scale-free
quaternion would do, but a norm far from 1 means a wrong column)."""
MIN_HALF_TURN_W = 1e-3
"""``w`` (after making it >= 0) must exceed this: Rodrigues parameters
``tan(θ/2)`` grow without bound as the angle nears a half turn."""


class CalibrationDataError(InputError):
    """Bad or missing calibration data; the message names the record."""


@dataclass(frozen=True)
class MeasurementErrors:
    """Half-widths of the measurement errors (§V): ``position`` [m] per
    coordinate, ``reading`` [m] per leg reading, ``axis`` per component of the
    unit rotation axis, ``angle`` [rad] of the rotation angle."""

    position: float
    reading: float
    axis: float
    angle: float

    FIELDS = ("position", "reading", "axis", "angle")

    def __post_init__(self) -> None:
        for name in self.FIELDS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise CalibrationDataError(f"errors.{name}: expected a finite number >= 0, got {v!r}")
        if self.angle >= 1.0:
            raise CalibrationDataError(f"errors.angle: {self.angle!r} rad is not a measurement error (must be < 1 rad)")

    def as_dict(self) -> dict[str, float]:
        return {k: float(getattr(self, k)) for k in self.FIELDS}


@dataclass(frozen=True)
class Measurements:
    """``p`` records: ``positions`` (p, 3), ``quaternions`` (p, 4, ``x y z w``),
    ``readings`` (p, 6), their ``errors``, and ``labels`` naming each record
    in messages (``"<source> record 3"``, or a stamp for bags)."""

    positions: np.ndarray
    quaternions: np.ndarray
    readings: np.ndarray
    errors: MeasurementErrors | None
    labels: tuple[str, ...]
    source: str = "<data>"

    def __post_init__(self) -> None:
        p = len(self.labels)
        for name, shape in (("positions", (p, 3)), ("quaternions", (p, 4)), ("readings", (p, N_LEGS))):
            arr = np.asarray(getattr(self, name), float)
            if arr.shape != shape:
                raise CalibrationDataError(f"{self.source}: {name} has shape {arr.shape}, expected {shape}")
            bad = ~np.isfinite(arr).all(axis=1)
            if bad.any():
                raise CalibrationDataError(f"{self.labels[int(np.argmax(bad))]}: {name} is not finite")
            object.__setattr__(self, name, arr)
        norms = np.linalg.norm(self.quaternions, axis=1)
        bad = np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE
        if bad.any():
            k = int(np.argmax(bad))
            raise CalibrationDataError(f"{self.labels[k]}: orientation has norm {norms[k]:.6g}, expected a unit quaternion")
        w = np.abs(self.quaternions[:, 3])
        if (w <= MIN_HALF_TURN_W).any():
            k = int(np.argmax(w <= MIN_HALF_TURN_W))
            raise CalibrationDataError(
                f"{self.labels[k]}: orientation is within {MIN_HALF_TURN_W:g} of a half turn (w = {self.quaternions[k, 3]:g}); "
                "Rodrigues parameters are unbounded there"
            )
        if p < N_PARAMS:
            raise CalibrationDataError(f"{self.source}: {p} record(s); each leg has {N_PARAMS} unknowns, so at least {N_PARAMS} are needed")

    def __len__(self) -> int:
        return len(self.labels)

    def with_errors(self, **overrides: float | None) -> "Measurements":
        """The same records with the given error bounds replacing the file's."""
        given = {k: v for k, v in overrides.items() if v is not None}
        if not given:
            return self
        base = self.errors.as_dict() if self.errors is not None else {}
        missing = [k for k in MeasurementErrors.FIELDS if k not in base and k not in given]
        if missing:
            raise CalibrationDataError(f"{self.source}: no error bound for {', '.join(missing)}")
        try:
            return replace(self, errors=MeasurementErrors(**{**base, **given}))
        except CalibrationDataError as exc:
            raise CalibrationDataError(f"{self.source}: {exc} (as given on the command line or in the file)") from None

    def boxes(self, leg: int) -> MeasurementBoxes:
        """The measurement boxes of ``leg`` (:class:`~.model.MeasurementBoxes`)."""
        if self.errors is None:
            raise CalibrationDataError(f"{self.source}: no error bounds (errors: position, reading, axis, angle)")
        e = self.errors
        return MeasurementBoxes(
            _decimal_box(self.positions, e.position),
            rodrigues_boxes(self.quaternions, e.axis, e.angle),
            _decimal_box(self.readings[:, leg], e.reading),
        )


def _decimal_box(value: np.ndarray, radius: float) -> Interval:
    """``value ± radius``, also widened by ``|value| 2**-52``: the decimal
    text was rounded to the nearest double (the robot files' rule)."""
    r = rd.up(rd.up(np.full(np.shape(value), float(radius))) + np.abs(value) * 2.0**-52)
    return Interval.around(value, r)


def _tan_half_bound(angle: float) -> float:
    """An upper bound of ``tan(angle / 2)`` for ``0 <= angle < 1``: with
    ``x = angle / 2 < 1/2``, every Taylor coefficient of ``tan`` is at most
    1, so ``tan x <= x + x³ + x⁵ + … = x / (1 - x²)``."""
    x = rd.up1(angle / 2.0)
    return float(rd.div_up(x, rd.down1(1.0 - rd.up1(x * x))))


def rodrigues_boxes(quaternions: np.ndarray, axis_error: float, angle_error: float) -> Interval:
    """Boxes (p, 3) holding the true Rodrigues parameters ``q = u tan(θ/2)``.

    The measured quaternion gives ``u_m = v/|v|`` and ``tan(θ_m/2) = |v|/w``
    (``w >= 0`` after a sign flip, same rotation); the components are read
    as ``[down, up]`` (decimal rounding). The truth has ``u ∈ u_m ± axis``
    (clipped to ``[-1, 1]``; any axis when ``v = 0``) and
    ``θ/2 = θ_m/2 + δ`` with ``|δ| <= angle/2``, so by the addition theorem
    ``tan(θ/2) = (t + τ)/(1 - tτ)`` with ``τ = tan δ ∈ ±tan(angle/2)``
    (:func:`_tan_half_bound`; ``1 - tτ > 0`` is checked)."""
    q = np.asarray(quaternions, float) * np.where(np.asarray(quaternions)[:, 3:4] < 0, -1.0, 1.0)
    qi = Interval(rd.down(q), rd.up(q))
    vec, w = qi[:, 0:3], qi[:, 3]
    nv = vec.norm(-1)
    t = nv / w
    tau_max = _tan_half_bound(float(angle_error))
    tau = Interval(np.full(len(q), -tau_max), np.full(len(q), tau_max))
    den = 1.0 - t * tau
    if not (den.lo > 0).all():
        k = int(np.argmax(~(den.lo > 0)))
        raise CalibrationDataError(f"record {k + 1}: the angle error reaches a half turn")
    half_tan = (t + tau) / den
    unit = Interval(-np.ones((len(q), 3)), np.ones((len(q), 3)))
    has_axis = nv.lo > 0
    u = Interval(np.where(has_axis[:, None], 0.0, -1.0), np.where(has_axis[:, None], 0.0, 1.0))
    if has_axis.any():
        safe = Interval(np.where(has_axis, nv.lo, 1.0), np.where(has_axis, nv.hi, 1.0))
        ua = (vec / safe[:, None] + Interval(np.full((len(q), 3), -float(axis_error)), np.full((len(q), 3), float(axis_error))))
        ua = ua.intersect(unit)
        u = Interval(np.where(has_axis[:, None], ua.lo, u.lo), np.where(has_axis[:, None], ua.hi, u.hi))
    return u * half_tan[:, None]


# --------------------------------------------------------------------------- #
# Files
# --------------------------------------------------------------------------- #
MAX_MAGNITUDE = 1e3
"""The largest magnitude of a number in a measurement file (m, or rad):
a kilometre is beyond any parallel robot, and far larger numbers would
overflow the certified computations."""


def _number(value: Any, where: str) -> float:
    x = finite_number(value, where, CalibrationDataError)
    if abs(x) > MAX_MAGNITUDE:
        raise CalibrationDataError(f"{where}: {x!r} is beyond ±{MAX_MAGNITUDE:g} (metres or radians)")
    return x


def _numbers(value: Any, n: int, where: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        got = f"{len(value)} element(s)" if isinstance(value, (list, tuple)) else repr(value)
        raise CalibrationDataError(f"{where}: expected a list of {n} numbers, got {got}")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def _errors_from(data: Any, where: str) -> MeasurementErrors | None:
    if data is None:
        return None
    if not isinstance(data, Mapping):
        raise CalibrationDataError(f"{where}: errors must be a mapping with keys {', '.join(MeasurementErrors.FIELDS)}")
    unknown = [k for k in data if k not in MeasurementErrors.FIELDS]
    missing = [k for k in MeasurementErrors.FIELDS if k not in data]
    if unknown or missing:
        parts = ([f"unknown key(s) {unknown}"] if unknown else []) + ([f"missing {missing}"] if missing else [])
        raise CalibrationDataError(f"{where}: errors: {'; '.join(parts)} (keys: {', '.join(MeasurementErrors.FIELDS)})")
    values = {k: _number(data[k], f"{where}: errors.{k}") for k in MeasurementErrors.FIELDS}
    try:
        return MeasurementErrors(**values)
    except CalibrationDataError as exc:
        raise CalibrationDataError(f"{where}: {exc}") from None


_RECORD_KEYS = ("position", "orientation", "legs")


def measurements_from_dict(data: Any, source: str = "<data>") -> Measurements:
    """:class:`Measurements` from the YAML structure (module docstring)."""
    if not isinstance(data, Mapping):
        raise CalibrationDataError(f"{source}: expected a mapping with 'errors' and 'measurements'")
    unknown = [k for k in data if k not in ("errors", "measurements")]
    if unknown:
        raise CalibrationDataError(f"{source}: unknown key(s) {unknown} (keys: errors, measurements)")
    records = data.get("measurements")
    if not isinstance(records, list) or not records:
        raise CalibrationDataError(f"{source}: 'measurements' must be a non-empty list of records")
    pos, quat, legs, labels = [], [], [], []
    for k, rec in enumerate(records, start=1):
        where = f"{source} record {k}"
        if not isinstance(rec, Mapping):
            raise CalibrationDataError(f"{where}: expected a mapping with keys {', '.join(_RECORD_KEYS)}")
        bad = [key for key in rec if key not in _RECORD_KEYS]
        missing = [key for key in _RECORD_KEYS if key not in rec]
        if bad or missing:
            parts = ([f"unknown key(s) {bad}"] if bad else []) + ([f"missing {missing}"] if missing else [])
            raise CalibrationDataError(f"{where}: {'; '.join(parts)}")
        pos.append(_numbers(rec["position"], 3, f"{where}: position"))
        quat.append(_numbers(rec["orientation"], 4, f"{where}: orientation (x, y, z, w)"))
        legs.append(_numbers(rec["legs"], N_LEGS, f"{where}: legs"))
        labels.append(where)
    return Measurements(np.array(pos), np.array(quat), np.array(legs), _errors_from(data.get("errors"), source),
                        tuple(labels), source)


def _read_csv(text: str, source: str) -> Measurements:
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:  # a field over the csv module's 131,072 characters, a NUL
        raise CalibrationDataError(f"{source}: not a readable CSV file: {exc}") from None
    rows = [r for r in rows if r and not (len(r) == 1 and not r[0].strip()) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise CalibrationDataError(f"{source}: empty file")
    header = [h.strip() for h in rows[0]]
    if tuple(header) != CSV_COLUMNS:
        raise CalibrationDataError(f"{source}: header must be {','.join(CSV_COLUMNS)}, got {','.join(header)}")
    pos, quat, legs, labels = [], [], [], []
    for k, row in enumerate(rows[1:], start=1):
        where = f"{source} record {k}"
        if len(row) != len(CSV_COLUMNS):
            raise CalibrationDataError(f"{where}: {len(row)} columns, expected {len(CSV_COLUMNS)}")
        vals = []
        for name, cell in zip(CSV_COLUMNS, row):
            try:
                v = float(cell)
            except ValueError:
                raise CalibrationDataError(f"{where}: {name}: not a number: {cell.strip()[:40]!r}") from None
            vals.append(_number(v, f"{where}: {name}"))
        pos.append(vals[0:3])
        quat.append(vals[3:7])
        legs.append(vals[7:])
        labels.append(where)
    if not labels:
        raise CalibrationDataError(f"{source}: no records after the header")
    return Measurements(np.array(pos), np.array(quat), np.array(legs), None, tuple(labels), source)


def load_measurements(path: str | os.PathLike[str]) -> Measurements:
    """Read a YAML or CSV measurement file (by extension: ``.csv`` is CSV,
    anything else YAML). Raises :class:`CalibrationDataError`."""
    source = os.fspath(path)
    if source.lower().endswith(".csv"):
        try:
            with open(source, encoding="utf-8") as fh:
                return _read_csv(fh.read(), source)
        except (OSError, UnicodeDecodeError) as exc:
            raise CalibrationDataError(f"{source}: cannot read: {exc}") from None
    data, source = read_yaml(source, CalibrationDataError)
    return measurements_from_dict(data, source)


def measurements_to_dict(m: Measurements) -> dict[str, Any]:
    """The YAML structure of ``m`` (inverse of :func:`measurements_from_dict`)."""
    out: dict[str, Any] = {}
    if m.errors is not None:
        out["errors"] = m.errors.as_dict()
    out["measurements"] = [
        {"position": p.tolist(), "orientation": q.tolist(), "legs": r.tolist()}
        for p, q, r in zip(m.positions, m.quaternions, m.readings)
    ]
    return out


def simulate(robot, poses: Sequence[Any], errors: MeasurementErrors, rng: np.random.Generator, *, shrink: float = 1e-6) -> Measurements:
    """Measurements of ``robot`` at ``poses`` (position, unit axis, angle)
    with uniform errors strictly inside the bounds (§V's protocol; the draws
    stay ``shrink`` (relative) inside, so that the double rounding of the
    simulation itself never pushes the truth out). The readings are exact
    for the robot's nominal geometry: ``|P + R b - a| - l``."""
    from ..kinematics import make_pose, inverse_kinematics

    inner = 1.0 - shrink
    pos, quat, legs = [], [], []
    for p, axis, angle in poses:
        pose = make_pose(p, [*(np.sin(angle / 2) * np.asarray(axis)), np.cos(angle / 2)])
        legs.append(inverse_kinematics(robot, pose) + rng.uniform(-1, 1, N_LEGS) * errors.reading * inner)
        pos.append(np.asarray(p) + rng.uniform(-1, 1, 3) * errors.position * inner)
        while True:  # a unit axis within the axis error of the true one
            u = np.asarray(axis) + rng.uniform(-1, 1, 3) * errors.axis * inner
            u /= np.linalg.norm(u)
            if np.all(np.abs(u - axis) <= errors.axis * inner):
                break
        th = angle + rng.uniform(-1, 1) * errors.angle * inner
        quat.append([*(np.sin(th / 2) * u), np.cos(th / 2)])
    labels = tuple(f"simulated record {k}" for k in range(1, len(poses) + 1))
    return Measurements(np.array(pos), np.array(quat), np.array(legs), errors, labels, "simulated")
