"""Reports of a calibration: ``dh.csv``, ``report.json`` and printed tables.

SI units in files (m, rad); mm and degrees only in printed tables.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from .dh import PARALLEL_THRESHOLD, DHChain, DHParameters
from .identify import Calibration
from .outliers import THRESHOLD as OUTLIER_THRESHOLD

__all__ = ["dh_csv", "report_dict", "table2", "write_json"]

_PARAMS = ("b", "theta", "a", "alpha", "beta")
_LENGTHS = ("b", "a")


def _rows(params: DHParameters, names: tuple[str, ...]):
    """(row name, kind, values dict) per row, base tilt first."""
    yield "base", "tilt", {"b": 0.0, "theta": 0.0, "a": 0.0, "alpha": params.base_tilt[0], "beta": params.base_tilt[1]}
    for i, name in enumerate(names):
        yield name, params.kind[i], {p: getattr(params, p)[i] for p in _PARAMS}


def _wrap(angle: float) -> float:
    return float(np.angle(np.exp(1j * angle)))


def dh_csv(cal: Calibration) -> str:
    """``dh.csv``: identified beside nominal per row, SI units, full precision.

    Rows: ``base`` (tilt of axis 1 on the base plane: α = γ about x, β = δ
    about y), then one per joint (its reading adds to θ); the last joint's
    row places the measured point. Columns ``<p>_nominal, <p>`` for p in
    b, theta, a, alpha, beta, then ``encoder_offset`` (identified minus
    nominal θ, to add to the controller's zero) and, after refinement,
    ``<p>_std``.
    """
    std = _param_std(cal)
    header = ["row", "kind"]
    for p in _PARAMS:
        header += [f"{p}_nominal", p]
    header.append("encoder_offset")
    if std is not None:
        header += [f"{p}_std" for p in _PARAMS]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    names = cal.robot.joint_names
    offsets = cal.encoder_offsets
    nominal_rows = list(_rows(cal.nominal.params, names))
    for k, (name, kind, values) in enumerate(_rows(cal.identified.params, names)):
        nominal = nominal_rows[k][2]
        row = [name, kind]
        for p in _PARAMS:
            row += [repr(float(nominal[p])), repr(float(values[p]))]
        row.append(repr(float(offsets[k - 1])) if k else "0.0")
        if std is not None:
            row += [repr(float(std[p][k])) for p in _PARAMS]
        writer.writerow(row)
    return out.getvalue()


def _param_std(cal: Calibration) -> dict[str, np.ndarray] | None:
    """Standard deviations per parameter, (n+1,) each with the base row first, or None."""
    ref = cal.refinement
    if ref is None or not hasattr(ref, "parameter_std"):
        return None
    return ref.parameter_std()


def report_dict(cal: Calibration) -> dict:
    """Everything ``report.json`` holds, as plain JSON types (SI units)."""
    names = cal.robot.joint_names
    sweeps = []
    scales = cal.joint_scales()
    for j, circle in enumerate(cal.circles):
        sweeps.append({
            "joint": names[j],
            "points": int(len(circle.residuals)),
            "arc_deg": float(np.rad2deg(circle.arc)),
            "radius_m": float(circle.radius),
            "fit_rms_m": circle.rms,
            "max_residual_m": circle.max_residual,
            "joint_scale": float(scales[j, 0]),
            "joint_scale_std": float(scales[j, 1]),
            "lock_rad": [None if k == j else float(v) for k, v in enumerate(cal.locks[j])],
        })
    p = cal.identified.params
    kinds = list(p.kind[:-1])
    report = {
        "format": "pincal-report v1",
        "robot": cal.robot.name,
        "urdf": str(cal.robot.urdf_path),
        "measurements": cal.measurements.source,
        "circle_fit": cal.method,
        "sweeps": sweeps,
        "base_plane": {
            "points": int(len(cal.base_residuals)),
            "rms_m": float(np.sqrt(np.mean(cal.base_residuals**2))),
            "max_residual_m": float(np.max(np.abs(cal.base_residuals))),
        },
        "rejected_outliers": {
            "test": "robust residual test, threshold %g robust noise scales" % OUTLIER_THRESHOLD,
            "lines": list(cal.rejected_lines),
        },
        "near_parallel_pairs": [
            [names[i], names[i + 1]] for i, k in enumerate(kinds) if k == "hayati"
        ],
        "parallel_threshold_deg": float(np.rad2deg(PARALLEL_THRESHOLD)),
        "measured_point_in_last_link_m": [float(v) for v in cal.point_in_last],
        "last_link": cal.robot.joint_names[-1],
        "device_pose_of_base": [[float(v) for v in row] for row in cal.device_pose],
        "encoder_offsets_rad": {n: float(v) for n, v in zip(names, cal.encoder_offsets)},
        "conventions": {
            "base_frame": "on the base plane at axis 1; heading: as the nominal robot's at zero readings",
            "gauge": "joint 1's offset is fixed by the base heading; the last joint's offset is "
            "relative to the measured point, whose azimuth on the fixture is unknown",
        },
    }
    ref = cal.refinement
    if ref is not None and hasattr(ref, "to_dict"):
        report["refinement"] = ref.to_dict()
    return report


def write_json(data: dict, path: str | Path) -> None:
    Path(path).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def table2(
    names: tuple[str, ...],
    columns: dict[str, DHChain],
    reference: str | None = None,
    std: dict[str, np.ndarray] | None = None,
) -> str:
    """A Table-2-style comparison: b, θ, a, α (and β on Hayati rows) per joint
    for each chain in ``columns`` (title -> chain), in mm and degrees; with
    ``reference``, the difference of the last column from it; with ``std``
    (``Refinement.parameter_std()``: base row first), the last column's
    standard deviations."""
    titles = list(columns)
    lines = []
    head = f"{'joint':<22}{'par':>5}" + "".join(f"{t:>14}" for t in titles)
    if reference:
        head += f"{'Δ vs ' + reference:>16}"
    if std is not None:
        head += f"{'± σ':>12}"
    lines.append(head)
    lines.append("-" * len(head))
    last = columns[titles[-1]].params
    for i, name in enumerate(names):
        kind = last.kind[i]
        pars = ["b", "theta", "a", "alpha"] + (["beta"] if kind == "hayati" else [])
        for p in pars:
            vals = [getattr(columns[t].params, p)[i] for t in titles]
            scale, unit = (1e3, "mm") if p in _LENGTHS else (np.rad2deg(1.0), "°")
            label = {"theta": "θ", "alpha": "α", "beta": "β"}.get(p, p)
            row = f"{name if p == 'b' else '':<22}{label + ' ' + unit:>5}"
            row += "".join(f"{v * scale:>14.4f}" for v in vals)
            if reference:
                ref = getattr(columns[reference].params, p)[i]
                diff = vals[-1] - ref
                if p not in _LENGTHS:
                    diff = _wrap(diff)
                row += f"{diff * scale:>16.4f}"
            if std is not None:
                row += f"{std[p][i + 1] * scale:>12.4f}"
            lines.append(row)
    return "\n".join(lines)
