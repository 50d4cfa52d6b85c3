"""The per-point sigma of spec v2: read by every parser in metres, exactly (the oracle: Python's
``decimal`` on the file's own text), the mm file equal to its SI twin to the bit, and written back
to the bit (value -> file -> value) in SI and in mm."""

from __future__ import annotations

import contextlib
from dataclasses import replace
from decimal import Decimal

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from helpers import BACKENDS, DATA, numbers_by
from helpers.measurements import (
    SLOW_PATH_GOOD,
    assert_same_rows,
    fast_path_only,
    outcome,
    read,
    simulated,
    slow_path_only,
)
from pincal.measurements import _fast, write_measurements
from pincal.measurements.syntax import LENGTH_EXPONENTS, sigma_value
from pincal.measurements.write import sigma_cell
from pincal.util.units import LENGTH_UNITS

SIGMA_FILES = ["kr5_v2_sigma.csv", "kr5_v2_sigma_mm.csv", "kr5_v2_sigma_mm_exponents.csv"]


def _decimal_sigmas(path) -> np.ndarray:
    """(N,) the sigma cells of a file in metres, by ``decimal``: the cell's exact value times the
    unit, rounded once (an oracle independent of the reader's parsers)."""
    lines = path.read_text().splitlines()
    scale = Decimal("0.001") if "# units: length=mm angle=deg" in lines else Decimal(1)
    rows = [line for line in lines if line and not line.startswith(("#", "sweep,"))]
    return np.array([float(Decimal(row.rsplit(",", 1)[1]) * scale) for row in rows])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", SIGMA_FILES)
def test_every_parser_reads_the_files_sigmas_exactly_in_metres(name, backend):
    path = DATA / "good" / name
    with (contextlib.nullcontext() if name in SLOW_PATH_GOOD else fast_path_only()), numbers_by(backend):
        fast = read(path)
    with slow_path_only():
        slow = read(path)
    expected = _decimal_sigmas(path)
    assert fast.sigma.shape == (57,) and (expected > 5e-6).all() and (expected < 5e-5).all()
    np.testing.assert_array_equal(fast.sigma, expected)
    np.testing.assert_array_equal(slow.sigma, expected)
    assert not fast.sigma.flags.writeable and fast.needs_version_2()


def test_mm_file_sigmas_equal_their_si_twin_to_the_bit():
    si = read(DATA / "good" / "kr5_v2_sigma.csv")
    for name in ("kr5_v2_sigma_mm.csv", "kr5_v2_sigma_mm_exponents.csv"):
        mm = read(DATA / "good" / name)
        assert mm.units == ("mm", "deg")
        np.testing.assert_array_equal(mm.sigma, si.sigma)
        np.testing.assert_allclose(mm.points, si.points, rtol=1e-12, atol=0)
    assert read(DATA / "good" / "kr5_v2_si.csv").sigma is None


@pytest.mark.parametrize("layout", ["crlf", "no_final_newline", "trailing_blank_lines", "blank_line_and_comment"])
@pytest.mark.parametrize("name", ["kr5_v2_sigma.csv", "kr5_v2_sigma_mm.csv"])
def test_sigma_files_laid_out_otherwise_read_alike(tmp_path, name, layout):
    """Line ends and blank or comment lines do not move the sigmas (the mm file's fast paths add the
    exponent at each line end: CRLF goes to the byte scan, a blank line among the rows to a slow block)."""
    data = (DATA / "good" / name).read_bytes()
    lines = data.split(b"\n")[:-1]
    edited = {
        "crlf": b"\r\n".join(lines) + b"\r\n",
        "no_final_newline": b"\n".join(lines),
        "trailing_blank_lines": data + b"\n\n",
        "blank_line_and_comment": b"\n".join([*lines[:20], b"", b"# a comment", *lines[20:]]) + b"\n",
    }[layout]
    path = tmp_path / name
    path.write_bytes(edited)
    for backend in BACKENDS:
        with numbers_by(backend):
            back = read(path)
        np.testing.assert_array_equal(back.sigma, read(DATA / "good" / name).sigma)
    with slow_path_only():
        assert_same_rows(read(path), back)


def _with_sigma(seed: int):
    """A simulated value with a full-precision sigma per row over five decades, 0.1 µm to 1 cm [m]."""
    rng = np.random.default_rng(seed)
    meas = simulated(rng)
    return replace(meas, sigma=10 ** rng.uniform(-7, -2, len(meas)))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("units", [("m", "rad"), ("mm", "deg"), ("mm", "rad")])
def test_round_trip_is_exact_to_the_bit(tmp_path, units, backend):
    meas = _with_sigma(3)
    path = tmp_path / "m.csv"
    write_measurements(meas, path, units=units)
    header = path.read_text().splitlines()[2 + (units != ("m", "rad"))]
    assert header.endswith(",x,y,z,sigma")
    with fast_path_only(), numbers_by(backend):
        back = read(path)
    np.testing.assert_array_equal(back.sigma, meas.sigma)
    with slow_path_only():
        np.testing.assert_array_equal(read(path).sigma, meas.sigma)
    if units == ("m", "rad"):
        np.testing.assert_array_equal(back.points, meas.points)


@given(st.floats(min_value=5e-324, max_value=1e300, allow_nan=False, allow_infinity=False))
def test_sigma_text_reads_back_to_the_bit_as_every_parser_reads_it(value):
    """What the writer writes in mm reads back to the same float by the slow path's rule and by the
    C parsers given ``<cell>e-3`` (the fast paths' rule: numpy's, pyarrow's); in metres it is ``repr``."""
    pa = _fast.pyarrow_module()
    for unit, exponent in LENGTH_EXPONENTS.items():
        assert LENGTH_UNITS[unit] == 10.0 ** exponent
        text = sigma_cell(value, exponent)
        assert "e" not in text.lower() or exponent == 0
        assert sigma_value(text, exponent) == value
        parsed = f"{text}e{exponent}" if exponent else text
        assert float(np.array([parsed]).astype(np.float64)[0]) == value
        if pa is not None:
            assert pa.array([parsed]).cast(pa.float64())[0].as_py() == value


def test_sigma_needs_version_2(tmp_path):
    meas = _with_sigma(0)
    with pytest.raises(ValueError, match="per-point sigma"):
        write_measurements(meas, tmp_path / "v1.csv", version=1)
    write_measurements(replace(meas, sigma=None), tmp_path / "v1.csv")
    assert (tmp_path / "v1.csv").read_text().startswith("# pincal-measurements v1\n")


@pytest.mark.parametrize("fraction, refused", [(0.09, False), (0.11, True)])
def test_a_sigma_is_judged_against_the_clouds_span(tmp_path, fraction, refused):
    """A sigma past a tenth of the points' span (bounding-box diagonal) is refused, on its line."""
    meas = _with_sigma(1)
    span = float(np.linalg.norm(meas.points.max(axis=0) - meas.points.min(axis=0)))
    sigma = np.array(meas.sigma)
    sigma[37] = fraction * span
    path = tmp_path / "m.csv"
    write_measurements(replace(meas, sigma=sigma), path)
    got = outcome(path)
    if refused:
        assert got[1] == 37 + 4 and "of the points' span" in got[2]  # after the version, comment, header
    else:
        assert got.sigma[37] == sigma[37]
