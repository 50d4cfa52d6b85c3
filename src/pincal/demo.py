"""The KUKA KR5 case of the paper's Table 2, end to end, as text.

Two robots: the KR5 exactly as specified (the paper's experiment) and a
perturbed one (every joint placement moved by up to 1 mm and 0.1° per
axis). Two device noises: uniform ±0.01 mm and ±0.1 mm per coordinate.
Each case: simulate, calibrate, and compare specification / truth /
identified, with the largest parameter errors next to the paper's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .geometry.spatial import wrap_angle
from .pipeline import calibrate, write_outputs
from .reports.report import table2
from .robot.load import load_robot
from .simulation.simulate import CampaignPlan, perturb_robot, random_configurations, simulate
from .simulation.truth import truth_chain, truth_points
from .util.output import staged_directory

__all__ = ["PAPER_TABLE2_01MM", "run_demo"]

#: The paper's largest errors at ±0.1 mm: |Δb| [mm], |Δa| [mm], |Δα| [deg].
PAPER_TABLE2_01MM = (0.144, 0.099, 0.023)


def _max_errors(identified, truth) -> tuple[float, float, float]:
    """Largest |Δb| [mm], |Δa| [mm], |Δα| [deg] over the axis-to-axis rows."""
    p, t = identified.params, truth.params
    rows = slice(0, len(p.kind) - 1)
    db = np.abs(p.b - t.b)[rows].max() * 1e3
    da = np.abs(p.a - t.a)[rows].max() * 1e3
    dal = np.rad2deg(np.abs(wrap_angle(p.alpha - t.alpha))[rows].max())
    return float(db), float(da), float(dal)


def run_demo(points: int = 360, seed: int = 0, out: Path | None = None, force: bool = False) -> str:
    """Run the four KR5 cases; returns the report text. With ``out``, the
    perturbed ±0.1 mm case's outputs are written there too."""
    robot = load_robot("kr5")
    perturbed, _ = perturb_robot(robot, seed=seed)
    held_out = random_configurations(robot, 1000, np.random.default_rng(seed + 99))
    text = [
        f"pincal demo: KUKA KR5 arc, {points} points a sweep over the widest arcs the limits allow,",
        "other joints locked at zero, 36 base-plane points, device at a random pose 2-4 m away.",
        "Identified = circle point analysis (joint-aware circle fits) + joint refinement.",
        "Errors are against the truth; the paper's Table 2 at ±0.1 mm: "
        "|Δb| <= {:.3f} mm, |Δa| <= {:.3f} mm, |Δα| <= {:.3f}°.".format(*PAPER_TABLE2_01MM),
    ]
    for truth_name, truth in (("as specified", robot), ("perturbed", perturbed)):
        for noise in (1e-5, 1e-4):
            campaign = simulate(truth, CampaignPlan(points=points, noise=noise), seed=seed)
            cal = calibrate(campaign.measurements, robot, noise=noise)
            reference = truth_chain(truth, campaign.point_in_last, cal)
            db, da, dal = _max_errors(cal.identified, reference)
            calibrated = np.linalg.norm(
                cal.predict(held_out) - truth_points(truth, campaign.point_in_last, cal, held_out), axis=1
            )
            nominal = np.linalg.norm(
                robot.chain().points(held_out, campaign.point_in_last)
                - truth_points(truth, campaign.point_in_last, cal, held_out), axis=1,
            )
            text += [
                "",
                f"== KR5 {truth_name}, noise uniform ±{noise * 1e3:g} mm ==",
                table2(robot.joint_names, {"spec": cal.nominal, "truth": reference, "identified": cal.identified},
                       reference="truth", std=cal.refinement.parameter_std()),
                f"largest errors: |Δb| {db:.4f} mm, |Δa| {da:.4f} mm, |Δα| {dal:.4f}°"
                + (
                    "  (paper: {:.3f} mm, {:.3f} mm, {:.3f}°)".format(*PAPER_TABLE2_01MM) if noise == 1e-4 else ""
                ),
                f"position error at 1000 held-out poses: nominal RMS {_rms(nominal) * 1e3:.3f} mm, "
                f"calibrated RMS {_rms(calibrated) * 1e3:.4f} mm (max {calibrated.max() * 1e3:.4f} mm); "
                f"predicted RMS {cal.refinement.predicted_position_error(held_out).rms * 1e3:.4f} mm",
            ]
            if out is not None and truth is perturbed and noise == 1e-4:
                with staged_directory(out, force) as tmp:
                    names = [p.name for p in write_outputs(cal, tmp)]
                text.append(f"wrote {out}/: {', '.join(names)}")
    return "\n".join(text)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))
