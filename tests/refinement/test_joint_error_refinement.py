"""Joint errors identified with the geometry: the Jacobian's error columns, noise-free recovery of
compliance and harmonics, a circle point campaign with compliance, and the refusal of points-only sweeps.

The simulated arm's joint errors are built on the nominal robot (``error_basis(nominal, ...)``), as the
fit's columns are: the model then holds the truth exactly, and noise-free data give it back to rounding.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from helpers import robot
from pincal.errors import IdentificationError, PincalWarning
from pincal.identification.circle_point import identify
from pincal.pipeline import calibrate
from pincal.refinement import AxisModel
from pincal.robot.joint_errors import JointErrors, JointErrorTerms, Payload, error_basis
from pincal.simulation import CampaignPlan, perturb_robot, simulate

#: The payload's point in the tip frame [m]: the columns then do not depend on the identified point.
PAYLOAD = Payload(2.0, (0.02, -0.01, 0.05))
#: Compliances of joints 2-4 [rad/Nm] (the others' truly zero).
COMPLIANCE = {1: 2e-5, 2: 3e-5, 3: 1.5e-5}


def _truth_errors(nominal, terms: JointErrorTerms, seed: int) -> JointErrors:
    """The simulated arm's joint errors: ``COMPLIANCE``, and harmonics of 20-100 µrad, either sign."""
    basis = error_basis(nominal, terms, PAYLOAD if terms.compliance else None)
    rng = np.random.default_rng(seed)
    coef = np.array([COMPLIANCE.get(j, 0.0) if kind == "compliance" else rng.choice([-1, 1]) * rng.uniform(2e-5, 1e-4)
                     for kind, j, _ in basis.kinds])
    return JointErrors(basis, coef)


def _pose_plan(nominal, noise: float) -> CampaignPlan:
    lock = tuple(np.clip(np.full(nominal.n_joints, 0.3), nominal.lower, nominal.upper))
    return CampaignPlan(no_sweep=tuple(range(nominal.n_joints)), poses=80, base="none", noise=noise, lock=lock)


def _held_out(nominal, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(np.maximum(nominal.lower, -np.pi), np.minimum(nominal.upper, np.pi), (count, nominal.n_joints))


def _truth_device(truth, campaign, errors: JointErrors, q: np.ndarray) -> np.ndarray:
    """(N, 3) the real arm's measured point at readings ``q``, device frame [m]."""
    dev = campaign.device_in_root
    return (truth.chain().points(errors.model_angles(q), campaign.points_in_last[0]) - dev[:3, 3]) @ dev[:3, :3]


@pytest.mark.parametrize("name, terms", [("kr5", JointErrorTerms("inertials", 2)), ("ur5", JointErrorTerms("free", 1))])
def test_jacobian_with_joint_errors_matches_finite_differences(name, terms):
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=2)
    campaign = simulate(truth, CampaignPlan(noise=1e-4, poses=10), seed=3)
    errors = error_basis(nominal, terms, PAYLOAD if terms.compliance == "inertials" else None)
    model = AxisModel.from_calibration(identify(campaign.measurements, nominal), errors)
    q = _held_out(nominal, 20, seed=4)
    values = errors.evaluate(q)
    scale = np.ones(model.n_params)  # per parameter: a step that turns a joint by ~1e-6 rad at most
    scale[model.error_columns] = 1.0 / np.abs(values).max(axis=0)
    rng = np.random.default_rng(5)
    model = dataclasses.replace(model, error_coef=rng.normal(size=errors.size) * 1e-4 * scale[model.error_columns])
    x, jac = model.point_jacobian(q)
    assert np.allclose(x, model.predict(q), atol=1e-14)
    assert np.abs(model.model_angles(q) - q).max() > 1e-5  # the error columns are in play
    numeric = np.empty_like(jac)
    for p in range(model.n_params):
        step = np.zeros(model.n_params)
        step[p] = 1e-6 * scale[p]
        numeric[..., p] = (model.retract(step).predict(q) - model.retract(-step).predict(q)) / (2 * step[p])
    relative = np.abs(jac - numeric).max(axis=(0, 1)) * scale
    assert relative.max() < 1e-8, int(np.argmax(relative))


