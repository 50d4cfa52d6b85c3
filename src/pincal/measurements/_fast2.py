"""The vectorised parser of version 2 files (target column, empty swept cells); gives up
(``Fallback``) at any doubt, as the version 1 fast path does.

Simpler than the version 1 path (which stays as it is): the data lines are
joined without the comment lines, empty cells become ``nan`` by two byte
replacements, and one C parser reads the numbers (pyarrow's CSV reader if
installed, else numpy's ``loadtxt``). The number of NaN read must be the
number of empty cells counted in the bytes (so a literal ``nan`` makes it
give up), and NaN may stand only where the spec allows an empty cell. A sigma
column is read in metres: in a file in mm, each line gets ``e-3`` after its last
cell before the parse (``syntax.with_sigma_exponent``); every sigma must be
positive and finite.
"""

from __future__ import annotations

import io
import itertools

import numpy as np

from ..util.parallel import Background
from . import _fast
from ._fast import body_lines, float_columns, label_codes, without_crlf
from .syntax import Fallback, Layout, Parsed, body_end, comment_text, with_sigma_exponent
from .value import BASE, POSE

#: Longest target name the vectorised path reads (longer ones go to the slow path) [bytes].
_TARGET_WIDTH = 32
_TARGET_BYTES = np.zeros(256, dtype=bool)
_TARGET_BYTES[np.frombuffer(b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-",
                            dtype=np.uint8)] = True


def parse_fast_v2(data: bytes, start: int, first_line: int, layout: Layout) -> Parsed:
    """The data rows of ``data[start:]`` of a version 2 file; raise ``Fallback`` at any doubt."""
    if data.find(b"\r", start) >= 0:
        data, start = without_crlf(data, start)
    u = np.frombuffer(data, dtype=np.uint8)
    # pyarrow (for a body this big) refuses a row of the wrong cell count itself: the commas are
    # counted for loadtxt only.
    may_arrow = _fast.pyarrow_module() if u.size - start >= _fast.PYARROW_MIN_BYTES else None
    # pyarrow parses the body (as if it had no comment lines) while numpy checks it (not when the
    # sigma cells need their exponent first).
    early = None
    if may_arrow is not None and not layout.shifts_sigma:
        early = Background(_numbers_pyarrow, may_arrow, memoryview(data)[start:], layout)
    try:
        return _parse_checked(data, u, start, first_line, layout, may_arrow, early)
    finally:
        if early is not None:
            early.join()


def _parse_checked(data: bytes, u: np.ndarray, start: int, first_line: int, layout: Layout, may_arrow,
                   early: Background | None) -> Parsed:
    """``parse_fast_v2`` once the parser may be pyarrow: ``early``, pyarrow's numbers of the whole
    body, is used if the body has no comment line."""
    names, n, t = layout.names, len(layout.names), int(layout.target)
    starts, ends, comment, rows, commas = body_lines(data, u, start, count_commas=may_arrow is None)
    kind = label_codes(data, starts[rows], names)
    comment_spans = list(zip(starts[comment].tolist(), ends[comment].tolist()))
    if may_arrow is None:
        commas -= sum(data.count(b",", s, e) for s, e in comment_spans)
        if commas != (layout.n_cells - 1) * rows.size:
            raise Fallback
    targets = _targets(u, starts[rows], kind, names) if t else None
    body = _without_comments(data, start, comment_spans)
    b = np.frombuffer(body, dtype=np.uint8)
    empty = int(np.count_nonzero((b[:-1] == ord(",")) & (b[1:] == ord(","))))
    empty -= int(np.count_nonzero(kind == BASE)) * t  # base rows' empty target cells
    arrow = may_arrow if len(body) >= _fast.PYARROW_MIN_BYTES else None
    if arrow is None and may_arrow is not None and body.count(b",") != (layout.n_cells - 1) * rows.size:
        raise Fallback  # the comment lines made the body small: loadtxt's count, not done by the scan
    if layout.shifts_sigma:
        body = bytes(with_sigma_exponent(body, 0, body_end(body, 0), layout.sigma_exponent))
    if arrow is None:
        values = _numbers_loadtxt(body, layout)
    elif early is not None and not comment_spans:
        values = early.result()
    else:
        values = _numbers_pyarrow(arrow, body, layout)
    nan = np.isnan(values)
    if (values.shape != (rows.size, n + 3 + layout.sigma) or np.count_nonzero(nan) != empty
            or np.count_nonzero(np.isfinite(values)) != values.size - empty):
        raise Fallback
    _check_empty_cells(nan, kind, n)
    sigma = None
    if layout.sigma:
        sigma = np.ascontiguousarray(values[:, n + 3])
        if not (sigma > 0).all():
            raise Fallback
    comments = tuple(comment_text(data[a:e].decode("ascii")) for a, e in comment_spans)
    return Parsed(kind, values[:, :n], values[:, n:n + 3], rows + first_line, comments, targets, sigma)


