"""DH parameters of calibrations: nearly parallel axes as Hayati rows within the robot's size, and the
KR5's nominal parameters the paper's."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import _calibrate, robot
from pincal.simulation import truth_chain


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_near_parallel_pairs_stay_within_robot_size(name):
    """Realistic perturbations make the nominally parallel axes skew by ~0.1°:
    Hayati rows keep every parameter within the robot's size, and their
    accuracy matches the other rows'."""
    nominal = robot(name)
    size = np.abs(nominal.chain().placements[:, :3, 3]).sum()
    for seed in range(5):
        nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=50 + seed)
        p = cal.identified.params
        assert "hayati" in p.kind
        assert np.all(np.abs(p.b) < size) and np.all(np.abs(p.a) < size)
        ref = truth_chain(truth, campaign.point_in_last, cal).params
        hay = np.array([k == "hayati" for k in p.kind])
        dh_rows = np.array([k == "dh" for k in p.kind])
        err_h = np.abs(p.a - ref.a)[hay].max()
        err_d = np.abs(np.r_[p.a - ref.a, p.b - ref.b][np.r_[dh_rows, dh_rows]]).max()
        assert err_h < 3 * err_d + 1e-5
    # Classic DH on the same axes would put the common normal far away.
    from pincal.geometry.dh import extract_chain

    point = cal.identified.frames[-1][:3, 3]
    classic = extract_chain(list(cal.axes), cal.base_plane, point, ["dh"] * (nominal.n_joints - 1),
                            heading_angle=cal.nominal.heading_angle)
    assert np.abs(classic.params.b).max() > np.abs(p.b).max()


def test_identified_dh_of_kr5_are_the_papers():
    """The KR5 URDF's DH parameters are the paper's, up to sign conventions."""
    nominal, truth, campaign, cal = _calibrate("kr5", 0.0, seed=0)
    p = cal.nominal.params
    np.testing.assert_allclose(np.abs(p.b[[0, 3]]) * 1e3, [400, 620], atol=1e-9)
    np.testing.assert_allclose(np.abs(p.a[:3]) * 1e3, [180, 600, 120], atol=1e-9)
    np.testing.assert_allclose(np.abs(p.a[3:5]), 0, atol=1e-12)
    twist = np.rad2deg(np.abs(np.angle(np.exp(1j * p.alpha[:5]))))
    np.testing.assert_allclose(twist, [90, 0, 90, 90, 90], atol=1e-9)
