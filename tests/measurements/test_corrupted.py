"""Corrupted files: Hypothesis edits of the good version 1 and version 2 files are refused or read
validly, and the fast path (every backend, small blocks) agrees with the slow one on every edit."""

from __future__ import annotations

import tempfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import BACKENDS, DATA, numbers_by
from helpers.measurements import GOOD_BYTES, assert_same_rows, assert_valid, outcome, slow_path_only
from pincal.errors import PincalError
from pincal.measurements import BASE, Measurements, _slow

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


def _edits(cells: int, size: int):
    """Edits of a file of ``cells`` cells a row and about ``size`` bytes."""
    return st.one_of(
        st.tuples(st.just("drop_cell"), st.integers(0, 70), st.integers(0, cells - 1)),
        st.tuples(st.just("swap_columns"), st.integers(0, cells - 1), st.integers(0, cells - 1)),
        st.tuples(st.just("duplicate_line"), st.integers(0, 70)),
        st.tuples(st.just("set_cell"), st.integers(4, 61), st.integers(0, cells - 1),
                  st.text(alphabet="0123456789.eE+- \t\x0b\x1cnaifNAIF_x", max_size=8)),
        st.tuples(st.just("overwrite"), st.integers(0, size),
                  st.one_of(st.binary(min_size=1, max_size=3), st.sampled_from(
                      [b",", b"\n", b"\r", b"#", b"nan", b"-", b"e", b"9999", b" ", b"\x00", b";",
                       b"\xc3", b"\xff", b"\x0b", b"base,"]))),
        st.tuples(st.just("truncate"), st.integers(0, size)),
    )


_EDITS = _edits(10, len(GOOD_BYTES))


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


SIGMA_FILES = {name: (DATA / "good" / name).read_bytes() for name in ("kr5_v2_sigma.csv", "kr5_v2_sigma_mm.csv")}


@pytest.fixture(scope="module")
def sigma_files_read():
    """The unedited sigma files read, each with its sigma (else the edits prove nothing)."""
    for name in SIGMA_FILES:
        assert outcome(DATA / "good" / name).sigma.shape == (57,)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(SIGMA_FILES))
@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_corrupted_sigma_file_is_refused_or_read_validly(scratch, sigma_files_read, backend, name, data):
    """A sigma column, in metres or in mm (the fast paths add its exponent at each line end):
    both paths agree on every edit, and what is read has a positive finite sigma per row."""
    size = len(SIGMA_FILES[name])
    edits = data.draw(st.lists(_edits(11 + ("mm" in name), size), min_size=1, max_size=3))
    fast = both_paths_agree(scratch, backend, SIGMA_FILES[name], edits)
    if isinstance(fast, Measurements):
        assert_valid(fast)  # a sigma, if any, positive and finite on every row
