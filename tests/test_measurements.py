"""The measurement file: write -> read round trip, every refusal, fast path = slow path.

The corpus under ``data/good`` and ``data/bad`` is made by
``data/make_bad_corpus.py`` (a KR5-like arm, joints joint_a1..joint_a6); each
bad file is named after its cause and listed in ``BAD`` with the error class,
line and a key word of the reason the reader must give.
"""

from __future__ import annotations

import tempfile
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import BACKENDS, numbers_by
from pincal.errors import MeasurementFileError, MeasurementUnitsError, PincalError
from pincal.measurements import (
    BASE,
    POSE,
    Measurements,
    _arrow,
    _fast,
    _fast2,
    _slow,
    check_degenerate,
    check_units,
    read_measurements,
    syntax,
    write_measurements,
)
from pincal.measurements import read as reader
from pincal.measurements.syntax import MAX_LINE_CHARS

DATA = Path(__file__).parent / "data"
GOOD = DATA / "good" / "kr5_sweeps.csv"
GOOD_BYTES = GOOD.read_bytes()
NAMES = tuple(f"joint_a{i}" for i in range(1, 7))
#: KUKA KR5 sixx R650 joint limits [rad].
LOWER = np.radians([-155.0, -180.0, -15.0, -350.0, -130.0, -350.0])
UPPER = np.radians([155.0, 65.0, 158.0, 350.0, 130.0, 350.0])
KR5_REACH = 1.92  # [m], pincal.robots.load_robot("kr5").reach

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
    ("locked_joint_varies.csv", MFE, 15, "locked joint 'joint_a3' changes", {}),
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
]


def read(path: Path, **kwargs) -> Measurements:
    """``read_measurements`` with the KR5 chain and limits (``kwargs`` override)."""
    chain = {"joint_names": NAMES, "lower": LOWER, "upper": UPPER, "reach": None, **kwargs}
    options = {k: chain.pop(k) for k in ("lock_tolerance", "limit_tolerance", "couplings") if k in chain}
    return read_measurements(path, SimpleNamespace(**chain), **options)


@contextmanager
def slow_path_only():
    """Make the fast parsers give up on every file."""
    with parse_fast_patched(syntax._Fallback), mock.patch.object(reader, "parse_arrow", side_effect=syntax._Fallback):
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


def assert_valid(meas: Measurements) -> None:
    """The structure every value read must have."""
    n = len(meas)
    assert meas.q.shape == (n, 6) and meas.points.shape == (n, 3) and meas.source_lines.shape == (n,)
    assert np.isin(meas.kind, [POSE, BASE, *range(6)]).all()
    base = meas.kind == BASE
    assert np.isnan(meas.q[base]).all() and np.isfinite(meas.q[~base]).all()
    assert np.isfinite(meas.points).all()
    assert (np.diff(meas.source_lines) > 0).all() and meas.source_lines[0] >= 2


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


# ----------------------------------------------------------------------------- valid files


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", [0, 1])
def test_round_trip_is_exact(tmp_path, seed, backend):
    meas = simulated(np.random.default_rng(seed))
    path = tmp_path / "m.csv"
    write_measurements(meas, path, comments=("written by a test",))
    with fast_path_only(), numbers_by(backend):
        back = read(path)
    np.testing.assert_array_equal(back.kind, meas.kind)
    np.testing.assert_array_equal(back.q, meas.q)
    np.testing.assert_array_equal(back.points, meas.points)
    # After the version line, 2 comments and the header:
    np.testing.assert_array_equal(back.source_lines, np.arange(len(meas)) + 5)
    assert back.comments == ("robot: kr5", "written by a test")
    assert back.source == str(path)
    with slow_path_only():
        assert_same_rows(read(path), back)


def test_writer_refuses_a_comment_with_a_line_break(tmp_path):
    with pytest.raises(ValueError, match="line break"):
        write_measurements(simulated(np.random.default_rng(0)), tmp_path / "m.csv", ("a\nb",))


