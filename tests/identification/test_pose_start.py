"""Campaigns of poses alone (``pincal.identification.pose_start``, through ``pipeline.calibrate``):
the truth recovered, too few configurations refused, parked joints held.

Oracle: the perturbed truth's Pinocchio forward kinematics (``helpers.pinocchio_points``) at
held-out configurations, seen from the simulated device pose: the calibrated model with its own
registration (``Calibration.predict_device``) must give the points the device would measure.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from helpers import DATA, pinocchio_points, robot
from pincal.errors import CampaignError, IdentificationError
from pincal.identification.pose_start import start_from_poses
from pincal.pipeline import calibrate
from pincal.reports.report import dh_csv, report_dict
from pincal.robot.dh_table import load_robot_from_dh
from pincal.simulation import CampaignPlan, perturb_robot, simulate, truth_points

EXACT = 1e-9  # [m]


def poses_plan(n_joints: int, **kw) -> CampaignPlan:
    """Random configurations only: no sweep of any joint."""
    return CampaignPlan(no_sweep=tuple(range(n_joints)), poses=kw.pop("poses", 50), noise=kw.pop("noise", 0.0), **kw)


def device_errors(cal, truth, campaign, held, target=0) -> np.ndarray:
    """(N,) distance [m] of the calibrated device-frame points from the truth's (Pinocchio, device pose known)."""
    root = pinocchio_points(truth, held, campaign.points_in_last[target])
    dev = campaign.device_in_root
    return np.linalg.norm(cal.predict_device(held, target) - (root - dev[:3, 3]) @ dev[:3, :3], axis=1)


def quiet(meas, nominal, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return calibrate(meas, nominal, **kw)


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
@pytest.mark.parametrize("targets", [1, 3])
@pytest.mark.parametrize("base", ["none", "device"])
def test_noise_free_poses_recover_the_truth(name, targets, base):
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=3)
    campaign = simulate(truth, poses_plan(nominal.n_joints, targets=targets, base=base), seed=5)
    meas = campaign.measurements
    assert meas.n_sweeps == 0 and len(meas) == 50 * targets
    cal = quiet(meas, nominal)
    assert cal.sweeps == () and not cal.refinement.unidentified and cal.refinement.fit.converged
    held = np.random.default_rng(9).uniform(nominal.lower, nominal.upper, (100, nominal.n_joints))
    for t in range(targets):
        assert device_errors(cal, truth, campaign, held, t).max() < EXACT
    if base == "device":  # the device frame is the root: the calibrated chain is the truth's
        np.testing.assert_allclose(cal.predict(held), pinocchio_points(truth, held, campaign.point_in_last),
                                   rtol=0, atol=EXACT)
    # the nominal model was the start: its registration is the refinement's start residual
    assert 5e-4 < cal.refinement.fit.start_rms < 5e-3


def test_poses_with_base_rows_recover_the_truth_in_the_base_frame():
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=4)
    campaign = simulate(truth, poses_plan(6, base="plane"), seed=6)
    cal = quiet(campaign.measurements, nominal)
    assert cal.measurements.base_frame == "plane"
    held = np.random.default_rng(1).uniform(nominal.lower, nominal.upper, (100, 6))
    e = np.linalg.norm(cal.predict(held) - truth_points(truth, campaign.point_in_last, cal, held), axis=1)
    assert e.max() < EXACT and device_errors(cal, truth, campaign, held).max() < EXACT


def test_the_start_is_the_nominal_model_registered():
    """Before the refinement: the nominal chain's points, placed by the registration (Pinocchio on the nominal)."""
    nominal = robot("ur5")
    campaign = simulate(nominal, poses_plan(6, targets=3, base="none"), seed=2)  # the truth is nominal
    start = start_from_poses(campaign.measurements, nominal)
    held = np.random.default_rng(3).uniform(nominal.lower, nominal.upper, (50, 6))
    for t in range(3):
        assert device_errors(start, nominal, campaign, held, t).max() < 1e-9


def test_noisy_poses_error_is_the_predicted_one():
    """±0.1 mm, 50 configurations: the held-out error of a few seeds against the linearised prediction."""
    nominal = robot("kr5")
    ratios = []
    for seed in range(4):
        truth, _ = perturb_robot(nominal, seed=seed)
        campaign = simulate(truth, poses_plan(6, noise=1e-4, base="none"), seed=100 + seed)
        cal = quiet(campaign.measurements, nominal, noise=1e-4)
        held = np.random.default_rng(seed).uniform(nominal.lower, nominal.upper, (300, 6))
        measured = np.sqrt(np.mean(device_errors(cal, truth, campaign, held) ** 2))
        ratios.append(measured / cal.refinement.predicted_position_error(held).rms)
    assert 0.75 < np.sqrt(np.mean(np.square(ratios))) < 1.25


