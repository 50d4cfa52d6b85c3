"""Every report: ``dh.csv``, ``report.json``, and the printed tables of a calibration, its refinement and a plan.

SI units in files (m, rad); mm and degrees only in printed tables. The DH rows (``dh.csv``, the
printed table of a calibration) are ``dh_rows``'s, re-exported here.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.dh import PARALLEL_THRESHOLD
from ..identification.calibration import Calibration
from ..identification.outliers import THRESHOLD as OUTLIER_THRESHOLD
from ..identification.sweep_circles import STREAM_BIN
from ..util.output import atomic_file
from .campaign import campaign_notes, parked_report, weighting_report
from .dh_rows import calibration_table, dh_csv, table2

if TYPE_CHECKING:
    from ..planning import PlanResult
    from ..refinement import Refinement

__all__ = [
    "calibration_notes",
    "calibration_table",
    "dh_csv",
    "plan_table",
    "refinement_dict",
    "refinement_summary",
    "refinement_table",
    "report_dict",
    "std_table",
    "table2",
    "write_json",
]

def report_dict(cal: Calibration, tip=None) -> dict:
    """Everything ``report.json`` holds, as plain JSON types (SI units); ``tip``: the tip
    frame identified from a fixture (``tip_frame.fit_tip_frame``), or ``None`` (nominal)."""
    names = cal.robot.joint_names
    meas = cal.measurements
    kinds = list(cal.identified.params.kind[:-1])
    report = {
        "format": "pincal-report v2",
        "robot": cal.robot.name,
        "urdf": str(cal.robot.source_path),
        "measurements": cal.measurements.source,
        "circle_fit": cal.method,
        "sweeps": _sweeps_report(cal),
        "joints_without_sweep": [n for j, n in enumerate(names) if all(s.joint != j for s in cal.sweeps)],
        "base_plane": _base_plane_report(cal),
        "units_in_file": {"length": meas.units[0], "angle": meas.units[1]},
        "couplings": [f"{names[c.joint]} += {c.factor!r} * {names[c.source]}" for c in meas.couplings],
        "rejected_outliers": {
            "test": f"robust residual test, threshold {OUTLIER_THRESHOLD:g} robust noise scales",
            "lines": list(cal.rejected_lines),
        },
        "near_parallel_pairs": [
            [names[i], names[i + 1]] for i, k in enumerate(kinds) if k == "hayati"
        ],
        "parallel_threshold_deg": float(np.rad2deg(PARALLEL_THRESHOLD)),
        "measured_point_in_last_link_m": [float(v) for v in cal.point_in_last],
        "targets_in_last_link_m": {
            name or "measured_point": [float(v) for v in p] for name, p in zip(cal.target_names, cal.points_in_last)
        },
        "last_link": cal.robot.joint_names[-1],
        "device_pose_of_base": [[float(v) for v in row] for row in cal.base_in_device],
        "encoder_offsets_rad": {n: float(v) for n, v in zip(names, cal.reading_offsets)},
        "encoder_offsets_are": "to add to the controller's own readings" + (
            " (couplings applied: model offsets mapped back through them)" if meas.couplings else ""),
        "conventions": _conventions_report(meas.base_frame),
        "tip_frame": _tip_report(cal, tip),
        "parked_joints": parked_report(cal),
        "weighting": weighting_report(meas),
    }
    if cal.refinement is not None:
        report["refinement"] = refinement_dict(cal.refinement)
    return report


def _sweeps_report(cal: Calibration) -> list[dict]:
    """Per sweep: its joint, lock, weighting and circles (one per target)."""
    names, meas = cal.robot.joint_names, cal.measurements
    sweeps = []
    circles = iter(zip(cal.circles(), cal.joint_scales()))
    for s in cal.sweeps:
        rows, kept = cal.thinned.get(s.index, (len(s.rows), len(s.rows)))
        entry = {
            "joint": names[s.joint],
            "points_only": s.points_only,
            "sense_of_rotation": "from the nominal model (points only)" if s.points_only else "from the readings",
            "lock_rad": [None if k == s.joint else float(v) for k, v in enumerate(s.lock)],
            "weighting": (f"streamed: {rows} rows thinned to {kept} (points within {np.rad2deg(STREAM_BIN):g} deg "
                          "on their circle averaged; every bin weighs one)" if rows != kept
                          else "every row weighs one"),
            "circles": [],
        }
        for _ in s.circles:
            (_label, _, _, circle), (scale, scale_std) = next(circles)
            entry["circles"].append({
                "target": meas.targets[s.targets[len(entry["circles"])]] if meas.targets else None,
                "points": int(len(circle.residuals)),
                "arc_deg": float(np.rad2deg(circle.arc)),
                "radius_m": float(circle.radius),
                "fit_rms_m": circle.rms,
                "max_residual_m": circle.max_residual,
                "joint_scale": _json(scale),
                "joint_scale_std": _json(scale_std),
            })
        sweeps.append(entry)
    return sweeps


def _base_plane_report(cal: Calibration) -> dict:
    """Where the base plane comes from, and how well the base points lie on it."""
    residuals = cal.base_residuals
    return {
        "source": {"plane": "measured base points", "device": "the device frame (base: device)",
                   "none": "nominal (no base information)"}[cal.measurements.base_frame],
        "points": int(len(residuals)),
        "rms_m": _json(np.sqrt(np.mean(residuals**2))) if len(residuals) else None,
        "max_residual_m": _json(np.max(np.abs(residuals))) if len(residuals) else None,
    }


def _conventions_report(base_frame: str) -> dict:
    """The conventions that fix what the measurements cannot see, in words."""
    return {
        "base_frame": {
            "plane": "on the base plane at axis 1; heading: as the nominal robot's at zero readings",
            "device": "the device frame (the device was registered to the robot base)",
            "none": "no base information: the base tilt, the height of frame 1 on axis 1 and the heading "
            "keep their nominal values",
        }[base_frame],
        "gauge": "joint 1's offset is fixed by the base heading; the last joint's offset is "
        "relative to the measured point, whose azimuth on the fixture is unknown",
    }


def _tip_report(cal: Calibration, tip) -> dict:
    """The tip frame: identified from a fixture (its fit), or nominal relative to the measured point."""
    out = {"link": cal.robot.tip_frame, "identified": tip is not None}
    if tip is None:
        out["note"] = ("stays nominal relative to the measured point: give the designed "
                       "target positions (--fixture) of 3 or more measured targets to identify it")
        return out
    shift, turn = tip.shift
    out.update({
        "fixture": tip.fixture,
        "targets": list(tip.names),
        "fit_rms_m": tip.rms,
        "target_errors_m": {n: float(e) for n, e in zip(tip.names, tip.target_errors)},
        "shift_from_nominal_m": shift,
        "rotation_from_nominal_rad": turn,
        "placement_in_last_joint": [[float(v) for v in row] for row in tip.tip_in_last],
    })
    return out


def _json(value) -> float | None:
    """A float for JSON: ``None`` for NaN or infinity."""
    value = float(value)
    return value if np.isfinite(value) else None


def write_json(data: dict, path: str | Path) -> None:
    """Write ``data`` as indented JSON, atomically."""
    with atomic_file(path) as tmp:
        Path(tmp).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def refinement_summary(ref: Refinement, q: np.ndarray | None = None) -> str:
    """Printable fit statistics, predicted error and unidentified parameters."""
    pred = ref.predicted_position_error(q)
    start = "circle point start" if ref.fit.group_rows[1:-1].any() else "start: the nominal model registered"
    lines = [
        f"joint refinement: {'converged' if ref.fit.converged else 'NOT converged'} "
        f"in {ref.fit.iterations} iterations; "
        f"residual RMS {ref.fit.rms * 1e3:.4g} mm ({start} {ref.fit.start_rms * 1e3:.4g} mm); "
        f"noise σ {ref.fit.sigma * 1e3:.4g} mm ({ref.fit.sigma_source})",
        f"predicted position error over the workspace: RMS {pred.rms * 1e3:.4g} mm, "
        f"expected max {pred.expected_max * 1e3:.4g} mm",
    ]
    if ref.fit.sigma_source == "stated per point" and ref.fit.variance_factor is not None:
        lines.append(f"stated per-point sigmas: variance factor chi^2/dof {ref.fit.variance_factor:.4g} "
                     "(about 1 when they are right; above, the data hold errors they do not state, and the "
                     f"predicted error is {np.sqrt(ref.fit.variance_factor):.3g} x too small)")
    lines += [f"UNIDENTIFIED {f.name}: {f.reason}" for f in ref.unidentified]
    return "\n".join(lines)


def refinement_table(ref: Refinement, q: np.ndarray | None = None) -> str:
    """Printable summary and the std of every DH parameter (mm, deg)."""
    return "\n".join([refinement_summary(ref, q), *std_table(ref.parameter_std(), ref.joint_names)])


def refinement_dict(ref: Refinement, q: np.ndarray | None = None) -> dict:
    """The refinement in ``report.json``: plain JSON types, SI units."""
    pred = ref.predicted_position_error(q)
    std = ref.parameter_std()
    return {
        "model": "product of exponentials on the zero-reading axes; 4 parameters per axis, "
        "measured point, base plane",
        "converged": bool(ref.fit.converged),
        "iterations": int(ref.fit.iterations),
        "residual_rms_m": ref.fit.rms,
        "start_residual_rms_m": ref.fit.start_rms,
        "noise_sigma_m": ref.fit.sigma,
        "noise_sigma_source": ref.fit.sigma_source,
        "variance_factor": None if ref.fit.variance_factor is None else _json_float(ref.fit.variance_factor),
        "noise_kind": ref.noise_kind,
        "degrees_of_freedom": int(ref.fit.degrees_of_freedom),
        "free_parameters": [
            {"name": n, "std": _json_float(s)} for n, s in zip(ref.free_names, ref.free_std)
        ],
        "fixed_parameters": [dataclasses.asdict(f) for f in ref.fit.fixed],
        "dh_std": {
            "rows": ["base", *ref.joint_names],
            **{k: [_json_float(v) for v in vals] for k, vals in std.items()},
        },
        "predicted_position_error_m": {
            "rms": _json_float(pred.rms),
            "expected_max": _json_float(pred.expected_max),
            "configurations": int(len(pred.per_pose)),
        },
        "sweep_contributions": [
            {"group": s.group, "rows": s.rows, "rms_halved_m": _json_float(s.rms_halved),
             "increase": _json_float(s.increase)}
            for s in ref.sweep_contributions(q)
        ],
    }


def _json_float(v: float) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def std_table(std: dict[str, np.ndarray], joint_names: tuple[str, ...]) -> list[str]:
    """Rows of standard deviations per DH parameter, mm and degrees (base tilt: α = γ, β = δ)."""
    def fmt(v, scale):
        return f"{v * scale:>10.4g}" if np.isfinite(v) else f"{'inf':>10}"

    rows = ("base tilt", *joint_names)
    width = max(len(r) for r in rows) + 2
    lines = [f"{'std of':<{width}}{'b [mm]':>10}{'θ [deg]':>10}{'a [mm]':>10}{'α [deg]':>10}{'β [deg]':>10}"]
    for k, row in enumerate(rows):
        lines.append(
            f"{row:<{width}}" + fmt(std["b"][k], 1e3) + fmt(std["theta"][k], 180 / np.pi) + fmt(std["a"][k], 1e3)
            + fmt(std["alpha"][k], 180 / np.pi) + fmt(std["beta"][k], 180 / np.pi)
        )
    return lines


def plan_table(result: PlanResult) -> str:
    """A plan's printable report (mm and degrees)."""
    p = result.plan
    arc = "the widest arcs the limits allow" if p.arc is None else f"{np.rad2deg(p.arc):.4g} deg arcs"
    lock = "zero" if p.lock is None else "(" + ", ".join(f"{np.rad2deg(v):.4g}" for v in p.lock) + ") deg"
    if result.noise_kind == "uniform":
        kind = f"uniform ±{result.noise * 1e3:.4g} mm"
    else:
        kind = f"Gaussian σ {result.noise * 1e3:.4g} mm"
    swept = len(result.joint_names) - len(set(p.no_sweep))
    sweeps = ("no sweep" if swept == 0 else f"{swept} sweeps of {p.points} points over {arc}, other joints "
              f"locked at {lock}")
    base = f"{p.base_points} base points" if p.base == "plane" else "no base rows"
    lines = [
        f"pincal plan: {result.robot}: {sweeps}; {base}, {p.poses} poses ({result.rows} rows)",
        f"device noise: {kind} per coordinate (σ {result.sigma * 1e3:.4g} mm)",
        f"predicted calibrated position error over {len(result.error.per_pose)} random configurations: "
        f"RMS {result.error.rms * 1e3:.4g} mm, expected max {result.error.expected_max * 1e3:.4g} mm",
    ]
    if result.unidentified:
        for f in result.unidentified:
            lines.append(f"UNIDENTIFIED {f.name}: {f.reason}")
    else:
        w = result.weakest
        lines.append(
            f"weakest: {w.group} (half its information raises the RMS error by {w.increase * 100:.1f} %)"
        )
        lines.append(f"{'group':<22}{'rows':>6}{'RMS if halved [mm]':>20}{'increase':>10}")
        for s in result.impacts:
            lines.append(f"{s.group:<22}{s.rows:>6}{s.rms_halved * 1e3:>20.4g}{s.increase * 100:>9.1f}%")
        for target in (0.1e-3, 0.05e-3, 0.01e-3):
            lines.append(
                f"for a predicted RMS error of {target * 1e3:g} mm: device noise "
                f"{'±' if result.noise_kind == 'uniform' else 'σ '}{result.required_noise(target) * 1e3:.3g} mm"
            )
    lines += std_table(result.parameter_std, result.joint_names)
    lines += plan_error_lines(result)
    return "\n".join(lines)


