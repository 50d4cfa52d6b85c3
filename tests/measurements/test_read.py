"""Reading the measurement file: the good files, their layouts, every refusal (file, line, cause).

The corpus under ``tests/data/good`` and ``tests/data/bad`` is made by
``tests/data/make_bad_corpus.py`` (a KR5-like arm, joints joint_a1..joint_a6); each
bad file is named after its cause and listed in ``helpers.measurements.BAD``
with the error class, line and a key word of the reason the reader must give.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import tempfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import DATA
from helpers.measurements import BAD, GOOD, GOOD_BYTES, KR5_REACH, LOWER, NAMES, assert_valid, read
from pincal.errors import MeasurementFileError, MeasurementUnitsError
from pincal.measurements import BASE, Measurements, _slow, read_measurements, syntax, write_measurements
from pincal.measurements import read as reader

# ----------------------------------------------------------------------------- valid files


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


@pytest.mark.parametrize("later", [False, True])
def test_sha256_is_the_files_whether_hashed_at_once_or_beside_the_calibration(later):
    import hashlib

    with mock.patch.object(reader, "_HASH_LATER_BYTES", 0 if later else 1 << 40):
        meas = read(GOOD)
    assert meas.sha256 == hashlib.sha256(GOOD_BYTES).hexdigest()
    assert meas.subset(np.arange(5)).sha256 == meas.sha256


# ----------------------------------------------------------------------------- refusals


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("name, error, line, word, kwargs", BAD, ids=[b[0] for b in BAD])
def test_refuses(name, error, line, word, kwargs):
    """Each bad file: its class, line and cause, with no numpy warning on the way (overflows included)."""
    path = DATA / "bad" / name
    with pytest.raises(error) as info:
        read(path, **kwargs)
    assert type(info.value) is error
    assert info.value.line == line
    assert word in info.value.reason
    assert info.value.path == str(path)
    assert str(info.value).startswith(f"{path}:{line}: " if line else f"{path}: ")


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


def _first_long_line(data: bytes) -> int | None:
    """The oracle of the line limit: the 1-based number of the first line with more than 10 000
    characters (UTF-8: bytes that are not continuation bytes; a byte-order mark is none of line 1's),
    or with no line break in its first 40 002 bytes; None if there is none."""
    for number, line in enumerate(data.split(b"\n"), 1):
        if number == 1 and line.startswith(b"\xef\xbb\xbf"):
            line = line[3:]
        characters = sum(1 for b in line if b & 0xC0 != 0x80)
        if characters > 10_000 or len(line) >= 40_002:
            return number
    return None


_LINE = st.tuples(st.sampled_from([b"x", "é".encode(), "€".encode(), b"\x80"]),
                  st.sampled_from([0, 1, 2, 3_333, 4_999, 5_000, 5_001, 9_999, 10_000, 10_001, 13_334, 20_001]))


@settings(max_examples=120, deadline=None)
@given(lines=st.lists(_LINE, min_size=1, max_size=6), final_newline=st.booleans(), bom=st.booleans(),
       chunk=st.sampled_from([7, 4_096, 10_001, 40_003, 1 << 20]))
def test_reading_stops_at_the_first_line_past_the_limit_whatever_the_chunks(lines, final_newline, bom, chunk):
    """``read_bytes`` against the oracle on lines of ASCII and multibyte characters (and stray
    continuation bytes) around the limit, read in chunks of any size, into a buffer of the file's
    size or one grown a chunk at a time (as where the first cannot be had), with or without the
    fast scan (numpy 1 has none): the same bytes back, or the same refusal of the same first line."""
    data = (b"\xef\xbb\xbf" if bom else b"") + b"\n".join(text * count for text, count in lines)
    data += b"\n" if final_newline else b""
    expected = _first_long_line(data)
    outcomes = []
    with tempfile.TemporaryDirectory() as folder, mock.patch.object(syntax, "READ_CHUNK", chunk):
        path = Path(folder) / "lines.csv"
        path.write_bytes(data)
        variants = (contextlib.nullcontext(), mock.patch.object(syntax, "_room_for", return_value=bytearray()),
                    mock.patch.object(syntax, "_FIND", None))  # as is; grown a chunk at a time; no fast scan
        for variant in variants:
            with variant:
                try:
                    outcomes.append(syntax.read_bytes(path))
                except MeasurementFileError as e:
                    outcomes.append((e.line, e.reason))
    assert outcomes[0] == outcomes[1] == outcomes[2]
    if expected is None:
        assert outcomes[0] == data
    else:
        assert outcomes[0][0] == expected and outcomes[0][1].startswith("line longer than 10000 characters")


@pytest.mark.slow
def test_a_line_past_the_limit_stops_the_reading_with_memory_to_spare(tmp_path):
    """A 300 MB line after the good file's rows: refused at its line once a chunk of it is read,
    the process's peak RSS (getrusage, in a fresh process) growing by a few chunks, not 300 MB."""
    path = tmp_path / "one_long_line.csv"
    with open(path, "wb") as f:
        f.write(GOOD_BYTES)
        for _ in range(300):
            f.write(b"1" * 1_000_000)
    code = (
        "import resource, sys\n"
        "from pincal.errors import MeasurementFileError\n"
        "from pincal.measurements import read_measurements\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "try:\n"
        "    read_measurements(sys.argv[1], [f'joint_a{i}' for i in range(1, 7)])\n"
        "except MeasurementFileError as e:\n"
        "    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before\n"
        "    print(e.line, grown * 1024, e.reason, sep='\\n')\n"
    )
    # Through a shell that forks it: a process exec'd straight from this one would start its
    # ru_maxrss at this process's own (Linux keeps the high-water mark across exec).
    fresh = ["sh", "-c", '"$@"; exit $?', "sh"]
    out = subprocess.run([*fresh, sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True)
    line, grown, reason = out.stdout.splitlines()
    assert int(line) == 62
    assert int(grown) < 4 * syntax.READ_CHUNK + (8 << 20), f"peak RSS grew by {int(grown) >> 20} MiB"
    assert reason == ("line longer than 10000 characters: no line break in its first 40002 bytes (the rest "
                      "of the file is not read)")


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
