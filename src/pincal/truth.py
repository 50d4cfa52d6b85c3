"""The truth behind a simulated campaign, written for checking a calibration."""

from __future__ import annotations

import json
from pathlib import Path


from .output import staged_directory
from .robots import Robot
from .simulate import Perturbation, SimulatedCampaign
from .urdf import chain_urdf, write_urdf

__all__ = ["write_truth"]


def write_truth(
    directory: str | Path,
    nominal: Robot,
    truth: Robot,
    perturbation: Perturbation,
    campaign: SimulatedCampaign,
    force: bool = False,
) -> None:
    """Write ``truth.urdf`` (the real robot, with the frame ``measured_point``)
    and ``perturbation.json`` (SI units) into ``directory``, atomically."""
    with staged_directory(directory, force) as tmp:
        write_urdf(chain_urdf(nominal, truth.chain(), campaign.point_in_last), tmp / "truth.urdf")
        plan = campaign.plan
        data = {
            "robot": nominal.name,
            "joints": list(nominal.joint_names),
            "seed": perturbation.seed,
            "perturbation": {
                "model": "real joint placement = nominal * exp6(twist); twist = (v [m], w [rad])",
                "translation_m": perturbation.translation,
                "rotation_rad": perturbation.rotation,
                "twists": {n: [float(v) for v in t] for n, t in zip(nominal.joint_names, perturbation.twists)},
            },
            "device_pose_in_root": [[float(v) for v in row] for row in campaign.device_pose],
            "point_in_last_joint_m": [float(v) for v in campaign.point_in_last],
            "fixture_in_tip_m": [float(v) for v in plan.fixture],
            "tip_frame": nominal.tip_frame,
            "plan": {
                "points_per_sweep": plan.points,
                "arc_rad": plan.arc,
                "lock_rad": None if plan.lock is None else [float(v) for v in plan.lock],
                "base_points": plan.base_points,
                "poses": plan.poses,
                "noise_m": plan.noise,
                "noise_kind": plan.noise_kind,
            },
        }
        (tmp / "perturbation.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
