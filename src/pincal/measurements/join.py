"""A measurement file (spec v2) joined from what the devices export.

Two inputs, one row per measured point each:

- the joint log ``JOINTS.csv`` (the robot program's targets or the
  controller's log): comma-separated, a header line naming the columns, in
  any order: ``sweep`` (a chain joint, ``pose`` or ``base``), optional
  ``target`` and ``name``, and one column per chain joint, named as in the
  URDF. ``base`` rows leave their joint cells empty; a sweep row may leave
  the swept joint's cell empty (a points-only sweep); every other joint
  cell is filled. One angle unit for the whole file.
- the point export ``POINTS.txt`` of the tracker or camera: one point a
  line, a name then x, y, z. The separator is ``;``, a tab, ``,`` or spaces,
  found on the first line (in that order of precedence) and then required
  of every line; trailing empty fields are allowed (Spatial Analyzer writes
  ``P5;-274.556;-3189.212;-248.113;;;;``), and so is one header line first
  whose coordinate fields name x, y and z (``Name;X [mm];Y [mm];Z [mm]``).
  Decimals are ``.``: a ``,`` decimal is refused as such. One length unit.

In both files blank lines and comment lines (first non-blank characters
``#`` or ``//``) are skipped; the files are UTF-8 (a byte-order mark is
ignored) with ``\\n`` or ``\\r\\n`` line ends.

Rows are paired in order, or by name when the log has a ``name`` column.
Every number is copied as written (no conversion, nothing rounded) and the
units are declared in the ``# units:`` directive; the SI values are computed
only to check that the units are plausible for the robot (its joint limits
and reach) and, given its nominal model, that the pairing and the units are
right: the model registered to the points must be within its manufacturing
errors (``join_check``: angles in the wrong unit, a point missing or extra,
a mirrored device frame are refused, each named; a residual that stays
large with no known cause is a warning). Whatever cannot be joined exactly is refused with a
:class:`~pincal.errors.MeasurementFileError` naming the file, the line and
the cause: nothing is dropped or guessed. The structure of the sweeps
(locked joints constant, swept cells all empty or all filled) and their
geometry are the reader's to check.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._version import __version__
from ..errors import MeasurementFileError, MeasurementUnitsError, PincalError
from ..util.output import atomic_file, check_writable
from ..util.units import ANGLE_UNITS, LENGTH_UNITS
from .checks import joint_limits
from .device_files import JointLog, PointExport, SourceFile, printable, read_joint_log, read_only, read_point_export
from .directives import format_coupling
from .join_check import check_pairing, check_registration
from .value import Coupling

if TYPE_CHECKING:
    from ..geometry.kinematics import SerialChain
    from ..robot.model import Robot

__all__ = [
    "ANGLE_UNITS",
    "LENGTH_UNITS",
    "JoinedMeasurements",
    "JointLog",
    "PointExport",
    "SourceFile",
    "join_exports",
    "join_files",
    "read_joint_log",
    "read_point_export",
    "write_joined",
]

#: A joint value beyond its limit by more than this is refused [rad].
LIMIT_SLACK = 1e-3
#: The point cloud may span at most this many reaches of the robot...
MAX_SPAN_REACHES = 4.0
#: ...and at least this fraction of its reach (metres declared as millimetres span 1000x less).
MIN_SPAN_REACHES = 0.01

_UNIT_WORDS = {"m": "metres", "mm": "millimetres", "rad": "radians", "deg": "degrees"}


@dataclass(frozen=True, eq=False)
class JoinedMeasurements:
    """A measurement file (spec v2) joined from a joint log and a point export.

    Attributes:
        joint_names: (n,) chain joints, base to tip.
        length_unit: Declared length unit of the values (``LENGTH_UNITS``).
        angle_unit: Declared angle unit of the values (``ANGLE_UNITS``).
        by_name: Rows and points were paired by name (else in order).
        has_target: The file has a ``target`` column.
        sources: (joint log, point export).
        rows: (N,) the data lines, cells as written in the inputs.
        q: (N, n) the joint values [rad]; NaN where empty (for checks only).
        points: (N, 3) the points [m] (for checks only).
        comments: Free comment lines, without the leading ``# ``.
        couplings: The ``# coupling:`` directives to write (``J += K * I``), as given to the join.
        nominal_rms: RMS [m] of the nominal robot registered to the points (``join_check``), or None
            when it was not checked (no model given, too few rows with every reading).
    """

    joint_names: tuple[str, ...]
    length_unit: str
    angle_unit: str
    by_name: bool
    has_target: bool
    sources: tuple[SourceFile, SourceFile]
    rows: tuple[str, ...]
    q: np.ndarray
    points: np.ndarray
    comments: tuple[str, ...] = field(default=())
    couplings: tuple[str, ...] = field(default=())
    nominal_rms: float | None = None

    def __len__(self) -> int:
        return len(self.rows)

    def joined_by(self) -> str:
        """How rows and points were paired, as the ``# joined by`` comment says it."""
        return "name" if self.by_name else "order"

    def header(self) -> str:
        """The column header line."""
        return ",".join(["sweep", *(["target"] if self.has_target else []), *self.joint_names, "x", "y", "z"])

    def text(self) -> str:
        """The whole file: version line, units directive, comments, header, rows."""
        log, points = self.sources
        lines = [
            "# pincal-measurements v2",
            f"# units: length={self.length_unit} angle={self.angle_unit}",
            *(f"# coupling: {c}" for c in self.couplings),
            *(f"# {c}" for c in self.comments),
            f"# source: joint readings {printable(log.path)} (sha256 {log.sha256})",
            f"# source: points {printable(points.path)} (sha256 {points.sha256})",
            f"# joined by {self.joined_by()} (pincal {__version__} join)",
            self.header(),
            *self.rows,
        ]
        return "\n".join(lines) + "\n"


