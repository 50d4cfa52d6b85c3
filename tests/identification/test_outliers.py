"""Gross errors are found, reported by file line and excluded; the result barely moves."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import robot
from pincal.identification.outliers import THRESHOLD
from pincal.measurements import read_measurements, write_measurements
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan, perturb_robot, random_configurations, simulate, truth_points


def _campaign(tmp_path, n_outliers, seed=0, size=5e-3):
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=seed)
    campaign = simulate(truth, CampaignPlan(noise=1e-5, points=36), seed=seed)
    meas = campaign.measurements
    rng = np.random.default_rng(seed + 100)
    sweep_rows = np.flatnonzero(meas.kind >= 0)
    bad = np.sort(rng.choice(sweep_rows, n_outliers, replace=False))
    points = meas.points.copy()
    direction = rng.normal(size=(n_outliers, 3))
    points[bad] += size * direction / np.linalg.norm(direction, axis=1)[:, None]
    from dataclasses import replace

    path = tmp_path / "meas.csv"
    write_measurements(replace(meas, points=points), path)
    read = read_measurements(path, nominal)
    return nominal, truth, campaign, read, read.source_lines[bad]


def _error(cal, truth, campaign):
    q = random_configurations(cal.robot, 500, np.random.default_rng(1))
    err = np.linalg.norm(cal.predict(q) - truth_points(truth, campaign.point_in_last, cal, q), axis=1)
    return float(np.sqrt(np.mean(err**2)))


@pytest.mark.parametrize("refine", [False, True])
def test_one_percent_gross_outliers(tmp_path, refine):
    nominal, truth, campaign, meas, bad_lines = _campaign(tmp_path, n_outliers=2)
    clean = calibrate(campaign.measurements, nominal, joint_refinement=refine)
    cal = calibrate(meas, nominal, joint_refinement=refine)
    assert sorted(cal.rejected_lines) == sorted(int(v) for v in bad_lines)
    assert _error(cal, truth, campaign) <= 1.5 * _error(clean, truth, campaign)
    # Kept, they spoil the result.
    kept = calibrate(meas, nominal, joint_refinement=refine, reject_outliers=False)
    assert kept.rejected_lines == ()
    assert _error(kept, truth, campaign) > 2 * _error(clean, truth, campaign)


def test_clean_data_rejects_nothing(tmp_path):
    nominal, truth, campaign, meas, _ = _campaign(tmp_path, n_outliers=0)
    assert calibrate(meas, nominal, joint_refinement=False).rejected_lines == ()


def test_threshold_is_stated():
    assert THRESHOLD == 6.0


def _poses_campaign(seed, sigma=None, poses=80):
    from dataclasses import replace

    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=seed)
    plan = CampaignPlan(no_sweep=tuple(range(6)), poses=poses, base="none", noise=2e-5, noise_kind="gaussian",
                        sigma=sigma)
    campaign = simulate(truth, plan, seed=seed + 1)
    meas = replace(campaign.measurements, source_lines=np.arange(5, 5 + len(campaign.measurements)))
    return nominal, truth, campaign, meas


def _device_rms(cal, truth, campaign):
    q = random_configurations(cal.robot, 300, np.random.default_rng(2))
    root = truth.chain().points(q, campaign.point_in_last)
    dev = campaign.device_in_root
    e = np.linalg.norm(cal.predict_device(q) - (root - dev[:3, 3]) @ dev[:3, :3], axis=1)
    return float(np.sqrt(np.mean(e**2)))


def test_gross_errors_in_a_campaign_of_poses_are_rejected_by_the_refined_residuals():
    from dataclasses import replace

    nominal, truth, campaign, meas = _poses_campaign(3)
    assert calibrate(meas, nominal).rejected_lines == ()
    points = meas.points.copy()
    bad = np.array([7, 40])
    points[bad] += [[3e-3, 0, 0], [0, -2e-3, 1e-3]]
    cal = calibrate(replace(meas, points=points), nominal)
    assert cal.rejected_lines == tuple(int(v) for v in meas.source_lines[bad])
    assert _device_rms(cal, truth, campaign) < 2 * _device_rms(calibrate(meas, nominal), truth, campaign)


def test_pose_outliers_are_judged_against_their_own_sigma():
    """σ from 5 to 100 µm: 0.25 mm off on the most certain point is a gross error (50 of its σ) and is
    rejected; 0.25 mm off on the least certain (about 2.5 of its σ) is not. Unweighted, both are judged
    against the residual scale of all points together, and the certain point's error passes."""
    from dataclasses import replace

    nominal, truth, campaign, meas = _poses_campaign(4, sigma=(5e-6, 1e-4))
    assert calibrate(meas, nominal).rejected_lines == ()
    certain, loose = int(np.argmin(meas.sigma)), int(np.argmax(meas.sigma))
    points = meas.points.copy()
    for row in (certain, loose):
        points[row] += 2.5e-4 * np.array([0.6, 0.0, 0.8])
    edited = replace(meas, points=points)
    cal = calibrate(edited, nominal)
    assert cal.rejected_lines == (int(meas.source_lines[certain]),)
    unweighted = calibrate(replace(edited, sigma=None), nominal)
    assert int(meas.source_lines[certain]) not in unweighted.rejected_lines


def test_sweep_outliers_are_judged_against_their_own_sigma(tmp_path):
    """A sweep point 0.1 mm off, among points of σ 6 µm: stated with that σ it is rejected, stated with
    σ = 0.1 mm (as uncertain as its error) it is kept."""
    from dataclasses import replace

    nominal, truth, campaign, meas, _ = _campaign(tmp_path, n_outliers=0)
    row = int(np.flatnonzero(meas.kind == 2)[10])
    points = meas.points.copy()
    points[row] += [1e-4, 0.0, 0.0]
    sigma = np.full(len(meas), 1e-5 / np.sqrt(3))
    tight = calibrate(replace(meas, points=points, sigma=sigma), nominal, joint_refinement=False)
    assert tight.rejected_lines == (int(meas.source_lines[row]),)
    sigma[row] = 1e-4
    loose = calibrate(replace(meas, points=points, sigma=sigma), nominal, joint_refinement=False)
    assert loose.rejected_lines == ()
