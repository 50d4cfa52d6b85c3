"""The Calibration value: the map from axes to DH frames on every arm's joint frames, and a short repr."""

from __future__ import annotations

import numpy as np

from helpers import pinocchio_points, robot
from pincal.identification.circle_point import identify
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan, perturb_robot, simulate, truth_chain


def test_last_axis_along_the_joint_frame_x():
    """The Z1 turns its last joint about the joint frame's x (the KR5 about z): the identification's own
    provisional point must be off that axis. Noise-free: the truth's points exactly (Pinocchio's forward
    kinematics of the perturbed robot, in the truth's base frame)."""
    nominal = robot("z1")
    truth, _ = perturb_robot(nominal, seed=3)
    campaign = simulate(truth, CampaignPlan(points=12, base_points=6, noise=0.0), seed=5)
    cal = identify(campaign.measurements, nominal)
    q = np.random.default_rng(6).uniform(nominal.lower, nominal.upper, (100, nominal.n_joints))
    inv = np.linalg.inv(truth_chain(truth, campaign.point_in_last, cal).base)
    points = pinocchio_points(truth, q, campaign.point_in_last) @ inv[:3, :3].T + inv[:3, 3]
    assert np.abs(cal.predict(q) - points).max() < 1e-9


def test_repr_is_one_short_line_without_arrays():
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=1)
    meas = simulate(truth, CampaignPlan(points=10, base_points=5, poses=4, targets=3), seed=2).measurements
    refined, plain = calibrate(meas, nominal), identify(meas, nominal)
    text = repr(refined)
    assert "\n" not in text and len(text) < 300 and "array" not in text and "[" not in text
    assert text.startswith("Calibration(robot='kr5', 6 joints, ")
    assert f"{len(meas)} rows" in text and f"{len(meas.base_rows())} base" in text
    assert f"{len(meas.pose_rows())} pose" in text and f"{len(refined.sweeps)} sweeps" in text
    assert "targets smr1, smr2, smr3" in text and ", refined," in text
    assert ", not refined," in repr(plain)
