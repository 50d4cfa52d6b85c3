"""A calibration's DH rows as people read them: ``dh.csv`` and the printed table.

The rows are pincal's (``pincal.dh``: b, θ, a, α, β per joint, the base
tilt first), in the signs and zeros of the user's own DH table when the
robot was built from one (``--dh``; ``robot.dh_convention``: α −90° stays
−90°, θ 0 stays 0, the identified values small changes of them), else in
pincal's (α in (0, π)). What the measurements do not fix is marked, not
shown as "identified = nominal, Δ 0":

- the last joint's row places the measured point (b, θ, a: its height,
  azimuth and radius about the axis): identified, with no nominal; its θ,
  and so the last joint's zero (encoder offset), is a convention: the
  point's azimuth on the fixture is not measured; α (and β) are 0 by
  definition (frame n+1 sits on the point, z along axis n);
- joint 1's θ (and encoder offset) is the base heading, a convention (the
  nominal robot's) unless a heading point or a registered device fixed it;
  without base information, joint 1's b too (frame 1's nominal height);
- a joint parked for the whole campaign (``Calibration.parked``) has its axis
  where the start put it: its ``dh.csv`` kind is followed by `` held``
  (``dh held``) and its note says at which reading.

``dh.csv`` (SI units, numbers as ``util.numbers`` writes them) has the
nominal cells of the point row empty and a last column ``note`` saying, on
the base row, whose signs the rows follow and, on the marked rows, why.
The printed table (mm, degrees) shows ``—`` for "no nominal" and
``convention`` in the Δ column, with the reasons under it.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np

from ..geometry.dh import DHChain, DHParameters
from ..geometry.spatial import wrap_angle
from ..identification.calibration import Calibration
from ..robot.dh_convention import table_convention
from ..util.numbers import format_number

__all__ = ["DHRows", "calibration_rows", "calibration_table", "dh_csv", "table2"]

_PARAMS = ("b", "theta", "a", "alpha", "beta")
_LENGTHS = ("b", "a")
_LABELS = {"theta": "θ", "alpha": "α", "beta": "β"}
#: Values below this [m, rad] are rounding noise: written 0.
_NOISE = 1e-15
_NO_NOMINAL, _CONVENTION = "no nominal", "convention"


@dataclass(frozen=True, eq=False)
class DHRows:
    """A calibration's joint rows, nominal beside identified, in the signs the robot's table uses.

    Attributes:
        joints: (n,) chain joint names.
        kind: (n,) ``"dh"``, ``"hayati"`` or ``"point"`` (the last row).
        nominal, identified: {parameter: (n,)} b, theta, a, alpha, beta [m, rad]; NaN for no nominal
            (the measured point's row).
        marks: {(row, parameter): "no nominal" | "convention"} what the measurements do not fix.
        notes: (n,) per row why its marks are there ("" for none).
        signs: Whose signs and zeros the rows follow, in words ("the signs and zeros of the DH table
            X.csv", "pincal's signs (...)").
    """

    joints: tuple[str, ...]
    kind: tuple[str, ...]
    nominal: dict[str, np.ndarray]
    identified: dict[str, np.ndarray]
    marks: dict[tuple[int, str], str]
    notes: tuple[str, ...]
    signs: str


def _signed(params: DHParameters, convention) -> dict[str, np.ndarray]:
    values = {p: np.array(getattr(params, p), dtype=float) for p in _PARAMS}
    if convention is not None:
        values["theta"], values["a"], values["alpha"], values["beta"] = convention.rows(
            values["theta"], values["a"], values["alpha"], values["beta"], point_last=params.kind[-1] == "point")
    return values


def calibration_rows(cal: Calibration) -> DHRows:
    """The DH rows of ``cal`` (module docstring): the user's signs, conventions marked."""
    names, n = cal.robot.joint_names, cal.robot.n_joints
    convention = table_convention(cal.robot, cal.nominal.frames)
    marks: dict[tuple[int, str], str] = {}
    notes = [""] * n
    heading_fixed = cal.heading_point is not None or cal.measurements.base_frame == "device"
    if cal.measurements.base_frame == "none":
        marks[(0, "b")] = marks[(0, "theta")] = _CONVENTION
        notes[0] = "b, theta, encoder_offset: nominal (no base information: frame 1's height and the heading)"
    elif not heading_fixed:
        marks[(0, "theta")] = _CONVENTION
        notes[0] = "theta, encoder_offset: the base heading, a convention (the nominal robot's)"
    if cal.nominal.params.kind[-1] == "point":
        last = n - 1
        marks.update({(last, "b"): _NO_NOMINAL, (last, "a"): _NO_NOMINAL, (last, "theta"): _CONVENTION,
                      (last, "alpha"): _CONVENTION, (last, "beta"): _CONVENTION})
        notes[last] = ("places the measured point: b, theta, a its height, azimuth and radius about the axis "
                       "(identified, no nominal); theta and encoder_offset are conventions (the joint's zero is "
                       "relative to the point, whose azimuth on the fixture is not measured); alpha, beta 0 by "
                       "definition")
    for parked in cal.parked:  # held for the campaign: the data do not see its axis
        held = (f"held: parked at reading {parked.reading:.6g} rad for the whole campaign, its axis where the "
                "start put it (the nominal axis, placed on the data)")
        notes[parked.joint] = f"{notes[parked.joint]}; {held}" if notes[parked.joint] else held
    signs = ("the signs and zeros of the DH table " + convention.name if convention is not None
             else "pincal's signs (alpha in (0, pi): x_{i+1} along z_i x z_{i+1})")
    nominal = _signed(cal.nominal.params, convention)
    if cal.nominal.params.kind[-1] == "point":
        for p in _PARAMS:
            nominal[p][-1] = np.nan  # the measured point has no nominal: the identified one carried onto it
    return DHRows(tuple(names), tuple(cal.nominal.params.kind), nominal,
                  _signed(cal.identified.params, convention), marks, tuple(notes), signs)


def _number(value: float) -> str:
    """A value of ``dh.csv``: ``util.numbers``' text, empty for NaN (no such value)."""
    return "" if np.isnan(value) else format_number(value, zero_below=_NOISE)


def dh_csv(cal: Calibration) -> str:
    """``dh.csv``: identified beside nominal per row, SI units.

    Rows: ``base`` (tilt of axis 1 on the base plane: α = γ about x, β = δ
    about y), then one per joint (its reading adds to θ); the last joint's
    row places the measured point. Columns ``<p>_nominal, <p>`` for p in
    b, theta, a, alpha, beta, then ``encoder_offset`` (identified minus
    nominal θ, to add to the controller's zero), after refinement
    ``<p>_std``, and ``note`` (module docstring).
    """
    rows = calibration_rows(cal)
    std = None if cal.refinement is None else cal.refinement.parameter_std()
    header = ["row", "kind"]
    for p in _PARAMS:
        header += [f"{p}_nominal", p]
    header.append("encoder_offset")
    if std is not None:
        header += [f"{p}_std" for p in _PARAMS]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([*header, "note"])
    base_kind = {"plane": "tilt", "device": "device", "none": "nominal"}[cal.measurements.base_frame]
    tilt = [(0.0, 0.0)] * 3 + [(cal.nominal.params.base_tilt[0], cal.identified.params.base_tilt[0]),
                               (cal.nominal.params.base_tilt[1], cal.identified.params.base_tilt[1])]
    base = ["base", base_kind, *(_number(v) for pair in tilt for v in pair), "0"]
    writer.writerow(base + ([_number(std[p][0]) for p in _PARAMS] if std is not None else []) + [rows.signs])
    parked = {p.joint for p in cal.parked}  # their row's kind says so: "dh held"
    for i, name in enumerate(rows.joints):
        row = [name, rows.kind[i] + (" held" if i in parked else "")]
        for p in _PARAMS:
            row += [_number(rows.nominal[p][i]), _number(rows.identified[p][i])]
        row.append("0" if rows.marks.get((i, "theta")) == _CONVENTION else _number(cal.reading_offsets[i]))
        if std is not None:
            row += [_number(std[p][i + 1]) for p in _PARAMS]
        writer.writerow(row + [rows.notes[i]])
    return out.getvalue()


def _shown(value: float) -> float:
    """``value`` as the table prints it (4 decimals), without a sign on zero (``0.0000``, not ``-0.0000``)."""
    return round(float(value), 4) + 0.0


def _table_lines(rows: DHRows, titles: list[str], values: dict[str, dict[str, np.ndarray]],
                 reference: str | None, std: dict[str, np.ndarray] | None) -> list[str]:
    """Lines of a Table-2-style comparison of ``values`` (title -> {parameter: (n,)}), mm and degrees."""
    head = f"{'joint':<22}{'par':>5}" + "".join(f"{t:>14}" for t in titles)
    head += f"{'Δ vs ' + reference:>16}" if reference else ""
    head += f"{'± σ':>12}" if std is not None else ""
    lines = [head, "-" * len(head)]
    for i, name in enumerate(rows.joints):
        for p in ["b", "theta", "a", "alpha"] + (["beta"] if rows.kind[i] == "hayati" else []):
            scale, unit = (1e3, "mm") if p in _LENGTHS else (np.rad2deg(1.0), "°")
            mark = rows.marks.get((i, p))
            line = f"{name if p == 'b' else '':<22}{_LABELS.get(p, p) + ' ' + unit:>5}"
            for t in titles:
                v = values[t][p][i]
                line += f"{'—':>14}" if np.isnan(v) else f"{_shown(v * scale):>14.4f}"
            if reference:
                diff = values[titles[-1]][p][i] - values[reference][p][i]
                diff = diff if p in _LENGTHS else wrap_angle(diff)
                line += f"{'—' if mark == _NO_NOMINAL else mark:>16}" if mark else f"{_shown(diff * scale):>16.4f}"
            if std is not None:
                line += f"{std[p][i + 1] * scale:>12.4f}"
            lines.append(line)
    return lines


def table2(names: tuple[str, ...], columns: dict[str, DHChain], reference: str | None = None,
           std: dict[str, np.ndarray] | None = None) -> str:
    """A Table-2-style comparison: b, θ, a, α (and β on Hayati rows) per joint
    for each chain in ``columns`` (title -> chain), in mm and degrees, pincal's
    signs; with ``reference``, the difference of the last column from it; with
    ``std`` (``Refinement.parameter_std()``: base row first), the last column's
    standard deviations."""
    titles = list(columns)
    last = columns[titles[-1]].params
    rows = DHRows(tuple(names), tuple(last.kind), {}, {}, {}, ("",) * len(names), "")
    values = {t: {p: getattr(columns[t].params, p) for p in _PARAMS} for t in titles}
    return "\n".join(_table_lines(rows, titles, values, reference, std))


def calibration_table(cal: Calibration, std: dict[str, np.ndarray] | None = None) -> str:
    """The printed table of a calibration: nominal, identified and Δ per DH parameter (mm, degrees), in
    the signs of the robot's own table, what the measurements do not fix marked and explained under it."""
    rows = calibration_rows(cal)
    values = {"nominal": rows.nominal, "identified": rows.identified}
    lines = _table_lines(rows, ["nominal", "identified"], values, "nominal", std)
    lines.append(f"rows in {rows.signs}")
    lines += [f"{name}: {note}" for name, note in zip(rows.joints, rows.notes) if note]
    return "\n".join(lines)
