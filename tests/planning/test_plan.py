"""Measurement planning: predictions before measuring, checked against the refinement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers import robot
from pincal.identification.circle_point import identify
from pincal.planning import PlanResult, plan_calibration
from pincal.refinement import refine
from pincal.reports.report import plan_table
from pincal.simulation import CampaignPlan, perturb_robot, simulate, truth_points


def test_plan_predicts_what_the_refinement_then_reports():
    nominal = robot("kr5")
    plan = CampaignPlan(arc=np.deg2rad(90), noise=1e-4)
    result = plan_calibration(nominal, plan, 1e-4, seed=3)
    assert isinstance(result, PlanResult) and not result.unidentified
    truth, _ = perturb_robot(nominal, seed=4)
    campaign = simulate(truth, plan, seed=3)
    ref = refine(identify(campaign.measurements, nominal), noise=1e-4).refinement
    q = np.random.default_rng(3).uniform(nominal.lower, nominal.upper, (1000, nominal.n_joints))
    assert result.predicted_rms == pytest.approx(ref.predicted_position_error(q).rms, rel=0.05)
    for field, values in result.parameter_std.items():
        assert np.allclose(values, ref.parameter_std()[field], rtol=0.1, atol=1e-6)


def test_plan_agrees_with_simulated_campaigns():
    """The planned RMS error is what calibrations of simulated campaigns reach (20 campaigns, within 25 %)."""
    nominal = robot("ur5")
    plan = CampaignPlan(points=24, noise=1e-4)
    result = plan_calibration(nominal, plan, 1e-4, seed=5, n_eval=400)
    truth, _ = perturb_robot(nominal, seed=6)
    q = np.random.default_rng(7).uniform(nominal.lower, nominal.upper, (400, nominal.n_joints))
    errors = []
    for seed in range(20):
        campaign = simulate(truth, plan, seed=200 + seed)
        cal = refine(identify(campaign.measurements, nominal), noise=1e-4)
        errors.append(np.mean(np.sum((cal.predict(q) - truth_points(truth, campaign.point_in_last, cal, q)) ** 2, 1)))
    assert np.sqrt(np.mean(errors)) / result.predicted_rms == pytest.approx(1.0, abs=0.25)


def test_prediction_scales_with_the_device_noise():
    nominal = robot("panda")
    plan = CampaignPlan(points=18)
    a = plan_calibration(nominal, plan, 1e-4, n_eval=200)
    b = plan_calibration(nominal, plan, 2e-4, n_eval=200)
    assert b.predicted_rms == pytest.approx(2 * a.predicted_rms, rel=1e-9)
    # Uniform ±e is Gaussian σ = e/√3.
    g = plan_calibration(nominal, plan, 1e-4 / np.sqrt(3), noise_kind="gaussian", n_eval=200)
    assert g.predicted_rms == pytest.approx(a.predicted_rms, rel=1e-9)
    needed = a.required_noise(0.05e-3)
    assert plan_calibration(nominal, plan, needed, n_eval=200).predicted_rms == pytest.approx(0.05e-3, rel=1e-9)


def test_weakest_group():
    nominal = robot("kr5")
    few_base = plan_calibration(nominal, CampaignPlan(base_points=4), 1e-4, n_eval=300)
    assert few_base.weakest.group == "base"
    many_base = plan_calibration(nominal, CampaignPlan(base_points=200, arc=np.deg2rad(60)), 1e-4, n_eval=300)
    assert many_base.weakest.group in nominal.joint_names
    assert max(s.increase for s in many_base.impacts) == many_base.weakest.increase > 0
    more_points = plan_calibration(nominal, CampaignPlan(points=72, base_points=200, arc=np.deg2rad(60)), 1e-4,
                                   n_eval=300)
    assert more_points.predicted_rms < many_base.predicted_rms


def test_plan_table():
    nominal = robot("ur5")
    result = plan_calibration(nominal, CampaignPlan(points=12, arc=np.deg2rad(120)), 1e-5, n_eval=200)
    text = plan_table(result)
    assert "ur5" in text and "weakest" in text and "RMS" in text
    assert all(name in text for name in nominal.joint_names)
    assert result.predicted_max > result.predicted_rms
    assert result.plan.noise == 1e-5 and result.rows == 12 * nominal.n_joints + result.plan.base_points


def test_plan_refuses_bad_input():
    nominal = robot("kr5")
    with pytest.raises(ValueError):
        plan_calibration(nominal, CampaignPlan(), 0.0)
    with pytest.raises(ValueError):
        plan_calibration(nominal, CampaignPlan(), 1e-5, noise_kind="laplace")
    assert dataclasses.replace(CampaignPlan(), noise=0.0).noise == 0.0
