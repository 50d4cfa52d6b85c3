"""Numbers written for people and controllers: round decimals stay round, every other float round-trips."""

from __future__ import annotations

import math
from decimal import Decimal

import numpy as np
import yaml
from hypothesis import given
from hypothesis import strategies as st

from pincal.util.numbers import ROUND_DIGITS, ULPS, format_number, yaml_number

finite = st.floats(allow_nan=False, allow_infinity=False)


@given(finite)
def test_every_float_comes_back_within_a_few_ulps_and_exactly_unless_round(v):
    text = format_number(v)
    back = float(text)
    assert abs(back - v) <= ULPS * math.ulp(v)
    digits = len(Decimal(text).normalize().as_tuple().digits)
    assert back == v or digits <= ROUND_DIGITS  # moved only onto a round decimal
    assert not text.endswith(".0")


@given(st.integers(-10**12 + 1, 10**12 - 1), st.integers(-20, 8))
def test_a_round_decimal_comes_back_as_written(mantissa, exponent):
    d = Decimal(mantissa).scaleb(exponent)
    assert Decimal(format_number(float(d))) == d


def test_arithmetic_noise_off_a_round_value_is_written_as_that_value():
    # Degrees through radians and back, as `pincal plan --write-joints --angle-unit deg` computes them.
    noisy = np.rad2deg(np.deg2rad(-180.0) + np.deg2rad(170.0))
    assert repr(float(noisy)) == "-9.99999999999999"
    assert format_number(noisy) == "-10"
    assert format_number(np.deg2rad(89.159) * 180 / np.pi) == "89.159"
    assert format_number(0.39225000000000004) == "0.39225"
    assert format_number(math.pi) == repr(math.pi)  # no round decimal near: every digit
    assert format_number(6.123233995676799e-17) == "6.123233995676799e-17"
    assert format_number(6.123233995676799e-17, zero_below=1e-15) == format_number(-0.0) == "0"


@given(finite)
def test_yaml_numbers_are_floats_to_yaml_readers(v):
    read = yaml.safe_load(f"x: {yaml_number(v)}")["x"]
    assert isinstance(read, float) and read == float(format_number(v))