def join_exports(
    log: JointLog,
    points: PointExport,
    *,
    length_unit: str = "m",
    angle_unit: str = "rad",
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    reach: float | None = None,
    comments: tuple[str, ...] = (),
    couplings: Sequence[Coupling] = (),
    chain: SerialChain | None = None,
) -> JoinedMeasurements:
    """Pair the rows of ``log`` with the points of ``points`` into a v2 measurement file.

    Args:
        log: The joint log, values in ``angle_unit``.
        points: The point export, values in ``length_unit``.
        length_unit: ``m`` or ``mm``.
        angle_unit: ``rad`` or ``deg``.
        lower, upper: (n,) joint limits [rad], or None (then ∓2π).
        reach: The robot's reach [m], or None (no check of the cloud's size).
        comments: Free comment lines to write (no line breaks).
        couplings: The controller's couplings (``# coupling:`` directives written; the limits
            judged on the model's angles, as the reader does).
        chain: The nominal model (root frame) the join is proved against (``join_check``), or None.

    Returns:
        The file, rows in the log's order.

    Raises:
        MeasurementFileError: By order, the counts differ (the first row or point without a
            partner named; with ``chain``, the row or point the registration finds); by name, a
            row's name is not among the points, a point name repeats, or points are named by no
            row (all listed); (``chain``) a point missing or extra, a mirrored device frame.
        MeasurementUnitsError: A joint value beyond its limits by more than ``LIMIT_SLACK``, a cloud
            spanning more than ``MAX_SPAN_REACHES`` or less than ``MIN_SPAN_REACHES`` reaches,
            (``chain``) readings that register only in the other unit; the fitting unit named.
        ValueError: An unknown unit or a comment with a line break.
    """
    _check_options(length_unit, angle_unit, comments)
    model = _model_angles(log.angles, couplings)  # in the file's unit
    if log.names is None and abs(len(log) - len(points)) == 1 and chain is not None:
        check_pairing(log, points, model * ANGLE_UNITS[angle_unit], LENGTH_UNITS[length_unit], chain)
    order = _pair_by_name(log, points) if log.names is not None else _pair_by_order(log, points)
    _check_angles(dataclasses.replace(log, angles=model), angle_unit, lower, upper)
    if reach is not None:
        _check_span(points, order, length_unit, float(reach))
    rms = None if chain is None else check_registration(log, points, order, model, (length_unit, angle_unit), chain)
    rows = tuple(
        ",".join([sweep, *([log.targets[i]] if log.targets is not None else []), *log.cells[i],
                  *points.cells[k]])
        for i, (sweep, k) in enumerate(zip(log.sweeps, order.tolist()))
    )
    return JoinedMeasurements(
        log.joint_names, length_unit, angle_unit, log.names is not None, log.targets is not None,
        (log.source, points.source), rows, read_only(log.angles * ANGLE_UNITS[angle_unit]),
        read_only(points.coordinates[order] * LENGTH_UNITS[length_unit]), tuple(comments),
        tuple(format_coupling(c, log.joint_names) for c in couplings), rms,
    )


