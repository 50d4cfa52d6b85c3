"""The measurement file (spec: pincal-measurements v1): the value, writing, reading.

Reading has two parsers that must agree (the tests hold them to it):

- a fast path for well-formed files: the file is read once as bytes; line
  starts, sweep labels, the empty joint cells of base rows and the cell count
  are checked with numpy; the numbers are parsed by one call of a C parser,
  numpy's ``loadtxt`` (or pyarrow's CSV reader for big files, if pyarrow is
  installed: it is not a dependency). No Python code runs per row. At the
  slightest doubt (a byte it does not expect, a label it does not know, a
  cell count that does not add up, a value that is not finite) it gives up;
- a slow path, one line at a time, whose purpose is to name the first bad
  line and its cause. On a file the fast path merely found unusual (a stray
  whitespace-only line, a non-ASCII comment after the header) it returns
  the value the fast path would have.

Then the same checks run on the rows whichever path read them: units
(:func:`check_units`) and geometry (:func:`check_degenerate`).
"""

from __future__ import annotations

import functools
import io
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, NamedTuple, NoReturn, Sequence

import numpy as np

from .errors import MeasurementFileError, MeasurementUnitsError
from .output import atomic_file

__all__ = [
    "BASE",
    "POSE",
    "Measurements",
    "check_degenerate",
    "check_units",
    "read_measurements",
    "write_measurements",
]

#: Row kinds besides sweeps (a sweep row's kind is its joint's chain index >= 0).
BASE = -1
POSE = -2

HEADER_LINE = "# pincal-measurements v1"

#: Longest line a reader accepts [characters].
MAX_LINE_CHARS = 10_000
#: A joint value beyond its limit by more than this is refused as not radians [rad].
LIMIT_SLACK = 1e-3
#: Largest extent of the point cloud taken for metres when no reach is given [m].
MAX_CLOUD_SPAN = 50.0
#: With a reach given, the cloud may span at most this many reaches (a real
#: robot's points span at most two reaches, fixture and base points included;
#: decimetres span ten times more than metres).
REACH_FACTOR = 4.0
#: A sweep or base set spanning less than this is coincident [m].
MIN_SPAN = 1e-6
#: A sweep or base set whose second/first singular value is below this is collinear.
MIN_SINGULAR_RATIO = 1e-6
#: Fewest points a sweep or the base set may have.
MIN_POINTS = 3

_VERSION = re.compile(r"#\s*pincal-measurements\b\s*(\S*)")
# A number as the slow path accepts it: what the fast path's parsers accept as finite, with the
# whitespace loadtxt strips (other control characters make the fast path give up).
_NUMBER = re.compile(r"[ \t\v\f]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t\v\f]*")
_NON_FINITE = re.compile(r"[ \t\v\f]*[+-]?(?:nan|inf|infinity)[ \t\v\f]*", re.IGNORECASE)
_COMMA_DECIMAL = re.compile(r"[0-9],[0-9]")
_RESERVED = ("sweep", "base", "pose", "x", "y", "z")


@dataclass(frozen=True, eq=False)
class Measurements:
    """All points of one calibration, in file order.

    Attributes:
        joint_names: (n,) chain joint names, base to tip.
        kind: (N,) int row kind: joint index 0..n-1 for a sweep row,
            ``BASE`` (-1) for a base-plane point, ``POSE`` (-2) for a pose row.
        q: (N, n) joint readings [rad]; NaN on base rows.
        points: (N, 3) measured points in the device frame [m].
        lines: (N,) 1-based line number of each row in its file (0 if made in memory).
        source: The file the rows came from, or ``"<memory>"``.
        comments: Comment lines of the file, without the leading ``#`` (and the one
            space after it), the version line left out.
    """

    joint_names: tuple[str, ...]
    kind: np.ndarray
    q: np.ndarray
    points: np.ndarray
    lines: np.ndarray
    source: str = "<memory>"
    comments: tuple[str, ...] = field(default=())

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def __len__(self) -> int:
        return len(self.kind)

    def sweep_rows(self, joint: int) -> np.ndarray:
        """Row indices of the sweep of chain joint ``joint`` (0-based)."""
        return np.flatnonzero(self.kind == joint)

    def base_rows(self) -> np.ndarray:
        """Row indices of the base-plane points."""
        return np.flatnonzero(self.kind == BASE)

    def pose_rows(self) -> np.ndarray:
        """Row indices of the pose (several joints moved) points."""
        return np.flatnonzero(self.kind == POSE)

    def subset(self, rows: np.ndarray) -> "Measurements":
        """The rows ``rows`` (indices or boolean mask) as a new value."""
        return Measurements(
            self.joint_names, self.kind[rows], self.q[rows], self.points[rows],
            self.lines[rows], self.source, self.comments,
        )

    def sweep_name(self, kind: int) -> str:
        """The ``sweep`` column text of a row kind."""
        if kind == BASE:
            return "base"
        if kind == POSE:
            return "pose"
        return self.joint_names[kind]


