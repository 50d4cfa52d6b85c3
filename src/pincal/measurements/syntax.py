"""What the parsers share: reading the file (the line limit held while reading), line
splitting, the layout of the columns, the parsed rows."""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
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
#: No UTF-8 line of this many bytes is short enough (4 bytes a character at most, and a CR) [bytes].
_HOPELESS_LINE_BYTES = 4 * MAX_LINE_CHARS + 2
VERSION_PATTERN = re.compile(r"#\s*pincal-measurements\b\s*(\S*)")
# A number as the slow path accepts it: what the fast path's parsers accept as finite, with the
# whitespace loadtxt strips (other control characters make the fast path give up).
NUMBER_PATTERN = re.compile(r"[ \t\v\f]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t\v\f]*")
NON_FINITE_PATTERN = re.compile(r"[ \t\v\f]*[+-]?(?:nan|inf|infinity)[ \t\v\f]*", re.IGNORECASE)
COMMA_DECIMAL_PATTERN = re.compile(r"[0-9],[0-9]")
RESERVED_WORDS = ("sweep", "base", "pose", "x", "y", "z", "target", "sigma")
#: The power of ten of each length unit in metres: a ``sigma`` cell ``s`` in the file's unit is
#: read as the decimal ``s`` times ``10**exponent`` (the decimal point moved: exact), in metres.
LENGTH_EXPONENTS = {"m": 0, "mm": -3}

#: Bytes read at a time (``read_bytes``).
READ_CHUNK = 4 << 20


def read_bytes(path: str | Path) -> bytearray:
    """The bytes of the file, read a chunk of ``READ_CHUNK`` bytes at a time, each scanned as it
    comes: the first line past the length limit stops the reading and is refused (its line
    number and its length so far).

    A line is too long when it has more than ``MAX_LINE_CHARS`` characters (UTF-8),
    or no line break in its first ``4 * MAX_LINE_CHARS + 2`` bytes (no UTF-8 line that
    long is short enough: the rest of it is not read). The chunks are read into one buffer
    the size of the file, none of it written before it is read into (``_room_for``): the
    memory taken before a refusal is the lines before the long one and a chunk of it, and a
    well-formed file is read as fast as at once. The result is a ``bytearray`` that nothing
    changes afterwards; the parsers may take every line of it for short enough.
    """
    try:
        with open(path, "rb", buffering=0) as f:
            data, filled, at = _room_for(os.fstat(f.fileno()).st_size + 1), 0, 0
            while True:
                if filled == len(data):
                    data += bytes(READ_CHUNK)  # more than the file's size said (or not a regular file)
                with memoryview(data) as buffer:
                    got = f.readinto(buffer[filled:filled + READ_CHUNK]) or 0
                if not got:
                    break
                filled += got
                at = _vouch_lines(data, at or _first_line_start(data, filled), filled, False, path)
    except OSError as e:
        raise MeasurementFileError(path, None, f"cannot read the file: {e.strerror or e}") from e
    del data[filled:]
    _vouch_lines(data, at, filled, True, path)
    return data


@functools.cache
def _resize():
    """CPython's ``PyByteArray_Resize`` (which does not write the bytes it adds), or None."""
    try:
        resize = ctypes.pythonapi.PyByteArray_Resize
    except (AttributeError, ValueError):  # not CPython
        return None
    resize.argtypes, resize.restype = (ctypes.py_object, ctypes.c_ssize_t), ctypes.c_int
    return resize


def _room_for(size: int) -> bytearray:
    """A bytearray of ``size`` bytes. Past a chunk, none of them written: their memory is not
    taken till something is read into it (``bytearray(size)`` would first write zeros over all
    of it, and so hold a 2 GB file's size in memory before the scan refuses its first line);
    where that cannot be had (not CPython, no memory to reserve), an empty one, then grown a
    chunk at a time."""
    if size <= READ_CHUNK:
        return bytearray(size)
    data, resize = bytearray(), _resize()
    if resize is not None:
        with contextlib.suppress(MemoryError):
            resize(data, size)
    return data


def _first_line_start(data: bytearray, filled: int) -> int:
    """Where line 1's characters start in the ``filled`` bytes read: after a byte-order mark."""
    return 3 if filled >= 3 and data[:3] == b"\xef\xbb\xbf" else 0


def _line_of(data, at: int) -> int:
    """The 1-based number of the line starting at byte ``at``."""
    return 1 + data.count(b"\n", 0, at)


#: The windows of the fast scan: a run of bytes with no line break spans at most two windows less
#: two bytes, so where every window holds one, no line is too long [bytes].
_WINDOW = MAX_LINE_CHARS // 2
#: numpy's string search that stops at the first match, in C (numpy 2; numpy 1's ``np.char.find``
#: copies each window to a Python bytes: there the exact scan is as fast).
_FIND = getattr(getattr(np, "strings", None), "find", None)