def test_good_file():
    meas = read(GOOD)
    assert len(meas) == 57
    assert meas.comments == (
        "robot: KUKA KR5 sixx R650 (simulated by tests/data/make_bad_corpus.py)",
        "device: laser tracker 1.5 m from the base, noise 20 um",
    )
    assert len(meas.base_rows()) == 6 and len(meas.pose_rows()) == 3
    assert [len(meas.sweep_rows(j)) for j in range(6)] == [8] * 6
    np.testing.assert_array_equal(meas.source_lines, np.arange(5, 62))
    assert_valid(meas)
    assert meas.version == 1 and meas.targets == () and meas.n_targets == 1
    np.testing.assert_array_equal(meas.target, np.where(meas.kind == BASE, -1, 0))
    np.testing.assert_array_equal(meas.sweep, np.where(meas.kind >= 0, meas.kind, -1))
    assert meas.n_sweeps == 6 and meas.base_frame == "plane" and meas.units == ("m", "rad")


def test_locked_joints_need_not_be_zero():
    meas = read(GOOD)
    for j in range(6):
        q = meas.q[meas.sweep_rows(j)]
        locked = np.delete(q, j, axis=1)
        assert (locked == locked[0]).all() and (locked != 0).all()
        assert np.unique(q[:, j]).size == 8


def test_rows_in_any_order():
    good, shuffled = read(GOOD), read(DATA / "good" / "kr5_sweeps_shuffled.csv")
    # Match rows by their text position in the good file: the points identify them.
    order = np.lexsort(good.points.T)
    order_shuffled = np.lexsort(shuffled.points.T)
    np.testing.assert_array_equal(good.kind[order], shuffled.kind[order_shuffled])
    np.testing.assert_array_equal(good.q[order], shuffled.q[order_shuffled])
    np.testing.assert_array_equal(good.points[order], shuffled.points[order_shuffled])


@pytest.mark.parametrize("variant", ["crlf", "no_final_newline", "bom", "blank_lines_and_comments"])
def test_layout_variants_read_alike(variant):
    good = read(GOOD)
    other = read(DATA / "good" / f"kr5_sweeps_{variant}.csv")
    np.testing.assert_array_equal(other.kind, good.kind)
    np.testing.assert_array_equal(other.q, good.q)
    np.testing.assert_array_equal(other.points, good.points)
    if variant == "blank_lines_and_comments":
        assert other.comments == (*good.comments, "comment after the header", "another one")
        assert other.source_lines[0] == 7 and other.source_lines[-1] == 65
    else:
        assert other.comments == good.comments
        np.testing.assert_array_equal(other.source_lines, good.source_lines)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(p.name for p in (DATA / "good").glob("*.csv")))
def test_fast_path_reads_every_good_file_as_the_slow_path_does(name, backend):
    with fast_path_only(), numbers_by(backend):
        fast = read(DATA / "good" / name)
    with slow_path_only():
        slow = read(DATA / "good" / name)
    assert_same_rows(fast, slow)


@contextmanager
def arrow_must_read():
    """Fail the test if the Arrow-first parser gives up (it must read the file itself)."""
    real = _arrow.parse_arrow

    def must(*args):
        try:
            return real(*args)
        except syntax._Fallback as e:
            raise AssertionError(f"the Arrow parser gave up: {e.__cause__!r}") from e

    with mock.patch.object(_fast, "_PYARROW_MIN_BYTES", 0), mock.patch.object(reader, "parse_arrow", must), \
            fast_path_only():
        yield


@pytest.mark.skipif(_fast._pyarrow() is None, reason="pyarrow not installed")
@pytest.mark.parametrize("name", sorted(p.name for p in (DATA / "good").glob("*.csv")
                                        if "comments" not in p.name))
def test_arrow_parser_reads_good_files_itself(name):
    """Every good file without a comment or blank line among its rows (CRLF, a byte-order mark,
    no final newline, targets, empty swept cells, units included) is read by pyarrow's table."""
    with arrow_must_read():
        fast = read(DATA / "good" / name)
    with slow_path_only():
        assert_same_rows(fast, read(DATA / "good" / name))


