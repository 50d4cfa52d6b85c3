"""Numbers as pincal writes them for people and controllers: one rule, here.

``format_number(v)``: a round decimal (at most ``ROUND_DIGITS`` = 12
significant digits, what people write: ``0.089159``, ``1.57079632679``)
whose float is within ``ULPS`` = 16 units in the last place of ``v``
(``math.ulp``), the shortest such; else the shortest text that round-trips
(``repr``), digit for digit. An integral value is written without ``.0``.
So a float read from a short decimal comes back as that decimal, and one
that arithmetic left a few ulps off a round decimal comes back as the
decimal (degrees through radians and back: ``-9.99999999999999`` is 6 ulps
off ``-10``, ``29.999999999999964`` 10 ulps off ``30``); the change is at
most 16 ulps (4e-15 relative), below anything a robot, a tracker or a
controller resolves. Any other float keeps every digit: within 16 ulps of a
12-digit decimal is about one float in 500, and then it moves by those few ulps. ``zero_below`` writes values smaller in
magnitude as ``0`` (rounding noise such as ``cos(π/2)`` = 6e-17, where the
caller knows the scale: lengths in metres, angles in radians).

``yaml_number(v)``: the same text, always a float to YAML 1.1 readers
(PyYAML, xacro): ``-10.0``, ``1.0e-05``.
"""

from __future__ import annotations

import math

__all__ = ["ROUND_DIGITS", "ULPS", "format_number", "yaml_number"]

#: How far [units in the last place] a float may be from the round decimal written for it.
ULPS = 16
#: A round decimal has at most this many significant digits.
ROUND_DIGITS = 12


def format_number(value: float, *, zero_below: float = 0.0) -> str:
    """The text of ``value`` (module docstring): a round decimal within ``ULPS`` ulps, else ``repr``;
    ``-10`` for -9.99999999999999, ``0`` for magnitudes below ``zero_below``; ``nan``, ``inf`` as ``repr``."""
    v = float(value)
    if not math.isfinite(v):
        return repr(v)
    if v == 0.0 or abs(v) < zero_below:
        return "0"
    tolerance = ULPS * math.ulp(v)
    text = repr(v)
    for digits in range(1, ROUND_DIGITS + 1):  # significant digits
        short = f"{v:.{digits - 1}e}"
        if abs(float(short) - v) <= tolerance:
            text = repr(float(short))
            break
    return text[:-2] if text.endswith(".0") else text


def yaml_number(value: float, *, zero_below: float = 0.0) -> str:
    """``format_number``'s text, made a float for YAML 1.1 readers (``-10.0``, ``1.0e-05``)."""
    text = format_number(value, zero_below=zero_below)
    if not math.isfinite(float(value)):
        return {"nan": ".nan", "inf": ".inf", "-inf": "-.inf"}[text]
    mantissa, e, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + e + exponent
