"""Reading a measurement file: the preamble and header, then the fast or the slow parser, then the checks."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import MeasurementFileError
from ._fast import parse_fast
from ._slow import parse_blocks
from .checks import _check_degenerate, _check_lock_tolerance, _check_reach, _check_units, _groups, _limit
from .syntax import HEADER_LINE, _Fallback, _comment_text, _next_line, _read_bytes, _RESERVED, _VERSION, _Preamble
from .value import Measurements

__all__ = ["read_measurements"]



def read_measurements(path: str | Path, robot, *, lock_tolerance: float = 1e-6) -> Measurements:
    """Read and validate a measurement file (spec: pincal-measurements v1).

    Args:
        path: The file.
        robot: The nominal robot (``robots.Robot``, or anything with its
            ``joint_names`` (n,), ``lower`` and ``upper`` (n,) [rad] and
            ``reach`` [m]): the header must be exactly
            ``sweep,<joint_names...>,x,y,z``, joint values beyond the limits
            are refused as not radians, and a cloud wider than
            ``REACH_FACTOR`` reaches as not metres. A plain sequence of joint
            names checks the header alone (no limits, no reach).
        lock_tolerance: How far a locked joint may stray from its value at the
            sweep's first row [rad].

    Returns:
        The rows in file order; ``comments`` without the version line.

    Raises:
        MeasurementFileError: The file breaks the spec: a bad header (missing,
            misnamed, duplicate or reordered columns), a line that is not
            UTF-8, too long, truncated, with a wrong number of cells, a label
            that is neither ``base``, ``pose`` nor a chain joint, a value that
            is not a finite number (or a joint value on a base row), a missing
            or degenerate sweep, too few or degenerate base points. ``line``
            is the first bad line (``None`` if no single line is at fault)
            and ``reason`` says what is wrong.
        MeasurementUnitsError: The values look like millimetres or degrees.
        ValueError: An argument is not usable (the file is not read).
    """
    joint_names, lower, upper, reach = _chain_of(robot)
    n = len(_check_joint_names(joint_names))
    _limit(lower, n, 0.0, "lower")
    _limit(upper, n, 0.0, "upper")
    _check_reach(reach)
    _check_lock_tolerance(lock_tolerance)
    meas = _read(path, joint_names)
    groups = _groups(meas)
    _check_units(meas, groups, lower, upper, reach)
    _check_degenerate(meas, groups, lock_tolerance)
    return meas


def _chain_of(robot) -> tuple[Sequence[str], np.ndarray | None, np.ndarray | None, float | None]:
    """(joint names, lower, upper, reach) of a robot, or of a plain sequence of joint names."""
    if hasattr(robot, "joint_names"):
        return robot.joint_names, robot.lower, robot.upper, robot.reach
    return robot, None, None, None


def _read(path: str | Path, joint_names: Sequence[str]) -> Measurements:
    """Parse ``path`` into rows (syntax only: no unit or geometry checks)."""
    names = _check_joint_names(joint_names)
    data = _read_bytes(path)
    pre = _read_preamble(data, names, path)
    try:
        parsed = parse_fast(data, pre.body_start, pre.header_line + 1, names)
    except _Fallback:
        parsed = parse_blocks(data, pre.body_start, pre.header_line + 1, names, path)
    if len(parsed.kind) == 0:
        raise MeasurementFileError(path, pre.header_line, "header only: the file has no data rows")
    return Measurements(
        names, parsed.kind, parsed.q, parsed.points, parsed.lines,
        source=str(path), comments=(*pre.comments, *parsed.comments),
    )


def _check_joint_names(joint_names: Sequence[str]) -> tuple[str, ...]:
    """The chain joint names as a tuple, checked usable as column names."""
    if isinstance(joint_names, str):
        raise ValueError("joint_names must be a sequence of names, not one string")
    names = tuple(str(j) for j in joint_names)
    if not names:
        raise ValueError("joint_names is empty")
    if len(set(names)) != len(names):
        raise ValueError(f"joint_names has duplicates: {names}")
    for name in names:
        unusable = not name or name != name.strip() or any(c in name for c in ",#\n\r")
        if name in _RESERVED or unusable:
            raise ValueError(f"joint name {name!r} cannot be a column of a measurement file")
    return names


def _read_preamble(data: bytes, names: tuple[str, ...], path: str | Path) -> _Preamble:
    """Comments and blank lines up to the header, and the header checked."""
    if not data:
        raise MeasurementFileError(path, None, "the file is empty (expected a header line)")
    pos = 3 if data.startswith(b"\xef\xbb\xbf") else 0  # a UTF-8 byte-order mark says nothing
    line, comments, seen_comment = 0, [], False
    while pos <= len(data) - 1:
        end, text = _next_line(data, pos, line + 1, path)
        line += 1
        if text.startswith("#"):
            if seen_comment or not _is_version_line(text, path, line):
                comments.append(_comment_text(text))
            seen_comment = True
        elif text.strip():
            _check_header(text, names, path, line)
            return _Preamble(tuple(comments), line, end + 1)
        pos = end + 1
    raise MeasurementFileError(
        path, None, "no header line: the file holds only comments and blank lines"
    )


def _is_version_line(text: str, path: str | Path, line: int) -> bool:
    """Whether the first comment ``text`` is the version line; refuse versions other than v1."""
    m = _VERSION.match(text)
    if m is None:
        return False
    if m.group(1) != "v1":
        raise MeasurementFileError(
            path, line, f"unsupported format version {m.group(1) or '(none)'!r}: this reader "
            f"reads {HEADER_LINE[2:]!r}",
        )
    return True


def _check_header(text: str, names: tuple[str, ...], path: str | Path, line: int) -> None:
    """Refuse a header that is not exactly ``sweep,<names...>,x,y,z``, saying what is wrong."""
    expected = ["sweep", *names, "x", "y", "z"]
    cells = text.split(",")
    if cells == expected:
        return
    raise MeasurementFileError(path, line, _header_problem(cells, expected, names))


def _header_problem(cells: list[str], expected: list[str], names: tuple[str, ...]) -> str:
    """What is wrong with header ``cells``, in words."""
    text = ",".join(cells)
    wanted = f"(expected {','.join(expected)!r})"
    if len(cells) == 1 and ";" in text:
        return ("bad header: cells are separated by ';' not ',': this looks like an export in a "
                "comma-decimal locale ('0,5' for 0.5); pincal files use ',' between cells and '.' "
                f"for decimals {wanted}")
    if len(cells) == 1 and "\t" in text:
        return f"bad header: cells are separated by tabs, not ',' {wanted}"
    if cells[0] in ("base", "pose", *names):
        return f"no header: the first line that is not a comment is a data row {wanted}"
    problems = []
    for c in dict.fromkeys(cells):
        where = [i + 1 for i, d in enumerate(cells) if d == c]
        if len(where) > 1:
            problems.append(f"duplicate column {c!r} (columns {', '.join(map(str, where))})")
    missing = [e for e in expected if e not in cells]
    if missing:
        problems.append(f"missing column{'s' * (len(missing) > 1)} {', '.join(map(repr, missing))}")
    for c in dict.fromkeys(cells):
        if c not in expected:
            hint = (" (surrounding whitespace)" if c.strip() in expected
                    else f" (not a joint of the chain: {', '.join(names)})")
            problems.append(f"unexpected column {c!r}{hint}")
    if not problems:
        i = next(i for i, (c, e) in enumerate(zip(cells, expected)) if c != e)
        problems.append(
            f"columns out of order: column {i + 1} is {cells[i]!r}, expected {expected[i]!r}")
    return f"bad header: {'; '.join(problems)} {wanted}"


