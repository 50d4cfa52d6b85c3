"""What the devices export, read line by line: the joint log (``JOINTS.csv``) and a point export.

The joint log is the robot program's targets or the controller's log: a
header naming the columns in any order (``sweep``, optional ``target`` and
``name``, one column per chain joint), one row per measured point. The
point export is the tracker's or camera's: a name then x, y, z a line,
separated by ``;``, a tab, ``,`` or spaces (found on the first line, then
required of every line), trailing empty fields allowed, one optional header
line. Blank lines and ``#``/``//`` comment lines are skipped. Every cell is
kept as written; whatever is malformed is refused with file, line and cause.
``join`` pairs them.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MeasurementFileError
from ..util.units import NUMBER, parse_number

__all__ = ["JointLog", "PointExport", "SourceFile", "read_joint_log", "read_point_export"]

_SEPARATORS = (";", "\t", ",")
_SEPARATOR_WORDS = {";": "';'", "\t": "tabs", ",": "','", " ": "spaces"}
COMMA_DECIMAL_PATTERN = re.compile(r"[+-]?[0-9]*,[0-9]+(?:[eE][+-]?[0-9]+)?")
_TARGET = re.compile(r"[A-Za-z0-9_-]+")


@dataclass(frozen=True)
class SourceFile:
    """An input file as read.

    Attributes:
        path: The path as given.
        sha256: SHA-256 of the bytes read, hexadecimal.
    """

    path: str
    sha256: str


@dataclass(frozen=True, eq=False)
class JointLog:
    """The joint log as read (N rows, n chain joints).

    Attributes:
        source: The file.
        joint_names: (n,) chain joints, base to tip.
        sweeps: (N,) ``sweep`` cells: a chain joint name, ``pose`` or ``base``.
        targets: (N,) ``target`` cells (empty on base rows), or None without that column.
        names: (N,) ``name`` cells, unique, or None without that column.
        cells: (N,) per row its n joint cells as written, chain order, ``""`` where empty.
        angles: (N, n) the joint values in the file's unit; NaN where empty.
        lines: (N,) 1-based line number of each row.
    """

    source: SourceFile
    joint_names: tuple[str, ...]
    sweeps: tuple[str, ...]
    targets: tuple[str, ...] | None
    names: tuple[str, ...] | None
    cells: tuple[tuple[str, ...], ...]
    angles: np.ndarray
    lines: np.ndarray

    def __len__(self) -> int:
        return len(self.sweeps)


@dataclass(frozen=True, eq=False)
class PointExport:
    """The device's point export as read (M points).

    Attributes:
        source: The file.
        separator: ``;``, ``\\t``, ``,`` or ``" "`` (runs of blanks).
        names: (M,) point names.
        cells: (M,) per point its x, y, z as written.
        coordinates: (M, 3) the coordinates in the file's unit.
        lines: (M,) 1-based line number of each point.
    """

    source: SourceFile
    separator: str
    names: tuple[str, ...]
    cells: tuple[tuple[str, str, str], ...]
    coordinates: np.ndarray
    lines: np.ndarray

    def __len__(self) -> int:
        return len(self.names)






def printable(text: str) -> str:
    return text if text.isprintable() else repr(text)


def read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _content_lines(path: str | Path) -> tuple[list[tuple[int, str]], SourceFile]:
    """(line number, text) of the lines that are neither blank nor comments, and the file."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise MeasurementFileError(path, None, f"cannot read the file: {e.strerror or e}") from e
    source = SourceFile(str(path), hashlib.sha256(data).hexdigest())
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    out = []
    for number, raw in enumerate(data.split(b"\n"), 1):
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise MeasurementFileError(
                path, number, f"not UTF-8: byte 0x{raw[e.start]:02x} at column {e.start + 1}; "
                "save the file as UTF-8") from None
        text = text[:-1] if text.endswith("\r") else text
        stripped = text.strip()
        if stripped and not stripped.startswith(("#", "//")):
            out.append((number, text))
    return out, source


