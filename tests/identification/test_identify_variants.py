"""Campaigns the version 2 file allows, identified noise-free: the truth comes back.

Each variant is made from a simulated campaign by the edit a real campaign
would show (readings left out, base rows dropped, a joint's sweep missing,
a second target), and checked against the perturbed truth's own forward
kinematics at held-out configurations.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from helpers import robot
from pincal.identification.circle_point import identify
from pincal.identification.sweep_circles import STREAM_BIN, thin_streams
from pincal.measurements import BASE, Measurements
from pincal.pipeline import calibrate
from pincal.reports.report import dh_csv
from pincal.simulation import CampaignPlan, perturb_robot, random_configurations, simulate, truth_points

EXACT = 1e-9  # [m]


@pytest.fixture(scope="module", params=["kr5", "ur5"])
def case(request):
    nominal = robot(request.param)
    truth, _ = perturb_robot(nominal, seed=3)
    lock = tuple(np.clip(np.full(nominal.n_joints, 0.3), nominal.lower, nominal.upper))
    plan = CampaignPlan(noise=0.0, points=24, lock=lock)
    held = random_configurations(nominal, 200, np.random.default_rng(9))
    return nominal, truth, plan, held


def error(cal, truth, point, held, target=0) -> float:
    """Largest distance [m] of the calibrated point from the truth's, in the calibration's base frame."""
    return float(np.linalg.norm(cal.predict(held, target) - truth_points(truth, point, cal, held), axis=1).max())


def quiet_calibrate(meas, nominal):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return calibrate(meas, nominal)


def test_points_only_sweeps_recover_the_truth(case):
    nominal, truth, plan, held = case
    campaign = simulate(truth, plan, seed=5)
    meas = campaign.measurements
    q = np.array(meas.q)
    for j in range(nominal.n_joints):
        q[meas.kind == j, j] = np.nan  # nobody logged the swept joint
    only = dataclasses.replace(meas, q=q)
    assert all(only.points_only(s) for s in range(only.n_sweeps))
    cal = quiet_calibrate(only, nominal)
    assert all(s.points_only for s in cal.sweeps)
    assert error(cal, truth, campaign.point_in_last, held) < EXACT


def test_device_registered_to_the_base(case):
    nominal, truth, plan, held = case
    campaign = simulate(truth, plan, seed=5, device_in_root=np.eye(4))  # the device frame is the root
    meas = campaign.measurements
    device = dataclasses.replace(meas.subset(np.flatnonzero(meas.kind != BASE)), base_frame="device")
    cal = quiet_calibrate(device, nominal)
    truth_in_device = truth.chain().points(held, campaign.point_in_last)
    assert np.abs(cal.base_in_device - np.eye(4)).max() == 0
    assert np.linalg.norm(cal.predict_device(held) - truth_in_device, axis=1).max() < EXACT
    fixed = {f.name for f in cal.refinement.fit.fixed if f.kind == "convention"}
    assert "base frame: the device frame" in fixed
    assert dh_csv(cal).splitlines()[1].startswith("base,device,")


def test_no_base_information_keeps_the_nominal_height_and_heading(case):
    nominal, truth, plan, held = case
    campaign = simulate(truth, plan, seed=5)
    meas = campaign.measurements
    bare = meas.subset(np.flatnonzero(meas.kind != BASE))
    assert bare.base_frame == "none"
    cal = quiet_calibrate(bare, nominal)
    # Frame 1's height on axis 1 is the nominal one, by the convention.
    assert cal.identified.params.b[0] == pytest.approx(cal.nominal.params.b[0], abs=1e-12)
    # Whatever the base frame, the robot is exact: distances between its points at pairs of configurations.
    ours = cal.predict(held)
    real = truth.chain().points(held, campaign.point_in_last)

    def gaps(p):
        return np.linalg.norm(p[1:] - p[:-1], axis=1)

    assert np.abs(gaps(ours) - gaps(real)).max() < EXACT
    fixed = {f.name for f in cal.refinement.fit.fixed if f.kind == "convention"}
    assert {"base plane: tilt u", "base plane: tilt v", "base plane: offset"} <= fixed
    assert np.isfinite(cal.refinement.predicted_position_error().rms)
    assert dh_csv(cal).splitlines()[1].startswith("base,nominal,")  # dh.csv says how the base was fixed


@pytest.mark.parametrize("joint", [1, 3])
def test_a_joint_without_a_sweep_is_found_from_poses(case, joint):
    nominal, truth, plan, held = case
    campaign = simulate(truth, dataclasses.replace(plan, poses=30), seed=5)
    meas = campaign.measurements
    missing = meas.subset(np.flatnonzero(meas.kind != joint))
    cal = quiet_calibrate(missing, nominal)
    assert all(s.joint != joint for s in cal.sweeps)
    assert error(cal, truth, campaign.point_in_last, held) < EXACT


def test_a_joint_without_a_sweep_nor_poses_is_held_at_its_lock(case):
    """Locked at 0.3 rad in every other sweep, joint 3 never moved: it is parked, its axis held
    where the circle point start put it (a convention, not an unidentified parameter), and the
    calibrated robot is exact wherever joint 3 stands at that reading."""
    nominal, truth, plan, held = case
    campaign = simulate(truth, plan, seed=5)
    meas = campaign.measurements
    missing = meas.subset(np.flatnonzero(meas.kind != 2))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = calibrate(missing, nominal)
    name = nominal.joint_names[2]
    assert [(p.joint, p.reading) for p in cal.parked] == [(2, plan.lock[2])]
    assert not cal.refinement.unidentified and not any(name in str(w.message) for w in caught)
    conventions = {f.name: f.reason for f in cal.refinement.fit.fixed if f.kind == "convention"}
    for part in ("axis tilt u", "axis tilt v", "axis shift u", "axis shift v"):
        assert "held at reading 0.3 rad" in conventions[f"{name}: {part}"]
    start = identify(missing, nominal)
    np.testing.assert_array_equal(cal.refinement.model.directions[2], start.axes[2].direction)
    at_lock = held.copy()
    at_lock[:, 2] = plan.lock[2]
    assert error(cal, truth, campaign.point_in_last, at_lock) < EXACT
    assert error(cal, truth, campaign.point_in_last, held) > 1e-5  # elsewhere: the nominal axis, not the truth
    # The predicted error is that of the robot at its reading (finite, as every other parameter is determined).
    assert np.isfinite(cal.refinement.predicted_position_error().rms)


def test_a_joint_moved_by_too_few_poses_is_named(case):
    """One pose moves joint 3 (not parked), three coordinates for its axis: the refinement names it."""
    nominal, truth, plan, held = case
    meas = simulate(truth, dataclasses.replace(plan, poses=1), seed=5).measurements
    missing = meas.subset(np.flatnonzero(meas.kind != 2))
    assert np.ptp(missing.q[missing.kind != BASE, 2]) > 0.1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = calibrate(missing, nominal)
    assert not cal.parked and cal.refinement.unidentified
    assert any(nominal.joint_names[2] in str(w.message) for w in caught)


def test_two_targets_each_recovered(case):
    nominal, truth, plan, held = case
    first = simulate(truth, plan, seed=5)
    second = simulate(truth, dataclasses.replace(plan, fixture=(0.02, -0.05, 0.1)), seed=5)  # same draws
    a, b = first.measurements, second.measurements
    rows = np.flatnonzero(b.kind != BASE)
    kind = np.concatenate([a.kind, b.kind[rows]])
    meas = Measurements(
        a.joint_names, kind, np.vstack([a.q, b.q[rows]]), np.vstack([a.points, b.points[rows]]),
        np.zeros(len(kind), dtype=int),
        target=np.concatenate([np.where(a.kind == BASE, -1, 0), np.ones(len(rows), int)]),
        targets=("smr1", "smr2"), sweep=np.concatenate([a.sweep, b.sweep[rows]]), version=2,
    )
    cal = quiet_calibrate(meas, nominal)
    assert cal.points_in_last.shape == (2, 3)
    assert error(cal, truth, first.point_in_last, held, 0) < EXACT
    assert error(cal, truth, second.point_in_last, held, 1) < EXACT


def test_stream_thinning_merges_dwells_only(case):
    nominal, truth, plan, _ = case
    meas = simulate(truth, dataclasses.replace(plan, noise=1e-5), seed=5).measurements
    same, report = thin_streams(meas)
    assert report == {} and same is meas  # points 10 deg apart: nothing to thin
    rows = meas.rows_of_sweep(0)
    dwell = np.repeat(rows[:1], 200)  # the robot stood still at the first point for 2 s
    streamed = meas.subset(np.concatenate([dwell, np.arange(len(meas))]))
    thinned, report = thin_streams(streamed)
    assert report == {0: (len(rows) + 200, len(rows))}
    assert len(thinned) == len(meas)
    assert np.deg2rad(0.05) == STREAM_BIN
    # A return pass over the same readings (no two consecutive rows in one bin): each bin once.
    back = meas.subset(np.concatenate([rows, rows[-2::-1], np.setdiff1d(np.arange(len(meas)), rows)]))
    there_and_back, report = thin_streams(back)
    assert report == {0: (2 * len(rows) - 1, len(rows))} and len(there_and_back) == len(meas)
    # Recorded as points only, the bins come from the points' angle about a quick fit: the same.
    j = meas.sweep_joint(0)
    q = np.array(streamed.q)
    q[streamed.sweep == 0, j] = np.nan
    points_only = dataclasses.replace(streamed, q=q, version=2)
    thinned_too, report = thin_streams(points_only)
    assert report == {0: (len(rows) + 200, len(rows))}
    np.testing.assert_array_equal(thinned_too.points, thinned.points)