def _vouch_lines(data, at: int, size: int, end_of_file: bool, path: str | Path) -> int:
    """The start of the first line of ``data[at:size]`` (``at`` a line start; the bytes past
    ``size`` are not read yet) not yet known short enough, past the end at the end of the file;
    refuse the first line too long.

    The fast scan, a chunk at a time: the first line break of each window of ``_WINDOW`` bytes
    from ``at``, found by numpy for all the chunk's windows at once; every line before the last
    break of the windows that all hold one is short enough. Past a window without a break, and
    at the end, the exact scan (``_vouch_exactly``).
    """
    batch = max(2, READ_CHUNK // _WINDOW)
    while _FIND is not None and size - at >= 2 * _WINDOW:
        count = min((size - at) // _WINDOW, batch)
        windows = np.frombuffer(data, dtype=f"S{_WINDOW}", count=count, offset=at)
        first = _FIND(windows, b"\n")
        del windows  # no view of the buffer outlives this (it grows with the next chunk, a map is closed)
        missing = np.flatnonzero(first < 0)
        whole = int(missing[0]) if missing.size else count  # windows 0 .. whole - 1 hold a break
        if whole:
            at = data.rfind(b"\n", at + (whole - 1) * _WINDOW, at + whole * _WINDOW) + 1
        if missing.size:  # line by line past the window without a break (a long line is refused there)
            past = _vouch_exactly(data, at, size, end_of_file, path, until=at + MAX_LINE_CHARS + 1)
            if past == at:
                return at  # the line's end is in a chunk to come
            at = past
    return _vouch_exactly(data, at, size, end_of_file, path)


def _vouch_exactly(data, at: int, size: int, end_of_file: bool, path: str | Path, until: int | None = None) -> int:
    """``_vouch_lines`` line run by line run (up to ``until``, if given): from a line start, the
    last newline within the next ``MAX_LINE_CHARS + 1`` bytes ends a run of lines none of which
    is too long (one backward search per ten thousand bytes). Where there is none, the line is
    measured (characters, not bytes), and refused if too long."""
    rfind, find = data.rfind, data.find
    while (size - at > MAX_LINE_CHARS or (end_of_file and at < size)) and (until is None or at < until):
        end = rfind(b"\n", at, min(at + MAX_LINE_CHARS + 1, size))
        if end >= 0:
            at = end + 1
            continue
        end = find(b"\n", at + MAX_LINE_CHARS + 1, min(at + _HOPELESS_LINE_BYTES, size))
        if end < 0 and size - at >= _HOPELESS_LINE_BYTES:
            raise MeasurementFileError(
                path, _line_of(data, at),
                f"line longer than {MAX_LINE_CHARS} characters: no line break in its first "
                f"{_HOPELESS_LINE_BYTES} bytes (the rest of the file is not read)")
        if end < 0 and not end_of_file:
            return at  # the line's end is in a chunk to come
        end = size if end < 0 else end
        if end - at > MAX_LINE_CHARS and _utf8_length(data[at:end]) > MAX_LINE_CHARS:
            raise MeasurementFileError(
                path, _line_of(data, at), f"line longer than {MAX_LINE_CHARS} characters ({end - at} bytes)")
        at = end + 1
    return at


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
    sigma: np.ndarray | None = None  # (N,) [m] if a sigma column: in metres already (``sigma_value``)


class Layout(NamedTuple):
    """What the columns of a file are."""

    names: tuple[str, ...]  # the chain joints
    version: int = 1
    target: bool = False  # a target column after sweep (version 2)
    sigma: bool = False  # a sigma column after z (version 2)
    # The sigma cells are read as their decimal times 10**sigma_exponent (LENGTH_EXPONENTS of the
    # file's length unit): in metres, exactly.
    sigma_exponent: int = 0

    @property
    def n_cells(self) -> int:
        return len(self.names) + 4 + self.target + self.sigma

    @property
    def shifts_sigma(self) -> bool:
        """Whether the sigma cells need an exponent added (a sigma column, a length unit not metres)."""
        return self.sigma and self.sigma_exponent != 0


def sigma_value(cell: str, exponent: int) -> float:
    """The sigma [m] of a cell that ``NUMBER_PATTERN`` matches, in a file whose length unit is
    ``10**exponent`` m: the cell's decimal with ``exponent`` added to its own (the decimal
    point moved), rounded once to a float. So ``repr`` of a value in metres with its decimal
    point moved three places (what the writer writes in mm) reads back to the bit; the
    fast paths read the same by parsing ``<cell>e<exponent>`` (``with_sigma_exponent``)."""
    text = cell.strip(" \t\v\f")
    if not exponent:
        return float(text)
    mantissa, _, power = text.lower().partition("e")
    return float(f"{mantissa}e{int(power or 0) + exponent}")


def body_end(data, start: int) -> int:
    """Offset just past the last byte from ``start`` on that is not a line break (trailing blank
    lines off: the slow path skips them; a CSV reader would read them as rows)."""
    stop = len(data)
    while stop > start and data[stop - 1] in b"\r\n":
        stop -= 1
    return stop


def with_sigma_exponent(data, start: int, stop: int, exponent: int) -> memoryview:
    """The lines ``data[start:stop]`` with ``e<exponent>`` after each one's last cell (its sigma), in
    one copy: a C float parser then reads each sigma as ``sigma_value`` does.

    ``data[start:stop]`` holds whole lines with LF ends (no CR), ``stop`` just past the last
    line's last cell and only line breaks after it. A sigma cell with an exponent of its own, or
    empty, no longer parses (the fast path gives up); so does a blank line among the rows.
    """
    suffix = b"e%d" % exponent
    k = len(suffix)
    out = data.replace(b"\n", suffix + b"\n")
    a = start + k * data.count(b"\n", 0, start)
    b = len(out) - (len(data) - stop) - k * data.count(b"\n", stop)  # counted on the short ends
    if stop < len(data):
        return memoryview(out)[a:b + k]
    return memoryview(bytes(memoryview(out)[a:b]) + suffix)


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
