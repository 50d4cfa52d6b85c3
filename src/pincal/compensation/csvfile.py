"""Targets as a table (CSV), and the compensated table.

Read: comment lines (``#``; ``# units: length=mm angle=deg`` as in measurement files, before
the header), a header, one target per row. Columns, in any order:

- ``name`` (optional; without it a target is named by its line);
- ``x,y,z``: the TCP's position, optionally with ``qw,qx,qy,qz``: its orientation, a unit
  quaternion (without it the target is a position);
- the chain's joint columns (all of them): with ``x,y,z`` the seed (the configuration the
  nominal controller would take: it fixes the branch), alone the target itself (the TCP where
  the nominal model puts it at those readings).

The columns ``compensate_csv`` adds (``correction_mm``, ``correction_deg``, ``residual_m``,
``residual_rad``, ``status``) are allowed and ignored, so that a compensated table reads back.

Written: the provenance comment, the input's ``# units:`` line, then per target ``name``, the
joint readings to command (in the input's angle unit), ``x,y,z[,qw,qx,qy,qz]`` for a nominal
controller (in its length unit), ``correction_mm``, ``correction_deg`` (the change from the
target as written), ``residual_m``, ``residual_rad`` (how close the calibrated model's TCP is to
the target at those readings) and ``status`` (``compensated``, ``unchanged`` or ``skipped: why``).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..util.units import ANGLE_UNITS, LENGTH_UNITS, parse_number, parse_units
from .poses import pose, quaternion_matrix, quaternion_near
from .targets import JOINTS, POSE, POSITION, Target, TargetFileError, TargetProgram

if TYPE_CHECKING:
    from .table import Compensation

__all__ = ["OUTPUT_COLUMNS", "compensated_csv", "read_csv_targets"]

POSITION_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("qw", "qx", "qy", "qz")
#: Columns the compensated table adds (read back, they are ignored).
OUTPUT_COLUMNS = ("correction_mm", "correction_deg", "residual_m", "residual_rad", "status")
_UNITS = re.compile(r"#\s*units\s*:(.*)\Z", re.S)


def read_csv_targets(path: str | Path, joint_names: tuple[str, ...], text: str | None = None) -> TargetProgram:
    """The targets of a CSV table (module docstring); ``text``: the file's text if already read.

    Raises:
        TargetFileError: unreadable, no header or no row, an unknown, doubled or missing
            column, a cell that is not a number, a name given twice, a quaternion not of unit
            norm (file, line and cause).
    """
    path = Path(path)
    if text is None:
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            raise TargetFileError(path, None, f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    units, units_line, header, targets = ("m", "rad"), None, None, []
    for number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            match = _UNITS.match(stripped)
            if match is not None:
                units, units_line = _units(match.group(1), header, units_line, path, number), number
            continue
        cells = [c.strip() for c in next(csv.reader([raw]))]
        if header is None:
            header = _header(cells, joint_names, path, number)
            continue
        targets.append(_row(cells, header, joint_names, units, path, number, targets))
    if header is None:
        raise TargetFileError(path, None, "no header line (name,x,y,z[,qw,qx,qy,qz][,joints] or the joints)")
    if not targets:
        raise TargetFileError(path, None, "no target: no row after the header")
    return TargetProgram("csv", (path,), (text,), tuple(joint_names), tuple(targets), units=units)


def _units(body: str, header, units_line: int | None, path: Path, line: int) -> tuple[str, str]:
    """(length, angle) units of a ``# units:`` line, refused after the header or a second time."""
    if header is not None:
        raise TargetFileError(path, line, "the '# units:' line must come before the header")
    if units_line is not None:
        raise TargetFileError(path, line, f"a second '# units:' line (the first is on line {units_line})")
    try:
        return parse_units(body)
    except ValueError as exc:
        raise TargetFileError(path, line, f"'# units:': {exc}") from None


