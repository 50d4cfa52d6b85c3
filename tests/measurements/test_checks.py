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
