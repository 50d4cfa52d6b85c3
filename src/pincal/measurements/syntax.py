"""What both parsers share: the version line, line splitting, the parsed rows."""

from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import MeasurementFileError

HEADER_LINE = "# pincal-measurements v1"
HEADER_LINE_V2 = "# pincal-measurements v2"
#: A target name: letters, digits, ``_``, ``-``.
TARGET_NAME = re.compile(r"[A-Za-z0-9_-]+")

#: Longest line a reader accepts [characters].
MAX_LINE_CHARS = 10_000
VERSION_PATTERN = re.compile(r"#\s*pincal-measurements\b\s*(\S*)")
# A number as the slow path accepts it: what the fast path's parsers accept as finite, with the
# whitespace loadtxt strips (other control characters make the fast path give up).
NUMBER_PATTERN = re.compile(r"[ \t\v\f]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t\v\f]*")
NON_FINITE_PATTERN = re.compile(r"[ \t\v\f]*[+-]?(?:nan|inf|infinity)[ \t\v\f]*", re.IGNORECASE)
COMMA_DECIMAL_PATTERN = re.compile(r"[0-9],[0-9]")
RESERVED_WORDS = ("sweep", "base", "pose", "x", "y", "z", "target")

def read_bytes(path: str | Path) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise MeasurementFileError(path, None, f"cannot read the file: {e.strerror or e}") from e


class Fallback(Exception):
    """The fast path cannot vouch for the file; the slow path decides."""


class RowError(Exception):
    """A row breaks the spec; the argument is the reason."""


class Parsed(NamedTuple):
    """The data rows of a file, in file order (see :class:`Measurements`)."""

    kind: np.ndarray  # (N,) int
    q: np.ndarray  # (N, n) [rad], NaN on base rows
    points: np.ndarray  # (N, 3) [m]
    lines: np.ndarray  # (N,) 1-based line numbers
    comments: tuple[str, ...]  # comment lines after the header
    # If a target column: (N,) target name of each row (b'' on base rows), or the Arrow parser's
    # ``_arrow.Targets`` (the rows already indexed by name).
    targets: object = None


class Layout(NamedTuple):
    """What the columns of a file are."""

    names: tuple[str, ...]  # the chain joints
    version: int = 1
    target: bool = False  # a target column after sweep (version 2)

    @property
    def n_cells(self) -> int:
        return len(self.names) + 4 + self.target


def next_line(data: bytes, start: int, line: int, path: str | Path) -> tuple[int, str]:
    """The line beginning at byte ``start``: (byte offset of its end, its text).

    The end is the offset of its ``\\n`` (``len(data)`` for a last line without
    one); a final ``\\r`` is dropped from the text. A line too long is refused
    without decoding it, and one too long by far without even finding its end.
    """
    limit = start + 4 * MAX_LINE_CHARS + 2  # no UTF-8 line this long is short enough
    end = data.find(b"\n", start, limit)
    if end < 0:
        end = len(data)
        if end >= limit:
            raise MeasurementFileError(path, line, f"line longer than {MAX_LINE_CHARS} characters")
    raw = data[start:end]
    if len(raw) > MAX_LINE_CHARS and _utf8_length(raw) > MAX_LINE_CHARS:
        raise MeasurementFileError(
            path, line, f"line longer than {MAX_LINE_CHARS} characters ({len(raw)} bytes)"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise MeasurementFileError(
            path, line,
            f"not UTF-8: byte 0x{raw[e.start]:02x} at byte offset {start + e.start} of the file "
            f"(column {e.start + 1} of this line) is not valid UTF-8; save the file as UTF-8",
        ) from None
    return end, text[:-1] if text.endswith("\r") else text


def _utf8_length(raw: bytes) -> int:
    """Number of characters of UTF-8 bytes (continuation bytes do not count)."""
    u = np.frombuffer(raw, dtype=np.uint8)
    return int(np.count_nonzero((u & 0xC0) != 0x80))


def comment_text(text: str) -> str:
    """A comment line without its ``#`` and the one space after it."""
    body = text[1:]
    return body[1:] if body.startswith(" ") else body




def semicolon_problem(text: str) -> str:
    """Why a line whose cells are separated by ``;`` is refused: comma decimals when it holds
    ``','`` between digits, else just the separator."""
    if COMMA_DECIMAL_PATTERN.search(text):
        return ("cells are separated by ';': this looks like an export in a comma-decimal locale "
                "('0,5' for 0.5); pincal files use ',' between cells and '.' for decimals")
    return "cells separated by ';'; pincal files use ','"
