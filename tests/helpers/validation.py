"""Campaigns for the validation tests (tests/validation/, tests/cli/test_identify_cv.py): a rigid
perturbed arm, and one whose joints carry an error the calibration model lacks."""

from __future__ import annotations

import dataclasses

import numpy as np

from helpers import robot
from pincal.measurements import BASE, Measurements
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.util.noise import sample_noise


def rigid_campaign(name: str, plan: CampaignPlan, seed: int = 2):
    """(nominal robot, simulated campaign) of ``name`` perturbed (seed 1), measured as ``plan`` says."""
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=1)
    return nominal, simulate(truth, plan, seed=seed)


def joint_error_campaign(name: str, plan: CampaignPlan, amplitude: float, seed: int = 2) -> tuple:
    """(nominal robot, measurements) of ``name`` perturbed whose every joint turns by
    ``q + e_j sin(q + φ_j)`` when it reads ``q`` (a once-per-turn error, e.g. an eccentric gear,
    ``|e_j|`` ≤ ``amplitude`` [rad], seeded): points of the perturbed robot at those angles, seen
    from the campaign's device with its noise. The calibration's model has no such term."""
    nominal, campaign = rigid_campaign(name, plan, seed)
    truth, _ = perturb_robot(nominal, seed=1)
    meas = campaign.measurements
    rng = np.random.default_rng(seed + 100)
    e = rng.uniform(-amplitude, amplitude, nominal.n_joints)
    phase = rng.uniform(-np.pi, np.pi, nominal.n_joints)
    arm = np.flatnonzero(meas.kind != BASE)
    q = meas.q[arm] + e * np.sin(meas.q[arm] + phase)
    points = np.array(meas.points)
    device = campaign.device_in_root
    for t in range(meas.n_targets):
        mine = meas.target[arm] == t
        root = truth.chain().points(q[mine], campaign.points_in_last[t])
        points[arm[mine]] = (root - device[:3, 3]) @ device[:3, :3]
    points[arm] += sample_noise(rng, (len(arm), 3), plan.noise, plan.noise_kind)
    return nominal, dataclasses.replace(meas, points=points)


def numbered(meas: Measurements) -> Measurements:
    """``meas`` with rows numbered 1..N as if read from a file (``source_lines``)."""
    return dataclasses.replace(meas, source_lines=np.arange(1, len(meas) + 1))
