"""Synthetic campaigns: a perturbed "real" robot, its measurements, the truth behind them."""

from .simulate import (
    TARGET_SIDE,
    CampaignPlan,
    Perturbation,
    SimulatedCampaign,
    base_plane_points,
    perturb_robot,
    random_configurations,
    random_device_in_root,
    simulate,
    sweep_angles,
    target_offsets,
    targets_in_last,
)
from .stream import StreamProfile, stream_readings
from .truth import truth_chain, truth_points, write_truth

__all__ = [
    "CampaignPlan",
    "Perturbation",
    "SimulatedCampaign",
    "StreamProfile",
    "TARGET_SIDE",
    "base_plane_points",
    "perturb_robot",
    "random_configurations",
    "random_device_in_root",
    "simulate",
    "stream_readings",
    "sweep_angles",
    "target_offsets",
    "targets_in_last",
    "truth_chain",
    "truth_points",
    "write_truth",
]
