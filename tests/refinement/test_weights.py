"""Per-point uncertainty (``Measurements.sigma``): each row weighted by 1/σ² in the refinement, its
covariance and predicted accuracy, and the variance factor that checks the stated σ's.

Oracles: the weighted normal equations against the rows' own Jacobians (the model's, row by row)
scaled by 1/σ; integer weights against the same rows repeated (a row of σ/√k counts as k rows of
σ); the perturbed truth at held-out configurations for the accuracy.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from helpers import pinocchio_points, robot
from pincal.identification.circle_point import identify
from pincal.measurements import BASE, POSE
from pincal.pipeline import calibrate
from pincal.refinement import AxisModel, refine
from pincal.refinement.normal_equations import Problem
from pincal.reports.report import refinement_dict, refinement_summary
from pincal.simulation import CampaignPlan, perturb_robot, simulate


def _campaign(plan: CampaignPlan, seed: int = 5):
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=seed)
    return nominal, truth, simulate(truth, plan, seed=seed + 1)


def test_weighted_normal_equations_are_the_scaled_rows():
    """Sweeps (as weighted sufficient statistics), poses and base rows: JᵀWJ, JᵀWr and Σwr² equal the
    sums over the rows' own Jacobians and residuals times their weights; the plain cost stays Σr²."""
    nominal, _, campaign = _campaign(CampaignPlan(noise=1e-5, poses=40, points=12))
    meas = campaign.measurements
    sigma = np.random.default_rng(1).uniform(5e-6, 5e-5, len(meas))
    weighted = dataclasses.replace(meas, sigma=sigma)
    model = AxisModel.from_calibration(identify(meas, nominal))
    model = model.retract(np.random.default_rng(2).normal(size=model.n_params) * 1e-4)  # away from the start
    problem = Problem.build(weighted, model)
    assert len(problem.sweeps) == 6 and problem.sigma_ref == pytest.approx(np.sqrt(np.mean(sigma**2)))
    normal = problem.normal_equations(model)
    w = (problem.sigma_ref / sigma) ** 2
    arm = np.flatnonzero(meas.kind != BASE)
    x, jac = model.point_jacobian(meas.q[arm], meas.target[arm])  # (M, 3), (M, 3, p)
    r = x - meas.points[arm]
    base = meas.base_rows()
    d, base_jac = model.base_jacobian(meas.points[base])
    info = np.einsum("m,mcp,mcq->pq", w[arm], jac, jac)
    info[-3:, -3:] += np.einsum("b,bp,bq->pq", w[base], base_jac, base_jac)
    grad = np.einsum("m,mcp,mc->p", w[arm], jac, r)
    grad[-3:] += np.einsum("b,bp,b->p", w[base], base_jac, d)
    scale = np.abs(info).max()
    assert np.abs(normal.total - info).max() < 1e-9 * scale
    assert np.abs(normal.gradient - grad).max() < 1e-9 * np.abs(grad).max()
    assert normal.cost == pytest.approx(float(w[arm] @ np.sum(r**2, axis=1) + w[base] @ d**2), rel=1e-9)
    assert normal.unweighted_cost == pytest.approx(float(np.sum(r**2) + d @ d), rel=1e-9)
    # Without sigma nothing is weighted and the plain cost is the cost.
    plain = Problem.build(meas, model).normal_equations(model)
    assert plain.plain_cost is None and plain.unweighted_cost == plain.cost


def test_integer_weights_are_repeated_rows():
    """σ/√k on a row is that row measured k times with σ: the same fit and the same covariance."""
    nominal, _, campaign = _campaign(CampaignPlan(noise=1e-4, poses=60, no_sweep=tuple(range(6)), base="none"))
    meas = campaign.measurements
    k = np.random.default_rng(3).integers(1, 5, len(meas))
    sigma0 = 2e-5
    weighted = dataclasses.replace(meas, sigma=sigma0 / np.sqrt(k))
    repeated = meas.subset(np.repeat(np.arange(len(meas)), k))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = calibrate(weighted, nominal, reject_outliers=False)
        b = calibrate(repeated, nominal, noise=sigma0, noise_kind="gaussian", reject_outliers=False)
    assert a.refinement.fit.sigma_source == "stated per point" and b.refinement.fit.sigma_source == "stated"
    held = np.random.default_rng(4).uniform(nominal.lower, nominal.upper, (200, 6))
    assert np.abs(a.predict_device(held) - b.predict_device(held)).max() < 1e-9
    np.testing.assert_allclose(a.refinement.covariance, b.refinement.covariance, rtol=1e-5,
                               atol=1e-9 * np.abs(b.refinement.covariance).max())
    assert a.refinement.predicted_position_error(held).rms == pytest.approx(
        b.refinement.predicted_position_error(held).rms, rel=1e-5)


