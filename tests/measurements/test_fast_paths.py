"""The reader's fast paths read what the slow path reads, and refuse what it refuses (same line, same reason).

The fast paths: the byte scan with numpy's loadtxt or pyarrow's numbers, the
Arrow-first parser of big files, and the block parser that reads the blocks
before a bad line (``helpers.BACKENDS``, ``helpers.numbers_by``).
"""

from __future__ import annotations

import contextlib
from contextlib import contextmanager
from unittest import mock

import numpy as np
import pytest

from helpers import BACKENDS, DATA, numbers_by
from helpers.measurements import (
    BAD,
    GOOD,
    GOOD_BYTES,
    SLOW_PATH_GOOD,
    assert_same_rows,
    fast_path_only,
    outcome,
    parse_fast_patched,
    read,
    simulated,
    slow_path_only,
)
from pincal.measurements import _arrow, _fast, _fast2, _slow, read_measurements, syntax, write_measurements
from pincal.measurements import read as reader
from pincal.measurements.syntax import MAX_LINE_CHARS


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(p.name for p in (DATA / "good").glob("*.csv")))
def test_fast_path_reads_every_good_file_as_the_slow_path_does(name, backend):
    with (contextlib.nullcontext() if name in SLOW_PATH_GOOD else fast_path_only()), numbers_by(backend):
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
        except syntax.Fallback as e:
            raise AssertionError(f"the Arrow parser gave up: {e.__cause__!r}") from e

    with mock.patch.object(_fast, "PYARROW_MIN_BYTES", 0), mock.patch.object(reader, "parse_arrow", must), \
            fast_path_only():
        yield


@pytest.mark.skipif(_fast.pyarrow_module() is None, reason="pyarrow not installed")
@pytest.mark.parametrize("name", sorted(p.name for p in (DATA / "good").glob("*.csv")
                                        if "comments" not in p.name and p.name not in SLOW_PATH_GOOD))
def test_arrow_parser_reads_good_files_itself(name):
    """Every good file without a comment or blank line among its rows (CRLF, a byte-order mark,
    no final newline, targets, empty swept cells, units included) is read by pyarrow's table."""
    with arrow_must_read():
        fast = read(DATA / "good" / name)
    with slow_path_only():
        assert_same_rows(fast, read(DATA / "good" / name))


@pytest.mark.skipif(_fast.pyarrow_module() is None, reason="pyarrow not installed")
def _with_cell(row: bytes, k: int, text: bytes) -> bytes:
    cells = row.split(b",")
    cells[k] = text
    return b",".join(cells)


# Rows 0-3 of GOOD_BYTES are the preamble and header, 4-9 base rows, 10-17 joint_a1's sweep.
@pytest.mark.parametrize("edit, word", [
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
        except syntax.Fallback:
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_line_past_the_limit_is_refused_while_reading_before_any_parser(tmp_path, backend):
    """One long number pyarrow would read: the line breaks the spec's length limit, and the file is
    refused as it is read, naming that line (no parser, fast or slow, sees it)."""
    rows = GOOD_BYTES.split(b"\n")
    path = tmp_path / "long_number.csv"
    long_row = _with_cell(rows[10], 2, b"-1." + b"0" * 12_000)
    path.write_bytes(b"\n".join([*rows[:10], long_row, *rows[11:]]))
    parsers = [mock.patch.object(reader, name, side_effect=AssertionError(f"{name} ran"))
               for name in ("parse_arrow", "parse_fast", "parse_fast_v2", "parse_blocks")]
    with numbers_by(backend), parsers[0], parsers[1], parsers[2], parsers[3]:
        error, line, reason = outcome(path)
    assert (line, reason) == (11, f"line longer than {MAX_LINE_CHARS} characters ({len(long_row)} bytes)")


@pytest.mark.skipif(_fast.pyarrow_module() is None, reason="pyarrow not installed")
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
            raise syntax.Fallback
        if isinstance(layout, syntax.Layout):
            return _fast2.parse_fast_v2(data, start, first_line, layout)
        return _fast.parse_fast(data, start, first_line, layout)

    with mock.patch.object(_slow, "_BLOCK_LINES", 5), \
            parse_fast_patched(not_the_whole_file):
        assert_same_rows(read(path), whole)
    assert len(calls) > 10
