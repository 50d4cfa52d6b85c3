"""Sweeps of a version 2 file (rows with one label and the same locked readings), and the
diagnosis of a locked joint that moves with the swept one (a coupling the file does not declare)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MeasurementFileError

__all__ = ["coupling_hint", "group_sweeps"]

#: Fewest points a sweep may have.
MIN_POINTS = 3
#: A locked joint moving by this ratio of the swept joint's motion (in absolute value) is
#: taken for an undeclared coupling.
COUPLING_RATIO = (0.5, 2.0)


def _line(lines: np.ndarray, row: int) -> int | None:
    line = int(lines[row])
    return line if line > 0 else None


def group_sweeps(kind: np.ndarray, q: np.ndarray, lock_tolerance: float, names: tuple[str, ...],
                 lines: np.ndarray, path: str | Path) -> np.ndarray:
    """(N,) sweep index of each row (-1 on base and pose rows), by the version 2 rule.

    A sweep is the set of rows with one sweep label whose locked readings (every joint
    but the swept one, model angles [rad]) are within ``lock_tolerance`` of those of
    its first row. Sweeps are numbered by joint, then by first row.

    Raises:
        MeasurementFileError: A sweep with fewer than ``MIN_POINTS`` rows (naming
            the likely coupling or stray locked joint when one explains it), or
            whose swept cells are partly empty (naming the first row of the fewer:
            empty among filled ones, or filled among empty ones).
    """
    sweep = np.full(len(kind), -1, dtype=np.int64)
    count = 0
    for j in range(len(names)):
        rows = np.flatnonzero(kind == j)
        locked = np.delete(q[rows], j, axis=1)
        free = np.ones(rows.size, dtype=bool)
        while free.any():
            first = int(np.flatnonzero(free)[0])
            member = free & (np.abs(locked - locked[first]).max(axis=1, initial=0.0) <= lock_tolerance)
            members = rows[member]
            if members.size < MIN_POINTS:
                _refuse_small(q, rows, members, j, lock_tolerance, names, lines, path)
            empty = np.isnan(q[members, j])
            if empty.any() and not empty.all():
                # The odd rows are the fewer (on a tie, those unlike the first): the first of them is named.
                fewer = np.sign(empty.size - 2 * int(empty.sum()))
                odd_empty = bool(fewer > 0) if fewer else not empty[0]
                odd = int(members[np.flatnonzero(empty == odd_empty)[0]])
                raise MeasurementFileError(
                    path, _line(lines, odd),
                    f"sweep {names[j]!r} (from line {_line(lines, int(members[0]))}): the swept "
                    f"joint's cell is empty on {int(empty.sum())} of its {members.size} rows; "
                    "leave it empty on every row of the sweep (points only) or on none")
            sweep[members] = count
            count += 1
            free &= ~member
    return sweep


def _refuse_small(q, rows, members, j, tol, names, lines, path) -> None:
    """Refuse the sweep ``members`` of joint ``j`` (too few rows), with the likeliest cause."""
    first = int(members[0])
    ref = q[first]
    for k in range(len(names)):
        if k == j:
            continue
        others = [c for c in range(len(names)) if c not in (j, k)]
        near = rows[np.abs(q[rows][:, others] - ref[others]).max(axis=1, initial=0.0) <= tol]
        hint = coupling_hint(q, near, j, k, tol) if near.size >= MIN_POINTS else None
        if hint is not None:
            raise MeasurementFileError(path, _line(lines, first), coupling_message(names, j, k, *hint, tol))
    listed = ", ".join(str(_line(lines, int(r))) for r in members)
    reason = (f"sweep {names[j]!r} has {members.size} point{'s' * (members.size != 1)} "
              f"(lines {listed}); at least {MIN_POINTS} are needed")
    near = rows[~np.isin(rows, members)]
    if near.size:
        diff = np.abs(q[near] - ref)
        diff[:, j] = 0
        closest = int(np.argmin(diff.max(axis=1)))
        k = int(np.argmax(diff[closest]))
        reason += (f" (a sweep is the rows with one label and the same locked readings: the nearest "
                   f"other row, line {_line(lines, int(near[closest]))}, differs in locked joint "
                   f"{names[k]!r} by {float(diff[closest, k]):.3g} rad, more than the lock tolerance "
                   f"{tol:g} rad; if that is the encoders' jitter, raise --lock-tolerance)")
    raise MeasurementFileError(path, _line(lines, first), reason)


def coupling_hint(q: np.ndarray, rows: np.ndarray, j: int, k: int,
                  lock_tolerance: float) -> tuple[float, float] | None:
    """(ratio r, factor c) if, over ``rows``, joint ``k`` moves in proportion to the swept joint
    ``j`` (dq_k = r dq_j, ``COUPLING_RATIO[0] <= |r| <= COUPLING_RATIO[1]``, misfit within the
    lock tolerance or 0.1 % of k's motion), else None.

    ``c = -r`` (rounded to ±1 when within 0.1 % of it) is the factor of the directive
    ``# coupling: k += c * j`` that keeps ``k``'s model angle locked:
    ``reading_k + c * reading_j`` is then constant.
    """
    if rows.size < MIN_POINTS:
        return None
    x, y = q[rows, j], q[rows, k]
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        return None
    x, y = x - x.mean(), y - y.mean()
    if np.ptp(y) <= lock_tolerance or not np.any(x):
        return None
    r = float(x @ y / (x @ x))
    misfit = float(np.abs(y - r * x).max())
    if not (COUPLING_RATIO[0] <= abs(r) <= COUPLING_RATIO[1]) or misfit > max(lock_tolerance, 1e-3 * np.ptp(y)):
        return None
    c = -r
    if abs(abs(c) - 1.0) < 1e-3:
        c = float(np.sign(c))
    return r, c


def coupling_message(names, j: int, k: int, r: float, c: float, tol: float) -> str:
    """The refusal of a sweep of ``j`` whose locked joint ``k`` moves ``r`` times as ``j``."""
    factor = f"{c:g}" if c in (1.0, -1.0) else f"{c:.4g}"
    directive = f"{names[k]} += {factor} * {names[j]}"
    return (f"in sweep {names[j]!r}, locked joint {names[k]!r} moves with the swept joint "
            f"({r:.4g} times as much, beyond the lock tolerance {tol:g} rad): the controller "
            f"likely couples them; add the directive '# coupling: {directive}' to a version 2 file, "
            f"or pass --coupling '{directive}'")