@pytest.mark.parametrize("poses", [3, 8])
def test_too_few_configurations_are_refused(poses):
    nominal = robot("kr5")
    campaign = simulate(nominal, poses_plan(6, poses=poses, noise=1e-5, base="none"), seed=1)
    meas = dataclasses.replace(campaign.measurements, source="few.csv")
    with pytest.raises(CampaignError) as info:
        calibrate(meas, nominal)
    assert info.value.path == "few.csv"
    assert f"{poses} configuration(s)" in info.value.reason and "27 parameters" in info.value.reason
    assert "at least 10 configurations" in info.value.reason


def test_ten_configurations_are_enough_noise_free():
    """27 parameters, 3 coordinates a configuration: 10 configurations determine them with one to spare."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=8)
    campaign = simulate(truth, poses_plan(6, poses=10, base="none"), seed=2)
    cal = quiet(campaign.measurements, nominal)
    held = np.random.default_rng(0).uniform(nominal.lower, nominal.upper, (50, 6))
    assert device_errors(cal, truth, campaign, held).max() < 1e-8


def test_a_file_with_sweeps_is_not_a_pose_start():
    nominal = robot("kr5")
    meas = simulate(nominal, CampaignPlan(poses=20), seed=0).measurements
    with pytest.raises(IdentificationError, match="circle_point.identify"):
        start_from_poses(meas, nominal)


def test_collinear_targets_determine_the_model():
    """Three targets on a line on the last link: each point is determined, the calibration is exact
    (what they cannot fix, the tip frame's rotation about that line, is refused by the tip frame fit)."""
    nominal = robot("ur5")
    truth, _ = perturb_robot(nominal, seed=2)
    line = CampaignPlan(fixture=(0.05, 0.03, 0.08))
    campaigns = [simulate(truth, poses_plan(6, base="none", fixture=tuple(np.array(line.fixture) + d)), seed=4)
                 for d in ([0, 0, 0], [0.02, 0.0, 0.01], [0.04, 0.0, 0.02])]  # same draws: same configurations
    first = campaigns[0].measurements
    rows = len(first)
    meas = dataclasses.replace(
        first, kind=np.tile(first.kind, 3), q=np.tile(first.q, (3, 1)),
        points=np.vstack([c.measurements.points for c in campaigns]), source_lines=np.zeros(3 * rows, dtype=int),
        target=np.repeat(np.arange(3), rows), targets=("a", "b", "c"), sweep=np.full(3 * rows, -1), version=2,
    )
    cal = quiet(meas, nominal)
    held = np.random.default_rng(5).uniform(nominal.lower, nominal.upper, (50, 6))
    for t, c in enumerate(campaigns):
        root = pinocchio_points(truth, held, c.point_in_last)
        dev = c.device_in_root
        assert np.abs(cal.predict_device(held, t) - (root - dev[:3, 3]) @ dev[:3, :3]).max() < EXACT


# --------------------------------------------------------------------------- parked joints


def test_a_parked_first_joint_is_held_nominal(tmp_path):
    """The Motoman's torso axis E parked at 3.1e-5 rad (as in the Leica campaign): held at its reading,
    its axis the nominal one (registered), the truth recovered wherever E stands at that reading."""
    nominal = load_robot_from_dh(DATA / "dh" / "motoman_right_classic.csv", out_urdf=tmp_path / "motoman.urdf")
    assert nominal.joint_names[0] == "E"
    truth, _ = perturb_robot(nominal, seed=1)
    lock = (3.1e-5,) + (0.0,) * 6
    campaign = simulate(truth, poses_plan(7, base="none", parked=(0,), lock=lock, poses=60), seed=2)
    meas = campaign.measurements
    assert np.ptp(meas.q[:, 0]) == 0 and meas.q[0, 0] == 3.1e-5
    cal = quiet(meas, nominal)
    assert [(p.name, p.reading) for p in cal.parked] == [("E", 3.1e-5)]
    start = start_from_poses(meas, nominal)
    np.testing.assert_array_equal(cal.refinement.model.directions[0], start.axes[0].direction)
    np.testing.assert_array_equal(cal.refinement.model.anchors[0], start.axes[0].point)
    assert not cal.refinement.unidentified
    held = np.random.default_rng(4).uniform(nominal.lower, nominal.upper, (100, 7))
    held[:, 0] = 3.1e-5
    assert device_errors(cal, truth, campaign, held).max() < EXACT
    # said in the outputs: the fixed parameters, dh.csv's row kind, report.json
    tilt = {f.name: f for f in cal.refinement.fit.fixed}["E: axis tilt u"]
    assert tilt.kind == "convention" and "held at reading 3.1e-05 rad" in tilt.reason
    rows = {line.split(",")[0]: line.split(",")[1] for line in dh_csv(cal).splitlines()[1:]}
    assert rows["E"] == "dh held" and rows["S"] in ("dh", "hayati")
    report = report_dict(cal)
    assert report["parked_joints"][0]["joint"] == "E" and report["parked_joints"][0]["reading_rad"] == 3.1e-5
    # the predicted accuracy is that of the robot at E's reading (the default workspace holds E there)
    prediction = cal.refinement.predicted_position_error()
    assert np.isfinite(prediction.rms)
    assert prediction.rms == pytest.approx(cal.refinement.predicted_position_error(
        np.column_stack([np.full(1000, 3.1e-5), np.random.default_rng(0).uniform(
            nominal.lower, nominal.upper, (1000, 7))[:, 1:]])).rms, rel=0.2)


def test_a_parked_joint_in_the_middle_of_the_chain(tmp_path):
    """KR5 joint 3 parked at 0.4 rad in a campaign of poses: held, the rest identified."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=6)
    lock = (0.0, 0.0, 0.4, 0.0, 0.0, 0.0)
    campaign = simulate(truth, poses_plan(6, base="none", parked=(2,), lock=lock, targets=3), seed=3)
    cal = quiet(campaign.measurements, nominal)
    assert [p.joint for p in cal.parked] == [2] and not cal.refinement.unidentified
    held = np.random.default_rng(7).uniform(nominal.lower, nominal.upper, (100, 6))
    held[:, 2] = 0.4
    for t in range(3):
        assert device_errors(cal, truth, campaign, held, t).max() < EXACT
    free = dict(zip(cal.refinement.fit.parameter_names, cal.refinement.fit.free))
    assert not any(free[f"joint_a3: {p}"] for p in ("axis tilt u", "axis tilt v", "axis shift u", "axis shift v"))
    assert free["joint_a4: axis tilt u"] and free["joint_a2: axis shift v"]


def test_a_joint_that_moves_within_the_lock_tolerance_only_is_parked():
    """Encoder jitter of a parked joint (±5e-5 rad, under the 2e-4 rad lock tolerance): still parked; with a
    tolerance below the jitter it is a moving joint whose axis the poses hardly determine."""
    nominal = robot("kr5")
    campaign = simulate(nominal, poses_plan(6, base="none", noise=1e-5), seed=3)
    meas = campaign.measurements
    q = np.array(meas.q)
    q[:, 0] = 0.2 + np.random.default_rng(0).uniform(-5e-5, 5e-5, len(q))
    jitter = dataclasses.replace(meas, q=q)
    cal = quiet(jitter, nominal)
    assert [p.joint for p in cal.parked] == [0] and abs(cal.parked[0].reading - 0.2) < 5e-5
    tight = quiet(jitter, nominal, lock_tolerance=1e-5)
    assert tight.parked == ()


def test_what_the_poses_do_not_determine_is_named():
    """Joint 6 parked at 0.3 rad but on one configuration (not parked: it moved): three coordinates for its
    axis's four parameters; the rank test names what they leave undetermined, in a warning, and the rest is
    still exact where joint 6 stands at 0.3 rad."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=2)
    lock = (0.0,) * 5 + (0.3,)
    campaign = simulate(truth, poses_plan(6, base="none", parked=(5,), lock=lock), seed=3)
    meas = campaign.measurements
    q, points = np.array(meas.q), np.array(meas.points)
    q[0, 5] = 1.2
    dev = campaign.device_in_root
    points[0] = (truth.chain().points(q[:1], campaign.point_in_last)[0] - dev[:3, 3]) @ dev[:3, :3]
    moved_once = dataclasses.replace(meas, q=q, points=points)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = calibrate(moved_once, nominal)
    assert cal.parked == ()
    names = {f.name for f in cal.refinement.unidentified}
    assert names and all(n.startswith("joint_a6: axis") for n in names)
    assert any("joint_a6: axis" in str(w.message) and "not determined" in str(w.message) for w in caught)
    held = np.random.default_rng(1).uniform(nominal.lower, nominal.upper, (50, 6))
    held[:, 5] = 0.3
    assert device_errors(cal, truth, campaign, held).max() < EXACT
