"""Joint refinement: its Jacobian, noise-free recovery against Pinocchio, parameters
the data cannot determine, and the predicted accuracy checked by Monte Carlo."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from helpers import pinocchio_points, robot
from pincal.errors import PincalWarning
from pincal.identification.circle_point import identify
from pincal.measurements import POSE
from pincal.refinement import AxisModel, Refinement, refine
from pincal.refinement.normal_equations import Problem
from pincal.reports.report import refinement_dict, refinement_table
from pincal.simulation import CampaignPlan, perturb_robot, simulate, truth_chain, truth_points
from pincal.util.noise import noise_sigma


def _truth_base_points(truth, campaign, cal, q):
    """Pinocchio FK of the truth, in the truth's base frame (the documented convention)."""
    base = truth_chain(truth, campaign.point_in_last, cal).base
    inv = np.linalg.inv(base)
    return pinocchio_points(truth, q, campaign.point_in_last) @ inv[:3, :3].T + inv[:3, 3]


def _random_lock(nominal, seed):
    return tuple(np.random.default_rng(seed).uniform(nominal.lower, nominal.upper) * 0.6)


@pytest.mark.parametrize("name", ["kr5", "panda"])
def test_point_jacobian_matches_finite_differences(name):
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=2)
    campaign = simulate(truth, CampaignPlan(noise=1e-4, lock=_random_lock(nominal, 1)), seed=3)
    model = AxisModel.from_calibration(identify(campaign.measurements, nominal))
    q = np.random.default_rng(4).uniform(nominal.lower, nominal.upper, (20, nominal.n_joints))
    x, jac = model.point_jacobian(q)
    assert np.allclose(x, model.predict(q), atol=1e-14)
    h = 1e-6
    steps = np.eye(model.n_params) * h
    numeric = np.stack([(model.retract(e).predict(q) - model.retract(-e).predict(q)) / (2 * h) for e in steps], axis=-1)
    assert np.abs(jac - numeric).max() < 1e-8
    base = campaign.measurements.points[campaign.measurements.base_rows()]
    _, base_jac = model.base_jacobian(base)
    numeric = np.stack(
        [(model.retract(h * e).base_jacobian(base)[0] - model.retract(-h * e).base_jacobian(base)[0]) / (2 * h)
         for e in np.eye(model.n_params)],
        axis=-1,
    )
    assert np.abs(numeric[:, :-3]).max() == 0.0
    assert np.abs(base_jac - numeric[:, -3:]).max() < 1e-8