@pytest.mark.skipif(_fast._pyarrow() is None, reason="pyarrow not installed")
def _with_cell(row: bytes, k: int, text: bytes) -> bytes:
    cells = row.split(b",")
    cells[k] = text
    return b",".join(cells)


# Rows 0-3 of GOOD_BYTES are the preamble and header, 4-9 base rows, 10-17 joint_a1's sweep.
@pytest.mark.parametrize("edit, word", [
    # One long number pyarrow would read: the line breaks the spec's length limit.
    (lambda rows: [*rows[:10], _with_cell(rows[10], 2, b"-1." + b"0" * 12_000), *rows[11:]], "longer than"),
    # A lone CR between two whole rows: two rows for pyarrow, one line of 19 cells for the spec.
    (lambda rows: [*rows[:10], rows[10] + b"\r" + rows[11], *rows[12:]], "19 cells"),
    # A literal nan, an overflow: pyarrow reads them as floats.
    (lambda rows: [*rows[:10], _with_cell(rows[10], 2, b"nan"), *rows[11:]], "non-finite"),
    (lambda rows: [*rows[:10], _with_cell(rows[10], 8, b"1e999"), *rows[11:]], "non-finite"),
    # A blank line among the rows (pyarrow: a row of one empty label) and a comment line.
    (lambda rows: [*rows[:12], b"", *rows[12:]], None),
    (lambda rows: [*rows[:12], b"# " + b",".join([b"x"] * 10), *rows[12:]], None),
])
def test_arrow_parser_gives_up_where_the_spec_differs_from_pyarrow(tmp_path, edit, word):
    """What pyarrow would read but the spec refuses or reads otherwise: the Arrow parser gives
    up, and the file reads (or is refused) as the slow path says."""
    rows = GOOD_BYTES.split(b"\n")
    path = tmp_path / "edited.csv"
    path.write_bytes(b"\n".join(edit(rows)))
    real, gave_up = _arrow.parse_arrow, []

    def watched(*args):
        try:
            return real(*args)
        except syntax._Fallback:
            gave_up.append(True)
            raise

    with numbers_by("arrow"), mock.patch.object(reader, "parse_arrow", watched):
        fast = outcome(path)
    with slow_path_only():
        slow = outcome(path)
    assert gave_up
    if word is None:
        assert_same_rows(fast, slow)
    else:
        assert fast == slow and word in fast[2]


@pytest.mark.skipif(_fast._pyarrow() is None, reason="pyarrow not installed")
def test_arrow_parser_reads_a_line_exactly_at_the_length_limit(tmp_path):
    """The limit is the spec's (10 000 characters): a line that long is read by the Arrow parser
    itself, as the slow path reads it; one character more and it gives up (and the file is refused)."""
    rows = GOOD_BYTES.split(b"\n")
    cell = rows[10].split(b",")[2]  # '-1.210000'
    pad = MAX_LINE_CHARS - len(rows[10])
    at_limit = [*rows[:10], _with_cell(rows[10], 2, cell + b"0" * pad), *rows[11:]]
    assert len(at_limit[10]) == MAX_LINE_CHARS
    path = tmp_path / "long.csv"
    path.write_bytes(b"\n".join(at_limit))
    with arrow_must_read():
        fast = read(path)
    with slow_path_only():
        assert_same_rows(fast, read(path))
    at_limit[10] += b"0"
    path.write_bytes(b"\n".join(at_limit))
    with numbers_by("arrow"):
        assert "longer than" in outcome(path)[2]


def test_fast_path_scans_across_chunk_boundaries(tmp_path):
    meas = simulated(np.random.default_rng(2))
    path = tmp_path / "m.csv"
    write_measurements(meas, path)
    with mock.patch.object(_fast, "_CHUNK", 7), fast_path_only():
        np.testing.assert_array_equal(read(path).points, meas.points)
        np.testing.assert_array_equal(read(DATA / "good" / "kr5_sweeps_crlf.csv").q, read(GOOD).q)