def _check_options(length_unit: str, angle_unit: str, comments: tuple[str, ...]) -> None:
    if length_unit not in LENGTH_UNITS or angle_unit not in ANGLE_UNITS:
        raise ValueError(f"units must be one of {sorted(LENGTH_UNITS)} and {sorted(ANGLE_UNITS)}, "
                         f"got {length_unit!r}, {angle_unit!r}")
    if any("\n" in c or "\r" in c for c in comments):
        raise ValueError("a comment holds a line break; give one comment per line")


def _model_angles(readings: np.ndarray, couplings: Sequence[Coupling]) -> np.ndarray:
    """(N, n) the model's angles of the controller's ``readings``: J's = reading + K * reading of I."""
    model = np.array(readings, dtype=float)
    for c in couplings:
        model[:, c.joint] = readings[:, c.joint] + c.factor * readings[:, c.source]
    return model


def _pair_by_order(log: JointLog, points: PointExport) -> np.ndarray:
    n, m = len(log), len(points)
    if m < n:
        raise MeasurementFileError(
            log.source.path, int(log.lines[m]), f"row {m + 1} has no point: {points.source.path} holds "
            f"{m} points for {n} rows (joined by order; a 'name' column joins by name)")
    if m > n:
        raise MeasurementFileError(
            points.source.path, int(points.lines[n]), f"point {n + 1} ({points.names[n]!r}) has no row: "
            f"{log.source.path} holds {n} rows for {m} points (joined by order)")
    return np.arange(n)


def _pair_by_name(log: JointLog, points: PointExport) -> np.ndarray:
    index: dict[str, int] = {}
    for k, name in enumerate(points.names):
        if name in index:
            raise MeasurementFileError(
                points.source.path, int(points.lines[k]), f"point name {name!r} repeats line "
                f"{int(points.lines[index[name]])} (joined by name)")
        index[name] = k
    order = []
    for name, line in zip(log.names, log.lines.tolist()):
        if name not in index:
            raise MeasurementFileError(log.source.path, line, f"name {name!r} is not in {points.source.path}")
        order.append(index[name])
    unused = sorted(set(range(len(points))) - set(order))
    if unused:
        listed = ", ".join(repr(points.names[k]) for k in unused[:10]) + (", ..." if len(unused) > 10 else "")
        raise MeasurementFileError(
            points.source.path, int(points.lines[unused[0]]), f"{len(unused)} point(s) named by no row "
            f"of {log.source.path}: {listed}; remove them from the export or add their rows")
    return np.array(order, dtype=int)


