"""Reading a measurement file: the preamble and header, then the fast or the slow parser,
then units, couplings, sweeps and the checks."""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import MeasurementFileError
from ..util.parallel import Background
from . import _fast
from ._arrow import Targets, parse_arrow
from ._fast import parse_fast
from ._fast2 import parse_fast_v2
from ._slow import parse_blocks
from .checks import (
    LIMIT_TOLERANCE,
    LOCK_TOLERANCE,
    check_group_geometry,
    check_group_units,
    check_limit_tolerance,
    check_lock_tolerance,
    check_reach,
    check_wild_joints,
    joint_limits,
    row_groups,
)
from .directives import check_couplings, format_coupling
from .preamble import Preamble, check_joint_names, read_preamble
from .sweeps import group_sweeps
from .syntax import LENGTH_EXPONENTS, Fallback, Layout, Parsed, read_bytes
from .value import ANGLE_UNITS, BASE, LENGTH_UNITS, Coupling, Measurements

__all__ = ["read_measurements"]

#: Files at least this big are hashed in a thread beside what follows the parse [bytes].
_HASH_LATER_BYTES = 1 << 20


def read_measurements(path: str | Path, robot, *, lock_tolerance: float = LOCK_TOLERANCE,
                      limit_tolerance: float = LIMIT_TOLERANCE,
                      couplings: Sequence[Coupling] = ()) -> Measurements:
    """Read and validate a measurement file (spec: pincal-measurements v1 and v2).

    Args:
        path: The file.
        robot: The nominal robot (``robots.Robot``, or anything with its
            ``joint_names`` (n,), ``lower`` and ``upper`` (n,) [rad] and
            ``reach`` [m]): the header must be exactly
            ``sweep,[target,]<joint_names...>,x,y,z[,sigma]`` (target and sigma in
            version 2 only),
            joint values beyond the limits are refused, and a cloud wider than
            ``REACH_FACTOR`` reaches as not metres. A plain sequence of joint
            names checks the header alone (no limits, no reach).
        lock_tolerance: How far a locked joint's model angle may stray within a
            sweep [rad]; default ``LOCK_TOLERANCE`` (2e-4 rad, several counts of a
            real encoder). In version 2 it also tells sweeps apart.
        limit_tolerance: How far beyond its limit a joint value may be [rad];
            default ``LIMIT_TOLERANCE`` (1e-3 rad).
        couplings: Couplings to apply besides the file's ``# coupling:``
            directives (``parse_coupling('J += K * I', joint_names)``); a joint
            coupled both here and in the file is refused.

    Returns:
        The rows in file order, in SI units, ``q`` the model's angles (couplings
        applied), ``sigma`` [m] if the file has the column; ``comments`` without the
        version line and the directives.

    Raises:
        MeasurementFileError: The file breaks the spec (see
            ``docs/measurement-format.md``): ``line`` is the first bad line
            (``None`` if no single line is at fault) and ``reason`` says what is wrong.
        MeasurementUnitsError: The values are clearly not in the declared units.
        ValueError: An argument is not usable (the file is not read).
    """
    joint_names, lower, upper, reach = _chain_of(robot)
    names = check_joint_names(joint_names)
    n = len(names)
    joint_limits(lower, n, 0.0, "lower")
    joint_limits(upper, n, 0.0, "upper")
    check_reach(reach)
    check_lock_tolerance(lock_tolerance)
    check_limit_tolerance(limit_tolerance)
    couplings = _check_api_couplings(couplings, names)
    meas = _read(path, names, couplings)
    groups = row_groups(meas)
    if meas.version == 2:  # sweeps once no reading is wild (more than a turn past a limit: named as such)
        check_wild_joints(meas, groups, lower, upper, limit_tolerance)
        meas = replace(meas, sweep=group_sweeps(meas.kind, meas.q, lock_tolerance, names, meas.source_lines, path))
    check_group_units(meas, groups, lower, upper, reach, limit_tolerance)
    check_group_geometry(meas, groups, lock_tolerance)
    return meas


def _chain_of(robot) -> tuple[Sequence[str], np.ndarray | None, np.ndarray | None, float | None]:
    """(joint names, lower, upper, reach) of a robot, or of a plain sequence of joint names."""
    if hasattr(robot, "joint_names"):
        return robot.joint_names, robot.lower, robot.upper, robot.reach
    return robot, None, None, None


def _check_api_couplings(couplings: Sequence[Coupling], names: tuple[str, ...]) -> tuple[Coupling, ...]:
    out = tuple(couplings)
    for c in out:
        if not isinstance(c, Coupling):
            raise ValueError(f"couplings must be Coupling values (parse_coupling), got {c!r}")
        if not (0 <= c.joint < len(names) and 0 <= c.source < len(names)) or c.joint == c.source:
            raise ValueError(f"coupling {c!r}: joints must be two distinct chain indices 0..{len(names) - 1}")
        if not np.isfinite(c.factor):
            raise ValueError(f"coupling {c!r}: the factor is not finite")
    problem = check_couplings(out, names)
    if problem:
        raise ValueError(f"couplings: {problem}")
    return out


def _parse(data: bytes, pre: Preamble, layout: Layout, path: str | Path) -> Parsed:
    """The rows, by the first parser that vouches for them: Arrow-first (a big file, pyarrow
    installed), then the byte scan of the file's version, then the slow path block by block."""
    first, start = pre.header_line + 1, pre.body_start
    arrow = _fast.pyarrow_module() if len(data) - start >= _fast.PYARROW_MIN_BYTES else None
    try:
        if arrow is not None:
            with contextlib.suppress(Fallback):
                return parse_arrow(arrow, data, start, first, layout)
        if layout.version == 1:
            return parse_fast(data, start, first, layout.names)
        return parse_fast_v2(data, start, first, layout)
    except Fallback:
        return parse_blocks(data, start, first, layout, path)