@pytest.mark.parametrize("name", ["ur5", "kr5"])
@pytest.mark.parametrize("harmonics", [1, 2])
def test_noise_free_poses_give_back_compliance_harmonics_and_geometry(name, harmonics):
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=1)
    terms = JointErrorTerms("inertials", harmonics)
    errors = _truth_errors(nominal, terms, seed=5)
    campaign = simulate(truth, _pose_plan(nominal, 0.0), seed=7, joint_errors=errors)
    cal = calibrate(campaign.measurements, nominal, joint_errors=terms, payload=PAYLOAD)
    fit = cal.joint_errors
    assert fit.basis.names == errors.basis.names and not fit.fixed and cal.refinement.fit.converged
    assert cal.refinement.fit.rms < 1e-13
    nonzero = errors.coef != 0
    relative = np.abs(fit.coef - errors.coef)[nonzero] / np.abs(errors.coef[nonzero])
    assert relative.max() < 1e-9, fit.basis.names[np.flatnonzero(nonzero)[np.argmax(relative)]]
    assert np.abs(fit.coef[~nonzero]).max() < 1e-12  # the wrist compliances, truly zero [rad/Nm]
    q = _held_out(nominal, 300, seed=8)
    assert np.linalg.norm(cal.predict_device(q) - _truth_device(truth, campaign, errors, q), axis=1).max() < 1e-9


def test_a_payload_at_the_measured_point_is_placed_by_the_start():
    """With the payload at the measured point, the compliance columns are evaluated at the start's
    point (pose registration of the nominal robot), not the truth's: noise-free data then leave a
    bias of ~1e-3 relative in the compliances and under a micrometre in position."""
    nominal = robot("ur5")
    truth, _ = perturb_robot(nominal, seed=1)
    plan = _pose_plan(nominal, 0.0)
    terms = JointErrorTerms("inertials")
    campaign = simulate(truth, plan, seed=7)  # only for the truth's point
    basis = error_basis(nominal, terms, Payload(2.0), campaign.points_in_last[0])
    errors = JointErrors(basis, np.array([COMPLIANCE.get(j, 0.0) for _, j, _ in basis.kinds]))
    campaign = simulate(truth, plan, seed=7, joint_errors=errors)
    cal = calibrate(campaign.measurements, nominal, joint_errors=terms, payload=Payload(2.0))
    used = cal.joint_errors.basis.point_in_last
    assert 1e-5 < np.linalg.norm(used - campaign.points_in_last[0]) < 1e-2
    nonzero = errors.coef != 0
    relative = np.abs(cal.joint_errors.coef - errors.coef)[nonzero] / errors.coef[nonzero]
    assert 1e-6 < relative.max() < 1e-2
    q = _held_out(nominal, 300, seed=8)
    assert np.linalg.norm(cal.predict_device(q) - _truth_device(truth, campaign, errors, q), axis=1).max() < 2e-6


def test_a_circle_point_campaign_with_compliance_is_refined_with_its_joint_errors():
    """Sweeps with readings (the default plan) and 30 poses, ±0.01 mm: the compliances come out
    within their stated uncertainty, and the held-out error drops well below the rigid fit's."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=3)
    terms = JointErrorTerms("inertials")
    errors = _truth_errors(nominal, terms, seed=0)
    campaign = simulate(truth, CampaignPlan(poses=30), seed=4, joint_errors=errors)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        rigid = calibrate(campaign.measurements, nominal, noise=1e-5)
        cal = calibrate(campaign.measurements, nominal, noise=1e-5, joint_errors=terms, payload=PAYLOAD)
    assert rigid.joint_errors is None and cal.joint_errors is not None and not cal.joint_errors.fixed
    assert cal.refinement.fit.free[cal.refinement.fit.model.error_columns].all()
    fit = cal.joint_errors
    z = (fit.coef - errors.coef) / fit.std
    assert np.abs(z).max() < 4, dict(zip(fit.basis.names, z))
    q = _held_out(nominal, 300, seed=6)
    truth_points = _truth_device(truth, campaign, errors, q)
    with_errors = np.sqrt(np.mean(np.sum((cal.predict_device(q) - truth_points) ** 2, axis=1)))
    without = np.sqrt(np.mean(np.sum((rigid.predict_device(q) - truth_points) ** 2, axis=1)))
    assert with_errors < without / 5
    assert with_errors < 2 * cal.refinement.predicted_position_error(q).rms


def test_a_points_only_sweep_is_refused_with_joint_errors_naming_its_line():
    nominal = robot("kr5")
    meas = simulate(nominal, CampaignPlan(points_only=(2,), poses=20), seed=1).measurements
    first = meas.rows_of_sweep(2)[0]
    line = int(meas.source_lines[first])
    cause = rf"sweep of {nominal.joint_names[2]} \(line {line}\) has no readings"
    with pytest.raises(IdentificationError, match=cause):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PincalWarning)
            calibrate(meas, nominal, joint_errors=JointErrorTerms("inertials"), payload=PAYLOAD)
