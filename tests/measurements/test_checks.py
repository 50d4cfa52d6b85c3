"""The checks on rows in memory, without a file: units, and degenerate sweeps named without a line."""

from __future__ import annotations

import numpy as np
import pytest

from helpers.measurements import GOOD, KR5_REACH, LOWER, NAMES, UPPER, read
from pincal.errors import MeasurementFileError, MeasurementUnitsError
from pincal.measurements import Measurements, check_degenerate, check_units


def test_check_units_in_memory():
    meas = read(GOOD)
    check_units(meas, lower=LOWER, upper=UPPER, reach=KR5_REACH)
    with pytest.raises(MeasurementUnitsError, match="degrees"):
        check_units(Measurements(NAMES, meas.kind, np.degrees(meas.q), meas.points, meas.source_lines))


def test_check_degenerate_in_memory_names_no_line():
    meas = read(GOOD)
    keep = np.ones(len(meas), dtype=bool)
    keep[meas.sweep_rows(2)[2:]] = False
    rows = meas.subset(keep)
    in_memory = Measurements(NAMES, rows.kind, rows.q, rows.points, np.zeros(len(rows), dtype=int))
    with pytest.raises(MeasurementFileError, match="'joint_a3' has 2 points") as info:
        check_degenerate(in_memory)
    assert info.value.line is None and info.value.path == "<memory>"


def _with_value(meas: Measurements, row: int, column: int, value: float) -> Measurements:
    points = np.array(meas.points)
    points[row, column] = value
    return Measurements(NAMES, meas.kind, meas.q, points, meas.source_lines)


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("value", [1e308, -1e308, 1.7976931348623157e308, 60.0])
@pytest.mark.parametrize("row, column", [(0, 0), (35, 2), (56, 1)])
def test_a_wild_coordinate_is_named_on_its_row_without_overflow(row, column, value):
    """One value no robot's cloud holds (up to the largest float, with no overflow warning): its row
    and axis are named as not plausible, not the millimetres of an innocent row."""
    meas = read(GOOD)
    with pytest.raises(MeasurementUnitsError, match="is not a plausible coordinate") as info:
        check_units(_with_value(meas, row, column, value), lower=LOWER, upper=UPPER)
    assert info.value.line == meas.source_lines[row]
    assert info.value.reason.startswith(f"{'xyz'[column]} = {value:.6g} m is not a plausible coordinate")
    assert "millimetres" not in info.value.reason


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_wild_coordinates_are_a_minority_a_cloud_too_wide_is_a_unit():
    """Two wild values: the first in file order is named, the other counted. Every point far from
    the median (a file in mm declared m): no wild point, the unit is named."""
    meas = read(GOOD)
    wild = _with_value(_with_value(meas, 40, 1, -1e300), 12, 0, 1e250)
    with pytest.raises(MeasurementUnitsError, match=r"x = 1e\+250 m is not a plausible") as info:  # row 12 first
        check_units(wild)
    assert info.value.line == meas.source_lines[12] and "; 1 more point that far" in info.value.reason
    scaled = Measurements(NAMES, meas.kind, meas.q, 1e3 * meas.points, meas.source_lines)
    with pytest.raises(MeasurementUnitsError, match="they look like millimetres"):
        check_units(scaled)


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_degenerate_checks_take_any_float_without_overflow():
    """Rows made in memory at 1e200 m (the collinearity test is a ratio) pass as they do at 1 m, and
    coincident points at 1e300 m are coincident (no overflow on the way)."""
    meas = read(GOOD)
    for scale in (1.0, 1e200):
        check_degenerate(Measurements(NAMES, meas.kind, meas.q, scale * meas.points, meas.source_lines))
    points = np.array(meas.points)
    points[meas.sweep_rows(3)] = [1e300, -1e300, 1e300]
    with pytest.raises(MeasurementFileError, match="coincident points: the points of sweep 'joint_a4'"):
        check_degenerate(Measurements(NAMES, meas.kind, meas.q, points, meas.source_lines))
