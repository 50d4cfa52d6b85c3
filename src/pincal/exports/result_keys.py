"""The keys of ``report.json`` that ``result_dir.load_result`` reads back besides the calibration's own."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .result_dir import NominalModel
from .urdf import MEASURED_POINT

if TYPE_CHECKING:
    from ..identification.calibration import Calibration

__all__ = ["check_readings", "result_keys"]


def check_readings(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """(3, n) the readings of ``prediction_check`` [rad]: zero, the middle of the limits and 70 % of
    the way from the lower limit, each inside the limits ``lower``, ``upper`` (n,) [rad]."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    finite = np.isfinite(lower) & np.isfinite(upper)
    middle = np.where(finite, 0.5 * (lower + upper), 0.5)
    seventy = np.where(finite, 0.3 * lower + 0.7 * upper, 1.0)
    return np.clip(np.array([np.zeros_like(lower), middle, seventy]), lower, upper)


def result_keys(cal: Calibration, nominal: NominalModel | str) -> dict:
    """The keys of ``report.json`` that ``load_result`` reads besides the calibration's own:
    ``base_frame``, ``nominal_registration`` (``nominal``, or why there is none) and
    ``prediction_check`` (``cal``'s targets at ``check_readings``), as plain JSON types (SI units)."""
    names = [name or MEASURED_POINT for name in cal.target_names]
    readings = check_readings(cal.robot.lower, cal.robot.upper)
    about = ("the nominal chain registered rigidly (device pose, target points) to the training rows with "
             "every reading known: the 'before' model of pincal validate")
    if isinstance(nominal, str):
        registration = {"about": about, "unavailable": nominal}
    else:
        registration = {
            "about": about,
            "rows": int(nominal.rows),
            "position_error_rms_m": float(nominal.rms),
            "device_pose_of_base": _rows(nominal.base_in_device),
            "targets_in_last_link_m": {n: _rows(p) for n, p in zip(names, nominal.points_in_last)},
            "joint_placements": _rows(nominal.chain.placements),
            "joint_axes": _rows(nominal.chain.axes),
        }
    return {
        "base_frame": cal.measurements.base_frame,
        "nominal_registration": registration,
        "prediction_check": {
            "about": "each target in the device frame at these readings, as the calibration predicts it: "
            "calibrated.urdf and device_pose_of_base must give the same",
            "readings_rad": _rows(readings),
            "device_points_m": {n: _rows(cal.predict_device(readings, t)) for t, n in enumerate(names)},
        },
    }


def _rows(array: np.ndarray) -> list:
    """An array as nested lists of floats."""
    return np.asarray(array, dtype=float).tolist()
