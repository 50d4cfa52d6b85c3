"""Planning for joint errors: the larger model's prediction, checked against the refinement."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import robot
from pincal.identification.circle_point import identify
from pincal.planning import plan_calibration
from pincal.refinement import refine
from pincal.reports.report import plan_table
from pincal.robot.joint_errors import JointErrors, JointErrorTerms, Payload, error_basis
from pincal.simulation import CampaignPlan, simulate, targets_in_last

NOISE = 1e-5  # [m]


@pytest.fixture(scope="module")
def kr5_compliance():
    nominal = robot("kr5")
    plan = CampaignPlan(points=24, noise=NOISE)
    basis = error_basis(nominal, JointErrorTerms("inertials"), Payload(2.0), targets_in_last(nominal, plan)[0])
    return nominal, plan, basis, plan_calibration(nominal, plan, NOISE, seed=3, errors=basis)


def test_compliance_costs_accuracy_and_names_its_coefficients(kr5_compliance):
    nominal, plan, basis, result = kr5_compliance
    rigid = plan_calibration(nominal, plan, NOISE, seed=3)
    assert result.predicted_rms > rigid.predicted_rms
    assert result.error_names == basis.names and result.error_std.shape == (basis.size,)
    assert [s.joint for s in result.torque_spreads] == [basis.robot.joint_names[j] for j in basis.owner]
    assert rigid.error_names == () and rigid.torque_spreads == ()
    assert "predicted std of the joint error coefficients" in plan_table(result)
    assert "joint error" not in plan_table(rigid)


def test_planned_covariance_is_the_refinements(kr5_compliance):
    """The plan's prediction agrees with the covariance the refinement reports for one simulated
    campaign of the same plan with a compliant truth."""
    nominal, plan, basis, result = kr5_compliance
    truth = JointErrors(basis, np.full(basis.size, 1e-5))
    campaign = simulate(nominal, plan, seed=3, joint_errors=truth)
    cal = identify(campaign.measurements, nominal)
    ref = refine(cal, noise=NOISE, joint_errors=error_basis(nominal, basis.terms, basis.payload,
                                                           cal.points_in_last[0])).refinement
    q = np.random.default_rng(3).uniform(nominal.lower, nominal.upper, (1000, nominal.n_joints))
    assert result.predicted_rms == pytest.approx(ref.predicted_position_error(q).rms, rel=0.1)
    cols = np.arange(ref.fit.free.size)[ref.fit.model.error_columns]
    position = np.cumsum(ref.fit.free) - 1
    std = np.sqrt(np.diag(ref.covariance)[position[cols]])
    assert np.allclose(result.error_std, std, rtol=0.1)


def test_sweeps_that_leave_a_torque_nearly_constant_name_the_joint():
    nominal = robot("kr5")
    plan = CampaignPlan(points=24, arc=np.deg2rad(10), noise=NOISE)
    basis = error_basis(nominal, JointErrorTerms("inertials"), Payload(2.0), targets_in_last(nominal, plan)[0])
    result = plan_calibration(nominal, plan, NOISE, seed=3, errors=basis)
    weak = {s.joint: s for s in result.weak_torque}
    assert "joint_a2" in weak and not weak["joint_a2"].spans_workspace
    assert weak["joint_a2"].high - weak["joint_a2"].low < 3.0  # [Nm], of a range of about 140 Nm
    assert "torque varied too little to tell compliance from the zero offset" in plan_table(result)