def test_independent_sample_reads_alike_on_both_paths():
    path = DATA / "independent" / "ur5_sweeps_random_locks.csv"
    if not path.exists():
        pytest.skip("independent sample not present")
    names = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
             "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    with fast_path_only():
        fast = read_measurements(path, names)
    with slow_path_only():
        slow = read_measurements(path, names)
    assert_same_rows(fast, slow)
    assert len(fast) == 228 and len(fast.base_rows()) == 12


# ----------------------------------------------------------------------------- refusals


@pytest.mark.parametrize("name, error, line, word, kwargs", BAD, ids=[b[0] for b in BAD])
def test_refuses(name, error, line, word, kwargs):
    path = DATA / "bad" / name
    with pytest.raises(error) as info:
        read(path, **kwargs)
    assert type(info.value) is error
    assert info.value.line == line
    assert word in info.value.reason
    assert info.value.path == str(path)
    assert str(info.value).startswith(f"{path}:{line}: " if line else f"{path}: ")


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name, kwargs", [(b[0], b[4]) for b in BAD], ids=[b[0] for b in BAD])
def test_slow_path_gives_the_same_error(name, kwargs, backend):
    with numbers_by(backend):
        fast = outcome(DATA / "bad" / name, **kwargs)
    with slow_path_only():
        assert outcome(DATA / "bad" / name, **kwargs) == fast


@pytest.mark.parametrize("name, kwargs", [(b[0], b[4]) for b in BAD], ids=[b[0] for b in BAD])
def test_blocks_find_the_same_error(name, kwargs):
    """With blocks of 5 lines, the fast path reads the blocks before the bad line."""
    with mock.patch.object(_slow, "_BLOCK_LINES", 5):
        fast = outcome(DATA / "bad" / name, **kwargs)
    with slow_path_only():
        assert outcome(DATA / "bad" / name, **kwargs) == fast


@pytest.mark.parametrize("name", sorted(p.name for p in (DATA / "good").glob("*.csv")))
def test_blocks_read_good_files_alike(name):
    path = DATA / "good" / name
    whole = read(path)
    calls = []

    def not_the_whole_file(data, start, first_line, layout):
        calls.append(len(data))
        if len(calls) == 1:
            raise syntax._Fallback
        if isinstance(layout, syntax._Layout):
            return _fast2.parse_fast_v2(data, start, first_line, layout)
        return _fast.parse_fast(data, start, first_line, layout)

    with mock.patch.object(_slow, "_BLOCK_LINES", 5), \
            parse_fast_patched(not_the_whole_file):
        assert_same_rows(read(path), whole)
    assert len(calls) > 10


def test_every_bad_file_is_tested():
    assert {p.name for p in (DATA / "bad").iterdir()} == {b[0] for b in BAD}


def test_degrees_without_limits():
    with pytest.raises(MeasurementUnitsError, match="look like degrees") as info:
        read(DATA / "bad" / "degrees.csv", lower=None, upper=None)
    assert info.value.line == 11  # the first row with |q| > 2π: joint_a1 at -16.6°


def test_limits_may_allow_more_than_a_turn(tmp_path):
    meas = read(GOOD)
    q = meas.q.copy()
    q[meas.kind == 3, 3] += 2 * np.pi  # joint_a4 swept around 6.7 rad
    path = tmp_path / "wide.csv"
    write_measurements(Measurements(NAMES, meas.kind, q, meas.points, meas.source_lines), path)
    with pytest.raises(MeasurementUnitsError, match="joint 'joint_a4'"):
        read(path, lower=None, upper=None)
    wide = np.full(6, 4 * np.pi)
    np.testing.assert_array_equal(read(path, lower=-wide, upper=wide).q, q)


