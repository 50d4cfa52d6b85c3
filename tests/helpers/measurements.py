"""The measurement-file tests' corpus, reader and oracles (tests/measurements/: test_read, test_write,
test_fast_paths, test_checks, test_corrupted).

The corpus under ``tests/data/good`` and ``tests/data/bad`` is made by
``tests/data/make_bad_corpus.py`` (a KR5-like arm, joints joint_a1..joint_a6); each
bad file is named after its cause and listed in ``BAD`` with the error class,
line and a key word of the reason the reader must give.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace
from unittest import mock

import numpy as np

from helpers import DATA
from pincal.errors import MeasurementFileError, MeasurementUnitsError, PincalError
from pincal.measurements import BASE, POSE, Measurements, _slow, read_measurements, syntax
from pincal.measurements import read as reader

GOOD = DATA / "good" / "kr5_sweeps.csv"
GOOD_BYTES = GOOD.read_bytes()
NAMES = tuple(f"joint_a{i}" for i in range(1, 7))
#: KUKA KR5 sixx R650 joint limits [rad].
LOWER = np.radians([-155.0, -180.0, -15.0, -350.0, -130.0, -350.0])
UPPER = np.radians([155.0, 65.0, 158.0, 350.0, 130.0, 350.0])
KR5_REACH = 1.92  # [m], pincal.robot.load.load_robot("kr5").reach

#: Good files the fast paths give up on by design (the slow path reads them): a sigma with an
#: exponent of its own in a file in mm (``syntax.with_sigma_exponent``).
SLOW_PATH_GOOD = ("kr5_v2_sigma_mm_exponents.csv",)

MFE, MUE = MeasurementFileError, MeasurementUnitsError
#: (file in data/bad, error class, line, word in the reason, extra read_measurements arguments)
BAD = [
    ("empty.csv", MFE, None, "empty", {}),
    ("only_comments.csv", MFE, None, "no header", {}),
    ("header_only.csv", MFE, 4, "header only", {}),
    ("no_header.csv", MFE, 4, "no header", {}),
    ("unsupported_version.csv", MFE, 1, "version 'v3'", {}),
    ("missing_column.csv", MFE, 4, "missing column 'joint_a3'", {}),
    ("misnamed_column.csv", MFE, 4, "unexpected column 'joint_3'", {}),
    ("duplicate_column.csv", MFE, 4, "duplicate column 'joint_a2'", {}),
    ("wrong_column_order.csv", MFE, 4, "out of order", {}),
    ("joint_not_in_chain.csv", MFE, 20, "joint 'joint_a7' is not in the chain: joint_a1", {}),
    ("empty_sweep_label.csv", MFE, 20, "empty sweep cell", {}),
    ("nan_value.csv", MFE, 22, "non-finite value 'nan' in column 'joint_a4'", {}),
    ("inf_value.csv", MFE, 30, "non-finite value 'inf' in column 'y'", {}),
    ("overflow_value.csv", MFE, 31, "non-finite value '1e999' in column 'z'", {}),
    ("text_in_number.csv", MFE, 40, "non-numeric value '1.2O3' in column 'x'", {}),
    ("empty_joint_cell.csv", MFE, 33, "empty cell in joint column 'joint_a2'", {}),
    ("empty_point_cell.csv", MFE, 60, "empty cell in column 'z'", {}),
    ("wrong_cell_count.csv", MFE, 25, "wrong number of cells", {}),
    ("base_row_with_joints.csv", MFE, 6, "base row", {}),
    ("missing_sweep.csv", MFE, None, "joint 'joint_a5' has no sweep", {}),
    ("two_point_sweep.csv", MFE, 27, "sweep 'joint_a3' has 2 points", {}),
    ("coincident_points.csv", MFE, 35, "coincident", {}),
    ("collinear_points.csv", MFE, 19, "collinear", {}),
    ("locked_joint_varies.csv", MFE, 15,
     "locked joint 'joint_a3' is 1.94 on this line but 1.93 on most rows of the sweep (line 11)", {}),
    # the odd row is the sweep's first: it is named, not the second
    ("locked_joint_odd_first_row.csv", MFE, 11,
     "locked joint 'joint_a3' is 1.94 on this line but 1.93 on most rows of the sweep (line 12)", {}),
    ("swept_joint_two_values.csv", MFE, 51, "2 distinct values", {}),
    ("comma_decimal.csv", MFE, 4, "comma-decimal", {}),
    ("comma_decimal_values.csv", MFE, 5, "comma decimals", {}),
    ("semicolon_row.csv", MFE, 45, "cells separated by ';'; pincal files use ','", {}),
    ("semicolon_file.csv", MFE, 4, "cells separated by ';'; pincal files use ','", {}),
    ("millimetres.csv", MUE, 9, "millimetres", {}),
    ("degrees.csv", MUE, 11, "degrees", {}),
    ("non_utf8.csv", MFE, 3, "not UTF-8: byte 0xe9 at byte offset 102", {}),
    ("non_utf8_data.csv", MFE, 45, "not UTF-8", {}),
    ("truncated_last_line.csv", MFE, 61, "truncated", {}),
    ("collinear_base.csv", MFE, 5, "collinear points: the base points", {}),
    ("coincident_base.csv", MFE, 5, "coincident points: the base points", {}),
    ("too_few_base.csv", MFE, 5, "too few base points: 2", {}),
    ("no_base.csv", MFE, None, "too few base points: 0", {}),
    ("limit_slightly_beyond.csv", MUE, 59,
     "beyond the limit by 0.002 rad; check the URDF limits or pass --limit-tolerance", {}),
    ("locked_joint_follows_swept.csv", MFE, 20,
     "add the directive '# coupling: joint_a3 += 1 * joint_a2'", {}),
    # version 2
    ("v2_unknown_length_unit.csv", MFE, 2, "unknown length unit 'cm'", {}),
    ("v2_unknown_units_key.csv", MFE, 2, "unknown key 'temperature=20'", {}),
    ("v2_unknown_base.csv", MFE, 3, "unknown value 'floor' in '# base:'", {}),
    ("v2_units_twice.csv", MFE, 3, "a second '# units:' directive", {}),
    ("v2_base_twice.csv", MFE, 4, "a second '# base:' directive", {}),
    ("v2_directive_after_header.csv", MFE, 7, "a directive after the header", {}),
    ("v2_coupling_malformed.csv", MFE, 3, "malformed coupling 'joint_a3 = joint_a2'", {}),
    ("v2_coupling_not_in_chain.csv", MFE, 3, "joint 'joint_a7' is not in the chain", {}),
    ("v2_coupling_itself.csv", MFE, 3, "to itself", {}),
    ("v2_coupling_twice.csv", MFE, 4, "'joint_a3' is coupled twice", {}),
    ("v2_coupling_chain.csv", MFE, 4, "a chain of couplings", {}),
    ("v2_base_device_with_base_rows.csv", MFE, 6, "a base row, but '# base: device' (line 3)", {}),
    ("v2_sweep_partly_empty.csv", MFE, 23, "the swept joint's cell is empty on 4 of its 8 rows", {}),
    ("v2_missing_target.csv", MFE, 30, "missing target", {}),
    ("v2_malformed_target.csv", MFE, 30, "malformed target name 'smr 1'", {}),
    ("v2_target_on_base_row.csv", MFE, 6, "target 'smr1' on a base row", {}),
    ("v2_target_in_v1.csv", MFE, 4, "unexpected column 'target' (a version 2 column", {}),
    ("v2_locked_joint_follows_swept.csv", MFE, 19,
     "add the directive '# coupling: joint_a3 += 1 * joint_a2'", {}),
    ("v2_undeclared_millimetres.csv", MUE, 9, "declare them with '# units: length=mm'", {}),
    ("v2_metres_declared_mm.csv", MUE, 9, "they look like metres", {}),
    ("v2_locked_joint_varies.csv", MFE, 15, "differs in locked joint 'joint_a3' by 0.01 rad", {}),
    # the sigma column (version 2)
    ("v2_sigma_empty.csv", MFE, 30, "empty cell in column 'sigma'", {}),
    ("v2_sigma_zero.csv", MFE, 31, "sigma '0' is not positive", {}),
    ("v2_sigma_negative.csv", MFE, 32, "sigma '-0.021' is not positive", {}),
    ("v2_sigma_nan.csv", MFE, 33, "non-finite value 'nan' in column 'sigma'", {}),
    ("v2_sigma_overflow.csv", MFE, 34, "non-finite value '1e999' in column 'sigma' (overflows a float)", {}),
    ("v2_sigma_text.csv", MFE, 35, "non-numeric value '0.0x1' in column 'sigma'", {}),
    ("v2_sigma_in_v1.csv", MFE, 4, "unexpected column 'sigma' (a version 2 column: the file says v1)", {}),
    ("v2_sigma_not_last.csv", MFE, 4, "columns out of order: column 8 is 'sigma', expected 'x'", {}),
    ("v2_sigma_too_large.csv", MUE, 40, "sigma = 250 mm is more than 0.1 of the points' span (1839.77 mm)", {}),
    ("v2_sigma_metres_in_mm.csv", MUE, 44, "sigma = 5e-06 mm (5e-09 m) is below 0.1 µm", {}),
    # the units diagnoses name the row that holds the bad value
    ("wild_coordinate.csv", MUE, 40, "x = 1e+308 m is not a plausible coordinate: 1e+308 m from the median "
     "point, while the other points span 1.84 m", {}),
    ("v2_wild_coordinate_mm.csv", MUE, 33, "z = -1e+308 mm is not a plausible coordinate", {}),
    ("wild_joint_value.csv", MUE, 30, "joint 'joint_a2' = 1e+308 rad is beyond its limits [-3.142, 1.134] rad "
     "by more than the limit tolerance 0.001 rad: beyond the limit by 1e+308 rad, more than a turn", {}),
    ("v2_sweep_first_row_empty.csv", MFE, 19, "the swept joint's cell is empty on 1 of its 8 rows", {}),
    ("v2_sweep_one_row_filled.csv", MFE, 24, "the swept joint's cell is empty on 7 of its 8 rows", {}),
    ("v2_wild_joint_value.csv", MUE, 30, "more than a turn: not a plausible value of this joint; check this "
     "line's value", {}),
]


def read(path: Path, **kwargs) -> Measurements:
    """``read_measurements`` with the KR5 chain and limits (``kwargs`` override)."""
    chain = {"joint_names": NAMES, "lower": LOWER, "upper": UPPER, "reach": None, **kwargs}
    options = {k: chain.pop(k) for k in ("lock_tolerance", "limit_tolerance", "couplings") if k in chain}
    return read_measurements(path, SimpleNamespace(**chain), **options)


@contextmanager
def slow_path_only():
    """Make the fast parsers give up on every file."""
    with parse_fast_patched(syntax.Fallback), mock.patch.object(reader, "parse_arrow", side_effect=syntax.Fallback):
        yield


@contextmanager
def parse_fast_patched(side_effect):
    """Replace the fast parser wherever it is called (the reader and the block parser)."""
    with mock.patch.object(reader, "parse_fast", side_effect=side_effect), \
            mock.patch.object(_slow, "parse_fast", side_effect=side_effect), \
            mock.patch.object(reader, "parse_fast_v2", side_effect=side_effect), \
            mock.patch.object(_slow, "parse_fast_v2", side_effect=side_effect):
        yield


@contextmanager
def fast_path_only():
    """Fail the test if the slow parser runs."""
    ran = AssertionError("slow path ran")
    with mock.patch.object(_slow, "_parse_slow", side_effect=ran):
        yield


def outcome(path: Path, **kwargs):
    """The value read, or the error as (class, line, reason)."""
    try:
        return read(path, **kwargs)
    except PincalError as e:
        return type(e), e.line, e.reason


def assert_same_rows(a: Measurements, b: Measurements) -> None:
    assert a.joint_names == b.joint_names
    np.testing.assert_array_equal(a.kind, b.kind)
    np.testing.assert_array_equal(a.q, b.q)  # NaN where NaN, exact elsewhere
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.source_lines, b.source_lines)
    assert a.comments == b.comments
    np.testing.assert_array_equal(a.target, b.target)
    np.testing.assert_array_equal(a.sweep, b.sweep)
    assert (a.targets, a.couplings, a.base_frame, a.units, a.version) == \
        (b.targets, b.couplings, b.base_frame, b.units, b.version)
    assert (a.sigma is None) == (b.sigma is None)
    if a.sigma is not None:
        np.testing.assert_array_equal(a.sigma, b.sigma)  # to the bit


def assert_valid(meas: Measurements) -> None:
    """The structure every value read must have."""
    n = len(meas)
    assert meas.q.shape == (n, 6) and meas.points.shape == (n, 3) and meas.source_lines.shape == (n,)
    assert np.isin(meas.kind, [POSE, BASE, *range(6)]).all()
    base = meas.kind == BASE
    assert np.isnan(meas.q[base]).all() and np.isfinite(meas.q[~base]).all()
    assert np.isfinite(meas.points).all()
    assert (np.diff(meas.source_lines) > 0).all() and meas.source_lines[0] >= 2
    assert meas.sigma is None or (meas.sigma.shape == (n,) and (meas.sigma > 0).all() and np.isfinite(meas.sigma).all())


def simulated(rng: np.random.Generator, per_sweep: int = 40) -> Measurements:
    """Sweeps on circles with random (full-precision) locks, base and pose rows interleaved."""
    kinds, qs, points = [], [], []
    locks = (LOWER + UPPER) / 2 + rng.uniform(-0.5, 0.5, 6)
    for j in range(6):
        q = np.tile(locks, (per_sweep, 1))
        q[:, j] += np.linspace(-0.6, 0.6, per_sweep)
        centre, radius = rng.uniform(-1.5, 1.5, 3), rng.uniform(0.05, 0.8)
        u, v = np.linalg.qr(rng.standard_normal((3, 3)))[0][:, :2].T
        t = q[:, j]
        points.append(centre + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v))
        kinds.append(np.full(per_sweep, j))
        qs.append(q)
    kinds.append(np.array([BASE] * 5 + [POSE] * 4))
    qs.append(np.r_[np.full((5, 6), np.nan), rng.uniform(LOWER, UPPER, (4, 6))])
    points.append(np.r_[np.c_[rng.uniform(-1, 1, (5, 2)), np.zeros(5)], rng.uniform(-1, 1, (4, 3))])
    order = rng.permutation(sum(len(k) for k in kinds))
    kind, q = np.concatenate(kinds)[order], np.concatenate(qs)[order]
    p = np.concatenate(points)[order]
    lines = np.zeros(len(kind), dtype=np.int64)
    return Measurements(NAMES, kind, q, p, lines, comments=("robot: kr5",))
