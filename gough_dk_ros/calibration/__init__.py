"""Certified kinematic calibration (Daney, Papegay and Neumaier,
*Interval methods for certification of the kinematic calibration of
parallel robots*): measured poses and leg readings with bounded errors ->
interval geometry that the solver and the node use directly.

- :mod:`.model`: one leg's equations and their enclosures (§III, eq. 4, 6);
- :mod:`.safe_lp`: rigorous bounds on HiGHS's linear programs (§IV-B);
- :mod:`.newton`: the parametric interval Newton iteration and §V's
  refinement;
- :mod:`.measurements`: records, error bounds, YAML/CSV files;
- :mod:`.bag`: records from a rosbag2 bag (the ``ros`` extra);
- :mod:`.calibrate`: the whole robot, and the calibrated robot file;
- :mod:`.command`: ``gough-dk calibrate``.

The LPs need scipy (``pip install 'gough_dk_ros[calibrate]'``).
"""

from .calibrate import CalibrationResult, calibrate, initial_box, leg_truth
from .measurements import CalibrationDataError, MeasurementErrors, Measurements, load_measurements, simulate
from .newton import LegOutcome, NewtonSettings, calibrate_leg

__all__ = [
    "CalibrationDataError", "CalibrationResult", "LegOutcome", "MeasurementErrors", "Measurements",
    "NewtonSettings", "calibrate", "calibrate_leg", "initial_box", "leg_truth", "load_measurements", "simulate",
]
