"""What a campaign of poses, its parked joints and its per-point uncertainty add to the reports:
printed notes and ``report.json`` entries (``report`` uses them)."""

from __future__ import annotations

import numpy as np

from ..identification.calibration import Calibration
from ..measurements import BASE, Measurements

__all__ = ["campaign_notes", "parked_report", "weighting_report"]


def parked_report(cal: Calibration) -> list[dict]:
    """``report.json``'s ``parked_joints``: each joint held for the campaign, its reading [rad] and why."""
    return [{"joint": p.name, "reading_rad": p.reading, "spread_rad": p.spread, "note": p.note} for p in cal.parked]


def weighting_report(meas: Measurements) -> dict:
    """How the rows were weighted: equally, or by the file's per-point uncertainty."""
    if meas.sigma is None:
        return {"per_point_sigma": False, "note": "every point weighs the same (the noise is one unknown σ)"}
    return {
        "per_point_sigma": True,
        "note": "each point weighted by 1/sigma^2 (the file's sigma column); the covariance uses the stated "
        "sigmas, the variance factor chi^2/dof checks them",
        "sigma_min_m": float(meas.sigma.min()), "sigma_max_m": float(meas.sigma.max()),
        "sigma_rms_m": float(np.sqrt(np.mean(meas.sigma**2))),
    }


def campaign_notes(cal: Calibration) -> list[str]:
    """The lines on joints without a sweep (a campaign of poses alone), parked joints and per-point sigma."""
    names, meas = cal.robot.joint_names, cal.measurements
    parked = {p.joint for p in cal.parked}
    lines = []
    if not cal.sweeps:
        configurations = len({tuple(q) for q in meas.q[meas.kind != BASE].tolist()})
        found = ("every axis identified from the poses" if cal.refinement is not None else
                 "not refined (the paper's method has no circle to fit): the nominal model, registered")
        lines.append(f"a campaign of poses alone ({configurations} configurations, no sweep): started from the "
                     f"nominal model registered to the points, {found}")
    else:
        missing = [n for j, n in enumerate(names) if j not in parked and all(s.joint != j for s in cal.sweeps)]
        if missing:
            lines.append(f"no sweep of {', '.join(missing)}: identified from the pose rows "
                         "(started from the nominal axis)")
    lines += [f"parked joint {p.name}: {p.note}" for p in cal.parked]
    if meas.sigma is not None:
        lines.append(f"per-point uncertainty: each point weighted by 1/sigma^2 (sigma {meas.sigma.min() * 1e3:.3g} to "
                     f"{meas.sigma.max() * 1e3:.3g} mm)")
    return lines
