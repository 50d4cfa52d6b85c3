"""The fast parser: a well-formed file read in a few vectorised passes; gives up (``Fallback``) at any doubt."""

from __future__ import annotations

import functools
import io
import itertools
from collections.abc import Iterator

import numpy as np

from ..util.parallel import Background
from .syntax import MAX_LINE_CHARS, Fallback, Parsed, comment_text
from .value import BASE, POSE

# --------------------------------------------------------------------------- fast path

#: Bytes scanned at a time, to stay in cache.
_CHUNK = 1 << 20


def parse_fast(data: bytes, start: int, first_line: int, names: tuple[str, ...]) -> Parsed:
    """The data rows of ``data[start:]``, vectorised; raise ``Fallback`` at any doubt.

    ``start`` is the offset of a line start, and ``first_line`` that line's
    1-based number in the file.

    Line starts, labels, the emptiness of base rows' joint cells and the cell
    count are checked with numpy; the numbers are parsed by one call of a C
    parser (:func:`_numbers_loadtxt`, or :func:`_numbers_pyarrow` for big
    files when pyarrow is installed).
    """
    if data.find(b"\r", start) >= 0:
        data, start = without_crlf(data, start)
    u = np.frombuffer(data, dtype=np.uint8)
    arrow = pyarrow_module() if u.size - start >= PYARROW_MIN_BYTES else None
    n = len(names)
    # pyarrow parses the body (as if it had no comment lines) while numpy checks it.
    early = None if arrow is None else Background(_numbers_pyarrow, arrow, data, start, [], n)
    try:
        return _parse_checked(data, u, start, first_line, names, arrow, early)
    finally:
        if early is not None:
            early.join()


def _parse_checked(data: bytes, u: np.ndarray, start: int, first_line: int, names: tuple[str, ...],
                   arrow, early: Background | None) -> Parsed:
    """``parse_fast`` once the parser is chosen: ``early``, pyarrow's numbers of the whole body,
    is used if the body has no comment line."""
    # pyarrow refuses a row of the wrong cell count itself: the commas are counted for loadtxt only.
    starts, ends, comment, rows, commas = body_lines(data, u, start, count_commas=arrow is None)
    n = len(names)
    kind = label_codes(data, starts[rows], names)
    base = kind == BASE
    _check_base_cells(u, starts[rows[base]], n)
    comment_spans = list(zip(starts[comment].tolist(), ends[comment].tolist()))
    if arrow is None:
        commas -= sum(data.count(b",", s, e) for s, e in comment_spans)
        if commas != (n + 3) * rows.size:
            raise Fallback  # with the parser's check that no row is short, every row has n + 4 cells
    lines_before = data.count(b"\n", 0, start)
    if arrow is None:
        values = _numbers_loadtxt(_row_lines(data, starts, ends, rows, base, lines_before, n), n)
    elif early is not None and not comment_spans:
        values = early.result()
    else:
        values = _numbers_pyarrow(arrow, data, start, comment_spans, n)
    # Base rows' joint cells were checked empty and so read NaN: every other value must be finite.
    n_nan = n * np.count_nonzero(base)
    finite = np.count_nonzero(np.isfinite(values))
    if values.shape != (rows.size, n + 3) or finite != values.size - n_nan:
        raise Fallback
    comments = tuple(comment_text(data[s:e].decode("ascii")) for s, e in comment_spans)
    return Parsed(kind, values[:, :n], values[:, n:], rows + first_line, comments)


def body_lines(data: bytes, u: np.ndarray, start: int, count_commas: bool):
    """The lines of the body ``data[start:]`` (``u`` its bytes as uint8): (starts (L,), ends (L,),
    comment (L,) bool, rows (R,) the data lines' indices, commas counted or 0); ``Fallback``
    if a line is too long or no line holds data."""
    newlines, commas = _scan_body(u, start, ascii_known=data.isascii(), count_commas=count_commas)
    starts, ends = _line_spans(newlines, start, u.size)
    if starts.size == 0 or (ends - starts).max() > MAX_LINE_CHARS:
        raise Fallback
    blank = ends == starts
    comment = ~blank & (u[np.minimum(starts, u.size - 1)] == ord("#"))
    rows = np.flatnonzero(~blank & ~comment)  # body line index of each data row
    if rows.size == 0:
        raise Fallback
    return starts, ends, comment, rows, commas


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
        raise Fallback from e


#: Bodies at least this big go to pyarrow when it is installed [bytes]. It parses full-precision
#: numbers about 2.5x (1 thread) to 4x (2 threads) faster than loadtxt (benchmarks/parse_choice.py);
#: below this, loadtxt takes less time than importing pyarrow.
PYARROW_MIN_BYTES = 8 << 20


@functools.lru_cache(maxsize=1)
def pyarrow_module():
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
    return float_columns(pa, buffer, n + 4, 1)


def float_columns(pa, buffer, cells: int, skip: int) -> np.ndarray:
    """(R, cells - skip) the numbers of a comma-separated ``buffer`` of ``cells`` cells a row, the
    first ``skip`` left out, by pyarrow's CSV reader (NaN where empty); ``Fallback`` on any refusal."""
    columns = [f"c{k}" for k in range(cells)]
    numeric = columns[skip:]
    try:
        table = pa.csv.read_csv(
            buffer,
            read_options=pa.csv.ReadOptions(column_names=columns, use_threads=True),
            parse_options=pa.csv.ParseOptions(delimiter=",", quote_char=False, double_quote=False,
                                              escape_char=False, newlines_in_values=False),
            convert_options=pa.csv.ConvertOptions(
                column_types={c: pa.float64() for c in numeric}, include_columns=numeric,
                null_values=[""], strings_can_be_null=False, check_utf8=False),
        )
        values = np.empty((table.num_rows, len(numeric)))
        for k in range(len(numeric)):
            values[:, k] = table.column(k).to_numpy()
    except Exception as e:  # any refusal: the slow path says why
        raise Fallback from e
    return values


def without_crlf(data: bytes, start: int) -> tuple[bytes, int]:
    """``data`` with every ``\r\n`` made ``\n`` (line numbers unchanged), and ``start`` moved."""
    if data.count(b"\r", start) != data.count(b"\r\n", start):
        raise Fallback
    return data.replace(b"\r\n", b"\n"), start - data.count(b"\r\n", 0, start)


def _scan_body(u: np.ndarray, start: int, ascii_known: bool, count_commas: bool = True) -> tuple[np.ndarray, int]:
    """(offsets of the ``\n`` from ``start`` on, number of commas there (0 unless ``count_commas``)).

    ``Fallback`` on a byte that is not ASCII or a control character other
    than ``\n`` (numpy's float parser strips some, such as ``\x1c``, as
    whitespace: the slow path refuses them).
    """
    newlines, commas = [], 0
    for i in range(start, u.size, _CHUNK):
        chunk = u[i:i + _CHUNK]
        if not ascii_known and chunk.max() >= 0x80:
            raise Fallback
        found = np.flatnonzero(chunk < 0x20)
        if not (chunk[found] == ord("\n")).all():
            raise Fallback
        newlines.append(found + i)
        if count_commas:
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


def label_codes(data: bytes, starts: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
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
        raise Fallback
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
        raise Fallback


