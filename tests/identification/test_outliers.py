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