def _without_comments(data: bytes, start: int, comment_spans: list[tuple[int, int]]) -> bytes:
    """``data[start:]`` less its comment lines."""
    if not comment_spans:
        return data[start:]
    around = itertools.chain.from_iterable((s, e + 1) for s, e in comment_spans)
    cuts = [start, *around, len(data)]
    view = memoryview(data)
    return b"".join(view[a:b] for a, b in zip(cuts[::2], cuts[1::2]))


def _targets(u: np.ndarray, starts: np.ndarray, kind: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(R,) target name of each row as bytes (``b''`` on base rows); ``Fallback`` on an empty,
    malformed or long name, or a name on a base row."""
    label_len = np.array([len(s.encode()) + 1 for s in ("pose", "base", *names)])
    at = starts + label_len[kind - POSE]
    grid = u[np.minimum(at[:, None] + np.arange(_TARGET_WIDTH + 1), u.size - 1)].copy()
    comma = grid == ord(",")
    if not comma.any(axis=1).all():
        raise Fallback
    length = comma.argmax(axis=1)
    inside = np.arange(_TARGET_WIDTH + 1) < length[:, None]
    if not _TARGET_BYTES[grid[inside]].all() or ((length == 0) != (kind == BASE)).any():
        raise Fallback
    grid[~inside] = 0
    return np.ascontiguousarray(grid[:, :_TARGET_WIDTH]).view(f"S{_TARGET_WIDTH}").ravel()


def _numbers_loadtxt(body: bytes, layout: Layout) -> np.ndarray:
    """(R, n + 3 [+ 1]) joint values (NaN where empty), x, y, z [and sigma] of the data lines ``body``."""
    filled = body.replace(b",,", b",nan,").replace(b",,", b",nan,")
    t = int(layout.target)
    try:
        return np.loadtxt(io.BytesIO(filled), delimiter=",", comments=None, quotechar=None,
                          usecols=range(1 + t, layout.n_cells), dtype=np.float64, ndmin=2)
    except Exception as e:  # any refusal: the slow path says why
        raise Fallback from e


def _numbers_pyarrow(pa, body: bytes, layout: Layout) -> np.ndarray:
    """(R, n + 3 [+ 1]) joint values (NaN where empty), x, y, z [and sigma] of the data lines
    ``body``, by pyarrow."""
    return float_columns(pa, pa.py_buffer(body), layout.n_cells, 1 + int(layout.target))


def _check_empty_cells(nan: np.ndarray, kind: np.ndarray, n: int) -> None:
    """Empty cells only where version 2 allows them: every joint cell of a base row, the swept
    joint's cell of a sweep row (never x, y, z or sigma); ``Fallback`` otherwise."""
    allowed = np.zeros_like(nan)
    base = kind == BASE
    allowed[base, :n] = True
    sweep = np.flatnonzero(kind >= 0)
    allowed[sweep, kind[sweep]] = True
    if (nan & ~allowed).any() or not nan[base, :n].all():
        raise Fallback
