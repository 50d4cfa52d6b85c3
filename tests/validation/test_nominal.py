"""The nominal robot registered to the training rows (``pincal.validation.nominal``): where the
device saw it, against a simulation's known device pose and point."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers import robot
from pincal.errors import IdentificationError
from pincal.identification.circle_point import identify
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan, simulate
from pincal.validation import nominal as nominal_module
from pincal.validation import register_nominal, validation_report


def test_a_campaign_of_the_nominal_robot_registers_to_its_device_and_points():
    """Measured from the nominal robot itself, noise-free: the registration is the simulation's
    device pose and target points, and the nominal model predicts every row."""
    nominal = robot("ur5")
    campaign = simulate(nominal, CampaignPlan(noise=0.0, points=12, targets=3, poses=8), seed=5)
    model = register_nominal(identify(campaign.measurements, nominal))
    np.testing.assert_allclose(model.base_in_device, np.linalg.inv(campaign.device_in_root), atol=1e-10)
    np.testing.assert_allclose(model.points_in_last, campaign.points_in_last, atol=1e-10)
    meas = campaign.measurements
    arm = meas.kind != -1
    assert model.rows == int(arm.sum()) and model.rms < 1e-10
    np.testing.assert_allclose(model.predict_device(meas.q[arm], meas.target[arm]), meas.points[arm], atol=1e-10)


def test_points_only_and_base_rows_are_left_out_and_a_big_file_is_spread(monkeypatch):
    nominal = robot("kr5")
    campaign = simulate(nominal, CampaignPlan(noise=0.0, points=12, targets=2, points_only=(0, 3)), seed=6)
    cal = identify(campaign.measurements, nominal)
    meas = cal.measurements
    assert register_nominal(cal).rows == int(((meas.kind >= 0) & np.isfinite(meas.q).all(axis=1)).sum())
    monkeypatch.setattr(nominal_module, "MAX_ROWS", 10)
    small = register_nominal(cal)
    assert small.rows == 10  # five rows of each target
    np.testing.assert_allclose(small.base_in_device, np.linalg.inv(campaign.device_in_root), atol=1e-10)


def test_training_rows_that_cannot_place_it_are_said_in_the_report():
    nominal = robot("kr5")
    campaign = simulate(nominal, CampaignPlan(noise=1e-5, points=12, points_only=tuple(range(6))), seed=7)
    cal = calibrate(campaign.measurements, nominal)
    report = validation_report(cal)
    assert "no training row has every reading known" in report["nominal_registration"]["unavailable"]
    assert report["base_frame"] == "plane" and "cross_validation" not in report
    with pytest.raises(IdentificationError, match="no training row"):
        register_nominal(cal)
    # Sigma weights (a v2 column): rows weighted by 1/σ², the fit still exact on exact points.
    exact = simulate(nominal, CampaignPlan(noise=0.0, points=12, poses=6), seed=8).measurements
    weighted = dataclasses.replace(exact, sigma=np.linspace(1e-5, 1e-4, len(exact)))
    assert register_nominal(identify(weighted, nominal)).rms < 1e-10