def _header(cells: list[str], joint_names: tuple[str, ...], path: Path, line: int) -> dict[str, int]:
    """{column: index} of a header, checked."""
    known = ("name", *POSITION_COLUMNS, *QUATERNION_COLUMNS, *joint_names, *OUTPUT_COLUMNS)
    header = {}
    for i, cell in enumerate(cells):
        if cell not in known:
            raise TargetFileError(path, line, f"unknown column {cell!r} (expected name, x, y, z, qw, qx, qy, qz "
                                  f"and the chain's joints {', '.join(joint_names)})")
        if cell in header:
            raise TargetFileError(path, line, f"column {cell!r} given twice")
        header[cell] = i
    for group, what in ((POSITION_COLUMNS, "the position"), (QUATERNION_COLUMNS, "the quaternion"),
                        (joint_names, "the joints")):
        present = [c for c in group if c in header]
        if present and len(present) < len(group):
            missing = [c for c in group if c not in header]
            raise TargetFileError(path, line, f"{what}: no column {', '.join(missing)}")
    if "qw" in header and "x" not in header:
        raise TargetFileError(path, line, "an orientation (qw,qx,qy,qz) without a position (x,y,z)")
    if "x" not in header and joint_names[0] not in header:
        raise TargetFileError(path, line, "neither a position (x,y,z) nor the chain's joints "
                              f"({', '.join(joint_names)}): no target")
    return header


def _numbers(cells: list[str], header: dict[str, int], columns, scale: float, path: Path, line: int) -> np.ndarray:
    out = []
    for column in columns:
        try:
            out.append(parse_number(cells[header[column]]) * scale)
        except ValueError as exc:
            raise TargetFileError(path, line, f"column {column}: {exc}") from None
    return np.array(out)


def _row(cells: list[str], header: dict[str, int], joint_names: tuple[str, ...], units: tuple[str, str],
         path: Path, line: int, before: list[Target]) -> Target:
    """The target of one row."""
    if len(cells) != len(header):
        raise TargetFileError(path, line, f"{len(cells)} cells for the header's {len(header)} columns")
    name = cells[header["name"]] if "name" in header else f"line {line}"
    if not name:
        raise TargetFileError(path, line, "an empty name")
    for other in before:
        if other.name == name:
            raise TargetFileError(path, line, f"target {name!r} given twice (first on line {other.line})")
    readings = None
    if joint_names[0] in header:
        readings = _numbers(cells, header, joint_names, ANGLE_UNITS[units[1]], path, line)
    if "x" not in header:
        return Target(name, 0, line, JOINTS, None, readings, order=len(before))
    position = _numbers(cells, header, POSITION_COLUMNS, LENGTH_UNITS[units[0]], path, line)
    rotation, kind = None, POSITION
    if "qw" in header:
        quaternion = _numbers(cells, header, QUATERNION_COLUMNS, 1.0, path, line)
        try:
            rotation, kind = quaternion_matrix(quaternion), POSE
        except ValueError as exc:
            raise TargetFileError(path, line, str(exc)) from None
        old = tuple(quaternion)
    else:
        old = ()
    return Target(name, 0, line, kind, pose(position, rotation), readings, seed="zero", order=len(before), old=old)


def compensated_csv(table: Compensation, provenance: str) -> str:
    """The compensated table's text (module docstring); ``provenance``: its comment's text."""
    program = table.program
    length, angle = program.units
    oriented = any(t.kind == POSE for t in program.targets) or all(t.kind == JOINTS for t in program.targets)
    out = io.StringIO()
    out.write("".join(f"# {line}\n" for line in provenance.splitlines()))
    if program.units != ("m", "rad"):
        out.write(f"# units: length={length} angle={angle}\n")
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["name", *program.joint_names, *POSITION_COLUMNS, *(QUATERNION_COLUMNS if oriented else ()),
                     *OUTPUT_COLUMNS])
    for i, target in enumerate(program.targets):
        commanded = table.commanded[i]
        row = [target.name, *("" if np.isnan(v) else repr(float(v / ANGLE_UNITS[angle])) for v in table.readings[i]),
               *(repr(float(v / LENGTH_UNITS[length])) for v in commanded[:3, 3])]
        if oriented:
            old = np.array(target.old) if len(target.old) == 4 else None
            row += [repr(float(v)) for v in quaternion_near(commanded[:3, :3], old)]
        skipped = table.status[i].startswith("skipped")
        row += ["" if skipped else repr(float(v)) for v in (
            table.correction_m[i] * 1e3, np.rad2deg(table.correction_rad[i]), table.residual_m[i])]
        row += ["" if skipped or np.isnan(table.residual_rad[i]) else repr(float(table.residual_rad[i])),
                table.status[i]]
        writer.writerow(row)
    return out.getvalue()
