"""What the speed work must not change in the refinement: the model's columns (its Jacobians) and the
normal equations, whatever the threads, the chunks or the order of the rows."""

from __future__ import annotations

from unittest import mock

import numpy as np
import pytest

from helpers import robot
from pincal.identification.circle_point import identify
from pincal.refinement import AxisModel
from pincal.refinement.normal_equations import Problem
from pincal.simulation import CampaignPlan, perturb_robot, simulate


def _model_and_rows(targets: int, rows: int = 300):
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=5)
    meas = simulate(truth, CampaignPlan(noise=1e-5, poses=rows), seed=6).measurements
    model = AxisModel.from_calibration(identify(meas, nominal))
    if targets > 1:
        offsets = np.random.default_rng(7).uniform(-0.05, 0.05, (targets - 1, 3))
        model = AxisModel(model.directions, model.anchors, np.vstack([model.points, model.points[0] + offsets]),
                          model.plane_normal, model.plane_anchor)
    return model, meas


def test_normal_equations_are_the_same_to_the_bit_on_one_thread_or_several():
    from pincal.util import parallel

    model, meas = _model_and_rows(targets=1, rows=20_000)
    problem = Problem.build(meas, model)
    with mock.patch.object(parallel, "worker_count", return_value=1):
        one = problem.normal_equations(model, chunk=1000)
    with mock.patch.object(parallel, "worker_count", return_value=3):
        three = problem.normal_equations(model, chunk=1000)
    assert np.array_equal(one.information, three.information) and np.array_equal(one.gradient, three.gradient)
    assert one.cost == three.cost and np.array_equal(one.general_residuals, three.general_residuals)
    # And they are the sums of the rows' own Jacobians (the model's, row by row).
    x, jac = model.point_jacobian(problem.q, problem.target)
    flat = jac.reshape(-1, jac.shape[-1])
    poses = problem.group == meas.n_joints + 1
    assert np.allclose(three.information[-1], flat[np.repeat(poses, 3)].T @ flat[np.repeat(poses, 3)],
                       rtol=1e-9, atol=1e-12)
    assert np.allclose(three.general_residuals, x - problem.points, rtol=0, atol=1e-15)


def test_columns_of_several_targets_match_finite_differences():
    model, meas = _model_and_rows(targets=3)
    q = meas.q[meas.kind == -2][:40]
    target = np.random.default_rng(8).integers(0, 3, len(q))
    x, jac, directions, anchors = model.columns(q, target)
    assert np.allclose(x.T, model.predict(q, target), atol=1e-14)
    h = 1e-6
    numeric = np.stack([(model.retract(e).predict(q, target) - model.retract(-e).predict(q, target)) / (2 * h)
                        for e in np.eye(model.n_params) * h], axis=0)  # (p, N, 3)
    assert np.abs(np.transpose(jac, (0, 2, 1)) - numeric).max() < 1e-8
    x2, jac2, none1, none2 = model.columns(q, target, axes=False)
    assert none1 is None and none2 is None and np.array_equal(x, x2) and np.array_equal(jac, jac2)
    # The moved axes: axis i where joints 1..i-1 have turned it, checked by turning the zero-reading axes.
    for i in range(1, model.n_joints):
        partial = AxisModel(model.directions[:i], model.anchors[:i], np.vstack([model.anchors[i],
                            model.anchors[i] + model.directions[i]]), model.plane_normal, model.plane_anchor)
        a = partial.predict(q[:, :i], 0)
        b = partial.predict(q[:, :i], 1)
        assert np.allclose(anchors[i].T, a, atol=1e-12) and np.allclose(directions[i].T, b - a, atol=1e-12)


def test_normal_equations_do_not_depend_on_the_chunk():
    model, meas = _model_and_rows(targets=1, rows=20000)
    problem = Problem.build(meas, model)
    whole, small = problem.normal_equations(model), problem.normal_equations(model, chunk=777)
    scale = np.abs(whole.information).max()
    assert np.abs(whole.information - small.information).max() < 1e-12 * scale
    assert np.abs(whole.gradient - small.gradient).max() < 1e-12 * np.abs(whole.gradient).max()
    assert whole.cost == pytest.approx(small.cost, rel=1e-12)
    # ... and equal the normal equations of the Jacobian formed row by row.
    x, jac = model.point_jacobian(problem.q)
    block = jac.transpose(2, 0, 1).reshape(model.n_params, -1)  # (p, 3N)
    general = whole.information[-1]
    assert np.abs(general - block @ block.T).max() < 1e-12 * np.abs(general).max()


def test_problem_rows_line_up_when_points_only_sweeps_are_out_of_joint_order():
    """General rows that span one range of the file but not in order (points-only sweeps of
    joints 1, 3, 2 in that file order, then the pose rows) are gathered, not taken as one slice."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=5)
    plan = CampaignPlan(noise=1e-5, points=12, points_only=(0, 1, 2), base_points=6, poses=20)
    meas = simulate(truth, plan, seed=6).measurements
    kind = meas.kind
    first = np.flatnonzero((kind == -1) | (kind >= 3))  # base rows and the sweeps with readings
    order = np.concatenate([first, *(np.flatnonzero(kind == j) for j in (0, 2, 1)), np.flatnonzero(kind == -2)])
    swapped = meas.subset(order)
    model = AxisModel.from_calibration(identify(meas, nominal))
    problem = Problem.build(swapped, model)
    rows = problem.rows
    assert rows[-1] - rows[0] + 1 == len(rows) and not (np.diff(rows) == 1).all()  # the trap
    np.testing.assert_array_equal(problem.q, swapped.q[rows])
    np.testing.assert_array_equal(problem.points, swapped.points[rows])