def test_reach_bounds_the_cloud(tmp_path):
    meas = read(GOOD)
    path = tmp_path / "decimetres.csv"
    write_measurements(Measurements(NAMES, meas.kind, meas.q, 10 * meas.points, meas.source_lines,
                                          comments=meas.comments), path)
    read(path)  # 18 m: within 50 m when no reach is given
    read(GOOD, reach=KR5_REACH)  # the file in metres is within 4 reaches
    with pytest.raises(MeasurementUnitsError, match="millimetres") as info:
        read(path, reach=KR5_REACH)  # but not in decimetres
    assert info.value.line == 9 and "4 x the reach 1.92 m" in info.value.reason


def test_lock_tolerance_is_a_parameter():
    meas = read(DATA / "bad" / "locked_joint_varies.csv", lock_tolerance=0.02)
    assert len(meas) == 57


def test_enormous_line_is_refused(tmp_path):
    lines = GOOD.read_bytes().split(b"\n")
    lines[6] = b"#" + b"x" * 20_000
    path = tmp_path / "long_comment.csv"
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(MeasurementFileError, match="longer than 10000 characters") as info:
        read(path)
    assert info.value.line == 7


def test_enormous_line_without_newline_is_refused_without_decoding_it(tmp_path):
    path = tmp_path / "one_line.csv"
    path.write_bytes(GOOD.read_bytes() + b"1" * 30_000_000)
    real = _slow._parse_row

    def short_lines_only(text, *args, **kwargs):
        assert len(text) <= 10_000
        return real(text, *args, **kwargs)

    with mock.patch.object(_slow, "_parse_row", side_effect=short_lines_only):
        with pytest.raises(MeasurementFileError, match="longer than") as info:
            read(path)
    assert info.value.line == 62


def test_long_line_of_multibyte_characters_counts_characters(tmp_path):
    lines = GOOD.read_text(encoding="utf-8").split("\n")
    lines[1] = "# " + "é" * 9_000  # 18 002 bytes, 9 002 characters
    path = tmp_path / "accents.csv"
    path.write_text("\n".join(lines), encoding="utf-8")
    assert read(path).comments[0] == "é" * 9_000


def test_missing_file(tmp_path):
    with pytest.raises(MeasurementFileError, match="cannot read") as info:
        read(tmp_path / "nope.csv")
    assert info.value.line is None


def test_other_chain_names_the_columns():
    with pytest.raises(MeasurementFileError, match="missing columns 'j1', 'j2'") as info:
        read_measurements(GOOD, ["j1", "j2"])
    assert info.value.line == 4


@pytest.mark.parametrize("names", [[], ["a", "a"], ["x"], ["a,b"], "joint_a1"])
def test_unusable_joint_names(names):
    with pytest.raises(ValueError):
        read_measurements(GOOD, names)


@pytest.mark.parametrize("kwargs, word", [
    ({"lower": LOWER[:5]}, "shape"), ({"upper": np.zeros((6, 1))}, "shape"),
    ({"reach": -1.0}, "reach"), ({"lock_tolerance": -1e-6}, "lock_tolerance"),
])
def test_unusable_arguments_are_refused_before_reading(tmp_path, kwargs, word):
    with pytest.raises(ValueError, match=word):
        read(tmp_path / "never_read.csv", **kwargs)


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


# ----------------------------------------------------------------------------- corrupted files

GOOD_LINES = GOOD_BYTES.split(b"\n")[:-1]


def _corrupt(data: bytes, edit: tuple) -> bytes:
    what, *args = edit
    lines = data.split(b"\n")
    if what == "drop_cell":
        k, c = args[0] % len(lines), args[1]
        cells = lines[k].split(b",")
        del cells[c % len(cells)]
        lines[k] = b",".join(cells)
    elif what == "swap_columns":
        a, b = args
        for k, line in enumerate(lines):
            cells = line.split(b",")
            if len(cells) > max(a, b) and not line.startswith(b"#"):
                cells[a], cells[b] = cells[b], cells[a]
                lines[k] = b",".join(cells)
    elif what == "set_cell":
        k = args[0] % len(lines)
        cells = lines[k].split(b",")
        cells[args[1] % len(cells)] = args[2].encode()
        lines[k] = b",".join(cells)
    elif what == "duplicate_line":
        k = args[0] % len(lines)
        lines.insert(k, lines[k])
    elif what == "overwrite":
        at = args[0] % max(len(data), 1)
        return data[:at] + args[1] + data[at + len(args[1]):]
    elif what == "truncate":
        return data[:args[0] % (len(data) + 1)]
    return b"\n".join(lines)