def plan_error_lines(result: PlanResult) -> list[str]:
    """A plan's lines on its joint error model (none for rigid joints): each coefficient's predicted
    std, the joints whose torque the rows do not vary enough for their compliance, the undetermined."""
    from ..planning.plan import TYPICAL_COMPLIANCE, WEAK_COMPLIANCE_STD

    if not result.error_names:
        return []
    units = {"compliance": " rad/Nm", "harmonic": " rad"}

    def std(name, v):
        unit = next((u for k, u in units.items() if k in name.split(": ")[1]), "")
        return f"{name} {v:.3g}{unit}" if np.isfinite(v) else f"{name} undetermined"

    lines = ["predicted std of the joint error coefficients: "
             + "; ".join(std(n, v) for n, v in zip(result.error_names, result.error_std))]
    weak = result.weak_torque
    for small, words in ((False, "torque varied too little to tell compliance from the zero offset"),
                         (True, "compliance unresolved though the rows span the torque: small everywhere (a heavier "
                          "--payload shows it)")):
        named = [s for s in weak if s.spans_workspace == small]
        if named:
            lines.append(f"{words} (std above {WEAK_COMPLIANCE_STD:.3g} rad/Nm, a tenth of a typical "
                         f"{TYPICAL_COMPLIANCE:.3g}): " + "; ".join(
                             f"{s.joint} {s.low:.3g}..{s.high:.3g} Nm over the rows ({s.workspace[0]:.3g}.."
                             f"{s.workspace[1]:.3g} Nm over the workspace)" for s in named))
    missing = result.unidentified_errors
    if missing:
        lines.append("unidentified joint error parameters: " + ", ".join(f.name for f in missing))
    return lines