def _read(path: str | Path, names: tuple[str, ...], api_couplings: tuple[Coupling, ...] = ()) -> Measurements:
    """Parse ``path`` into rows: syntax, units and couplings (no unit or geometry checks; in a
    version 2 file, placeholder sweeps for the caller to replace with version 2's)."""
    data = read_bytes(path)
    pre = read_preamble(data, names, path)
    layout = Layout(names, pre.version, pre.target, pre.sigma, LENGTH_EXPONENTS[pre.directives.units[0]] * pre.sigma)
    parsed = _parse(data, pre, layout, path)
    # The hash of a big file is left to a thread (hashlib lets go of the GIL) once the parse, which
    # keeps every core busy, is done: the checks and the calibration leave a core free beside it.
    sha256 = (Background(lambda: hashlib.sha256(data).hexdigest()) if len(data) >= _HASH_LATER_BYTES
              else hashlib.sha256(data).hexdigest())
    if len(parsed.kind) == 0:
        raise MeasurementFileError(path, pre.header_line, "header only: the file has no data rows")
    comments = (*pre.comments, *parsed.comments)
    if pre.version == 1 and not api_couplings:
        return Measurements(names, parsed.kind, parsed.q, parsed.points, parsed.lines,
                            source=str(path), comments=comments, digest=sha256)
    d = pre.directives
    q, points = parsed.q, parsed.points
    length, angle = d.units
    if angle != "rad":
        q = q * ANGLE_UNITS[angle]
    if length != "m":
        points = points * LENGTH_UNITS[length]
    couplings = _all_couplings(d.couplings, d.coupling_lines, api_couplings, names, path)
    q = _apply_couplings(q, parsed.kind, parsed.lines, couplings, names, path)
    base = np.flatnonzero(parsed.kind == BASE)
    if d.base_device and base.size:
        raise MeasurementFileError(
            path, int(parsed.lines[base[0]]), f"a base row, but '# base: device' (line {d.base_line}) "
            "says the device frame is the robot's root frame: leave the base rows out, or the directive")
    target, targets = _target_indices(parsed.targets)
    # Version 2's sweeps are grouped once no reading is wild (read_measurements): till then each
    # joint's rows stand as one sweep, numbered by the joint (a placeholder cheaper to make).
    return Measurements(
        names, parsed.kind, q, points, parsed.lines, source=str(path), comments=comments,
        target=target, targets=targets, sweep=np.maximum(parsed.kind, -1), couplings=couplings,
        base_frame="device" if d.base_device else "plane" if base.size else "none",
        units=d.units, version=pre.version, digest=sha256, sigma=parsed.sigma,
    )


def _all_couplings(in_file, lines, api, names, path) -> tuple[Coupling, ...]:
    """The file's couplings, then those of the API; refuse a joint coupled in both, or a chain."""
    for c, line in zip(in_file, lines):
        for a in api:
            if a.joint == c.joint:
                raise MeasurementFileError(
                    path, line, f"joint {names[c.joint]!r} is coupled both by this directive and by "
                    f"--coupling '{format_coupling(a, names)}': give it once")
    problem = check_couplings((*in_file, *api), names)
    if problem:
        raise MeasurementFileError(path, None, f"the file's couplings and --coupling together: {problem}")
    return (*in_file, *api)


def _apply_couplings(q: np.ndarray, kind: np.ndarray, lines: np.ndarray, couplings, names,
                     path) -> np.ndarray:
    """(N, n) model angles from the readings ``q``: J's angle += K * I's reading."""
    if not couplings:
        return q
    out = q.copy()
    for c in couplings:
        unknown = np.flatnonzero((kind == c.source) & np.isnan(q[:, c.source]))
        if unknown.size:
            raise MeasurementFileError(
                path, int(lines[unknown[0]]),
                f"a points-only sweep of {names[c.source]!r}, but {names[c.joint]!r} is coupled to it "
                f"({format_coupling(c, names)}): the model angle of {names[c.joint]!r} is unknown "
                "without its reading")
        with np.errstate(over="ignore"):
            out[:, c.joint] = q[:, c.joint] + c.factor * q[:, c.source]
        wild = np.flatnonzero(np.isinf(out[:, c.joint]))
        if wild.size:  # readings near the largest float: no joint reads that
            r = int(wild[0])
            raise MeasurementFileError(
                path, int(lines[r]), f"the model angle of {names[c.joint]!r} ({format_coupling(c, names)}) "
                f"overflows: {names[c.joint]!r} = {q[r, c.joint]:.6g}, {names[c.source]!r} = "
                f"{q[r, c.source]:.6g} are not plausible joint readings")
    return out


def _target_indices(names_by_row: np.ndarray | Targets | None) -> tuple[np.ndarray | None, tuple[str, ...]]:
    """(N,) target index of each row (-1 on base rows) and the names in order of first appearance,
    from the name of each row (the byte-scanning and slow parsers), or as the Arrow parser indexed them."""
    if names_by_row is None:
        return None, ()
    if isinstance(names_by_row, Targets):
        return names_by_row.codes, names_by_row.names
    values, first, inverse = np.unique(names_by_row, return_index=True, return_inverse=True)
    named = values != b""
    order = np.argsort(np.where(named, first, -1), kind="stable")  # b'' (base rows) first
    rank = np.empty(values.size, dtype=np.int64)
    rank[order] = np.arange(values.size) - (~named).sum()
    rank[~named] = -1
    return rank[inverse.ravel()], tuple(v.decode("ascii") for v in values[order][named[order]])