def test_sweep_statistics_equal_the_row_by_row_normal_equations():
    """A sweep reduced to sufficient statistics gives exactly the normal equations of its rows."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=5)
    meas = simulate(truth, CampaignPlan(noise=1e-4, lock=_random_lock(nominal, 6), poses=7), seed=7).measurements
    start = AxisModel.from_calibration(identify(meas, nominal))
    as_poses = dataclasses.replace(meas, kind=np.where(meas.kind >= 0, POSE, meas.kind), sweep=np.full(len(meas), -1))
    reduced, rowwise = Problem.build(meas, start), Problem.build(as_poses, start)
    assert len(reduced.sweeps) == nominal.n_joints and len(rowwise.sweeps) == 0
    # Away from the reference model the statistics are still exact (an identity, not a linearisation).
    model = start.retract(np.random.default_rng(8).normal(size=start.n_params) * 1e-3)
    a, b = reduced.normal_equations(model), rowwise.normal_equations(model)
    assert np.allclose(a.total, b.total, rtol=1e-10, atol=1e-10 * np.abs(b.total).max())
    assert np.allclose(a.gradient, b.gradient, rtol=1e-8, atol=1e-10 * np.abs(b.gradient).max())
    assert a.cost == pytest.approx(b.cost, rel=1e-9)
    ra, rb = reduced.residuals(model, a), rowwise.residuals(model, b)
    assert np.abs(ra - rb).max() < 1e-12


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
def test_noise_free_refinement_recovers_truth(name):
    """Started from a noisy circle point result, refinement on noise-free rows
    (90° arcs, random locks, some poses) lands on the truth."""
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=11)
    plan = CampaignPlan(points=24, arc=np.deg2rad(90), lock=_random_lock(nominal, 12), poses=20, noise=0.0)
    clean = simulate(truth, plan, seed=13)
    noisy = simulate(truth, dataclasses.replace(plan, noise=1e-4), seed=13)
    start = dataclasses.replace(identify(noisy.measurements, nominal), measurements=clean.measurements)
    cal = refine(start)
    ref = cal.refinement
    assert isinstance(ref, Refinement) and ref.fit.converged and ref.fit.iterations >= 1
    assert not ref.unidentified
    q = np.random.default_rng(14).uniform(nominal.lower, nominal.upper, (1000, nominal.n_joints))
    oracle = _truth_base_points(truth, clean, cal, q)
    assert np.linalg.norm(start.predict(q) - oracle, axis=1).max() > 1e-5  # the start was off
    assert np.linalg.norm(cal.predict(q) - oracle, axis=1).max() < 1e-9
    assert ref.fit.rms < 1e-12


def test_gauges_and_conventions_are_listed():
    nominal = robot("ur5")
    cal = refine(identify(simulate(nominal, CampaignPlan(noise=1e-5), seed=1).measurements, nominal), noise=1e-5)
    ref = cal.refinement
    n = nominal.n_joints
    assert ref.fit.free.sum() == 4 * n + 6 and len(ref.covariance) == 4 * n + 6
    gauges = {f.name for f in ref.fit.fixed if f.kind == "gauge"}
    for j in nominal.joint_names:
        assert {f"{j}: position along axis", f"{j}: rotation about axis"} <= gauges
    conventions = {f.name for f in ref.fit.fixed if f.kind == "convention"}
    assert {"base frame: position in the base plane", "base frame: heading"} <= conventions
    assert all(f.reason for f in ref.fit.fixed)


def test_collinear_base_points_leave_the_plane_tilt_unidentified_and_say_so():
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=1)
    campaign = simulate(truth, CampaignPlan(noise=1e-5), seed=2)
    meas = campaign.measurements
    rows = meas.base_rows()
    on_line = np.column_stack([np.linspace(0.3, 0.6, len(rows)), np.full(len(rows), 0.2), np.zeros(len(rows))])
    pose = campaign.device_in_root
    points = meas.points.copy()
    points[rows] = (on_line - pose[:3, 3]) @ pose[:3, :3]
    cal = identify(dataclasses.replace(meas, points=points), nominal)
    with pytest.warns(PincalWarning, match="not determined"):
        ref = refine(cal, noise=1e-5).refinement
    assert len(ref.unidentified) == 1
    fixed = ref.unidentified[0]
    assert fixed.name.startswith("base plane: tilt")
    # The reason names the line the base points lie on: root x, seen from the device (Rᵀ e_x).
    direction = np.array([float(v) for v in fixed.reason.split("(")[1].split(")")[0].split(",")])
    assert abs(abs(direction @ pose[0, :3]) - 1.0) < 1e-3
    std = ref.parameter_std()
    assert np.isinf(std["alpha"][0]) or np.isinf(std["beta"][0])  # the base tilt
    assert np.isfinite(std["a"][3]) and np.isfinite(std["alpha"][4])  # the arm is still determined
    assert np.isinf(ref.predicted_position_error().rms)


def _dh_vector(cal):
    p = cal.identified.params
    return np.concatenate([p.b, p.theta, p.a, p.alpha, p.beta, p.base_tilt])


def test_predicted_error_holds_by_monte_carlo():
    """30 campaigns at ±0.1 mm: the observed RMS error at held-out poses is the predicted one (within 20 %),
    better than the paper's method's, and the DH parameters scatter as their predicted std."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=21)
    plan = CampaignPlan(noise=1e-4, arc=np.deg2rad(90))
    q = np.random.default_rng(22).uniform(nominal.lower, nominal.upper, (300, nominal.n_joints))
    observed, paper, predicted, sigmas, params = [], [], [], [], []
    for seed in range(30):
        campaign = simulate(truth, plan, seed=100 + seed)
        cal = refine(identify(campaign.measurements, nominal), noise=1e-4)
        params.append(_dh_vector(cal))
        observed.append(np.mean(np.sum((cal.predict(q) - truth_points(truth, campaign.point_in_last, cal, q)) ** 2, 1)))
        alg = identify(campaign.measurements, nominal, method="algebraic")
        paper.append(np.mean(np.sum((alg.predict(q) - truth_points(truth, campaign.point_in_last, alg, q)) ** 2, 1)))
        if seed < 3:
            predicted.append(cal.refinement.predicted_position_error(q).rms)
            sigmas.append(refine(identify(campaign.measurements, nominal)).refinement.fit.sigma)
    rms = np.sqrt(np.mean(observed))
    assert rms / np.mean(predicted) == pytest.approx(1.0, abs=0.2)
    assert rms < np.sqrt(np.mean(paper))
    assert np.mean(sigmas) == pytest.approx(noise_sigma(1e-4, "uniform"), rel=0.1)
    params = np.array(params)
    spread = np.angle(np.exp(1j * (params - params[0])))  # every parameter varies by far less than π
    std = cal.refinement.dh_std()
    real = std > 1e-9  # not the structural zeros (β on DH rows, b on Hayati rows, α of the point row)
    ratio = spread.std(axis=0, ddof=1)[real] / std[real]
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.15) and np.all((ratio > 0.55) & (ratio < 1.6))


def test_many_pose_rows_take_the_warm_start_and_reach_the_same_optimum():
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=31)
    campaign = simulate(truth, CampaignPlan(noise=1e-4, poses=3000), seed=32)
    cal = identify(campaign.measurements, nominal)
    whole, chunked = refine(cal, noise=1e-4), refine(cal, noise=1e-4, chunk_rows=500)
    assert whole.refinement.fit.converged and chunked.refinement.fit.converged
    q = np.random.default_rng(33).uniform(nominal.lower, nominal.upper, (200, nominal.n_joints))
    spread = whole.refinement.predicted_position_error(q).rms
    assert np.abs(whole.predict(q) - chunked.predict(q)).max() < 0.05 * spread
    assert np.allclose(whole.refinement.covariance, chunked.refinement.covariance, rtol=1e-3, atol=0)


def test_report_values():
    nominal = robot("panda")
    campaign = simulate(nominal, CampaignPlan(noise=1e-5), seed=41)
    ref = refine(identify(campaign.measurements, nominal), noise=1e-5, noise_kind="uniform").refinement
    assert ref.fit.sigma == pytest.approx(1e-5 / np.sqrt(3)) and ref.fit.sigma_source == "stated"
    assert ref.fit.residuals.shape == (len(campaign.measurements), 3)
    std = ref.parameter_std()
    assert set(std) == {"b", "theta", "a", "alpha", "beta"}
    assert all(v.shape == (nominal.n_joints + 1,) and np.all(np.isfinite(v)) for v in std.values())
    groups = [s.group for s in ref.sweep_contributions()]
    assert groups == ["base", *nominal.joint_names]
    data = refinement_dict(ref)
    json.dumps(data)
    assert data["predicted_position_error_m"]["rms"] > 0
    assert "predicted position error" in refinement_table(ref)
    assert noise_sigma(2e-5, "gaussian") == 2e-5
