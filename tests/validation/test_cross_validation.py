"""K-fold cross-validation of the whole calibration (``pincal.validation.cross_validation``): the
held-out error of a rigid arm is its prediction, an unmodelled joint error shows, and no fold
sees the rows it predicts."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from helpers import robot
from helpers.validation import joint_error_campaign, numbered, rigid_campaign
from pincal.errors import PincalWarning
from pincal.identification.calibration import Calibration
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan
from pincal.validation import CrossValidationError, cross_validate

LOCK = {"kr5": (0.4, -0.8, 0.9, 0.7, -0.6, 1.2), "ur5": (0.4, -1.2, 1.1, -0.7, 0.9, 0.5)}


def _cv(name, meas, k=5, **options):
    run = functools.partial(calibrate, robot=robot(name), **options)
    main = run(meas)
    return main, cross_validate(meas, run, k, main=main)


@pytest.mark.parametrize("name, plan", [
    ("kr5", CampaignPlan(noise=1e-4, lock=LOCK["kr5"])),                             # sweeps cut into arcs
    ("ur5", CampaignPlan(noise=5e-5, lock=LOCK["ur5"], targets=3, poses=30, base="none")),  # and poses
    ("kr5", CampaignPlan(noise=1e-4, lock=LOCK["kr5"], poses=40, no_sweep=(1,))),   # a joint from poses alone
], ids=["kr5-sweeps", "ur5-targets-poses", "kr5-no-sweep-a2"])
def test_a_rigid_arms_cross_validated_error_is_its_prediction(name, plan):
    _, campaign = rigid_campaign(name, plan)
    main, cv = _cv(name, campaign.measurements)
    assert abs(cv.ratio - 1) < 0.1, cv.ratio
    assert not cv.unmodelled and cv.note is None
    # The device noise is most of it; the model's own error is the rest, as predicted (device frame).
    assert cv.rms > np.sqrt(3) * main.refinement.fit.sigma
    assert sum(len(f.rows) for f in cv.folds) == int((campaign.measurements.kind != -1).sum())  # every arm row


@pytest.mark.parametrize("name, plan, noise", [
    ("kr5", CampaignPlan(noise=1e-5, lock=LOCK["kr5"]), None),
    ("ur5", CampaignPlan(noise=1e-5, lock=LOCK["ur5"], poses=30), 1e-5),
], ids=["kr5-sweeps-sigma-from-residuals", "ur5-sweeps-poses-noise-stated"])
def test_a_joint_error_the_model_lacks_shows_as_the_30_percent_note(name, plan, noise):
    """Joints that turn by q + e sin(q + φ) (e up to 0.03°) when they read q: the folds' models
    miss their held-out rows by far more than they expect. With σ from the residuals the error
    hides partly in σ (sweeps show it: 1.6-1.9 x over seeds 2-6); at random poses it looks like
    noise, and shows against the device's stated noise (10-29 x)."""
    nominal, meas = joint_error_campaign(name, plan, amplitude=np.deg2rad(0.03))
    with pytest.warns(PincalWarning, match="times its reading"):  # the main run's circles see a joint's scale off
        _, cv = _cv(name, meas, noise=noise)
    assert cv.ratio > 1.3 and cv.unmodelled
    assert "the data hold errors the model does not describe" in cv.note
    _, rigid = rigid_campaign(name, plan)
    assert not _cv(name, rigid.measurements, noise=noise)[1].unmodelled  # the same campaign without it


def test_no_fold_sees_the_rows_it_predicts():
    _, campaign = rigid_campaign("ur5", CampaignPlan(noise=1e-5, points=12, targets=2, poses=12))
    meas = numbered(campaign.measurements)
    seen = []

    def spy(training) -> Calibration:
        seen.append(set(training.source_lines.tolist()))
        return calibrate(training, robot("ur5"))

    cv = cross_validate(meas, spy, 3)
    every = set(meas.source_lines.tolist())
    predicted = [set(meas.source_lines[f.rows].tolist()) for f in cv.folds]
    for training, rows in zip(seen, predicted):
        assert rows and not training & rows
        assert training | rows <= every
    assert set().union(*predicted) == set(meas.source_lines[meas.kind != -1].tolist())  # every arm row once
    for f, training in zip(cv.folds, seen):
        # What each fold predicts is its own model's: calibrated again on the same rows, the same errors.
        cal = calibrate(meas.subset(np.isin(meas.source_lines, sorted(training))), robot("ur5"))
        errors = np.linalg.norm(meas.points[f.rows] - cal.predict_device(meas.q[f.rows], meas.target[f.rows]), axis=1)
        np.testing.assert_allclose(f.errors, errors, atol=1e-12)


def test_the_expected_error_is_the_folds_covariance_in_the_device_frame():
    """A fold's expectation, against finite differences of its own model's prediction along the
    covariance's principal directions (an independent route to tr(J C Jᵀ))."""
    _, campaign = rigid_campaign("kr5", CampaignPlan(noise=1e-4, points=18))
    meas = campaign.measurements
    _, cv = _cv("kr5", meas, k=3)
    fold = cv.folds[0]
    training = meas.subset(~np.isin(np.arange(len(meas)), _held_out(meas, cv, 0)))
    cal = calibrate(training, robot("kr5"))
    fit, ref = cal.refinement.fit, cal.refinement
    values, vectors = np.linalg.eigh(ref.covariance)
    q, target = meas.q[fold.rows], meas.target[fold.rows]
    total = np.zeros(len(q))
    for value, vector in zip(values, vectors.T):
        step = np.zeros(len(fit.free))
        step[fit.free] = vector * 1e-6
        moved = (fit.model.retract(step).predict(q, target) - fit.model.retract(-step).predict(q, target)) / 2e-6
        total += value * np.sum(moved**2, axis=1)
    np.testing.assert_allclose(fold.expected - 3 * fit.sigma**2, total, rtol=1e-4, atol=1e-16)


def _held_out(meas, cv, i):
    """Every row of fold ``i``'s configurations (its predicted rows and their twins: none here)."""
    return cv.folds[i].rows


def test_rows_the_main_run_rejected_are_not_predicted():
    _, campaign = rigid_campaign("kr5", CampaignPlan(noise=1e-5, points=18, poses=20))
    meas = numbered(campaign.measurements)
    pose = meas.pose_rows()[3]
    points = np.array(meas.points)
    points[pose] += [0.01, 0.0, 0.0]  # a gross error of 10 mm
    meas = dataclasses.replace(meas, points=points)
    main, cv = _cv("kr5", meas, k=3)
    assert main.rejected_lines == (int(meas.source_lines[pose]),)
    assert cv.excluded == 1 and all(pose not in f.rows for f in cv.folds)
    assert cv.ratio < 1.1


def test_folds_that_cannot_be_made_or_determined_are_refused():
    _, campaign = rigid_campaign("kr5", CampaignPlan(noise=1e-5, points=6, poses=2, no_sweep=(1,)))
    meas = campaign.measurements
    run = functools.partial(calibrate, robot=robot("kr5"))
    with pytest.raises(CrossValidationError, match="2 folds or more"):
        cross_validate(meas, run, 1)
    with pytest.raises(CrossValidationError, match="at most that many folds"):
        cross_validate(meas, run, 200)
    # Joint 2 has no sweep: one of its two poses cannot determine its axis.
    with pytest.raises(CrossValidationError, match=r"fold \d: without its held-out rows joint_a2.* is not determined"):
        cross_validate(meas, run, 2)