def calibration_notes(cal: Calibration) -> list[str]:
    """Printable lines on what the measurements did not fix and how it was fixed instead."""
    names, meas = cal.robot.joint_names, cal.measurements
    lines = []
    if meas.base_frame == "none":
        lines.append("base: no base rows and no registered device: the base tilt, the height of frame 1 on "
                     f"{names[0]} and the heading keep their nominal values")
    elif meas.base_frame == "device":
        lines.append("base: the device frame is the root frame (base: device); tilt, height and heading identified")
    only = sorted({names[s.joint] for s in cal.sweeps if s.points_only})
    if only:
        lines.append(f"points-only sweeps ({', '.join(only)}): their sense of rotation is the nominal model's")
    lines += campaign_notes(cal)
    for index, (before, after) in sorted(cal.thinned.items()):
        sweep = next(s for s in cal.sweeps if s.index == index)
        lines.append(f"streamed sweep of {names[sweep.joint]}: {before} rows thinned to {after} "
                     f"(points within {np.rad2deg(STREAM_BIN):g} deg on their circle averaged)")
    if meas.couplings:
        lines.append("couplings applied: " + "; ".join(
            f"{names[c.joint]} += {c.factor:g} * {names[c.source]}" for c in meas.couplings)
            + "; encoder offsets are those to add to the controller's own readings")
    return lines

