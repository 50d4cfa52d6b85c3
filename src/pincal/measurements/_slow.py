"""The slow parser: one line at a time, to name the first bad line and its cause."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..errors import MeasurementFileError
from ._fast import parse_fast
from ._fast2 import parse_fast_v2
from .syntax import (
    COMMA_DECIMAL_PATTERN,
    NON_FINITE_PATTERN,
    NUMBER_PATTERN,
    TARGET_NAME,
    Fallback,
    Layout,
    Parsed,
    RowError,
    comment_text,
    next_line,
    semicolon_problem,
    sigma_value,
)
from .value import BASE, POSE

# --------------------------------------------------------------------------- slow path


#: Lines a block of the slow path holds.
_BLOCK_LINES = 8192


def parse_blocks(data: bytes, start: int, first_line: int, layout: Layout,
                 path: str | Path) -> Parsed:
    """The data rows of ``data[start:]`` block by block, in order; the first bad line raises.

    Each block of ``_BLOCK_LINES`` lines goes to the fast path (of the file's
    version), and to the line-by-line parser only if the fast path gives up on
    it: the first bad line is found at the cost of parsing one block slowly.
    """
    u = np.frombuffer(data, dtype=np.uint8)
    newlines = np.flatnonzero(u[start:] == ord("\n")) + start
    bounds = [start, *(newlines[_BLOCK_LINES - 1::_BLOCK_LINES] + 1).tolist()]
    if bounds[-1] < len(data):
        bounds.append(len(data))
    parts, line = [], first_line
    for a, b in zip(bounds[:-1], bounds[1:]):
        try:
            if layout.version == 1:
                parts.append(parse_fast(data[a:b], 0, line, layout.names))
            else:
                parts.append(parse_fast_v2(data[a:b], 0, line, layout))
        except Fallback:
            parts.append(_parse_slow(data, a, b, line, layout, path))
        line += data.count(b"\n", a, b)
    if not parts:
        return _parse_slow(data, start, start, first_line, layout, path)
    return Parsed(
        np.concatenate([p.kind for p in parts]), np.concatenate([p.q for p in parts]),
        np.concatenate([p.points for p in parts]), np.concatenate([p.lines for p in parts]),
        tuple(itertools.chain.from_iterable(p.comments for p in parts)),
        np.concatenate([p.targets for p in parts]) if layout.target else None,
        np.concatenate([p.sigma for p in parts]) if layout.sigma else None,
    )


def _parse_slow(data: bytes, start: int, stop: int, first_line: int, layout: Layout,
                path: str | Path) -> Parsed:
    """The data rows of the lines in ``data[start:stop]``, one at a time; the first bad line
    raises with its cause (``first_line``: the 1-based number of the line at ``start``)."""
    names = layout.names
    lookup = {"base": BASE, "pose": POSE, **{name: i for i, name in enumerate(names)}}
    kinds, targets, qs, points, sigmas, lines, comments = [], [], [], [], [], [], []
    pos, line = start, first_line - 1
    while pos < stop:
        end, text = next_line(data, pos, line + 1, path)
        line += 1
        pos = end + 1
        if text.startswith("#"):
            comments.append(comment_text(text))
            continue
        if not text.strip():
            continue
        try:
            kind, target, q, p, sigma = _parse_row(text, layout, lookup, truncated=end == len(data))
        except RowError as e:
            raise MeasurementFileError(path, line, str(e)) from None
        kinds.append(kind)
        targets.append(target)
        qs.append(q)
        points.append(p)
        sigmas.append(sigma)
        lines.append(line)
    n = len(names)
    return Parsed(
        np.array(kinds, dtype=np.int64), np.array(qs, dtype=np.float64).reshape(-1, n),
        np.array(points, dtype=np.float64).reshape(-1, 3), np.array(lines, dtype=np.int64),
        tuple(comments),
        np.array([t.encode("ascii") for t in targets], dtype="S") if layout.target else None,
        np.array(sigmas, dtype=np.float64) if layout.sigma else None,
    )


def _parse_row(text: str, layout: Layout, lookup: dict[str, int],
               truncated: bool) -> tuple[int, str, list[float], list[float], float]:
    """(kind, target ('' if none), q (n,) [file units], point (3,) [file units], sigma [m] (NaN
    if no column)) of one data line; ``RowError`` if it is bad.

    ``truncated``: the line is the last and has no newline. In version 2 the
    swept joint's cell of a sweep row may be empty (NaN: a points-only sweep).
    """
    names = layout.names
    n, t = len(names), int(layout.target)
    cells = text.split(",")
    target = ""
    try:
        if len(cells) != layout.n_cells:
            raise RowError(_cell_count_problem(text, len(cells), layout, truncated))
        label = cells[0]
        if label not in lookup:
            if label == "sweep":
                raise RowError("a second header line")
            raise RowError("empty sweep cell" if not label.strip() else
                            f"joint {label!r} is not in the chain: {', '.join(names)}")
        kind = lookup[label]
        if t:
            target = _target(cells[1], kind)
        joint_cells = cells[1 + t:n + 1 + t]
        if kind == BASE:
            for name, cell in zip(names, joint_cells):
                if cell:
                    raise RowError(f"base row with a value in joint column {name!r} ({cell!r}): "
                                    "joint cells must be empty on base rows")
            q = [math.nan] * n
        else:
            q = [math.nan if (layout.version >= 2 and j == kind and not cell) else
                 _number(cell, name, label) for j, (name, cell) in enumerate(zip(names, joint_cells))]
        p = [_number(cell, axis, label) for axis, cell in zip("xyz", cells[n + 1 + t:n + 4 + t])]
        sigma = _sigma(cells[-1], layout.sigma_exponent) if layout.sigma else math.nan
    except RowError as e:
        if truncated and len(cells) == layout.n_cells:
            raise RowError(f"{e}; the last line has no newline: is the file truncated?") from None
        raise
    return kind, target, q, p, sigma


def _target(cell: str, kind: int) -> str:
    """The target name in ``cell`` of a row of ``kind``; ``RowError`` if it is not allowed."""
    if kind == BASE:
        if cell:
            raise RowError(f"target {cell!r} on a base row: the target cell must be empty on base rows")
        return ""
    if not cell:
        raise RowError("missing target: the target cell is required on every row but base rows")
    if not TARGET_NAME.fullmatch(cell):
        raise RowError(f"malformed target name {cell!r}: letters, digits, '_' and '-' only")
    return cell


def _cell_count_problem(text: str, count: int, layout: Layout, truncated: bool) -> str:
    """Why a line with ``count`` cells (not ``layout.n_cells``) is refused."""
    n, expected = len(layout.names), layout.n_cells
    columns = "sweep, target," if layout.target else "sweep,"
    what = (f"{count} cell{'s' * (count != 1)}, expected {expected} ({columns} {n} joints, x, y, z"
            f"{', sigma' if layout.sigma else ''})")
    if ";" in text:
        return f"{what}: {semicolon_problem(text)}"
    if truncated and count < expected:
        return f"truncated line: {what}, and no newline at the end of the file"
    if count > expected and COMMA_DECIMAL_PATTERN.search(text) and "." not in text:
        return (f"{what}: the values look like comma decimals ('0,5' for 0.5); "
                "pincal files use '.' for decimals")
    return f"wrong number of cells: {what}"


def _number(cell: str, column: str, label: str) -> float:
    """The finite float in ``cell`` of ``column``; ``RowError`` naming the column if none."""
    if NUMBER_PATTERN.fullmatch(cell):
        value = float(cell)
        if math.isfinite(value):
            return value
        raise RowError(f"non-finite value {cell!r} in column {column!r} (overflows a float)")
    if NON_FINITE_PATTERN.fullmatch(cell):
        raise RowError(f"non-finite value {cell!r} in column {column!r}")
    if not cell.strip():
        _refuse_empty(column, label)
    raise RowError(f"non-numeric value {cell!r} in column {column!r}")


def _sigma(cell: str, exponent: int) -> float:
    """The sigma [m] in ``cell`` (``syntax.sigma_value``): a positive finite number, or ``RowError``."""
    if NUMBER_PATTERN.fullmatch(cell):
        value = sigma_value(cell, exponent)
        if not math.isfinite(value):
            raise RowError(f"non-finite value {cell!r} in column 'sigma' (overflows a float)")
        if value <= 0:
            raise RowError(f"sigma {cell!r} is not positive: it is the standard deviation of each "
                           "coordinate of the row's point, > 0")
        return value
    if NON_FINITE_PATTERN.fullmatch(cell):
        raise RowError(f"non-finite value {cell!r} in column 'sigma'")
    if not cell.strip():
        raise RowError("empty cell in column 'sigma': every row needs its sigma when the file has the column")
    raise RowError(f"non-numeric value {cell!r} in column 'sigma'")


def _refuse_empty(column: str, label: str) -> NoReturn:
    if column in ("x", "y", "z"):
        raise RowError(f"empty cell in column {column!r}: every row needs x, y, z")
    kind = "pose" if label == "pose" else "sweep"
    raise RowError(f"empty cell in joint column {column!r}: a {kind} row needs every joint value")


