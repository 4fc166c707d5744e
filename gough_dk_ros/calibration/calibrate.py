"""Calibrate a whole robot, leg by leg, and write the certified geometry.

The legs are independent (Daney, Papegay and Neumaier §III), so each runs
:func:`~.newton.calibrate_leg` on its own records. The result is a robot
with *interval geometry* (Merlet §4.2.4): each ``A_i``, ``b_i`` and offset
is the midpoint of its certified interval with the radius as tolerance, so
the node and the solver prove their poses for every geometry the
measurements allow. The file also keeps its provenance (measurement count,
error bounds, date, per-leg iterations).

What is certified: every parameter vector **inside the initial box**
(``nominal ± radius``) that fits every measurement within its error bounds
lies in the output intervals. An empty leg is the certified statement that
no parameters in that box fit: the leg is named, and no file is written.
"""

from __future__ import annotations

import datetime as _dt
import math
import time
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from .. import rounding as rd
from ..interval import Interval
from ..robot import Robot, to_dict
from ..robot.model import _plane_distances, least_squares_plane
from .measurements import CalibrationDataError, Measurements
from .leg_sets import leg_set, parameter_bounds, parameter_box
from .newton import LegOutcome, NewtonSettings, calibrate_leg

__all__ = ["CalibrationResult", "calibrate", "initial_box", "leg_truth"]

PARAMETER_NAMES = ("a_x", "a_y", "a_z", "b_x", "b_y", "b_z", "l")


def leg_truth(robot: Robot, leg: int) -> np.ndarray:
    """The nominal ``(a, b, l)`` of ``leg`` in ``robot``."""
    return np.concatenate([robot.base_points[leg], robot.platform_points[leg], [robot.leg_offsets[leg]]])


TRACKING_BALL = (0.01, 0.03)
"""The ball (m, rad) of :meth:`CalibrationResult.tracking_check`."""


def direction_label(column: np.ndarray) -> str:
    """A leg-set direction as its main components, "0.71 a_z - 0.70 l"."""
    terms = [(v, n) for v, n in zip(column, PARAMETER_NAMES) if abs(v) >= 0.1] or [(float(np.max(column)), "?")]
    out = ""
    for k, (v, n) in enumerate(terms):
        sign = "-" if v < 0 else ("+" if k else "")
        out += f"{' ' if k else ''}{sign}{' ' if k else ''}{abs(v):.2f} {n}"
    return out


UNDETERMINED = 0.9
"""A parameter whose certified radius keeps this share of its initial radius
is reported as not determined by the data."""


def initial_box(robot: Robot, leg: int, radius: float) -> Interval:
    """``x_0 = nominal ± radius`` (§V), widened by the robot's own tolerances."""
    tol = np.concatenate([robot.base_tolerance[leg], robot.platform_tolerance[leg], [robot.leg_offset_tolerance[leg]]])
    return Interval.around(leg_truth(robot, leg), rd.up(tol + radius))