_EDITS = st.one_of(
    st.tuples(st.just("drop_cell"), st.integers(0, 70), st.integers(0, 9)),
    st.tuples(st.just("swap_columns"), st.integers(0, 9), st.integers(0, 9)),
    st.tuples(st.just("duplicate_line"), st.integers(0, 70)),
    st.tuples(st.just("set_cell"), st.integers(4, 61), st.integers(0, 9),
              st.text(alphabet="0123456789.eE+- \t\x0b\x1cnaifNAIF_x", max_size=8)),
    st.tuples(st.just("overwrite"), st.integers(0, len(GOOD_BYTES)),
              st.one_of(st.binary(min_size=1, max_size=3), st.sampled_from(
                  [b",", b"\n", b"\r", b"#", b"nan", b"-", b"e", b"9999", b" ", b"\x00", b";",
                   b"\xc3", b"\xff", b"\x0b", b"base,"]))),
    st.tuples(st.just("truncate"), st.integers(0, len(GOOD_BYTES))),
)


@pytest.fixture(scope="module")
def scratch():
    with tempfile.TemporaryDirectory() as folder:
        yield Path(folder) / "corrupted.csv"


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(_EDITS, min_size=1, max_size=3))
def test_corrupted_file_is_refused_or_read_validly(scratch, backend, edits):
    fast = both_paths_agree(scratch, backend, GOOD_BYTES, edits)
    if isinstance(fast, Measurements):
        assert_valid(fast)


def both_paths_agree(scratch: Path, backend: str, data: bytes, edits) -> object:
    """``data`` with ``edits`` made, read by the fast path (with ``backend``) and the slow one:
    the same rows, or the same refusal (a PincalError); returns the fast path's outcome."""
    for edit in edits:
        data = _corrupt(data, edit)
    scratch.write_bytes(data)
    with numbers_by(backend), mock.patch.object(_slow, "_BLOCK_LINES", 7):
        fast = outcome(scratch)  # any exception but a PincalError fails the test
    with slow_path_only():
        slow = outcome(scratch)
    if isinstance(fast, Measurements):
        assert isinstance(slow, Measurements)
        assert_same_rows(fast, slow)
    else:
        assert fast == slow
        assert issubclass(fast[0], PincalError)
    return fast


RICH_BYTES = (DATA / "good" / "kr5_v2_rich.csv").read_bytes()


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(_EDITS, min_size=1, max_size=3))
def test_corrupted_v2_file_is_refused_or_read_validly(scratch, backend, edits):
    """Version 2 (targets, empty swept cells, directives): both paths agree, on every edit."""
    fast = both_paths_agree(scratch, backend, RICH_BYTES, edits)
    if isinstance(fast, Measurements):
        assert np.isfinite(fast.points).all()
        nan = np.isnan(fast.q)
        allowed = np.zeros_like(nan)
        allowed[fast.kind == BASE] = True
        sweep = np.flatnonzero(fast.kind >= 0)
        allowed[sweep, fast.kind[sweep]] = True
        assert not (nan & ~allowed).any()


@pytest.mark.parametrize("later", [False, True])
def test_sha256_is_the_files_whether_hashed_at_once_or_beside_the_calibration(later):
    import hashlib

    with mock.patch.object(reader, "_HASH_LATER_BYTES", 0 if later else 1 << 40):
        meas = read(GOOD)
    assert meas.sha256 == hashlib.sha256(GOOD_BYTES).hexdigest()
    assert meas.subset(np.arange(5)).sha256 == meas.sha256
