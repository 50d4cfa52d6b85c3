"""Writing a measurement file: full precision, atomically; version 2 only when the value needs it."""

from __future__ import annotations

import math
from decimal import Decimal
from pathlib import Path

import numpy as np

from ..util.output import atomic_file
from .directives import DIRECTIVE, format_coupling
from .syntax import HEADER_LINE, HEADER_LINE_V2, LENGTH_EXPONENTS
from .value import ANGLE_UNITS, BASE, LENGTH_UNITS, Measurements

__all__ = ["sigma_cell", "write_measurements"]


def _format_rows(meas: Measurements) -> list[str]:
    """One version 1 text line per row, numbers as ``repr(float)`` (shortest exact round trip)."""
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


def _cell(v: float) -> str:
    return "" if math.isnan(v) else repr(v)


def sigma_cell(sigma: float, exponent: int) -> str:
    """The text of a sigma [m] in a file whose length unit is ``10**exponent`` m: ``repr`` of
    the value with its decimal point moved (exact, no exponent: ``2e-05`` m is ``0.02`` in
    mm), which the reader reads back to the bit (``syntax.sigma_value``)."""
    if not exponent:
        return repr(sigma)
    return format(Decimal(repr(sigma)).scaleb(-exponent), "f")


def _format_rows_v2(meas: Measurements, units: tuple[str, str]) -> list[str]:
    """One version 2 text line per row: controller readings in ``units``, empty cells for NaN,
    the sigma last if the value has one."""
    q = meas.readings(meas.q)
    if units[1] != "rad":
        q = q / ANGLE_UNITS[units[1]]
    points = meas.points * 1e3 if units[0] == "mm" else meas.points
    names = [meas.sweep_name(k) for k in range(-2, meas.n_joints)]
    exponent = LENGTH_EXPONENTS[units[0]]
    sigmas = [None] * len(meas) if meas.sigma is None else [sigma_cell(s, exponent) for s in meas.sigma.tolist()]
    out = []
    for kind, t, qi, p, sigma in zip(meas.kind.tolist(), meas.target.tolist(), q.tolist(), points.tolist(), sigmas):
        cells = [names[kind + 2]]
        if meas.targets:
            cells.append("" if t < 0 else meas.targets[t])
        cells += ["" if kind == BASE else _cell(v) for v in qi]
        cells += [repr(v) for v in p]
        if sigma is not None:
            cells.append(sigma)
        out.append(",".join(cells))
    return out


def write_measurements(meas: Measurements, path: str | Path, comments: tuple[str, ...] = (), *,
                       units: tuple[str, str] = ("m", "rad"), version: int | None = None) -> None:
    """Write ``meas`` as a measurement file, atomically (temporary file, then rename).

    Version 1 (byte for byte as before) unless the value needs version 2
    (``meas.needs_version_2()``: targets, points-only sweeps, several sweeps of
    a joint or none, couplings, ``base_frame == "device"``, per-point sigma, units
    other than SI asked by ``units``) or ``version=2`` is asked. Version 2 writes the
    directives (``# units:``, ``# base: device``, one ``# coupling:`` per coupling), a
    target column when ``meas.targets``, the controller's readings
    (``meas.readings(meas.q)``), empty cells where ``q`` is NaN, and a ``sigma``
    column when ``meas.sigma`` is not None.

    Numbers are written with full precision (``repr(float)``), divided by the
    unit's size in SI (``mm``: ``v * 1e3``; ``deg``: ``v / (π / 180)``), so
    reading the file back gives the same floats in SI units (exactly, or
    within 1e-15 relative when converted); a sigma, ``sigma_cell``, to the bit in mm
    as in metres. The comments are ``meas.comments`` then ``comments``, one ``# `` line each.

    Args:
        units: (length, angle) to write (``meas.units`` is what the file read declared;
            pass it to write the same units back).
        version: 1, 2 or None (the lowest that holds the value).

    Raises:
        ValueError: A comment holds a line break, or ``version=1`` for a value that needs 2.
    """
    path = Path(path)
    units = tuple(units)
    if units[0] not in LENGTH_UNITS or units[1] not in ANGLE_UNITS:
        raise ValueError(f"units must be (m|mm, rad|deg), got {units!r}")
    needs_2 = meas.needs_version_2() or units != ("m", "rad")
    if version not in (None, 1, 2):
        raise ValueError(f"version must be 1, 2 or None, got {version!r}")
    if version == 1 and needs_2:
        raise ValueError("this value needs version 2 of the format (targets, points-only or "
                         "repeated sweeps, couplings, a device base, per-point sigma or units other than SI)")
    all_comments = (*meas.comments, *comments)
    if any("\n" in c or "\r" in c for c in all_comments):
        raise ValueError("a comment holds a line break; write one comment per line")
    if version == 2 or (version is None and needs_2):
        for c in all_comments:
            if DIRECTIVE.match(f"# {c}"):
                raise ValueError(f"comment {c!r} would read as a version 2 directive")
        directives = []
        if units != ("m", "rad"):
            directives.append(f"# units: length={units[0]} angle={units[1]}")
        if meas.base_frame == "device":
            directives.append("# base: device")
        directives += [f"# coupling: {format_coupling(c, meas.joint_names)}" for c in meas.couplings]
        columns = ["sweep", *(["target"] if meas.targets else []), *meas.joint_names, "x", "y", "z",
                   *(["sigma"] if meas.sigma is not None else [])]
        text = [HEADER_LINE_V2, *directives, *(f"# {c}" for c in all_comments), ",".join(columns),
                *_format_rows_v2(meas, units)]
    else:
        header = ",".join(["sweep", *meas.joint_names, "x", "y", "z"])
        text = [HEADER_LINE, *(f"# {c}" for c in all_comments), header, *_format_rows(meas)]
    with atomic_file(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write("\n".join(text) + "\n")
