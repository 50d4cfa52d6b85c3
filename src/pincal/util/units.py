"""Declared units (``# units: length=L angle=A`` lines) and numbers, as every pincal file reads them.

The measurement file, the DH table and ``pincal join`` share them: metres or
millimetres, radians or degrees, converted to SI when read; numbers with
``.`` decimals and an optional exponent, finite.
"""

from __future__ import annotations

import math
import re

__all__ = ["ANGLE_UNITS", "LENGTH_UNITS", "NUMBER", "parse_number", "parse_units"]

#: Length units a file may declare: metres per unit.
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
#: Angle units a file may declare: radians per unit.
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
#: A number as pincal's files write it: '.' decimals, optional exponent.
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def parse_units(text: str) -> tuple[str, str]:
    """(length unit, angle unit) of the body of a ``# units:`` line (``length=mm angle=deg``;
    either may be left out: ``m`` and ``rad``).

    Raises:
        ValueError: empty, a part that is not key=value, an unknown key or unit, a key twice.
    """
    units, seen = {"length": "m", "angle": "rad"}, set()
    allowed = {"length": LENGTH_UNITS, "angle": ANGLE_UNITS}
    parts = text.replace(",", " ").split()
    if not parts:
        raise ValueError("empty units line: expected length=m|mm angle=rad|deg")
    for part in parts:
        key, eq, value = part.partition("=")
        if not eq:
            raise ValueError(f"{part!r} is not key=value (expected length=m|mm angle=rad|deg)")
        if key not in allowed:
            raise ValueError(f"unknown key {part!r} in the units (expected length=m|mm angle=rad|deg)")
        if key in seen:
            raise ValueError(f"{key!r} given twice in the units")
        if value not in allowed[key]:
            raise ValueError(f"unknown {key} unit {value!r} (expected {'|'.join(allowed[key])})")
        seen.add(key)
        units[key] = value
    return units["length"], units["angle"]


def parse_number(text: str) -> float:
    """The finite float a cell holds.

    Raises:
        ValueError: not a number, or not finite (the message says which).
    """
    if NUMBER.fullmatch(text.strip()):
        value = float(text)
        if math.isfinite(value):
            return value
        raise ValueError(f"{text!r} is not a finite number (it overflows)")
    if text.strip().lstrip("+-").lower() in ("nan", "inf", "infinity"):
        raise ValueError(f"{text!r} is not a finite number")
    raise ValueError(f"{text!r} is not a number")
