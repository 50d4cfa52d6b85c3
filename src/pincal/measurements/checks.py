"""Checks on the rows, whichever parser read them: units (metres, radians) and geometry (sweeps, base set)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import MeasurementFileError, MeasurementUnitsError
from ..util.arrays import distinct, rows_by_value
from ..util.parallel import map_blocks
from .plausible import MIN_SPAN, box_span, check_sigma, farthest, refuse_wild_point
from .sweeps import MIN_POINTS, coupling_hint, coupling_message
from .value import BASE, Measurements

__all__ = ["LIMIT_TOLERANCE", "LOCK_TOLERANCE", "check_degenerate", "check_units"]

#: Default lock tolerance [rad]: how far a locked joint's reading may stray within a sweep.
#: 2e-4 rad is several counts of a typical 17-20-bit encoder behind a gearbox (one count at
#: the joint is 2π / 2^17 / ratio ≈ 5e-5 rad / ratio, and real controllers report a few
#: counts of jitter: 2e-5 rad is common), and far below any sweep step (a sweep of 360
#: points over 90° steps 4e-3 rad). The swept joint's readings must be this far apart.
LOCK_TOLERANCE = 2e-4
#: Default limit tolerance [rad]: a joint value beyond its limit by more is refused.
LIMIT_TOLERANCE = 1e-3
#: Largest extent of the point cloud taken for metres when no reach is given [m].
MAX_CLOUD_SPAN = 50.0
#: A file declaring millimetres whose cloud spans less than this holds metres [m]
#: (a robot's sweeps span decimetres at least: 1 cm is a robot-sized cloud in metres read as mm).
MIN_MM_CLOUD_SPAN = 0.01
#: With a reach given, the cloud may span at most this many reaches (a real
#: robot's points span at most two reaches, fixture and base points included;
#: decimetres span ten times more than metres).
REACH_FACTOR = 4.0
#: A sweep or base set whose second/first singular value is below this is collinear.
MIN_SINGULAR_RATIO = 1e-6

# --------------------------------------------------------------------------- checks


class RowGroup(NamedTuple):
    """The rows of one kind and their per-column extremes (NaN on base rows' joints)."""

    kind: int
    rows: slice | np.ndarray  # into the Measurements arrays, in file order
    first: int  # index of the group's first row
    q_min: np.ndarray  # (n,) [rad]
    q_max: np.ndarray  # (n,) [rad]
    p_min: np.ndarray  # (3,) [m]
    p_max: np.ndarray  # (3,) [m]


def row_groups(meas: Measurements) -> dict[int, RowGroup]:
    """The rows of each kind present, with column extremes, by kind.

    Rows of one kind that are adjacent in the file are taken as slices (no
    copy); otherwise as sorted index arrays (``arrays.rows_by_value``).
    Extremes by ``column_extremes``, a group a core.
    """
    out: dict[int, RowGroup] = {}
    items = list(rows_by_value(meas.kind).items())

    def group(g: int) -> RowGroup:
        k, rows = items[g]
        nan = np.full(meas.n_joints, np.nan)
        q_min, q_max = (nan, nan) if k == BASE else column_extremes(meas.q[rows])
        p_min, p_max = column_extremes(meas.points[rows])
        first = rows.start if isinstance(rows, slice) else int(rows[0])
        return RowGroup(k, rows, first, q_min, q_max, p_min, p_max)

    for g in map_blocks(group, len(items)):  # groups on every core
        out[g.kind] = g
    return out


#: Rows folded into one when reducing a C-contiguous block column by column (``column_extremes``).
_FOLD = 256


def column_extremes(block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((c,) minimum, (c,) maximum) of each column of an (m, c) block, m > 0 (NaN if a column has one).

    A C-contiguous block is reduced as (m / 256, 256 c) rows, then the 256
    partial results: numpy's reduction along the rows of a few columns steps
    once per row, of many columns once per 256 rows (about 7x faster).
    """
    m = (len(block) // _FOLD) * _FOLD if block.flags.c_contiguous else 0
    if m == 0:
        return block.min(axis=0), block.max(axis=0)
    wide = block[:m].reshape(m // _FOLD, -1)
    low = wide.min(axis=0).reshape(_FOLD, -1).min(axis=0)
    high = wide.max(axis=0).reshape(_FOLD, -1).max(axis=0)
    if m < len(block):
        low = np.minimum(low, block[m:].min(axis=0))
        high = np.maximum(high, block[m:].max(axis=0))
    return low, high


def _row_indices(rows: slice | np.ndarray) -> np.ndarray:
    return np.arange(rows.start, rows.stop) if isinstance(rows, slice) else rows


def _line(meas: Measurements, row: int) -> int | None:
    """The file line of ``row``, or None for rows made in memory."""
    line = int(meas.source_lines[row])
    return line if line > 0 else None


def check_units(meas: Measurements, *, lower: np.ndarray | None = None,
                upper: np.ndarray | None = None, reach: float | None = None,
                limit_tolerance: float = LIMIT_TOLERANCE) -> None:
    """Refuse joint values beyond their limits (saying degrees when they look like degrees),
    points that look like millimetres or hold a value no robot's cloud holds, and sigmas in
    another unit than the points.

    A joint value beyond ``[lower, upper]`` by more than ``limit_tolerance`` [rad] is
    refused; where no limit is given (None or NaN), beyond ``[-2π, 2π]``. The
    diagnosis is degrees only when all the joint's values, taken for degrees,
    lie within the limits while as radians they do not, and some |value| > 2π. The
    point cloud (its bounding-box diagonal) may span at most
    ``MAX_CLOUD_SPAN`` m, or ``REACH_FACTOR * reach`` if ``reach`` [m] is given: past
    that, a point whose coordinate lies farther than that from the median point while
    the other points are within it is named (a wild value: ``x = 1e+308 m is not a
    plausible coordinate``), else the cloud is taken for millimetres. A sigma may be
    at most ``MAX_SIGMA_FRACTION`` of the cloud's span, and in a file declaring
    millimetres at least ``MIN_MM_SIGMA``. No value overflows on the way.

    Args:
        meas: The rows.
        lower: (n,) joint lower limits [rad], or None.
        upper: (n,) joint upper limits [rad], or None.
        reach: The robot's reach [m], or None.

    Raises:
        MeasurementUnitsError: Naming the row at fault (the first, or the one whose value
            decides: the farthest point, the largest or smallest sigma).
        ValueError: ``lower``, ``upper`` or ``reach`` are not usable.
    """
    check_limit_tolerance(limit_tolerance)
    check_group_units(meas, row_groups(meas), lower, upper, reach, limit_tolerance)


def check_group_units(meas: Measurements, groups: dict[int, RowGroup], lower: np.ndarray | None,
                 upper: np.ndarray | None, reach: float | None,
                 limit_tolerance: float = LIMIT_TOLERANCE) -> None:
    lo = joint_limits(lower, meas.n_joints, -2 * np.pi, "lower")
    hi = joint_limits(upper, meas.n_joints, 2 * np.pi, "upper")
    check_reach(reach)
    _check_degrees(meas, groups, lo, hi, limit_tolerance)
    span = _check_metres(meas, groups, reach)
    check_sigma(meas, span)


def check_reach(reach: float | None) -> None:
    if reach is not None and not (np.isfinite(reach) and reach > 0):
        raise ValueError(f"reach must be a positive length [m], got {reach!r}")


def check_limit_tolerance(limit_tolerance: float) -> None:
    if not (np.isfinite(limit_tolerance) and limit_tolerance >= 0):
        raise ValueError(
            f"limit_tolerance must be a non-negative angle [rad], got {limit_tolerance!r}")


def check_lock_tolerance(lock_tolerance: float) -> None:
    if not (np.isfinite(lock_tolerance) and lock_tolerance >= 0):
        raise ValueError(
            f"lock_tolerance must be a non-negative angle [rad], got {lock_tolerance!r}")


def joint_limits(limit: np.ndarray | None, n: int, default: float, what: str) -> np.ndarray:
    """(n,) limits [rad], ``default`` where none is given (None or NaN)."""
    if limit is None:
        return np.full(n, default)
    out = np.asarray(limit, dtype=float)
    if out.shape != (n,):
        raise ValueError(f"{what} has shape {out.shape}, expected ({n},)")
    return np.where(np.isnan(out), default, out)


def check_wild_joints(meas: Measurements, groups: dict[int, RowGroup], lower: np.ndarray | None,
                      upper: np.ndarray | None, limit_tolerance: float = LIMIT_TOLERANCE) -> None:
    """Refuse the first row with a joint value beyond its limits by more than a turn past the
    tolerance (as ``check_units`` would: degrees, or not a plausible value), before anything else
    looks at the readings (version 2's sweeps: a wild reading is no sweep of its own)."""
    lo = joint_limits(lower, meas.n_joints, -2 * np.pi, "lower")
    hi = joint_limits(upper, meas.n_joints, 2 * np.pi, "upper")
    _check_degrees(meas, groups, lo, hi, limit_tolerance, slack=2 * np.pi)


def _check_degrees(meas: Measurements, groups: dict[int, RowGroup], lo: np.ndarray,
                   hi: np.ndarray, tol: float, slack: float = 0.0) -> None:
    """Refuse the first row with a joint value beyond its limits by more than ``tol + slack``
    (group extremes tell whether), saying degrees if they look like degrees."""
    far = tol + slack
    if all((g.q_min >= lo - far).all() and (g.q_max <= hi + far).all()
           for g in groups.values() if g.kind != BASE):
        return
    out = (meas.q < lo - far) | (meas.q > hi + far)
    rows = np.flatnonzero(out.any(axis=1))
    if rows.size == 0:
        return  # the extremes were NaN (points-only sweeps, rows made in memory)
    row = int(rows[0])
    j = int(np.flatnonzero(out[row])[0])
    value = float(meas.q[row, j])
    values = meas.q[:, j][~np.isnan(meas.q[:, j])]
    as_degrees = np.radians(values)
    if ((as_degrees >= lo[j] - tol) & (as_degrees <= hi[j] + tol)).all() and \
            (np.abs(values) > 2 * np.pi).any():
        declared = meas.units[1]
        guess = (f"the joint values look like degrees ({value:.6g} deg = {np.radians(value):.6g} rad); "
                 + ("the file holds radians" if declared == "rad" and meas.version == 1 else
                    "declare them with '# units: angle=deg'" if declared == "rad" else
                    "they were declared degrees and are read as such: degrees twice?"))
    else:
        limit = lo[j] if value < lo[j] else hi[j]
        excess = abs(value - limit)
        wild = int(np.count_nonzero((values < lo[j] - 2 * np.pi) | (values > hi[j] + 2 * np.pi)))
        guess = (f"beyond the limit by {excess:.3g} rad; check the URDF limits or pass --limit-tolerance"
                 if excess <= 2 * np.pi else
                 f"beyond the limit by {excess:.3g} rad, more than a turn: not a plausible value of this "
                 + ("joint; check this line's value" if wild == 1 else
                    f"joint, nor are {wild - 1} more of its values; check their unit") + " (and the URDF limits)")
    raise MeasurementUnitsError(
        meas.source, _line(meas, row),
        f"joint {meas.joint_names[j]!r} = {value:.6g} rad is beyond its limits "
        f"[{lo[j]:.4g}, {hi[j]:.4g}] rad by more than the limit tolerance {tol:g} rad: {guess}",
    )


def _check_metres(meas: Measurements, groups: dict[int, RowGroup], reach: float | None) -> float:
    """Refuse a point cloud far wider than a robot (naming the wild point if one value makes it
    so, else the farthest point from its centre) or, in millimetres, narrower than 1 cm; the
    cloud's span [m]."""
    if not groups:
        return 0.0
    limit = MAX_CLOUD_SPAN if reach is None else REACH_FACTOR * float(reach)
    lo = np.min([g.p_min for g in groups.values()], axis=0)
    hi = np.max([g.p_max for g in groups.values()], axis=0)
    span = box_span(lo, hi)
    if meas.units[0] == "mm" and span < MIN_MM_CLOUD_SPAN:
        raise MeasurementUnitsError(
            meas.source, _line(meas, farthest(meas.points, lo / 2 + hi / 2)),
            f"the points span {span:.6g} m once read as the declared millimetres, less than "
            f"{MIN_MM_CLOUD_SPAN:g} m: they look like metres; declare '# units: length=m' (or none)")
    if span <= limit:
        return span
    basis = "a robot-sized cloud" if reach is None else f"{REACH_FACTOR:g} x the reach {reach:g} m"
    refuse_wild_point(meas, limit, basis)
    raise MeasurementUnitsError(
        meas.source, _line(meas, farthest(meas.points, lo / 2 + hi / 2)),
        f"the points span {span:.6g} m, more than {limit:g} m ({basis}): they look like "
        "millimetres (or another unit); "
        + ("the file holds metres" if meas.version == 1 else
           "declare them with '# units: length=mm'" if meas.units[0] == "m" else
           f"the file declares {meas.units[0]}"),
    )


def check_degenerate(meas: Measurements, *, lock_tolerance: float = LOCK_TOLERANCE) -> None:
    """Refuse sweeps and base sets that cannot define an axis or a plane.

    Every sweep needs at least ``MIN_POINTS`` points whose other joints stay
    within ``lock_tolerance`` [rad] of their values at the sweep's first row,
    and (unless recorded as points only) whose swept joint takes at least 3
    values more than ``lock_tolerance`` apart; the points of a sweep (of each
    of its targets with ``MIN_POINTS`` or more, one at least) must be neither
    coincident (spanning less than ``MIN_SPAN`` m) nor collinear (second
    singular value of the centred points below ``MIN_SINGULAR_RATIO`` of the
    first). The base set needs at least ``MIN_POINTS`` points, neither
    coincident nor collinear. Pose rows are not checked.

    Version 1 (``meas.version == 1``): every chain joint has one sweep (all
    its rows) and the base set is required. Version 2: a joint may have
    several sweeps (``meas.sweep``) or none, and the base set is checked when present.

    Raises:
        MeasurementFileError: Naming the joint and a line of the sweep at fault
            (``line`` None for a missing sweep, or for rows made in memory).
    """
    check_group_geometry(meas, row_groups(meas), lock_tolerance)


def check_group_geometry(meas: Measurements, groups: dict[int, RowGroup], lock_tolerance: float) -> None:
    check_lock_tolerance(lock_tolerance)
    if meas.version >= 2:
        _check_degenerate_v2(meas, groups, lock_tolerance)
        return
    for j, name in enumerate(meas.joint_names):
        if j not in groups:
            raise MeasurementFileError(
                meas.source, None, f"joint {name!r} has no sweep: every chain joint needs one"
            )

    def sweep(j: int) -> None:
        _check_sweep(meas, groups[j], lock_tolerance, f"sweep {meas.joint_names[j]!r}")
        _check_spread(meas, groups[j], f"the points of sweep {meas.joint_names[j]!r}")

    map_blocks(sweep, meas.n_joints)  # on every core; the first sweep at fault raises
    _check_base(meas, groups.get(BASE))


def _check_base(meas: Measurements, base: RowGroup | None) -> None:
    n_base = 0 if base is None else _row_indices(base.rows).size
    if n_base < MIN_POINTS:
        raise MeasurementFileError(
            meas.source, None if base is None else _line(meas, base.first),
            f"too few base points: {n_base}; at least {MIN_POINTS} non-collinear base points "
            "are needed",
        )
    _check_spread(meas, base, "the base points")


def _group_of(meas: Measurements, kind: int, rows: np.ndarray) -> RowGroup:
    """The group of the ascending ``rows``; one run of rows is taken as a slice (no copies)."""
    first = int(rows[0])
    if rows[-1] - first + 1 == len(rows):
        rows = slice(first, int(rows[-1]) + 1)
    return RowGroup(kind, rows, first, *column_extremes(meas.q[rows]), *column_extremes(meas.points[rows]))


def _check_degenerate_v2(meas: Measurements, groups: dict[int, RowGroup], tol: float) -> None:
    def sweep(s: int) -> None:
        rows = meas.rows_of_sweep(s)
        if rows.size == 0:
            return
        j = int(meas.kind[rows[0]])
        group = _group_of(meas, j, rows)
        what = f"sweep {meas.joint_names[j]!r} (from line {_line(meas, group.first)})"
        _check_sweep(meas, group, tol, what, points_only=bool(np.isnan(meas.q[rows[0], j])))
        targets = meas.target[rows]
        spread = 0
        for t in distinct(targets):
            sub = rows[targets == t]
            if sub.size >= MIN_POINTS:
                name = f" target {meas.targets[t]!r}" if meas.targets else ""
                _check_spread(meas, _group_of(meas, j, sub), f"the points of {what}{name}")
                spread += 1
        if not spread:
            raise MeasurementFileError(
                meas.source, _line(meas, group.first),
                f"{what}: no target has {MIN_POINTS} points in it (a circle per target needs them)")

    map_blocks(sweep, meas.n_sweeps)  # on every core; the first sweep at fault raises
    if BASE in groups:
        _check_base(meas, groups[BASE])


def _check_sweep(meas: Measurements, group: RowGroup, lock_tolerance: float, what: str,
                 points_only: bool = False) -> None:
    j = group.kind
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
        hint = coupling_hint(meas.q, rows, j, k, lock_tolerance)
        if hint is not None:
            raise MeasurementFileError(meas.source, _line(meas, int(rows[r])),
                                       coupling_message(meas.joint_names, j, k, *hint, lock_tolerance))
        odd = _odd_lock(q, j, lock_tolerance)
        if odd is not None:  # one row (or a few) off the lock the others keep: that row is named
            r, k, ref = odd
            change = (f"locked joint {meas.joint_names[k]!r} is {float(q[r, k])!r} on this line but "
                      f"{float(q[ref, k])!r} on most rows of the sweep (line {_line(meas, int(rows[ref]))}), "
                      f"more than the lock tolerance {lock_tolerance:g} rad apart")
        else:  # a drift: from the first row on
            change = (f"locked joint {meas.joint_names[k]!r} changes from {float(q0[k])!r} "
                      f"(line {_line(meas, group.first)}) to {float(q[r, k])!r}, by more than the lock "
                      f"tolerance {lock_tolerance:g} rad")
        raise MeasurementFileError(
            meas.source, _line(meas, int(rows[r])),
            f"in {what}, {change} (if that is the encoders' jitter, raise --lock-tolerance)")
    if points_only:
        return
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


def _odd_lock(q: np.ndarray, j: int, tol: float) -> tuple[int, int, int] | None:
    """(row, joint, reference row) of the first row of a sweep ``q`` (m, n) whose locked joint
    is more than ``tol`` from that joint's median over the sweep (the odd row, be it the first),
    and of the first row whose locked joints are all within ``tol`` of theirs; None if there
    is no such pair (the rows drift: no median stands for the lock)."""
    off = np.abs(q - np.median(q, axis=0)) > tol
    off[:, j] = False
    odd, fine = off.any(axis=1), ~off.any(axis=1)
    if not (odd.any() and fine.any()):
        return None
    r = int(np.flatnonzero(odd)[0])
    return r, int(np.flatnonzero(off[r])[0]), int(np.flatnonzero(fine)[0])


def _check_spread(meas: Measurements, group: RowGroup, what: str) -> None:
    """Refuse the group's points if they are coincident or collinear."""
    span = box_span(group.p_min, group.p_max)
    if span < MIN_SPAN:
        raise MeasurementFileError(
            meas.source, _line(meas, group.first),
            f"coincident points: {what} span {span:.3g} m (less than {MIN_SPAN:g} m)",
        )
    # Singular values of the centred points from their 3 x 3 scatter (cheap for many points).
    # Centring on the box centre keeps the rounding of the scatter near 1e-16 of its largest
    # eigenvalue, so 1e-12 (the ratio 1e-6 squared) is well resolved.
    # The mean is taken out of the scatter rather than the points (one pass less): the box centre
    # is within half the box of the mean, so that costs at most a few roundings of the largest.
    centred = meas.points[group.rows] - (group.p_min / 2 + group.p_max / 2)
    if span > 1e100:  # values no robot's points take (rows made in memory): scaled, not to overflow
        centred = centred / span
    mean = np.ones(len(centred)) @ centred / len(centred)
    scatter = centred.T @ centred - len(centred) * np.outer(mean, mean)
    s = np.sqrt(np.clip(np.linalg.eigvalsh(scatter)[::-1], 0.0, None))
    ratio = float(s[1] / s[0])
    if ratio < MIN_SINGULAR_RATIO:
        raise MeasurementFileError(
            meas.source, _line(meas, group.first),
            f"collinear points: {what} lie on a line (second/first singular value "
            f"{ratio:.3g} < {MIN_SINGULAR_RATIO:g})",
        )
