"""What no measuring device gives, told from the values (``checks.check_units`` calls these once the
cloud is known too wide, or robot-sized): one wild coordinate among a robot-sized cloud, sigmas in
another unit than the points; and spans that never overflow."""

from __future__ import annotations

import math

import numpy as np

from ..errors import MeasurementUnitsError
from ..util.units import LENGTH_UNITS
from .value import Measurements

__all__ = ["MAX_SIGMA_FRACTION", "MIN_MM_SIGMA", "MIN_SPAN", "box_span", "check_sigma", "farthest",
           "refuse_wild_point"]

#: A sigma larger than this fraction of the point cloud's span is refused: points that uncertain
#: cannot define the circles (the sigmas are in another unit than the points).
MAX_SIGMA_FRACTION = 0.1
#: A file declaring millimetres whose sigma is below this holds sigmas in metres [m]: no device
#: measuring a robot reports 0.1 µm (a laser tracker's 10-50 µm in metres, read as mm, is 10-50 nm).
MIN_MM_SIGMA = 1e-7
#: A sweep or base set spanning less than this is coincident [m].
MIN_SPAN = 1e-6


def box_span(lo: np.ndarray, hi: np.ndarray) -> float:
    """The diagonal of the box ``[lo, hi]`` (each (3,) [m], finite) [m], without overflowing: a
    box no float can measure spans ``inf``."""
    return 4.0 * math.hypot(*(hi / 4 - lo / 4).tolist())  # a Python float: inf past the largest


def farthest(points: np.ndarray, centre: np.ndarray) -> int:
    """The row of ``points`` (N, 3) farthest from ``centre`` (3,), without overflowing."""
    d = points / 4 - centre / 4
    scale = float(np.abs(d).max())
    return int(np.argmax(np.linalg.norm(d / scale, axis=1))) if scale > 0 else 0


def _line(meas: Measurements, row: int) -> int | None:
    """The file line of ``row``, or None for rows made in memory."""
    line = int(meas.source_lines[row])
    return line if line > 0 else None


def refuse_wild_point(meas: Measurements, limit: float, basis: str) -> None:
    """Refuse the first point with a coordinate farther than ``limit`` [m] from the median point
    when those are a minority and the other points span at most ``limit``: one value no robot's
    cloud holds (a typo, an overflow), not a unit. Return if there is none."""
    points = meas.points
    centre = np.median(points, axis=0)  # a minority of wild values moves it by a hair
    half = np.abs(points / 2 - centre / 2)  # half distances: no overflow
    far = (half > limit / 2).any(axis=1)
    n_far = int(np.count_nonzero(far))
    if n_far == 0 or 2 * n_far >= len(points):
        return
    rest = points[~far]
    others = box_span(rest.min(axis=0), rest.max(axis=0))
    if others > limit:
        return
    row = int(np.flatnonzero(far)[0])
    axis = int(np.argmax(half[row]))
    unit = meas.units[0]
    value = float(points[row, axis]) / LENGTH_UNITS[unit]
    distance = 2.0 * float(half[row, axis])
    raise MeasurementUnitsError(
        meas.source, _line(meas, row),
        f"{'xyz'[axis]} = {value:.6g} {unit} is not a plausible coordinate: {distance:.3g} m from the "
        f"median point, while the other points span {others:.3g} m (at most {limit:g} m, {basis})"
        + (f"; {n_far - 1} more point{'s' * (n_far > 2)} that far" if n_far > 1 else ""),
    )


def check_sigma(meas: Measurements, span: float) -> None:
    """Refuse sigmas clearly not in the points' unit: one above ``MAX_SIGMA_FRACTION`` of the
    cloud's ``span`` [m] (the largest is named), or in a file declaring mm one below
    ``MIN_MM_SIGMA`` (the smallest is named). Nothing else about a sigma's unit can be told from
    the file: 20 µm written as 20 in a mm file reads as 20 mm, a plausible (poor) device."""
    if meas.sigma is None or len(meas) == 0:
        return
    unit = meas.units[0]
    per_unit = LENGTH_UNITS[unit]
    big = int(np.argmax(meas.sigma))
    sigma = float(meas.sigma[big])
    if span >= MIN_SPAN and sigma > MAX_SIGMA_FRACTION * span:
        raise MeasurementUnitsError(
            meas.source, _line(meas, big),
            f"sigma = {sigma / per_unit:.6g} {unit} is more than {MAX_SIGMA_FRACTION:g} of the points' span "
            f"({span / per_unit:.6g} {unit}): no circle is fitted to points that uncertain; the sigmas must "
            f"be in the file's length unit ({unit}), as the points are")
    small = int(np.argmin(meas.sigma))
    sigma = float(meas.sigma[small])
    if unit == "mm" and sigma < MIN_MM_SIGMA:
        raise MeasurementUnitsError(
            meas.source, _line(meas, small),
            f"sigma = {sigma / per_unit:.6g} mm ({sigma:.3g} m) is below {MIN_MM_SIGMA * 1e6:g} µm, finer than "
            "any device measuring a robot: the sigmas look like metres in a file that declares mm; "
            "write them in mm, as the points are")