@dataclass
class CalibrationResult:
    """The outcome of :func:`calibrate`: one :class:`~.newton.LegOutcome` a
    leg, in robot order."""

    initial_robot: Robot
    measurements: Measurements
    radius: float
    legs: list[LegOutcome]
    time_s: float

    @property
    def consistent(self) -> bool:
        return all(o.consistent for o in self.legs)

    def inconsistent_legs(self) -> list[int]:
        return [o.leg for o in self.legs if not o.consistent]

    def least_squares_fit(self, leg: int) -> tuple[float, float]:
        """A float least-squares fit of ``leg``'s seven parameters to the
        records, from the initial robot's, with no box (a hint, never a
        proof): ``(distance, residual)``, the largest parameter change (m)
        and the largest residual |P + R b - a| - (L + l) left (m)."""
        from scipy.optimize import least_squares
        from scipy.spatial.transform import Rotation

        m, r0 = self.measurements, self.initial_robot
        pos, rot, reads = m.positions, Rotation.from_quat(m.quaternions), m.readings[:, leg]
        start = np.concatenate([r0.base_points[leg], r0.platform_points[leg], [r0.leg_offsets[leg]]])

        def residual(v):
            return np.linalg.norm(pos + rot.apply(v[3:6]) - v[0:3], axis=1) - (reads + v[6])

        with np.errstate(all="ignore"):
            fit = least_squares(residual, start, x_scale=1e-3)
        return float(np.max(np.abs(fit.x - start))), float(np.max(np.abs(fit.fun)))

    def inconsistent_message(self) -> str:
        """Why the calibration failed, and what to try (for exit status 1)."""
        bad = self.inconsistent_legs()
        hints = []
        for i in bad:
            distance, residual = self.least_squares_fit(i)
            if residual <= 2.0 * self._error_scale() and distance > self.radius:
                hints.append(f"leg {i + 1}: a least-squares fit moves its parameters by {distance:.3g} m, beyond "
                             f"--radius {self.radius:g}: try --radius {_round_up(1.5 * distance):g}")
            elif residual > 2.0 * self._error_scale():
                hints.append(f"leg {i + 1}: even a least-squares fit leaves a residual of {residual:.3g} m, above the "
                             "error bounds: check the measurements and their error bounds")
        return _inconsistent_message(bad, self.radius) + ("; " + "; ".join(hints) if hints else "")

    def _error_scale(self) -> float:
        """A float scale (m) of what the error bounds let a leg's residual be."""
        e, r0 = self.measurements.errors, self.initial_robot
        arm = float(np.max(np.linalg.norm(r0.platform_points, axis=1)))
        return e.reading + math.sqrt(3.0) * e.position + arm * (e.angle + 2.0 * e.axis)

    def robot(self, name: str | None = None) -> Robot:
        """The calibrated robot: interval geometry from the certified boxes.

        Nominal values are the boxes' midpoints and tolerances their radii
        (rounded up, so ``nominal ± tolerance`` covers the box). The leg
        ranges keep the initial robot's *reading* ranges with the new
        offsets (``|A_i B_i| = reading + offset``, so a range shifts with its
        offset interval), and the planarity tolerance admits the new nominal
        platform points (the formulation bounds their non-planarity
        rigorously). Raises :class:`CalibrationDataError` for an
        inconsistent leg."""
        if self.inconsistent_legs():
            raise CalibrationDataError(self.inconsistent_message())
        r0 = self.initial_robot
        base, base_tol = r0.base_points.copy(), r0.base_tolerance.copy()
        plat, plat_tol = r0.platform_points.copy(), r0.platform_tolerance.copy()
        off, off_tol = r0.leg_offsets.copy(), r0.leg_offset_tolerance.copy()
        leg_range = r0.leg_range.copy()
        for o in self.legs:
            mid = o.box.mid()
            tol = rd.up(np.maximum(mid - o.box.lo, o.box.hi - mid))
            i = o.leg
            base[i], base_tol[i] = mid[0:3], tol[0:3]
            plat[i], plat_tol[i] = mid[3:6], tol[3:6]
            off[i], off_tol[i] = mid[6], tol[6]
            # the stroke in reading terms (reading = |AB| - offset, the offset anywhere in its
            # tolerance), then shifted by the new offset interval; every operation rounded outward
            lo_reading = rd.down1(rd.down1(float(r0.leg_range[i, 0]) - float(r0.leg_offsets[i])) - float(r0.leg_offset_tolerance[i]))
            hi_reading = rd.up1(rd.up1(float(r0.leg_range[i, 1]) - float(r0.leg_offsets[i])) + float(r0.leg_offset_tolerance[i]))
            leg_range[i] = [rd.down1(lo_reading + o.box.lo[6]), rd.up1(hi_reading + o.box.hi[6])]
            if not leg_range[i][0] > 0:
                leg_range[i][0] = min(1e-9, leg_range[i][1] / 2)
        planarity = max(r0.planarity_tolerance, rd.up1(float(np.max(_plane_distances(plat))) * (1 + 1e-6)))
        sets = [o.leg_set for o in sorted(self.legs, key=lambda o: o.leg)]
        whole = len(sets) == len(r0.base_points) and all(s is not None for s in sets)
        return replace(
            r0, name=name or f"{r0.name}_calibrated", base_points=base, base_tolerance=base_tol,
            platform_points=plat, platform_tolerance=plat_tol, leg_offsets=off, leg_offset_tolerance=off_tol,
            leg_range=leg_range, planarity_tolerance=planarity, leg_sets=tuple(sets) if whole else None,
        )

    def provenance(self) -> dict[str, Any]:
        """What the robot file's ``provenance`` key records."""
        m = self.measurements
        return {
            "method": "certified implicit calibration (Daney, Papegay, Neumaier): parametric interval Newton, LP enclosure",
            "date": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
            "measurements": m.source,
            "records": len(m),
            "errors": m.errors.as_dict() if m.errors is not None else None,
            "initial_robot": self.initial_robot.name,
            "initial_radius_m": self.radius,
            "iterations": [o.iterations for o in self.legs],
        }

    def to_yaml_dict(self, name: str | None = None) -> dict[str, Any]:
        """The robot file (the robot's keys and ``provenance``)."""
        return {**to_dict(self.robot(name)), "provenance": self.provenance()}

    def narrowed(self, o: LegOutcome) -> np.ndarray:
        """Each parameter's certified radius over its initial radius (1: the
        data did not narrow it)."""
        return o.box.rad() / initial_box(self.initial_robot, o.leg, self.radius).rad()

    def undetermined(self) -> list[str]:
        """The parameters the data left at :data:`UNDETERMINED` of their
        initial radius or more, as "leg 3 a_z"."""
        return [f"leg {o.leg + 1} {name}" for o in self.legs if o.box is not None
                for name, r in zip(PARAMETER_NAMES, self.narrowed(o)) if r >= UNDETERMINED]

    def direction_shares(self, o: LegOutcome) -> np.ndarray:
        """Each leg-set coefficient's certified radius over the initial box's
        half-width along its direction (``sum_i |T_ij| rad_i``; 1: the data
        did not narrow that combination)."""
        t = o.leg_set.basis
        initial = np.abs(t).T @ initial_box(self.initial_robot, o.leg, self.radius).rad()
        return o.leg_set.coefficient_box().rad() / initial

    def undetermined_directions(self) -> list[str]:
        """The leg-set directions the data left at :data:`UNDETERMINED` of
        their initial half-width or more, as "leg 3: 0.71 a_z - 0.70 l"."""
        return [f"leg {o.leg + 1}: {direction_label(o.leg_set.basis[:, j])}" for o in self.legs if o.leg_set is not None
                for j, r in enumerate(self.direction_shares(o)) if r >= UNDETERMINED]

    def tracking_check(self, linear_radius: float = TRACKING_BALL[0], angular_radius: float = TRACKING_BALL[1],
                       limit: int = 40) -> dict[str, Any]:
        """certify with the calibrated robot at (up to ``limit`` of) the
        measured poses, with their readings and error bounds, in a ball of
        ``linear_radius`` m and ``angular_radius`` rad: how many are
        ``unique``. A prediction of tracking in the measured workspace (the
        measured pose is the centre; nothing here is a proof about other
        poses)."""
        from ..kinematics import Pose
        from ..results import Verdict
        from ..solver import DKSolver

        m = self.measurements
        solver = DKSolver(self.robot())
        errors = np.full(6, float(m.errors.reading))
        picks = np.linspace(0, len(m) - 1, min(limit, len(m))).round().astype(int) if len(m) else []
        verdicts: dict[str, int] = {}
        for k in picks:
            res = solver.certify(m.readings[k], errors, center=Pose(m.positions[k], m.quaternions[k]),
                                 linear_radius=linear_radius, angular_radius=angular_radius, budget_s=1.0)
            verdicts[res.status.value] = verdicts.get(res.status.value, 0) + 1
        return {"ball": [linear_radius, angular_radius], "poses": len(picks), "verdicts": verdicts,
                "unique": verdicts.get(Verdict.UNIQUE.value, 0)}

    def summary(self, tracking: bool = True) -> dict[str, Any]:
        """Plain data: per leg, the radius of each parameter and its share of
        the initial radius, iterations, time; the parameters the data did not
        narrow, and what helps."""
        legs = []
        for o in self.legs:
            entry: dict[str, Any] = {"leg": o.leg + 1, "consistent": o.consistent, "iterations": o.iterations,
                                     "converged": o.converged, "time_s": round(o.time_s, 4)}
            if o.box is not None:
                entry["mid"] = dict(zip(PARAMETER_NAMES, o.box.mid().tolist()))
                entry["rad"] = dict(zip(PARAMETER_NAMES, o.box.rad().tolist()))
                entry["of_initial_radius"] = dict(zip(PARAMETER_NAMES, np.round(self.narrowed(o), 4).tolist()))
            if o.leg_set is not None:
                entry["leg_set"] = {
                    "coefficient_rad": o.leg_set.coefficient_box().rad().tolist(),
                    "of_initial_radius": np.round(self.direction_shares(o), 4).tolist(),
                    "directions": [direction_label(o.leg_set.basis[:, j]) for j in range(len(PARAMETER_NAMES))],
                }
            if o.volumes:
                entry["refinement_volumes"] = o.volumes
            legs.append(entry)
        out = {"consistent": self.consistent, "records": len(self.measurements), "time_s": round(self.time_s, 3), "legs": legs}
        loose = self.undetermined()
        out["undetermined"] = loose
        out["undetermined_directions"] = self.undetermined_directions()
        advice = []
        if loose:
            advice.append(f"{len(loose)} parameter(s) kept {UNDETERMINED:.0%} or more of the initial radius, alone; the "
                          "file's leg_sets keep the combinations the data fixed, and certify uses them, so only "
                          "the undetermined directions' effect on the lengths widens its solutions.")
        if self.consistent and tracking:
            check = self.tracking_check()
            out["tracking_check"] = check
            if check["unique"] < check["poses"]:
                advice.append(f"certify with this file is unique at only {check['unique']} of {check['poses']} measured "
                              f"poses (ball {check['ball'][0]:g} m, {check['ball'][1]:g} rad): tracking with it may "
                              "stop. More poses, larger tilts, or a smaller --radius (a better initial robot) help.")
        if advice:
            out["advice"] = " ".join(advice)
        return out