def _number(cell: str, path: str, line: int, what: str) -> float:
    """The value of a number cell; refuses anything else, naming the cause."""
    try:
        return parse_number(cell)
    except ValueError as exc:
        reason = (f"{what} = {cell!r} has a comma decimal separator: export with '.' decimals"
                  if COMMA_DECIMAL_PATTERN.fullmatch(cell) else f"{what} = {exc}")
    raise MeasurementFileError(path, line, reason)


def read_joint_log(path: str | Path, joint_names: Sequence[str]) -> JointLog:
    """Read the joint log ``path`` (see the module docstring for the format).

    Args:
        path: The file.
        joint_names: (n,) the robot's chain joints, base to tip; the file has
            one column for each and no other joint column.

    Raises:
        MeasurementFileError: A missing, unknown or repeated column; a line
            with the wrong number of cells, an unknown ``sweep`` label, a
            joint value on a base row, an empty joint cell that is not the
            swept joint's, a value that is not a finite number, an empty or
            malformed target, an empty or repeated name; no rows.
        ValueError: ``joint_names`` repeat a name or use a reserved column name.
    """
    names = tuple(joint_names)
    clash = set(names) & {"sweep", "target", "name", "base", "pose"}
    if clash or len(set(names)) != len(names):
        raise ValueError(f"joint names {names} cannot be columns of a joint log (a repeat, or {sorted(clash)})")
    lines, source = _content_lines(path)
    where = source.path
    if not lines:
        raise MeasurementFileError(where, None, "no header line: the file holds only comments and blank lines")
    header_line, header = lines[0]
    columns = [c.strip() for c in header.split(",")]
    col = _log_columns(columns, names, where, header_line)
    if len(lines) == 1:
        raise MeasurementFileError(where, header_line, "header only: the file has no rows")
    labels = {"base", "pose", *names}
    sweeps, targets, row_names, cells, angles, numbers = [], [], [], [], [], []
    seen: dict[str, int] = {}
    for line, text in lines[1:]:
        sweep, joint_cells, target, name = _log_row(text, line, columns, col, names, labels, where, seen)
        angles.append([_number(c, where, line, j) if c else math.nan for c, j in zip(joint_cells, names)])
        if target is not None:
            targets.append(target)
        if name is not None:
            row_names.append(name)
        sweeps.append(sweep)
        cells.append(joint_cells)
        numbers.append(line)
    return JointLog(
        source, names, tuple(sweeps), tuple(targets) if "target" in col else None,
        tuple(row_names) if "name" in col else None, tuple(cells),
        read_only(np.array(angles, dtype=float).reshape(len(sweeps), len(names))),
        read_only(np.array(numbers, dtype=int)),
    )


def _log_row(text: str, line: int, columns: list[str], col: dict[str, int], names: tuple[str, ...],
             labels: set[str], where: str, seen: dict[str, int]) -> tuple[str, tuple[str, ...], str | None, str | None]:
    """One row of a joint log: (sweep label, joint cells, target or None, name or None), checked;
    ``seen`` ({name: line}) gains the row's name."""
    row = [c.strip() for c in text.split(",")]
    if len(row) != len(columns):
        raise MeasurementFileError(where, line, f"{len(row)} cells, the header has {len(columns)}")
    sweep = row[col["sweep"]]
    if sweep not in labels:
        raise MeasurementFileError(
            where, line, f"sweep {sweep!r} is neither 'base', 'pose' nor a joint of the chain "
            f"({', '.join(names)})")
    joint_cells = tuple(row[col[j]] for j in names)
    _check_joint_cells(sweep, joint_cells, names, where, line)
    target = _target(row[col["target"]], sweep, where, line) if "target" in col else None
    name = None
    if "name" in col:
        name = row[col["name"]]
        if not name:
            raise MeasurementFileError(where, line, "empty name: with a 'name' column every row names its point")
        if name in seen:
            raise MeasurementFileError(where, line, f"name {name!r} repeats line {seen[name]}")
        seen[name] = line
    return sweep, joint_cells, target, name