def test_noise_with_per_point_sigma_is_refused():
    nominal, _, campaign = _campaign(CampaignPlan(noise=1e-5, poses=20, no_sweep=tuple(range(6)), base="none"))
    meas = dataclasses.replace(campaign.measurements, sigma=np.full(len(campaign.measurements), 1e-5))
    with pytest.raises(ValueError, match="sigma per point"):
        calibrate(meas, nominal, noise=1e-5)
    with pytest.raises(ValueError, match="sigma per point"):
        refine(calibrate(meas, nominal, joint_refinement=False), noise=1e-5)


def _device_rms(cal, truth, campaign, held) -> float:
    root = pinocchio_points(truth, held, campaign.point_in_last)
    dev = campaign.device_in_root
    e = np.linalg.norm(cal.predict_device(held) - (root - dev[:3, 3]) @ dev[:3, :3], axis=1)
    return float(np.sqrt(np.mean(e**2)))


def test_weighting_by_sigma_is_more_accurate_and_predicts_its_error():
    """Points of σ from 5 to 100 µm (Gaussian): weighted by 1/σ², the held-out error is smaller than the
    unweighted fit's, it is the predicted one, and the variance factor is about 1."""
    nominal = robot("kr5")
    plan = CampaignPlan(no_sweep=tuple(range(6)), poses=60, base="none", noise_kind="gaussian", sigma=(5e-6, 1e-4))
    held = np.random.default_rng(0).uniform(nominal.lower, nominal.upper, (300, 6))
    weighted, unweighted, ratios, factors = [], [], [], []
    for seed in range(8):
        truth, _ = perturb_robot(nominal, seed=seed)
        campaign = simulate(truth, plan, seed=50 + seed)
        meas = campaign.measurements
        assert meas.sigma is not None and meas.sigma.min() >= 5e-6 and meas.sigma.max() <= 1e-4
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cal = calibrate(meas, nominal)
            plain = calibrate(dataclasses.replace(meas, sigma=None), nominal)
        weighted.append(_device_rms(cal, truth, campaign, held))
        unweighted.append(_device_rms(plain, truth, campaign, held))
        ratios.append(weighted[-1] / cal.refinement.predicted_position_error(held).rms)
        factors.append(cal.refinement.fit.variance_factor)
    assert np.sqrt(np.mean(np.square(weighted))) < 0.8 * np.sqrt(np.mean(np.square(unweighted)))
    assert 0.8 < np.sqrt(np.mean(np.square(ratios))) < 1.25
    assert 0.8 < np.mean(factors) < 1.2


def test_the_variance_factor_flags_understated_sigmas():
    """The file states σ ten times smaller than the noise: χ²/dof about 100, said in the summary and report."""
    nominal, _, campaign = _campaign(CampaignPlan(no_sweep=tuple(range(6)), poses=80, base="none",
                                                  noise_kind="gaussian", sigma=(2e-5, 4e-5)))
    meas = campaign.measurements
    understated = dataclasses.replace(meas, sigma=meas.sigma / 10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal = calibrate(understated, nominal)
    factor = cal.refinement.fit.variance_factor
    assert 60 < factor < 160
    assert "variance factor" in refinement_summary(cal.refinement)
    assert refinement_dict(cal.refinement)["variance_factor"] == pytest.approx(factor)


def test_a_sweep_campaign_with_sigma_is_weighted_too():
    """Sweeps, base and pose rows with per-point σ: the noise-free truth is still recovered and the
    sufficient statistics of the sweeps are weighted (the plain residual RMS is the unweighted one)."""
    nominal, truth, campaign = _campaign(CampaignPlan(noise=0.0, poses=10, lock=(0.2,) * 6))
    meas = campaign.measurements
    sigma = np.where(meas.kind == POSE, 1e-5, 3e-5)
    cal = calibrate(dataclasses.replace(meas, sigma=sigma), nominal)
    fit = cal.refinement.fit
    assert fit.sigma_source == "stated per point" and fit.sigma == pytest.approx(np.sqrt(np.mean(sigma**2)))
    assert fit.rms < 1e-12
    plain = calibrate(meas, nominal)
    held = np.random.default_rng(2).uniform(nominal.lower, nominal.upper, (100, 6))
    assert np.abs(cal.predict(held) - plain.predict(held)).max() < 1e-9
