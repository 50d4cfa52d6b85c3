"""The Arrow-first parser of big files: pyarrow's CSV reader parses every column (labels and
targets dictionary-encoded, never Python strings), then a few vectorised checks of the parsed
columns; gives up (``Fallback``) at any doubt, as the byte-scanning fast paths do.

What lets the parsed table stand for the file line for line: no lone ``\\r``
(pyarrow would split a line there), and every other odd line is refused by
pyarrow or by the checks. A blank or comment line in the body is a row whose
label is ``''`` or starts with ``#`` (a label no chain has) or with the wrong
cell count, so row ``i`` is line ``first_line + i``. No line is too long for the
spec: ``syntax.read_bytes`` refused the file at the first one. pyarrow's
float parser refuses control characters and non-ASCII bytes, accepts the
spaces and tabs the slow path strips, and reads an empty cell as null: the
nulls must be exactly the empty cells the spec allows, and every value not
null finite (a literal ``nan`` or ``inf`` makes it give up). A sigma column must
be positive; in a file in mm its cells are read with ``e-3`` appended
(``syntax.with_sigma_exponent``: one copy of the body), CRLF files then left to
the byte-scanning path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..util.parallel import Background, map_blocks
from .syntax import TARGET_NAME, Fallback, Layout, Parsed, body_end, with_sigma_exponent
from .value import BASE, POSE


class Targets(NamedTuple):
    """The target column of a file, already indexed."""

    codes: np.ndarray  # (N,) int64 index into ``names``, -1 on base rows
    names: tuple[str, ...]  # in order of first appearance


def parse_arrow(pa, data: bytes, start: int, first_line: int, layout: Layout) -> Parsed:
    """The data rows of ``data[start:]`` by pyarrow (``pa``, its ``csv`` module loaded); raise
    ``Fallback`` at any doubt. ``first_line``: the 1-based number of the line at ``start``."""
    stop = body_end(data, start)
    if stop <= start:
        raise Fallback
    if layout.shifts_sigma:
        if data.find(b"\r", start) >= 0:
            raise Fallback
        buffer = pa.py_buffer(with_sigma_exponent(data, start, stop, layout.sigma_exponent))
    else:
        buffer = pa.py_buffer(data).slice(start, stop - start)
    breaks = Background(_check_line_breaks, data, start, stop)  # while pyarrow parses
    try:
        table = _read_table(pa, buffer, layout)
    finally:
        breaks.join()
    breaks.result()
    names, n, t = layout.names, len(layout.names), int(layout.target)
    kind = _codes(table.column(0), {"base": BASE, "pose": POSE, **{s: i for i, s in enumerate(names)}})
    targets = _targets(table.column(1), kind) if t else None
    q, points, sigma, nulls, nan = _floats(table, 1 + t, n, int(layout.sigma))
    _check_nulls(q, nulls, nan, kind, layout.version)
    lines = np.arange(first_line, first_line + len(kind), dtype=np.int64)
    return Parsed(kind, q, points, lines, (), targets, sigma)


def _check_line_breaks(data: bytes, start: int, stop: int) -> None:
    """``Fallback`` on a lone ``\\r`` (pyarrow would end a line there, the spec does not)."""
    if data.find(b"\r", start, stop) >= 0 and data.count(b"\r", start, stop) != data.count(b"\r\n", start, stop):
        raise Fallback


def _read_table(pa, buffer, layout: Layout):
    """The body (a pyarrow buffer) as a pyarrow Table: the label (and target) dictionary-encoded,
    the rest float64 (null where empty); ``Fallback`` on any refusal (a wrong cell count, a cell
    not a number)."""
    columns = [f"c{k}" for k in range(layout.n_cells)]
    words = 1 + int(layout.target)
    types = {c: (pa.dictionary(pa.int32(), pa.binary()) if k < words else pa.float64())
             for k, c in enumerate(columns)}
    try:
        return pa.csv.read_csv(
            buffer,
            read_options=pa.csv.ReadOptions(column_names=columns, use_threads=True),
            parse_options=pa.csv.ParseOptions(delimiter=",", quote_char=False, double_quote=False,
                                              escape_char=False, newlines_in_values=False,
                                              ignore_empty_lines=False),
            convert_options=pa.csv.ConvertOptions(column_types=types, null_values=[""],
                                                  strings_can_be_null=False, check_utf8=False),
        )
    except Exception as e:  # any refusal: the byte-scanning path, then the slow one, say why
        raise Fallback from e


def _dictionary_chunks(column):
    """Per chunk of a dictionary-encoded column: (its row offset, its words (bytes), their
    (M,) indices, which words it uses: a dictionary may hold more)."""
    at = 0
    for chunk in column.chunks:
        words = chunk.dictionary.to_pylist()
        indices = chunk.indices.to_numpy()
        yield at, words, indices, np.bincount(indices, minlength=len(words)) > 0
        at += len(chunk)


def _codes(column, lookup: dict[str, int]) -> np.ndarray:
    """(N,) ``lookup`` of each cell of a dictionary-encoded column; ``Fallback`` on a word not in it."""
    known = {k.encode("utf-8"): v for k, v in lookup.items()}
    out = np.empty(len(column), dtype=np.int64)
    for at, words, indices, present in _dictionary_chunks(column):
        if any(present[k] and w not in known for k, w in enumerate(words)):
            raise Fallback
        table = np.array([known.get(w, POSE - 1) for w in words], dtype=np.int64)
        out[at:at + len(indices)] = table[indices]
    return out


def _targets(column, kind: np.ndarray) -> Targets:
    """The target column indexed by name in order of first appearance; ``Fallback`` on a
    malformed name, a missing one, or one on a base row."""
    order: dict[bytes, int] = {b"": -1}
    codes = np.empty(len(column), dtype=np.int64)
    for at, words, indices, present in _dictionary_chunks(column):
        new = [k for k, w in enumerate(words) if present[k] and w not in order]
        for k in sorted(new, key=lambda k: int(np.argmax(indices == k))):  # first appearance
            word = words[k]
            if not (word.isascii() and TARGET_NAME.fullmatch(word.decode("ascii"))):
                raise Fallback
            order[word] = len(order) - 1
        table = np.array([order.get(w, -2) for w in words], dtype=np.int64)  # -2: words never used
        codes[at:at + len(indices)] = table[indices]
    if ((codes == -1) != (kind == BASE)).any():
        raise Fallback
    return Targets(codes, tuple(w.decode("ascii") for w in order if w))


#: The CSV reader's chunks (of about 10^4 rows) copied out per block of rows (``_floats``).
_CHUNKS_PER_BLOCK = 8


def _floats(table, first: int, n: int, sigma: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int, int]:
    """((N, n) joint values, (N, 3) x, y, z and (N,) sigma (None if ``sigma`` is 0): the float
    columns from ``first`` on, NaN where null; their number of nulls, and of NaN in the joint
    values); ``Fallback`` on a value not finite where it is not null (a literal ``inf``, an
    overflow), a NaN among x, y, z, sigma, or a sigma not positive.

    The arrays are column-major (each column contiguous, as Arrow holds it: a copy of its
    buffers, and what the per-column work after it reads best), filled a block of chunks at a
    time on every core (``parallel.map_blocks``).
    """
    q_columns, p_columns = np.empty((n, table.num_rows)), np.empty((3 + sigma, table.num_rows))
    columns = [table.column(first + k).chunks for k in range(n + 3 + sigma)]
    sizes = [len(chunk) for chunk in columns[0]]
    if any([len(chunk) for chunk in column] != sizes for column in columns) or sum(sizes) != table.num_rows:
        raise Fallback  # not the reader's layout: nothing is assumed
    starts = np.concatenate(([0], np.cumsum(sizes)))

    def block(b: int) -> tuple[int, int, bool]:
        """Chunks of block ``b``: (nulls, NaN in q, every value finite but the NaN in q, and the
        sigmas positive)."""
        lo, hi = b * _CHUNKS_PER_BLOCK, min((b + 1) * _CHUNKS_PER_BLOCK, len(sizes))
        nulls = 0
        for c in range(lo, hi):
            at, rows = int(starts[c]), sizes[c]
            for k in range(n + 3 + sigma):
                chunk = columns[k][c]
                column = np.frombuffer(chunk.buffers()[1], dtype=np.float64, count=rows, offset=8 * chunk.offset)
                if chunk.null_count:
                    nulls += chunk.null_count
                    valid = np.unpackbits(np.frombuffer(chunk.buffers()[0], dtype=np.uint8), bitorder="little")
                    column = np.where(valid[chunk.offset:chunk.offset + rows].astype(bool), column, np.nan)
                (q_columns[k] if k < n else p_columns[k - n])[at:at + rows] = column
        mine_q, mine_p = q_columns[:, starts[lo]:starts[hi]], p_columns[:, starts[lo]:starts[hi]]
        nan = int(np.count_nonzero(np.isnan(mine_q)))
        finite = np.count_nonzero(np.isfinite(mine_q)) == mine_q.size - nan and bool(np.isfinite(mine_p).all())
        return nulls, nan, finite and (not sigma or bool((mine_p[3] > 0).all()))

    results = map_blocks(block, -(-len(sizes) // _CHUNKS_PER_BLOCK))
    if not all(finite for _, _, finite in results):
        raise Fallback
    return (q_columns.T, p_columns[:3].T, p_columns[3] if sigma else None,
            sum(r[0] for r in results), sum(r[1] for r in results))


def _check_nulls(q: np.ndarray, nulls: int, n_nan: int, kind: np.ndarray, version: int) -> None:
    """Empty cells (the only NaN: a literal ``nan`` is refused) only where the spec allows them:
    every joint cell of a base row, and in version 2 the swept joint's cell of a sweep row.
    ``n_nan``: the NaN in ``q``, all of them (``_floats`` found the rest finite)."""
    if n_nan != nulls:
        raise Fallback
    base = kind == BASE
    if not np.isnan(q[base]).all():
        raise Fallback
    expected = q.shape[1] * np.count_nonzero(base)
    if version >= 2 and n_nan > expected:
        sweep = np.flatnonzero(kind >= 0)
        expected += int(np.count_nonzero(np.isnan(q[sweep, kind[sweep]])))
    if n_nan != expected:
        raise Fallback
