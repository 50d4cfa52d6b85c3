"""Synthetic campaigns: a perturbed "real" robot, its measurements, the truth behind them, the KR5 demo."""

from .simulate import (
    CampaignPlan,
    Perturbation,
    SimulatedCampaign,
    perturb_robot,
    random_configurations,
    random_device_in_root,
    simulate,
    sweep_angles,
)
from .truth import truth_chain, truth_points, write_truth

__all__ = [
    "CampaignPlan",
    "Perturbation",
    "SimulatedCampaign",
    "perturb_robot",
    "random_configurations",
    "random_device_in_root",
    "simulate",
    "sweep_angles",
    "truth_chain",
    "truth_points",
    "write_truth",
]
