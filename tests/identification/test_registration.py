"""A chain registered to measured points (``pincal.identification.registration``): against the known
device pose and target points of a simulation, and against SciPy's least squares."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from helpers import pinocchio_points, robot
from pincal.errors import IdentificationError
from pincal.identification.registration import register_chain
from pincal.simulation import CampaignPlan, simulate


def _poses(name: str, targets: int, noise: float = 0.0, seed: int = 4):
    nominal = robot(name)
    plan = CampaignPlan(no_sweep=tuple(range(nominal.n_joints)), poses=50, targets=targets, base="none", noise=noise)
    campaign = simulate(nominal, plan, seed=seed)
    meas = campaign.measurements
    rows = meas.pose_rows()
    return nominal, campaign, meas.q[rows], meas.target[rows], meas.points[rows]


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
@pytest.mark.parametrize("targets", [1, 3])
def test_noise_free_points_give_the_device_pose_and_the_targets(name, targets):
    nominal, campaign, q, target, points = _poses(name, targets)
    reg = register_chain(nominal.chain(), q, target, points, targets)
    np.testing.assert_allclose(reg.base_in_device, np.linalg.inv(campaign.device_in_root), atol=1e-12)
    np.testing.assert_allclose(reg.points_in_last, campaign.points_in_last, atol=1e-12)
    assert reg.rms < 1e-12
    # The prediction at other readings, against Pinocchio's forward kinematics of the robot.
    other = np.random.default_rng(9).uniform(nominal.lower, nominal.upper, (20, nominal.n_joints))
    root = pinocchio_points(nominal, other, campaign.points_in_last[0])
    device = (root - campaign.device_in_root[:3, 3]) @ campaign.device_in_root[:3, :3]
    np.testing.assert_allclose(reg.predict_device(nominal.chain(), other, 0), device, atol=1e-11)


def test_weighted_noisy_fit_is_scipys_least_squares_optimum():
    nominal, _, q, target, points = _poses("ur5", 3, noise=2e-4, seed=7)
    weights = np.random.default_rng(3).uniform(0.2, 5.0, len(q))
    reg = register_chain(nominal.chain(), q, target, points, 3, weights=weights)
    frames = nominal.chain().joint_frames(q)[:, -1]

    def residuals(x):
        rot = Rotation.from_rotvec(x[:3]).as_matrix()
        p = x[6:].reshape(3, 3)
        seen = np.einsum("nij,nj->ni", frames[:, :3, :3], p[target]) + frames[:, :3, 3]
        return ((points - seen @ rot.T - x[3:6]) * np.sqrt(weights)[:, None]).ravel()

    start = np.concatenate([Rotation.from_matrix(reg.base_in_device[:3, :3]).as_rotvec() + 0.01,
                            reg.base_in_device[:3, 3] + 0.01, reg.points_in_last.ravel() + 0.01])
    best = least_squares(residuals, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(reg.base_in_device[:3, 3], best.x[3:6], atol=1e-9)
    np.testing.assert_allclose(reg.points_in_last.ravel(), best.x[6:], atol=1e-9)
    assert np.sum(residuals(np.concatenate([Rotation.from_matrix(reg.base_in_device[:3, :3]).as_rotvec(),
                                            reg.base_in_device[:3, 3], reg.points_in_last.ravel()]))**2) \
        <= 2 * best.cost * (1 + 1e-9)


def test_points_on_a_line_and_a_target_without_rows_are_refused():
    nominal, _, q, target, points = _poses("kr5", 1)
    line = np.outer(np.linspace(0, 1, len(q)), [1.0, 2.0, 3.0])
    with pytest.raises(IdentificationError, match="on a line"):
        register_chain(nominal.chain(), np.zeros_like(q), target, line, 1)
    with pytest.raises(IdentificationError, match="target 1 has no row"):
        register_chain(nominal.chain(), q, target, points, 2)
