"""A DH table's units judged from its values, as the measurement reader judges its files.

A table without a ``# units:`` line is metres and radians. No serial arm has
a link longer than ``MAX_LINK`` (10 m: the largest industrial arms reach
about 4 m, their longest single offset under 2 m), no DH angle exceeds a
full turn ``MAX_ANGLE`` (2π) in radians and no joint limit two turns
``MAX_LIMIT`` (4π: multi-turn wrists reach ±400°): a table whose ``d`` or
``a`` is longer, or whose θ, α, lower or upper is larger in magnitude, is
not in those units, and is refused with the ``# units:`` line that makes
it plausible (``length=mm`` when its lengths fit in millimetres,
``angle=deg`` when its angles fit in degrees), naming the file, the line,
the column and the value. A table that declares millimetres but spans less
than ``MIN_MM_REACH`` (1 cm, its offsets added up) holds metres: refused too.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import DHTableError
from ..util.units import ANGLE_UNITS, LENGTH_UNITS

__all__ = ["LENGTH_COLUMNS", "MAX_ANGLE", "MAX_LIMIT", "MAX_LINK", "MIN_MM_REACH", "check_table_units"]

#: A link (|d| or |a|) longer than this is no serial arm's [m].
MAX_LINK = 10.0
#: A DH angle (θ, α) beyond this in magnitude is more than a full turn [rad].
MAX_ANGLE = 2 * math.pi
#: A joint limit beyond this in magnitude is more than two turns [rad].
MAX_LIMIT = 4 * math.pi
#: A table declaring millimetres whose offsets add up to less than this holds metres [m].
MIN_MM_REACH = 0.01
#: The columns holding lengths, and joint limits; every other value column holds a DH angle.
LENGTH_COLUMNS = ("d", "a")
_LIMIT_COLUMNS = ("lower", "upper")
#: Rounding slack on the bounds (a limit of exactly 2π written to 16 digits).
_SLACK = 1e-9


def _fits(value: float, column: str, unit: str) -> bool:
    if column in LENGTH_COLUMNS:
        return abs(value * LENGTH_UNITS[unit]) <= MAX_LINK
    bound = MAX_LIMIT if column in _LIMIT_COLUMNS else MAX_ANGLE
    return abs(value * ANGLE_UNITS[unit]) <= bound + _SLACK


def check_table_units(path: Path, rows: list[tuple[int, dict[str, float]]], units: tuple[str, str],
                      units_line: int | None) -> None:
    """Refuse a table whose values are implausible in its units (module docstring).

    Args:
        path: The table file.
        rows: Per row its line and {column: value in the file's unit} (the DH and limit columns).
        units: (length unit, angle unit) declared (``m``, ``rad`` without a units line).
        units_line: The line of the ``# units:`` comment, or None.

    Raises:
        DHTableError: the first value beyond its bound, with the units line to write.
    """
    length, angle = units
    values = [(line, c, v) for line, row in rows for c, v in row.items()]
    bad = next(((line, c, v) for line, c, v in values if not _fits(v, c, length if c in LENGTH_COLUMNS else angle)),
               None)
    if bad is None:
        reach = sum(abs(v) for _, c, v in values if c in LENGTH_COLUMNS) * LENGTH_UNITS[length]
        if length == "mm" and 0 < reach < MIN_MM_REACH:
            raise DHTableError(path, units_line, f"declared millimetres, but the offsets add up to "
                               f"{reach * 1e3:.4g} mm: no arm is that small; the values look like metres: "
                               "declare length=m")
        return
    line, column, value = bad
    is_length = column in LENGTH_COLUMNS
    unit, scale = (length, LENGTH_UNITS[length]) if is_length else (angle, ANGLE_UNITS[angle])
    lengths_mm = any(c in LENGTH_COLUMNS and not _fits(v, c, length) for _, c, v in values) and \
        all(_fits(v, c, "mm") for _, c, v in values if c in LENGTH_COLUMNS)
    angles_deg = any(c not in LENGTH_COLUMNS and not _fits(v, c, angle) for _, c, v in values) and \
        all(_fits(v, c, "deg") for _, c, v in values if c not in LENGTH_COLUMNS)
    bound = (f"a link longer than any serial arm's ({MAX_LINK:g} m)" if is_length
             else "more than two turns (4π rad) for a joint limit" if column in _LIMIT_COLUMNS
             else "more than a full turn (2π rad)")
    declared = (f"declared at line {units_line}" if units_line is not None
                else "no '# units:' line: metres and radians")
    si = f"{value * scale:.6g} {'m' if is_length else 'rad'}"
    said = f"column {column!r} = {value:g} is read as {si} ({declared}), {bound}"
    if (lengths_mm or angles_deg) and (length, angle) != ("mm" if lengths_mm else length,
                                                          "deg" if angles_deg else angle):
        fix = f"length={'mm' if lengths_mm else length} angle={'deg' if angles_deg else angle}"
        what = " and ".join(w for w, on in (("millimetres", lengths_mm), ("degrees", angles_deg)) if on)
        verb = "write the units line" if units_line is not None else "add the line"
        raise DHTableError(path, line, f"{said}: the table looks like {what}: {verb} '# units: {fix}' "
                           "before the header")
    raise DHTableError(path, line, f"{said} in {unit} or any unit pincal reads: is this a serial arm's DH table?")