def _outside(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return (q < lo - LIMIT_SLACK) | (q > hi + LIMIT_SLACK)


def _check_angles(log: JointLog, unit: str, lower: np.ndarray | None, upper: np.ndarray | None) -> None:
    """Refuse the first joint value beyond its limits, saying whether the other unit fits."""
    n = len(log.joint_names)
    lo, hi = joint_limits(lower, n, -2 * math.pi, "lower"), joint_limits(upper, n, 2 * math.pi, "upper")
    out = _outside(log.angles * ANGLE_UNITS[unit], lo, hi)
    if not out.any():
        return
    row = int(np.flatnonzero(out.any(axis=1))[0])
    j = int(np.flatnonzero(out[row])[0])
    other = "deg" if unit == "rad" else "rad"
    if not _outside(log.angles * ANGLE_UNITS[other], lo, hi).any():
        hint = f"the values look like {_UNIT_WORDS[other]}: pass --angle-unit {other}"
    else:
        hint = f"is the unit ({_UNIT_WORDS[unit]}) or the reading wrong?"
    value = log.cells[row][j] + f" {unit}" + (f" ({log.angles[row, j] * ANGLE_UNITS[unit]:.6g} rad)"
                                              if unit != "rad" else "")
    raise MeasurementUnitsError(
        log.source.path, int(log.lines[row]), f"joint {log.joint_names[j]!r} = {value} is beyond its limits "
        f"[{lo[j]:.4g}, {hi[j]:.4g}] rad by more than {LIMIT_SLACK:g} rad: {hint}")


def _check_span(points: PointExport, order: np.ndarray, unit: str, reach: float) -> None:
    """Refuse a cloud much wider or much smaller than the robot, saying whether the other unit fits."""
    xyz = points.coordinates[order]
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    span = float(np.linalg.norm(hi - lo))  # in the file's unit
    smallest, largest = MIN_SPAN_REACHES * reach, MAX_SPAN_REACHES * reach

    def fits(u: str) -> bool:
        return smallest <= span * LENGTH_UNITS[u] <= largest

    if fits(unit):
        return
    other = "mm" if unit == "m" else "m"
    if fits(other):
        hint = f"they look like {_UNIT_WORDS[other]}: pass --length-unit {other}"
    else:
        hint = f"is the unit ({_UNIT_WORDS[unit]}) wrong, or are these not this robot's points?"
    bound = (f"more than {MAX_SPAN_REACHES:g}" if span * LENGTH_UNITS[unit] > largest
             else f"less than {MIN_SPAN_REACHES:g}") + f" x the robot's reach {reach:.4g} m"
    k = int(order[np.argmax(np.linalg.norm(xyz - (lo + hi) / 2, axis=1))])
    si = f" ({span * LENGTH_UNITS[unit]:.6g} m)" if unit != "m" else ""
    raise MeasurementUnitsError(
        points.source.path, int(points.lines[k]), f"the points span {span:.6g} {unit}{si}, {bound} "
        f"(farthest point: {points.names[k]!r}): {hint}")


# --------------------------------------------------------------------------- writing


def write_joined(path: str | Path, joined: JoinedMeasurements) -> None:
    """Write ``joined`` to ``path`` atomically (a temporary file, then a rename)."""
    with atomic_file(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(joined.text())


def join_files(
    joints: str | Path,
    points: str | Path,
    out: str | Path,
    robot: Robot,
    *,
    length_unit: str = "m",
    angle_unit: str = "rad",
    force: bool = False,
    couplings: Sequence[Coupling] = (),
) -> JoinedMeasurements:
    """Read ``joints`` and ``points``, join them for ``robot`` and write ``out``; one call.

    Args:
        joints: The joint log (angles in ``angle_unit``).
        points: The point export (lengths in ``length_unit``).
        out: The measurement file to write; an existing one is replaced only with ``force``.
        robot: The nominal robot: chain joint names, limits, reach.
        length_unit: ``m`` or ``mm``.
        angle_unit: ``rad`` or ``deg``.
        force: Replace an existing ``out``.
        couplings: The controller's couplings, written as ``# coupling:`` directives.

    Raises:
        OutputExistsError: ``out`` exists and not ``force``.
        PincalError: ``out`` is one of the inputs.
        MeasurementFileError: See :func:`read_joint_log`, :func:`read_point_export`, :func:`join_exports`.
    """
    out = check_writable(out, force)
    for source in (joints, points):
        if out.exists() and Path(source).exists() and os.path.samefile(out, source):
            raise PincalError(f"{out}: is an input of the join; write the measurement file elsewhere")
    log = read_joint_log(joints, robot.joint_names)
    export = read_point_export(points)
    joined = join_exports(
        log, export, length_unit=length_unit, angle_unit=angle_unit, lower=robot.lower,
        upper=robot.upper, reach=robot.reach, comments=(f"robot: {printable(robot.name)}",),
        couplings=couplings, chain=robot.chain(),
    )
    write_joined(out, joined)
    return joined