def _log_columns(columns: list[str], names: tuple[str, ...], path: str, line: int) -> dict[str, int]:
    """Column name -> position; refuses a repeated, unknown or missing column."""
    known = ("sweep", "target", "name", *names)
    if len(columns) == 1 and any(s in columns[0] for s in (";", "\t")):
        raise MeasurementFileError(path, line, "one column: the joint log is comma-separated")
    col: dict[str, int] = {}
    for i, c in enumerate(columns):
        if c in col:
            raise MeasurementFileError(path, line, f"column {c!r} twice (cells {col[c] + 1} and {i + 1})")
        if c not in known:
            raise MeasurementFileError(
                path, line, f"column {c!r} is neither sweep, target, name nor a joint of the chain "
                f"({', '.join(names)})")
        col[c] = i
    missing = [c for c in ("sweep", *names) if c not in col]
    if missing:
        raise MeasurementFileError(path, line, f"no column {missing[0]!r} (the header needs sweep and "
                                   f"every chain joint: {', '.join(names)})")
    return col


def _check_joint_cells(sweep: str, cells: tuple[str, ...], names: tuple[str, ...], path: str,
                       line: int) -> None:
    if sweep == "base":
        filled = [j for j, c in zip(names, cells) if c]
        if filled:
            raise MeasurementFileError(
                path, line, f"a base row with a joint value ({filled[0]} = {cells[names.index(filled[0])]!r}): "
                "the joint cells of base rows are empty")
        return
    for j, c in zip(names, cells):
        if not c and j != sweep:
            what = "a pose row needs every joint" if sweep == "pose" else \
                "only the swept joint's cell may be empty (a points-only sweep)"
            raise MeasurementFileError(path, line, f"{j} is empty: {what}")


def _target(cell: str, sweep: str, path: str, line: int) -> str:
    if sweep == "base":
        if cell:
            raise MeasurementFileError(path, line, f"target {cell!r} on a base row: its target cell is empty")
        return cell
    if not cell:
        raise MeasurementFileError(path, line, "empty target: with a 'target' column every row but base rows names one")
    if not _TARGET.fullmatch(cell):
        raise MeasurementFileError(path, line, f"target {cell!r} is not a name (letters, digits, '_' and '-')")
    return cell


def read_point_export(path: str | Path) -> PointExport:
    """Read the device's point export ``path`` (see the module docstring for the format).

    Raises:
        MeasurementFileError: A line that is not a name and three finite
            numbers with the file's separator (a ``,`` decimal is named as
            such); no points.
    """
    lines, source = _content_lines(path)
    where = source.path
    if not lines:
        raise MeasurementFileError(where, None, "no points: the file holds only comments and blank lines")
    first = lines[0][1]
    sep = next((s for s in _SEPARATORS if s in first), " ")
    if _is_header(_fields(first, sep)):
        if len(lines) == 1:
            raise MeasurementFileError(where, lines[0][0], "header only: the file has no points")
        lines = lines[1:]
    names, cells, coords = [], [], []
    for line, text in lines:
        fields = _fields(text, sep)
        if len(fields) != 4 or not all(fields):
            raise MeasurementFileError(where, line, _fields_problem(fields, sep))
        coords.append([_number(c, where, line, a) for c, a in zip(fields[1:], "xyz")])
        names.append(fields[0])
        cells.append(tuple(fields[1:]))
    return PointExport(
        source, sep, tuple(names), tuple(cells), read_only(np.array(coords, dtype=float)),
        read_only(np.array([line for line, _ in lines], dtype=int)),
    )


def _fields(text: str, sep: str) -> list[str]:
    """The fields of a line, stripped, trailing empty fields left out."""
    fields = text.split() if sep == " " else [f.strip() for f in text.split(sep)]
    while fields and not fields[-1]:
        fields.pop()
    return fields


def _is_header(fields: list[str]) -> bool:
    return len(fields) == 4 and all(
        axis in f.lower() and not NUMBER.fullmatch(f) for f, axis in zip(fields[1:], "xyz"))


def _fields_problem(fields: list[str], sep: str) -> str:
    expected = f"expected a name then x, y, z separated by {_SEPARATOR_WORDS[sep]} (as on the file's first line)"
    if len(fields) == 4:
        return f"field {fields.index('') + 1} is empty: {expected}"
    return f"{len(fields)} field{'s' if len(fields) != 1 else ''}: {expected}"


# --------------------------------------------------------------------------- joining
