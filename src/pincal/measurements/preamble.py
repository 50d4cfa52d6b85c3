"""What precedes the data rows: the version line, version 2 directives, the header."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from ..errors import MeasurementFileError
from .directives import DIRECTIVE, Directives, parse_directive
from .syntax import RESERVED_WORDS, VERSION_PATTERN, comment_text, next_line, semicolon_problem

#: Versions this reader reads.
VERSIONS = ("v1", "v2")
_DIRECTIVE_BYTES = re.compile(rb"#[ \t]*(?:units|base|coupling)[ \t]*:")


class Preamble(NamedTuple):
    """What precedes the data rows."""

    comments: tuple[str, ...]  # free-text comment lines before the header
    header_line: int  # 1-based
    body_start: int  # byte offset of the line after the header
    version: int  # 1 or 2
    target: bool  # a target column (version 2)
    directives: Directives
    sigma: bool = False  # a sigma column (version 2)


def check_joint_names(joint_names: Sequence[str]) -> tuple[str, ...]:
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
        if name in RESERVED_WORDS or unusable:
            raise ValueError(f"joint name {name!r} cannot be a column of a measurement file")
    return names


def read_preamble(data: bytes, names: tuple[str, ...], path: str | Path) -> Preamble:
    """Comments, directives (version 2) and blank lines up to the header, and the header checked.

    In version 2, a directive after the header is refused here too (before the rows are read).
    """
    if not data:
        raise MeasurementFileError(path, None, "the file is empty (expected a header line)")
    pos = 3 if data.startswith(b"\xef\xbb\xbf") else 0  # a UTF-8 byte-order mark says nothing
    line, comments, seen_comment, version, found = 0, [], False, 1, Directives()
    while pos <= len(data) - 1:
        end, text = next_line(data, pos, line + 1, path)
        line += 1
        if text.startswith("#"):
            directive = DIRECTIVE.match(text) if version == 2 else None
            if directive is not None:
                found = parse_directive(directive.group(1), directive.group(2), found, names, path, line)
            elif seen_comment or (v := _version_of(text, path, line)) is None:
                comments.append(comment_text(text))
            else:
                version = v
            seen_comment = True
        elif text.strip():
            target, sigma = _check_header(text, names, path, line, version, data[end + 1:end + 1 + 4096])
            if version == 2:
                _refuse_late_directive(data, end + 1, line, path)
            return Preamble(tuple(comments), line, end + 1, version, target, found, sigma)
        pos = end + 1
    raise MeasurementFileError(
        path, None, "no header line: the file holds only comments and blank lines"
    )


def _version_of(text: str, path: str | Path, line: int) -> int | None:
    """The version of the first comment ``text`` if it is the version line; refuse others."""
    m = VERSION_PATTERN.match(text)
    if m is None:
        return None
    if m.group(1) not in VERSIONS:
        raise MeasurementFileError(
            path, line, f"unsupported format version {m.group(1) or '(none)'!r}: this reader "
            f"reads pincal-measurements {' and '.join(VERSIONS)}",
        )
    return int(m.group(1)[1:])


def _refuse_late_directive(data: bytes, body_start: int, header_line: int, path: str | Path) -> None:
    """Refuse the first directive after the header (each comment line after it is looked at)."""
    at = body_start - 1  # the header's newline: comment lines start after a newline
    while (at := data.find(b"\n#", at)) >= 0:
        at += 1
        if _DIRECTIVE_BYTES.match(data, at):
            line = header_line + 1 + data.count(b"\n", body_start, at)
            raise MeasurementFileError(path, line, "a directive after the header: directives "
                                       "('# units:', '# base:', '# coupling:') come before it")


def _check_header(text: str, names: tuple[str, ...], path: str | Path, line: int, version: int,
                  after: bytes) -> tuple[bool, bool]:
    """Refuse a header that is not exactly ``sweep,[target,]<names...>,x,y,z[,sigma]`` (target and
    sigma only in version 2), saying what is wrong; whether it has the target column, and the
    sigma column. ``after``: the bytes that follow (to tell a ``;`` separator with ``.``
    decimals from a comma-decimal export)."""
    cells = text.split(",")
    target = version == 2 and cells[1:2] == ["target"]
    sigma = version == 2 and "sigma" in cells
    expected = ["sweep", *(["target"] if target else []), *names, "x", "y", "z", *(["sigma"] if sigma else [])]
    if cells == expected:
        return target, sigma
    next_line = after.split(b"\n", 1)[0].decode("utf-8", "replace")
    raise MeasurementFileError(path, line, _header_problem(cells, expected, names, next_line))


def _header_problem(cells: list[str], expected: list[str], names: tuple[str, ...], next_line: str) -> str:
    """What is wrong with header ``cells``, in words."""
    text = ",".join(cells)
    wanted = f"(expected {','.join(expected)!r})"
    if len(cells) == 1 and ";" in text:
        return f"bad header: {semicolon_problem(next_line)} {wanted}"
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
                    else " (a version 2 column: the file says v1)" if c in ("target", "sigma")
                    else f" (not a joint of the chain: {', '.join(names)})")
            problems.append(f"unexpected column {c!r}{hint}")
    if not problems:
        i = next(i for i, (c, e) in enumerate(zip(cells, expected)) if c != e)
        problems.append(
            f"columns out of order: column {i + 1} is {cells[i]!r}, expected {expected[i]!r}")
    return f"bad header: {'; '.join(problems)} {wanted}"
