"""The truth behind a simulated campaign: written for checking a calibration, and compared with one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..exports.joint_errors_file import JOINT_ERRORS_JSON, write_joint_errors
from ..exports.urdf import write_chain_urdf
from ..geometry.dh import DHChain, extract_chain
from ..geometry.lines import Plane
from ..identification.calibration import Calibration
from ..robot.joint_errors import JointErrors
from ..robot.model import Robot, nominal_axes
from ..util.output import staged_directory
from .simulate import Perturbation, SimulatedCampaign

__all__ = ["truth_chain", "truth_points", "write_truth"]


def write_truth(
    directory: str | Path,
    nominal: Robot,
    truth: Robot,
    perturbation: Perturbation,
    campaign: SimulatedCampaign,
    force: bool = False,
    joint_errors: JointErrors | None = None,
) -> None:
    """Write ``truth.urdf`` (the real robot, with the frame ``measured_point``, or with
    several targets one frame ``measured_point_<name>`` each) and ``perturbation.json``
    (SI units; every target's point) into ``directory``, atomically; with ``joint_errors``, the
    arm's joint errors as ``joint_errors.json`` (``exports.joint_errors_file``)."""
    names = campaign.target_names
    named = len(campaign.points_in_last) > 1 or names != ("",)
    targets = dict(zip(names, campaign.points_in_last)) if named else None
    with staged_directory(directory, force) as tmp:
        write_chain_urdf(nominal, truth.chain(), tmp / "truth.urdf", point_in_last=campaign.point_in_last,
                         targets=targets)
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
            "device_pose_in_root": [[float(v) for v in row] for row in campaign.device_in_root],
            "point_in_last_joint_m": [float(v) for v in campaign.point_in_last],
            "fixture_in_tip_m": [float(v) for v in plan.fixture],
            "targets": [
                {"name": name, "frame": f"measured_point_{name}" if named else "measured_point",
                 "point_in_last_joint_m": [float(v) for v in point]}
                for name, point in zip(names, campaign.points_in_last)
            ],
            "tip_frame": nominal.tip_frame,
            "plan": _plan_data(plan, nominal.joint_names),
        }
        (tmp / "perturbation.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        if joint_errors is not None:
            write_joint_errors(joint_errors, tmp / JOINT_ERRORS_JSON, str(nominal.source_path))


def _plan_data(plan, names: tuple[str, ...]) -> dict:
    """The plan measured, as JSON types (SI units; joints by name)."""
    return {
        "points_per_sweep": plan.points,
        "arc_rad": plan.arc,
        "lock_rad": None if plan.lock is None else [float(v) for v in plan.lock],
        "base_points": plan.base_points,
        "poses": plan.poses,
        "noise_m": plan.noise,
        "noise_kind": plan.noise_kind,
        "targets": plan.targets,
        "points_only": [names[j] for j in plan.points_only],
        "base": plan.base,
        "no_sweep": [names[j] for j in plan.no_sweep],
        "parked": [names[j] for j in plan.parked],
        "sigma_m": None if plan.sigma is None else [float(v) for v in plan.sigma],
        "coupling": [
            {"joint": names[j], "factor": float(k), "source": names[i]}
            for j, k, i in plan.coupling
        ],
        "stream": None if not plan.stream else {
            "rate_hz": plan.stream_profile.rate, "dwell_s": plan.stream_profile.dwell,
            "overshoot_rad": plan.stream_profile.overshoot, "settle_s": plan.stream_profile.settle,
            "ramp": plan.stream_profile.ramp,
        },
    }


def truth_chain(truth: Robot, point_in_last: np.ndarray, like: Calibration) -> DHChain:
    """DH frames of a known robot (e.g. a simulation's truth) under the
    conventions of ``like``: same pair kinds, base plane z = 0 of its root,
    the nominal heading. Frames are in the truth's root frame."""
    axes, frames = nominal_axes(truth)
    point = frames[-1][:3, :3] @ point_in_last + frames[-1][:3, 3]
    kinds = list(like.identified.params.kind[:-1])
    root_plane = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    return extract_chain(axes, root_plane, point, kinds, heading_angle=like.nominal.heading_angle)


def truth_points(truth: Robot, point_in_last: np.ndarray, like: Calibration, q: np.ndarray) -> np.ndarray:
    """(N, 3) a known robot's measured point at readings ``q`` (N, n), in its
    base frame under ``like``'s conventions, comparable with ``like.predict(q)``."""
    base_inv = np.linalg.inv(truth_chain(truth, point_in_last, like).base)
    pts = truth.chain().points(q, point_in_last)
    return pts @ base_inv[:3, :3].T + base_inv[:3, 3]