# --------------------------------------------------------------------------- writing


def _format_rows(meas: Measurements) -> list[str]:
    """One text line per row, numbers as ``repr(float)`` (shortest exact round trip)."""
    n = meas.n_joints
    names = [meas.sweep_name(k) for k in range(-2, n)]
    labels = [names[k + 2] for k in meas.kind.tolist()]
    values = np.concatenate([meas.q, meas.points], axis=1).tolist()
    row_fmt = "%s," + ",".join(["%r"] * (n + 3))
    base_fmt = "base," + "," * n + "%r,%r,%r"
    return [
        base_fmt % tuple(v[n:]) if label == "base" else row_fmt % (label, *v)
        for label, v in zip(labels, values)
    ]


def write_measurements(path: str | Path, meas: Measurements,
                       comments: tuple[str, ...] = ()) -> None:
    """Write ``meas`` as a measurement file, atomically (temporary file, then rename).

    Numbers are written with full precision (``repr(float)``), so reading the
    file back gives the same floats. The comments are ``meas.comments`` then
    ``comments``, each on one ``# `` line.

    Raises:
        ValueError: A comment holds a line break.
    """
    path = Path(path)
    all_comments = (*meas.comments, *comments)
    if any("\n" in c or "\r" in c for c in all_comments):
        raise ValueError("a comment holds a line break; write one comment per line")
    header = ",".join(["sweep", *meas.joint_names, "x", "y", "z"])
    text = [HEADER_LINE, *(f"# {c}" for c in all_comments), header, *_format_rows(meas)]
    with atomic_file(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write("\n".join(text) + "\n")


# --------------------------------------------------------------------------- reading


def read_measurements(
    path: str | Path,
    joint_names: Sequence[str],
    *,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    lock_tolerance: float = 1e-6,
    reach: float | None = None,
) -> Measurements:
    """Read and validate a measurement file (spec: pincal-measurements v1).

    Args:
        path: The file.
        joint_names: (n,) the robot's chain joints, base to tip; the header
            must be exactly ``sweep,<joint_names...>,x,y,z``.
        lower: (n,) joint lower limits [rad], or None.
        upper: (n,) joint upper limits [rad], or None.
        lock_tolerance: How far a locked joint may stray from its value at the
            sweep's first row [rad].
        reach: The robot's reach [m]; if given, a cloud wider than
            ``REACH_FACTOR`` reaches is refused as not metres.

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


def _read(path: str | Path, joint_names: Sequence[str]) -> Measurements:
    """Parse ``path`` into rows (syntax only: no unit or geometry checks)."""
    names = _check_joint_names(joint_names)
    data = _read_bytes(path)
    pre = _read_preamble(data, names, path)
    try:
        parsed = _parse_fast(data, pre.body_start, pre.header_line + 1, names)
    except _Fallback:
        parsed = _parse_blocks(data, pre.body_start, pre.header_line + 1, names, path)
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


def _read_bytes(path: str | Path) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise MeasurementFileError(path, None, f"cannot read the file: {e.strerror or e}") from e


class _Fallback(Exception):
    """The fast path cannot vouch for the file; the slow path decides."""


class _RowError(Exception):
    """A row breaks the spec; the argument is the reason."""


class _Preamble(NamedTuple):
    """What precedes the data rows."""

    comments: tuple[str, ...]  # comment lines before the header, version line left out
    header_line: int  # 1-based
    body_start: int  # byte offset of the line after the header


class _Parsed(NamedTuple):
    """The data rows of a file, in file order (see :class:`Measurements`)."""

    kind: np.ndarray  # (N,) int
    q: np.ndarray  # (N, n) [rad], NaN on base rows
    points: np.ndarray  # (N, 3) [m]
    lines: np.ndarray  # (N,) 1-based line numbers
    comments: tuple[str, ...]  # comment lines after the header


def _next_line(data: bytes, start: int, line: int, path: str | Path) -> tuple[int, str]:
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


def _comment_text(text: str) -> str:
    """A comment line without its ``#`` and the one space after it."""
    body = text[1:]
    return body[1:] if body.startswith(" ") else body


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


# --------------------------------------------------------------------------- fast path

#: Bytes scanned at a time, to stay in cache.
_CHUNK = 1 << 20


def _parse_fast(data: bytes, start: int, first_line: int, names: tuple[str, ...]) -> _Parsed:
    """The data rows of ``data[start:]``, vectorised; raise ``_Fallback`` at any doubt.

    ``start`` is the offset of a line start, and ``first_line`` that line's
    1-based number in the file.

    Line starts, labels, the emptiness of base rows' joint cells and the cell
    count are checked with numpy; the numbers are parsed by one call of a C
    parser (:func:`_numbers_loadtxt`, or :func:`_numbers_pyarrow` for big
    files when pyarrow is installed).
    """
    if data.find(b"\r", start) >= 0:
        data, start = _without_crlf(data, start)
    u = np.frombuffer(data, dtype=np.uint8)
    newlines, commas = _scan_body(u, start, ascii_known=data.isascii())
    starts, ends = _line_spans(newlines, start, u.size)
    if starts.size == 0 or (ends - starts).max() > MAX_LINE_CHARS:
        raise _Fallback
    blank = ends == starts
    comment = ~blank & (u[np.minimum(starts, u.size - 1)] == ord("#"))
    rows = np.flatnonzero(~blank & ~comment)  # body line index of each data row
    if rows.size == 0:
        raise _Fallback
    n = len(names)
    kind = _label_codes(data, starts[rows], names)
    base = kind == BASE
    _check_base_cells(u, starts[rows[base]], n)
    comment_spans = list(zip(starts[comment].tolist(), ends[comment].tolist()))
    commas -= sum(data.count(b",", s, e) for s, e in comment_spans)
    if commas != (n + 3) * rows.size:
        raise _Fallback  # with the parser's check that no row is short, every row has n + 4 cells
    lines_before = data.count(b"\n", 0, start)
    arrow = _pyarrow() if u.size - start >= _PYARROW_MIN_BYTES else None
    if arrow is None:
        values = _numbers_loadtxt(_row_lines(data, starts, ends, rows, base, lines_before, n), n)
    else:
        values = _numbers_pyarrow(arrow, data, start, comment_spans, n)
    # Base rows' joint cells were checked empty and so read NaN: every other value must be finite.
    n_nan = n * np.count_nonzero(base)
    finite = np.count_nonzero(np.isfinite(values))
    if values.shape != (rows.size, n + 3) or finite != values.size - n_nan:
        raise _Fallback
    comments = tuple(_comment_text(data[s:e].decode("ascii")) for s, e in comment_spans)
    return _Parsed(kind, values[:, :n], values[:, n:], rows + first_line, comments)


def _row_lines(data: bytes, starts: np.ndarray, ends: np.ndarray, rows: np.ndarray,
               base: np.ndarray, lines_before: int, n: int) -> Iterator[bytes]:
    """The data lines ``rows`` of ``data`` in file order, base lines with ``nan`` joint cells.

    Runs of sweep and pose lines come straight from a line iterator over
    ``data`` (C iterators end to end): Python steps once per run and per base
    line, not per line.
    """
    is_row = np.zeros(starts.size + 2, dtype=np.int8)
    is_row[rows[~base] + 1] = 1
    step = np.diff(is_row)
    run_first, run_end = np.flatnonzero(step == 1), np.flatnonzero(step == -1)
    events = sorted([(int(a), int(b) - int(a)) for a, b in zip(run_first, run_end)]
                    + [(int(r), 0) for r in rows[base]])
    lines = iter(io.BytesIO(data))
    parts, at = [], -lines_before  # body line index the iterator `lines` is at
    nan_cells = b"base" + b",nan" * n
    for first, count in events:
        if count:
            parts.append(itertools.islice(lines, first - at, first - at + count))
            at = first + count
        else:
            s, e = int(starts[first]), int(ends[first])
            parts.append((nan_cells + data[s + 4 + n:e + 1],))
    return itertools.chain.from_iterable(parts)


def _numbers_loadtxt(lines: Iterator[bytes], n: int) -> np.ndarray:
    """(R, n + 3) joint values and x, y, z of the data ``lines``, by numpy's C ``loadtxt``."""
    try:
        return np.loadtxt(lines, delimiter=",", comments=None, quotechar=None,
                          usecols=range(1, n + 4), dtype=np.float64, ndmin=2)
    except Exception as e:  # any refusal: the slow path says why
        raise _Fallback from e


#: Bodies at least this big go to pyarrow when it is installed [bytes]. It parses full-precision
#: numbers about 2.5x (1 thread) to 4x (2 threads) faster than loadtxt (benchmarks/parse_choice.py);
#: below this, loadtxt takes less time than importing pyarrow.
_PYARROW_MIN_BYTES = 8 << 20


@functools.lru_cache(maxsize=1)
def _pyarrow():
    """The ``pyarrow`` module with its ``csv`` reader loaded, or None if not installed."""
    try:
        import pyarrow
        import pyarrow.csv  # noqa: F401
    except ImportError:
        return None
    return pyarrow


def _numbers_pyarrow(pa, data: bytes, start: int, comment_spans: list[tuple[int, int]],
                     n: int) -> np.ndarray:
    """(R, n + 3) joint values (NaN where empty) and x, y, z of the data lines, by pyarrow.

    The lines from ``start`` on are read in place, less the comment lines; pyarrow
    skips the blank ones and refuses a row with a wrong number of cells.
    """
    if comment_spans:
        around = itertools.chain.from_iterable((s, e + 1) for s, e in comment_spans)
        cuts = [start, *around, len(data)]
        view = memoryview(data)
        buffer = pa.py_buffer(b"".join(view[a:b] for a, b in zip(cuts[::2], cuts[1::2])))
    else:
        buffer = pa.py_buffer(data).slice(start)
    columns = [f"c{k}" for k in range(n + 4)]
    try:
        table = pa.csv.read_csv(
            buffer,
            read_options=pa.csv.ReadOptions(column_names=columns, use_threads=True),
            parse_options=pa.csv.ParseOptions(delimiter=",", quote_char=False, double_quote=False,
                                              escape_char=False, newlines_in_values=False),
            convert_options=pa.csv.ConvertOptions(
                column_types={c: pa.float64() for c in columns[1:]}, include_columns=columns[1:],
                null_values=[""], strings_can_be_null=False, check_utf8=False),
        )
        values = np.empty((table.num_rows, n + 3))
        for k in range(n + 3):
            values[:, k] = table.column(k).to_numpy()
    except Exception as e:  # any refusal: the slow path says why
        raise _Fallback from e
    return values


def _without_crlf(data: bytes, start: int) -> tuple[bytes, int]:
    """``data`` with every ``\r\n`` made ``\n`` (line numbers unchanged), and ``start`` moved."""
    if data.count(b"\r", start) != data.count(b"\r\n", start):
        raise _Fallback
    return data.replace(b"\r\n", b"\n"), start - data.count(b"\r\n", 0, start)


def _scan_body(u: np.ndarray, start: int, ascii_known: bool) -> tuple[np.ndarray, int]:
    """(offsets of the ``\n`` from ``start`` on, number of commas there).

    ``_Fallback`` on a byte that is not ASCII or a control character other
    than ``\n`` (numpy's float parser strips some, such as ``\x1c``, as
    whitespace: the slow path refuses them).
    """
    newlines, commas = [], 0
    for i in range(start, u.size, _CHUNK):
        chunk = u[i:i + _CHUNK]
        if not ascii_known and chunk.max() >= 0x80:
            raise _Fallback
        found = np.flatnonzero(chunk < 0x20)
        if not (chunk[found] == ord("\n")).all():
            raise _Fallback
        newlines.append(found + i)
        commas += int(np.count_nonzero(chunk == ord(",")))
    return (np.concatenate(newlines) if newlines else np.zeros(0, dtype=np.intp)), commas


def _line_spans(newlines: np.ndarray, start: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(L,) start and end byte offsets of the lines from ``start`` on.

    A line's end is the offset of its ``\n`` (``size`` for a last line without
    one); a file ending in ``\n`` has no empty line after it.
    """
    starts = np.concatenate(([start], newlines + 1))
    ends = np.concatenate((newlines, [size]))
    if starts[-1] == size:
        starts, ends = starts[:-1], ends[:-1]
    return starts, ends


def _label_codes(data: bytes, starts: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(R,) row kind of the data lines beginning at ``starts``: which ``label,`` each begins with.

    Each line's first bytes are read as 64-bit words and compared with each
    label and its comma under a mask; labels with their comma are prefix-free,
    so at most one matches.
    """
    labels = [s.encode("utf-8") + b"," for s in ("base", "pose", *names)]
    codes = (BASE, POSE, *range(len(names)))
    width = -(-max(map(len, labels)) // 8) * 8
    words = _leading_words(data, starts, width)
    kind = np.full(starts.size, POSE - 1)
    for label, code in zip(labels, codes):
        value = np.frombuffer(label.ljust(width, b"\0"), dtype="<u8")
        mask = np.frombuffer((b"\xff" * len(label)).ljust(width, b"\0"), dtype="<u8")
        hit = np.ones(starts.size, dtype=bool)
        for w in range(-(-len(label) // 8)):
            hit &= (words[:, w] & mask[w]) == value[w]
        kind[hit] = code
    if (kind < POSE).any():
        raise _Fallback
    return kind


def _leading_words(data: bytes, starts: np.ndarray, width: int) -> np.ndarray:
    """(R, width // 8) little-endian 64-bit words of the ``width`` bytes from each of ``starts``
    (NUL past the end of the data)."""
    n_full = len(data) - width + 1
    if n_full <= 0:
        n_full, data = 1, data.ljust(width, b"\0")
    windows = np.ndarray((n_full,), dtype=f"S{width}", buffer=data, strides=(1,))
    out = windows[np.minimum(starts, n_full - 1)].view("<u8").reshape(-1, width // 8)
    for r in np.flatnonzero(starts >= n_full):
        s = int(starts[r])
        out[r] = np.frombuffer(data[s:s + width].ljust(width, b"\0"), dtype="<u8")
    return out


def _check_base_cells(u: np.ndarray, starts: np.ndarray, n: int) -> None:
    """Base lines must read ``base`` then ``n + 1`` commas then a non-comma (empty joint cells)."""
    if starts.size == 0:
        return
    grid = u[np.minimum(starts[:, None] + np.arange(4, 4 + n + 2), u.size - 1)]
    if not ((grid[:, :-1] == ord(",")).all() and (grid[:, -1] != ord(",")).all()):
        raise _Fallback


# --------------------------------------------------------------------------- slow path


#: Lines a block of the slow path holds.
_BLOCK_LINES = 8192


def _parse_blocks(data: bytes, start: int, first_line: int, names: tuple[str, ...],
                  path: str | Path) -> _Parsed:
    """The data rows of ``data[start:]`` block by block, in order; the first bad line raises.

    Each block of ``_BLOCK_LINES`` lines goes to the fast path, and to the
    line-by-line parser only if the fast path gives up on it: the first bad
    line is found at the cost of parsing one block slowly.
    """
    u = np.frombuffer(data, dtype=np.uint8)
    newlines = np.flatnonzero(u[start:] == ord("\n")) + start
    bounds = [start, *(newlines[_BLOCK_LINES - 1::_BLOCK_LINES] + 1).tolist()]
    if bounds[-1] < len(data):
        bounds.append(len(data))
    parts, line = [], first_line
    for a, b in zip(bounds[:-1], bounds[1:]):
        try:
            parts.append(_parse_fast(data[a:b], 0, line, names))
        except _Fallback:
            parts.append(_parse_slow(data, a, b, line, names, path))
        line += data.count(b"\n", a, b)
    if not parts:
        return _parse_slow(data, start, start, first_line, names, path)
    return _Parsed(
        np.concatenate([p.kind for p in parts]), np.concatenate([p.q for p in parts]),
        np.concatenate([p.points for p in parts]), np.concatenate([p.lines for p in parts]),
        tuple(itertools.chain.from_iterable(p.comments for p in parts)),
    )


def _parse_slow(data: bytes, start: int, stop: int, first_line: int, names: tuple[str, ...],
                path: str | Path) -> _Parsed:
    """The data rows of the lines in ``data[start:stop]``, one at a time; the first bad line
    raises with its cause (``first_line``: the 1-based number of the line at ``start``)."""
    lookup = {"base": BASE, "pose": POSE, **{name: i for i, name in enumerate(names)}}
    kinds, qs, points, lines, comments = [], [], [], [], []
    pos, line = start, first_line - 1
    while pos < stop:
        end, text = _next_line(data, pos, line + 1, path)
        line += 1
        pos = end + 1
        if text.startswith("#"):
            comments.append(_comment_text(text))
            continue
        if not text.strip():
            continue
        try:
            kind, q, p = _parse_row(text, names, lookup, truncated=end == len(data))
        except _RowError as e:
            raise MeasurementFileError(path, line, str(e)) from None
        kinds.append(kind)
        qs.append(q)
        points.append(p)
        lines.append(line)
    n = len(names)
    return _Parsed(
        np.array(kinds, dtype=np.int64), np.array(qs, dtype=np.float64).reshape(-1, n),
        np.array(points, dtype=np.float64).reshape(-1, 3), np.array(lines, dtype=np.int64),
        tuple(comments),
    )


def _parse_row(text: str, names: tuple[str, ...], lookup: dict[str, int],
               truncated: bool) -> tuple[int, list[float], list[float]]:
    """(kind, q (n,) [rad], point (3,) [m]) of one data line; ``_RowError`` if it is bad.

    ``truncated``: the line is the last and has no newline.
    """
    n = len(names)
    cells = text.split(",")
    try:
        if len(cells) != n + 4:
            raise _RowError(_cell_count_problem(text, len(cells), n, truncated))
        label = cells[0]
        if label not in lookup:
            if label == "sweep":
                raise _RowError("a second header line")
            raise _RowError("empty sweep cell" if not label.strip() else
                            f"joint {label!r} is not in the chain: {', '.join(names)}")
        kind = lookup[label]
        if kind == BASE:
            for name, cell in zip(names, cells[1:n + 1]):
                if cell:
                    raise _RowError(f"base row with a value in joint column {name!r} ({cell!r}): "
                                    "joint cells must be empty on base rows")
            q = [math.nan] * n
        else:
            q = [_number(cell, name, label) for name, cell in zip(names, cells[1:n + 1])]
        p = [_number(cell, axis, label) for axis, cell in zip("xyz", cells[n + 1:])]
    except _RowError as e:
        if truncated and len(cells) == n + 4:
            raise _RowError(f"{e}; the last line has no newline: is the file truncated?") from None
        raise
    return kind, q, p


def _cell_count_problem(text: str, count: int, n: int, truncated: bool) -> str:
    """Why a line with ``count`` cells (not ``n + 4``) is refused."""
    what = f"{count} cell{'s' * (count != 1)}, expected {n + 4} (sweep, {n} joints, x, y, z)"
    if ";" in text:
        return (f"{what}: cells are separated by ';': this looks like an export in a comma-decimal "
                "locale ('0,5' for 0.5); pincal files use ',' between cells and '.' for decimals")
    if truncated and count < n + 4:
        return f"truncated line: {what}, and no newline at the end of the file"
    if count > n + 4 and _COMMA_DECIMAL.search(text) and "." not in text:
        return (f"{what}: the values look like comma decimals ('0,5' for 0.5); "
                "pincal files use '.' for decimals")
    return f"wrong number of cells: {what}"


def _number(cell: str, column: str, label: str) -> float:
    """The finite float in ``cell`` of ``column``; ``_RowError`` naming the column if none."""
    if _NUMBER.fullmatch(cell):
        value = float(cell)
        if math.isfinite(value):
            return value
        raise _RowError(f"non-finite value {cell!r} in column {column!r} (overflows a float)")
    if _NON_FINITE.fullmatch(cell):
        raise _RowError(f"non-finite value {cell!r} in column {column!r}")
    if not cell.strip():
        _refuse_empty(column, label)
    raise _RowError(f"non-numeric value {cell!r} in column {column!r}")


def _refuse_empty(column: str, label: str) -> NoReturn:
    if column in ("x", "y", "z"):
        raise _RowError(f"empty cell in column {column!r}: every row needs x, y, z")
    kind = "pose" if label == "pose" else "sweep"
    raise _RowError(f"empty cell in joint column {column!r}: a {kind} row needs every joint value")


# --------------------------------------------------------------------------- checks


class _Group(NamedTuple):
    """The rows of one kind and their per-column extremes (NaN on base rows' joints)."""

    kind: int
    rows: slice | np.ndarray  # into the Measurements arrays, in file order
    first: int  # index of the group's first row
    q_min: np.ndarray  # (n,) [rad]
    q_max: np.ndarray  # (n,) [rad]
    p_min: np.ndarray  # (3,) [m]
    p_max: np.ndarray  # (3,) [m]


def _groups(meas: Measurements) -> dict[int, _Group]:
    """The rows of each kind present, with column extremes, by kind.

    Rows of one kind that are adjacent in the file are taken as slices (no
    copy); otherwise as sorted index arrays. Extremes are per column (a
    strided 1-d reduction is faster than an axis-0 one over few columns).
    """
    kind = np.asarray(meas.kind)
    out: dict[int, _Group] = {}
    if kind.size == 0:
        return out
    cuts = np.flatnonzero(kind[1:] != kind[:-1]) + 1
    heads = kind[np.concatenate(([0], cuts))]
    if np.unique(heads).size == heads.size:
        bounds = np.concatenate(([0], cuts, [kind.size])).tolist()
        spans = {int(k): slice(a, b) for k, a, b in zip(heads.tolist(), bounds[:-1], bounds[1:])}
    else:
        order = np.argsort(kind.astype(np.int16 if kind.max() < 2**15 else np.int64), kind="stable")
        sorted_kind = kind[order]
        values = np.unique(heads)
        lo = np.searchsorted(sorted_kind, values, "left")
        hi = np.searchsorted(sorted_kind, values, "right")
        spans = {int(k): order[a:b] for k, a, b in zip(values.tolist(), lo, hi)}
    for k, rows in spans.items():
        q, p = meas.q[rows], meas.points[rows]
        nan = np.full(meas.n_joints, np.nan)
        q_min = nan if k == BASE else np.array([q[:, c].min() for c in range(q.shape[1])])
        q_max = nan if k == BASE else np.array([q[:, c].max() for c in range(q.shape[1])])
        p_min = np.array([p[:, c].min() for c in range(3)])
        p_max = np.array([p[:, c].max() for c in range(3)])
        first = rows.start if isinstance(rows, slice) else int(rows[0])
        out[k] = _Group(k, rows, first, q_min, q_max, p_min, p_max)
    return out


def _row_indices(rows: slice | np.ndarray) -> np.ndarray:
    return np.arange(rows.start, rows.stop) if isinstance(rows, slice) else rows


def _line(meas: Measurements, row: int) -> int | None:
    """The file line of ``row``, or None for rows made in memory."""
    line = int(meas.lines[row])
    return line if line > 0 else None


def check_units(meas: Measurements, *, lower: np.ndarray | None = None,
                upper: np.ndarray | None = None, reach: float | None = None) -> None:
    """Refuse joint values that look like degrees and points that look like millimetres.

    A joint value beyond ``[lower, upper]`` by more than ``LIMIT_SLACK`` is
    refused; where no limit is given (None or NaN), beyond ``[-2π, 2π]``. The
    point cloud (its bounding-box diagonal) may span at most
    ``MAX_CLOUD_SPAN`` m, or ``REACH_FACTOR * reach`` if ``reach`` [m] is given.

    Args:
        meas: The rows.
        lower: (n,) joint lower limits [rad], or None.
        upper: (n,) joint upper limits [rad], or None.
        reach: The robot's reach [m], or None.

    Raises:
        MeasurementUnitsError: Naming the first row at fault.
        ValueError: ``lower``, ``upper`` or ``reach`` are not usable.
    """
    _check_units(meas, _groups(meas), lower, upper, reach)


def _check_units(meas: Measurements, groups: dict[int, _Group], lower: np.ndarray | None,
                 upper: np.ndarray | None, reach: float | None) -> None:
    lo = _limit(lower, meas.n_joints, -2 * np.pi, "lower")
    hi = _limit(upper, meas.n_joints, 2 * np.pi, "upper")
    _check_reach(reach)
    _check_degrees(meas, groups, lo, hi)
    _check_metres(meas, groups, reach)


def _check_reach(reach: float | None) -> None:
    if reach is not None and not (np.isfinite(reach) and reach > 0):
        raise ValueError(f"reach must be a positive length [m], got {reach!r}")


def _check_lock_tolerance(lock_tolerance: float) -> None:
    if not (np.isfinite(lock_tolerance) and lock_tolerance >= 0):
        raise ValueError(
            f"lock_tolerance must be a non-negative angle [rad], got {lock_tolerance!r}")


def _limit(limit: np.ndarray | None, n: int, default: float, what: str) -> np.ndarray:
    """(n,) limits [rad], ``default`` where none is given (None or NaN)."""
    if limit is None:
        return np.full(n, default)
    out = np.asarray(limit, dtype=float)
    if out.shape != (n,):
        raise ValueError(f"{what} has shape {out.shape}, expected ({n},)")
    return np.where(np.isnan(out), default, out)


def _check_degrees(meas: Measurements, groups: dict[int, _Group], lo: np.ndarray,
                   hi: np.ndarray) -> None:
    """Refuse the first row with a joint value beyond its limits (group extremes tell whether)."""
    if all((g.q_min >= lo - LIMIT_SLACK).all() and (g.q_max <= hi + LIMIT_SLACK).all()
           for g in groups.values() if g.kind != BASE):
        return
    out = (meas.q < lo - LIMIT_SLACK) | (meas.q > hi + LIMIT_SLACK)
    rows = np.flatnonzero(out.any(axis=1))
    if rows.size == 0:
        return  # the extremes were NaN (rows made in memory): not a question of units
    row = int(rows[0])
    j = int(np.flatnonzero(out[row])[0])
    value = float(meas.q[row, j])
    if lo[j] - LIMIT_SLACK <= np.radians(value) <= hi[j] + LIMIT_SLACK:
        guess = (f"the joint values look like degrees "
                 f"({value:.6g} deg = {np.radians(value):.6g} rad)")
    elif abs(value) > 2 * np.pi + LIMIT_SLACK:
        guess = "the joint values look like degrees"
    else:
        guess = "are the joint values degrees, or the limits wrong?"
    raise MeasurementUnitsError(
        meas.source, _line(meas, row),
        f"joint {meas.joint_names[j]!r} = {value:.6g} is beyond its limits "
        f"[{lo[j]:.4g}, {hi[j]:.4g}] rad by more than {LIMIT_SLACK:g} rad: {guess}; "
        "the file holds radians",
    )


def _check_metres(meas: Measurements, groups: dict[int, _Group], reach: float | None) -> None:
    """Refuse a point cloud far wider than a robot: the farthest point from its centre is named."""
    if not groups:
        return
    limit = MAX_CLOUD_SPAN if reach is None else REACH_FACTOR * float(reach)
    lo = np.min([g.p_min for g in groups.values()], axis=0)
    hi = np.max([g.p_max for g in groups.values()], axis=0)
    span = float(np.linalg.norm(hi - lo))
    if span <= limit:
        return
    row = int(np.argmax(np.linalg.norm(meas.points - (lo + hi) / 2, axis=1)))
    basis = "a robot-sized cloud" if reach is None else f"{REACH_FACTOR:g} x the reach {reach:g} m"
    raise MeasurementUnitsError(
        meas.source, _line(meas, row),
        f"the points span {span:.6g} m, more than {limit:g} m ({basis}): they look like "
        "millimetres (or another unit); the file holds metres",
    )


def check_degenerate(meas: Measurements, *, lock_tolerance: float = 1e-6) -> None:
    """Refuse sweeps and base sets that cannot define an axis or a plane.

    Every chain joint needs a sweep of at least ``MIN_POINTS`` points whose
    other joints stay within ``lock_tolerance`` [rad] of their values at the
    sweep's first row, and whose swept joint takes at least 3 values more than
    ``lock_tolerance`` apart; the points of a sweep must be neither coincident
    (spanning less than ``MIN_SPAN`` m) nor collinear (second singular value
    of the centred points below ``MIN_SINGULAR_RATIO`` of the first). The base
    set needs at least ``MIN_POINTS`` points, neither coincident nor collinear.
    Pose rows are not checked.

    Raises:
        MeasurementFileError: Naming the joint and a line of the sweep at fault
            (``line`` None for a missing sweep, or for rows made in memory).
    """
    _check_degenerate(meas, _groups(meas), lock_tolerance)


def _check_degenerate(meas: Measurements, groups: dict[int, _Group], lock_tolerance: float) -> None:
    _check_lock_tolerance(lock_tolerance)
    for j, name in enumerate(meas.joint_names):
        if j not in groups:
            raise MeasurementFileError(
                meas.source, None, f"joint {name!r} has no sweep: every chain joint needs one"
            )
    for j in range(meas.n_joints):
        _check_sweep(meas, groups[j], lock_tolerance)
    base = groups.get(BASE)
    n_base = 0 if base is None else _row_indices(base.rows).size
    if n_base < MIN_POINTS:
        raise MeasurementFileError(
            meas.source, None if base is None else _line(meas, base.first),
            f"too few base points: {n_base}; at least {MIN_POINTS} non-collinear base points "
            "are needed",
        )
    _check_spread(meas, base, "the base points")


def _check_sweep(meas: Measurements, group: _Group, lock_tolerance: float) -> None:
    j = group.kind
    what = f"sweep {meas.joint_names[j]!r}"
    rows = _row_indices(group.rows)
    if rows.size < MIN_POINTS:
        lines = ", ".join(str(_line(meas, r)) for r in rows)
        raise MeasurementFileError(
            meas.source, _line(meas, group.first),
            f"{what} has {rows.size} point{'s' * (rows.size != 1)} (lines {lines}); "
            f"at least {MIN_POINTS} are needed",
        )
    q0 = meas.q[group.first]
    strays = np.maximum(group.q_max - q0, q0 - group.q_min) > lock_tolerance
    strays[j] = False
    if strays.any():
        q = meas.q[group.rows]
        moved = np.abs(q - q0) > lock_tolerance
        moved[:, j] = False
        r = int(np.flatnonzero(moved.any(axis=1))[0])
        k = int(np.flatnonzero(moved[r])[0])
        raise MeasurementFileError(
            meas.source, _line(meas, int(rows[r])),
            f"in {what}, locked joint {meas.joint_names[k]!r} changes from {float(q0[k])!r} "
            f"(line {_line(meas, group.first)}) to {float(q[r, k])!r}, by more than the lock "
            f"tolerance {lock_tolerance:g} rad",
        )
    swept = meas.q[group.rows, j]
    lo, hi = group.q_min[j], group.q_max[j]
    if not np.any((swept > lo + lock_tolerance) & (swept < hi - lock_tolerance)):
        distinct = 1 + int(hi - lo > lock_tolerance)
        raise MeasurementFileError(
            meas.source, _line(meas, group.first),
            f"in {what}, the swept joint takes {distinct} distinct value{'s' * (distinct != 1)} "
            f"(from {float(lo)!r} to {float(hi)!r} rad); at least 3, more than the lock tolerance "
            f"{lock_tolerance:g} rad apart, are needed to define a circle",
        )
    _check_spread(meas, group, f"the points of {what}")


def _check_spread(meas: Measurements, group: _Group, what: str) -> None:
    """Refuse the group's points if they are coincident or collinear."""
    span = float(np.linalg.norm(group.p_max - group.p_min))
    if span < MIN_SPAN:
        raise MeasurementFileError(
            meas.source, _line(meas, group.first),
            f"coincident points: {what} span {span:.3g} m (less than {MIN_SPAN:g} m)",
        )
    # Singular values of the centred points from their 3 x 3 scatter (cheap for many points).
    # Centring on the box centre keeps the rounding of the scatter near 1e-16 of its largest
    # eigenvalue, so 1e-12 (the ratio 1e-6 squared) is well resolved.
    centred = meas.points[group.rows] - (group.p_min + group.p_max) / 2
    centred -= centred.mean(axis=0)
    s = np.sqrt(np.clip(np.linalg.eigvalsh(centred.T @ centred)[::-1], 0.0, None))
    ratio = float(s[1] / s[0])
    if ratio < MIN_SINGULAR_RATIO:
        raise MeasurementFileError(
            meas.source, _line(meas, group.first),
            f"collinear points: {what} lie on a line (second/first singular value "
            f"{ratio:.3g} < {MIN_SINGULAR_RATIO:g})",
        )