def _round_up(x: float) -> float:
    """``x`` rounded up to two significant digits."""
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.ceil(x / scale) * scale


def _inconsistent_message(legs: list[int], radius: float) -> str:
    names = ", ".join(f"leg {i + 1}" for i in legs)
    return (f"{names}: no parameters within the initial box (nominal ± {radius:g} m) fit these measurements "
            "within their error bounds (certified): inconsistent data, error bounds too small, or an initial "
            "geometry farther than the radius from the truth")


def calibrate(robot: Robot, measurements: Measurements, *, radius: float, settings: NewtonSettings = NewtonSettings(),
              legs: Any = None, progress: Callable[[int, LegOutcome], None] | None = None) -> CalibrationResult:
    """Certified calibration of ``robot``'s legs (all, or the indices in
    ``legs``) from ``measurements``: §IV on each leg's records, from the
    initial box ``nominal ± radius``. ``progress(leg, outcome)`` is called
    after each leg. A 3-2-1 robot is refused: its legs share platform
    points, which independent legs cannot keep equal."""
    if robot.architecture != "gough":
        raise CalibrationDataError(f"calibration needs a Gough-Stewart robot; {robot.name!r} is {robot.architecture}")
    if not (isinstance(radius, (int, float)) and np.isfinite(radius) and radius > 0):
        raise CalibrationDataError(f"radius: expected a finite number > 0 (metres), got {radius!r}")
    if measurements.errors is None:
        raise CalibrationDataError(f"{measurements.source}: no error bounds (errors: position, reading, axis, angle)")
    t0 = time.monotonic()
    outcomes = []
    plane = least_squares_plane(robot.platform_points)
    for i in range(robot.base_points.shape[0]) if legs is None else legs:
        boxes = measurements.boxes(i)
        o = calibrate_leg(i, initial_box(robot, i, radius), boxes, settings)
        if o.box is not None:
            t1 = time.monotonic()
            deadline = None if settings.budget_s is None else t1 + max(0.0, settings.budget_s - o.time_s)
            o.leg_set = leg_set(o.box, boxes, plane, settings, deadline)
            if o.leg_set is None:
                o.box = None  # the rotated step proved the leg inconsistent
            else:
                o.box = o.box.intersect(parameter_box(o.leg_set))
                tighter = parameter_bounds(o.leg_set, o.box, boxes)
                if tighter is not None:
                    o.box = tighter
            o.time_s += time.monotonic() - t1
        outcomes.append(o)
        if progress is not None:
            progress(i, o)
    return CalibrationResult(robot, measurements, float(radius), outcomes, time.monotonic() - t0)
