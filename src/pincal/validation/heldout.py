"""A calibration result on held-out points: how well it predicts what it never saw.

The calibrated model, with its registration and target points as identified (nothing refitted),
predicts every held-out row in the device frame (``CalibrationResult.predict_device``); so does
the nominal model registered to the training rows at identify time (``nominal_registration``: the
"before" figure). What a row is:

- a sweep or pose row with every reading known: a prediction of each model, its error
  ``|measured - predicted|`` [m];
- a base row (a point on the floor): not a prediction of the arm; its distance to the identified
  base plane instead, when the result has one (``base_frame`` plane or device), else left out;
- a points-only sweep row: the swept joint's reading is unknown, so no model predicts the point.
  Left out, and counted: optimising the angle out (the distance to the predicted circle, as the
  refinement does) would hide the error along the circle, which a joint-angle error makes.

The held-out file must be of the result's chain (its header names the result's joints), name only
targets the result knows (or none, when the result has one unnamed target), declare the couplings
the result was calibrated with (the readings must be logged the same way: they are not guessed),
and not declare its device frame to be the robot's (``# base: device``) unless the result's was.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MeasurementFileError
from ..exports.result_dir import CalibrationResult
from ..exports.urdf import MEASURED_POINT
from ..measurements import BASE, POSE, Measurements
from ..measurements.directives import format_coupling
from ..measurements.preamble import Preamble, read_preamble
from .statistics import ErrorStatistics, ModelErrors, error_statistics, model_errors

__all__ = ["Validation", "check_heldout", "check_heldout_header", "predictable_rows", "validate_result"]

#: Bytes of a held-out file read again to name the line of a directive or of its header.
_PREAMBLE_BYTES = 1 << 20


def predictable_rows(meas: Measurements) -> np.ndarray:
    """(N,) indices of the rows a model predicts: sweep and pose rows with every reading known."""
    arm = (meas.kind >= 0) | (meas.kind == POSE)
    return np.flatnonzero(arm & np.isfinite(meas.q).all(axis=1))


@dataclass(frozen=True, eq=False)
class Validation:
    """A result's predictions of held-out rows.

    Attributes:
        result: The result folder.
        source: The held-out file.
        rows: (N,) the rows predicted (indices into the held-out measurements).
        calibrated: The calibrated model's errors at them.
        nominal: The registered nominal model's, or ``None`` (``nominal_note`` says why).
        nominal_note: Why there is no nominal figure ("" when there is).
        base_plane: |distance| of the base rows to the identified base plane [m], or ``None``.
        left_out: What was not predicted, in words, one entry each (empty: nothing).
    """

    result: Path
    source: str
    rows: np.ndarray
    calibrated: ModelErrors
    nominal: ModelErrors | None
    nominal_note: str
    base_plane: ErrorStatistics | None
    left_out: tuple[str, ...]

    @property
    def ratio(self) -> dict[str, float] | None:
        """Nominal over calibrated RMS, overall (``""``) and per target name (``inf`` over an RMS of
        zero); ``None`` without nominal."""
        if self.nominal is None:
            return None

        def over(a: float, b: float) -> float:
            return a / b if b > 0 else float("inf")

        out = {"": over(self.nominal.overall.rms, self.calibrated.overall.rms)}
        for name, stats in self.calibrated.per_target.items():
            out[name or MEASURED_POINT] = over(self.nominal.per_target[name].rms, stats.rms)
        return out


def validate_result(result: CalibrationResult, meas: Measurements) -> Validation:
    """Predict the held-out rows ``meas`` (read against ``result.robot``) by ``result``.

    Raises:
        MeasurementFileError: ``meas`` is not a held-out file of this result (``check_heldout``),
            or it has no row a model predicts.
    """
    target = check_heldout(result, meas)
    rows = predictable_rows(meas)
    if len(rows) == 0:
        raise MeasurementFileError(meas.source, None, "no sweep or pose row with every reading known: nothing "
                                   "to predict (base rows and points-only sweeps are not predictions of the arm)")
    q, measured = meas.q[rows], meas.points[rows]
    names = result.target_names
    calibrated = model_errors(np.linalg.norm(measured - result.predict_device(q, target[rows]), axis=1),
                              target[rows], names)
    nominal = None
    if result.nominal is not None:
        nominal = model_errors(np.linalg.norm(measured - result.nominal.predict_device(q, target[rows]), axis=1),
                               target[rows], names)
    base_plane, left_out = _base_rows(result, meas)
    points_only = int(((meas.kind >= 0) & ~np.isfinite(meas.q).all(axis=1)).sum())
    if points_only:
        left_out += (f"{points_only} points-only sweep row{'s' * (points_only > 1)} (the swept joint's reading "
                     "is unknown: no model predicts the point)",)
    return Validation(result.directory, meas.source, rows, calibrated, nominal, result.nominal_note, base_plane,
                      left_out)


def _base_rows(result: CalibrationResult, meas: Measurements) -> tuple[ErrorStatistics | None, tuple[str, ...]]:
    """The base rows' |distance| to the identified base plane (the x-y plane of the result's root
    frame, in the device frame), or what was left out and why."""
    base = meas.base_rows()
    if len(base) == 0:
        return None, ()
    if result.base_frame not in ("plane", "device"):
        why = ("the result has no identified base plane (calibrated without base information)"
               if result.base_frame == "none" else "report.json does not say how the base was fixed")
        return None, (f"{len(base)} base row{'s' * (len(base) > 1)}: {why}",)
    pose = result.base_in_device
    distance = (meas.points[base] - pose[:3, 3]) @ pose[:3, 2]
    return error_statistics(np.abs(distance)), ()


def check_heldout(result: CalibrationResult, meas: Measurements) -> np.ndarray:
    """(N,) each row's target as an index into ``result.target_names`` (-1 on base rows).

    Raises:
        MeasurementFileError: ``meas`` is of another chain, names a target the result does not
            know (or none, when the result has several), declares other couplings than the result
            was calibrated with, or declares its device frame the robot's when the result's was not.
    """
    path = meas.source
    if meas.joint_names != result.joint_names:
        raise MeasurementFileError(path, None, f"its joints {list(meas.joint_names)} are not the chain of the "
                                   f"result {result.directory} {list(result.joint_names)}")
    _check_couplings(result, meas)
    if meas.base_frame == "device" and result.base_frame != "device":
        pre = _preamble(meas)
        line = pre.directives.base_line if pre else None
        raise MeasurementFileError(path, line, "'# base: device' says the device frame is the robot's, but the "
                                   f"result {result.directory} was calibrated in a device frame placed elsewhere: "
                                   "held-out points must be measured in the training's device frame")
    return _target_indices(result, meas)


def check_heldout_header(path: str | Path, joint_names: tuple[str, ...], result: Path | str = "the result") -> None:
    """Refuse, before it is read, a held-out file whose header names another chain's joints than
    ``joint_names`` (the result's): the reader would list every column; the cause is the robot.

    A header this check cannot take apart (no ``sweep`` first, no ``x,y,z`` last) is the reader's to judge.

    Raises:
        MeasurementFileError: its joint columns are another robot's, or other names than the result's.
    """
    found = _header(Path(path))
    if found is None:
        return
    line, cells = found
    if cells[:1] != ["sweep"] or cells[-3:] != ["x", "y", "z"]:
        return
    columns = [c for c in cells[1:-3] if c != "target"]
    unknown = [c for c in columns if c not in joint_names]
    if not unknown:
        return
    chain = ", ".join(joint_names)
    if len(unknown) == len(columns):
        raise MeasurementFileError(path, line, f"its joints ({', '.join(columns)}) are none of the chain of {result} "
                                   f"({chain}): a file of another robot")
    missing = [j for j in joint_names if j not in columns]
    raise MeasurementFileError(path, line, f"joint column(s) {', '.join(unknown)} are not in the chain of {result} "
                               f"({chain})" + (f"; missing: {', '.join(missing)}" if missing else "")
                               + ": other joint names than the result's")


def _header(path: Path) -> tuple[int, list[str]] | None:
    """(1-based line, cells) of the first line of ``path`` that is neither a comment nor blank, or None."""
    if not path.is_file():
        return None
    with open(path, "rb") as f:
        head = f.read(_PREAMBLE_BYTES)
    text = head.decode("utf-8", "replace").removeprefix("\ufeff")
    for number, line in enumerate(text.splitlines(), 1):
        if line.strip() and not line.startswith("#"):
            return number, line.strip().split(",")
    return None


def _target_indices(result: CalibrationResult, meas: Measurements) -> np.ndarray:
    names = result.target_names
    known = ", ".join(repr(n) for n in names)
    if names == ("",):
        if meas.targets:
            row = int(np.flatnonzero(meas.target >= 0)[0])
            raise MeasurementFileError(meas.source, _line(meas, row), f"target {meas.targets[meas.target[row]]!r}: "
                                       f"the result {result.directory} knows one unnamed target (its file had no "
                                       "target column); leave the column out")
        return np.where(meas.kind == BASE, -1, 0)
    if not meas.targets:
        pre = _preamble(meas)
        raise MeasurementFileError(meas.source, pre.header_line if pre else None,
                                   f"no target column, but the result {result.directory} has targets {known}: "
                                   "say which one each row measures (a 'target' column, spec v2)")
    for t, name in enumerate(meas.targets):
        if name not in names:
            row = int(np.flatnonzero(meas.target == t)[0])
            raise MeasurementFileError(meas.source, _line(meas, row), f"target {name!r} is not one the result "
                                       f"{result.directory} knows ({known})")
    table = np.array([names.index(name) for name in meas.targets] + [-1])
    return table[meas.target]  # -1 (base rows) picks the last entry


def _check_couplings(result: CalibrationResult, meas: Measurements) -> None:
    """Refuse held-out readings logged with other couplings than the result's."""
    if set(meas.couplings) == set(result.couplings):
        return
    names = result.joint_names

    def words(couplings) -> str:
        return "; ".join(format_coupling(c, names) for c in couplings) or "none"

    pre = _preamble(meas)
    lines = dict(zip(pre.directives.couplings, pre.directives.coupling_lines)) if pre else {}
    extra = [c for c in meas.couplings if c not in result.couplings]
    line = lines.get(extra[0]) if extra else None
    missing = [c for c in result.couplings if c not in meas.couplings]
    fix = (f"; add '# coupling: {format_coupling(missing[0], names)}' to the file or pass --coupling"
           if missing and not extra else "")
    raise MeasurementFileError(meas.source, line, f"its couplings ({words(meas.couplings)}) are not those the result "
                               f"{result.directory} was calibrated with ({words(result.couplings)}): the readings "
                               f"must be logged as the training's{fix}")


def _line(meas: Measurements, row: int) -> int | None:
    line = int(meas.source_lines[row])
    return line if line > 0 else None


def _preamble(meas: Measurements) -> Preamble | None:
    """The held-out file's preamble (directives, header line), read again; ``None`` if it is not a file."""
    path = Path(meas.source)
    if not path.is_file():
        return None
    with open(path, "rb") as f:
        head = f.read(_PREAMBLE_BYTES)
    try:
        return read_preamble(head, meas.joint_names, path)
    except MeasurementFileError:
        return None
