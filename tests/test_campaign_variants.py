"""Campaign variants (spec v2) round trip: simulate -> file -> read -> calibrate -> the truth.

Oracle: the perturbed truth robot's forward kinematics (``truth_points``, or
the truth's points mapped into the device frame) at 300 held-out random
configurations, and the refinement's own linearised prediction of its error.
What ``simulate`` writes for each variant is tested in tests/simulation/test_simulate.py.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings

import numpy as np
import pytest

from helpers import _robot, _truth
from pincal.errors import MeasurementFileError, PincalWarning
from pincal.measurements import read_measurements, write_measurements
from pincal.pipeline import calibrate
from pincal.reports.report import report_dict
from pincal.simulation import CampaignPlan, simulate, truth_points

NOISE = 1e-4  # ±0.1 mm uniform
HELD_OUT = 300
SEEDS = range(5)


def _held_out(robot):
    return np.random.default_rng(12345).uniform(robot.lower, robot.upper, (HELD_OUT, robot.n_joints))


def _round_trip(campaign, robot, tmp_path=None, **write):
    """The campaign's measurements as the file gives them back (or as they are, without a path)."""
    meas = campaign.measurements
    if tmp_path is None:
        return meas
    path = tmp_path / "meas.csv"
    write_measurements(meas, path, **write)
    return read_measurements(path, robot)


@functools.cache
def _run(name, plan, seed, noise=NOISE):
    """(calibration, campaign, truth) of one simulated campaign, calibrated with the stated noise."""
    nominal, truth = _robot(name), _truth(name, seed)
    campaign = simulate(truth, dataclasses.replace(plan, noise=noise), seed=1000 + seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        cal = calibrate(campaign.measurements, nominal, noise=noise if noise > 0 else None)
    return cal, campaign, truth


def _errors(cal, campaign, truth, target=0):
    """(HELD_OUT,) position error [m] of one target, in the base frame (device frame for base device/none)."""
    q = _held_out(cal.robot)
    point = campaign.points_in_last[target]
    if campaign.plan.base == "plane":
        return np.linalg.norm(cal.predict(q, target) - truth_points(truth, point, cal, q), axis=1)
    root = truth.chain().points(q, point)
    dev = campaign.device_in_root
    device = (root - dev[:3, 3]) @ dev[:3, :3]
    return np.linalg.norm(cal.predict_device(q, target) - device, axis=1)


def _rms(e):
    return float(np.sqrt(np.mean(e**2)))


def _stats(name, plan, seeds=SEEDS):
    """RMS over seeds of the measured RMS error, of the predicted one, and the RMS of their ratio."""
    measured, predicted = [], []
    q = _held_out(_robot(name))
    for s in seeds:
        cal, campaign, truth = _run(name, plan, s)
        measured.append(_rms(_errors(cal, campaign, truth)))
        predicted.append(cal.refinement.predicted_position_error(q).rms)
    m, p = np.array(measured), np.array(predicted)
    return float(np.sqrt(np.mean(m**2))), float(np.sqrt(np.mean(p**2))), float(np.sqrt(np.mean((m / p) ** 2)))


FULL = CampaignPlan(points=36)


def test_points_only_all_joints_noise_free_kr5():
    plan = dataclasses.replace(FULL, points_only=tuple(range(6)))
    for s in (1, 2):
        cal, campaign, truth = _run("kr5", plan, s, noise=0.0)
        assert _errors(cal, campaign, truth).max() < 1e-9


def test_points_only_all_joints_noise_free_panda():
    plan = dataclasses.replace(FULL, points_only=tuple(range(7)))
    cal, campaign, truth = _run("panda", plan, 1, noise=0.0)
    assert _errors(cal, campaign, truth).max() < 1e-9


def test_points_only_all_joints_accuracy_kr5():
    n = 6
    full, _, _ = _stats("kr5", FULL)
    po, pred, ratio = _stats("kr5", dataclasses.replace(FULL, points_only=tuple(range(n))))
    assert po <= 1.2 * full
    assert 0.7 < ratio < 1.3


def test_points_only_accuracy_against_full_arcs_and_its_prediction(tmp_path):
    # Joints 3..6 points-only (joints 1 and 2 keep their readings: their senses fix the rest).
    plan = dataclasses.replace(FULL, points_only=(2, 3, 4, 5))
    cal, campaign, truth = _run("kr5", plan, 0, noise=0.0)
    assert _errors(cal, campaign, truth).max() < 1e-9
    full, full_pred, _ = _stats("kr5", FULL)
    po, po_pred, ratio = _stats("kr5", plan)
    assert po_pred > full_pred  # the readings carried information
    assert po / full <= 1.2 * po_pred / full_pred
    assert 0.7 < ratio < 1.3


def _kabsch_angle(a, b):
    """Angle [deg] of the rotation best mapping the point set ``a`` (T, 3) onto ``b``."""
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, 1.0, d]) @ vt
    skew = rot - rot.T
    sine = 0.5 * np.linalg.norm([skew[2, 1], skew[0, 2], skew[1, 0]])
    return float(np.rad2deg(np.arctan2(sine, 0.5 * (np.trace(rot) - 1))))


def _orientation_errors(cal, campaign, truth):
    """(HELD_OUT,) angle [deg] between identified and true last-link frames (three targets, Kabsch)."""
    q = _held_out(cal.robot)
    ident = np.stack([cal.predict(q, t) for t in range(3)], axis=1)
    true = np.stack([truth_points(truth, campaign.points_in_last[t], cal, q) for t in range(3)], axis=1)
    return np.array([_kabsch_angle(i, t) for i, t in zip(ident, true)])


def test_three_targets_each_as_good_as_one_and_the_orientation_identified():
    plan = dataclasses.replace(FULL, targets=3)
    cal, campaign, truth = _run("kr5", plan, 0, noise=0.0)
    for t in range(3):
        assert _errors(cal, campaign, truth, t).max() < 1e-9
    assert _orientation_errors(cal, campaign, truth).max() < 1e-7
    single = []
    per_target = np.zeros((len(SEEDS), 3))
    angles = []
    for k, s in enumerate(SEEDS):
        single.append(_rms(_errors(*_run("kr5", FULL, s))))
        cal, campaign, truth = _run("kr5", plan, s)
        per_target[k] = [_rms(_errors(cal, campaign, truth, t)) for t in range(3)]
        angles.append(_orientation_errors(cal, campaign, truth))
    single_rms = np.sqrt(np.mean(np.square(single)))
    for t in range(3):
        assert np.sqrt(np.mean(per_target[:, t] ** 2)) <= 1.05 * single_rms
    # last link orientation: RMS over poses and seeds [deg] (about 0.017°: the targets'
    # errors are correlated, far below 0.05 mm over the triangle's 35 mm radius, 0.08°)
    assert np.sqrt(np.mean(np.square(angles))) < 0.05


@pytest.mark.parametrize("base", ["device", "none"])
def test_base_device_and_none(base):
    plan = dataclasses.replace(FULL, base=base)
    cal, campaign, truth = _run("kr5", plan, 0, noise=0.0)
    e = _errors(cal, campaign, truth)  # device frame
    assert e.max() < 1e-9
    # relative: distances between the points at pairs of configurations
    q = _held_out(cal.robot)
    pred, true = cal.predict(q), truth.chain().points(q, campaign.point_in_last)
    d_pred = np.linalg.norm(pred[1:] - pred[:-1], axis=1)
    d_true = np.linalg.norm(true[1:] - true[:-1], axis=1)
    assert np.abs(d_pred - d_true).max() < 1e-9
    report = report_dict(cal)
    fixed = [f["name"] for f in report["refinement"]["fixed_parameters"]]
    if base == "device":
        assert "device frame" in report["conventions"]["base_frame"]
        assert "base frame: the device frame" in fixed
        # the device frame is the root: the calibrated points are the truth's root-frame points
        assert np.abs(pred - true).max() < 1e-9
    else:
        assert "nominal" in report["conventions"]["base_frame"]
        assert {"base plane: tilt u", "base plane: tilt v", "base plane: offset", "base frame: heading"} <= set(fixed)
    # ±0.1 mm: both run and stay near their own prediction
    measured, _, ratio = _stats("kr5", plan, seeds=range(3))
    assert measured < 2e-4 and 0.6 < ratio < 1.4


@pytest.mark.parametrize("joint", [1, 3])
def test_joint_without_sweep_from_poses(joint):
    plan = dataclasses.replace(FULL, no_sweep=(joint,), poses=30)
    cal, campaign, truth = _run("kr5", plan, 0, noise=0.0)
    assert _errors(cal, campaign, truth).max() < 1e-9
    assert cal.robot.joint_names[joint] not in {cal.robot.joint_names[s.joint] for s in cal.sweeps}
    full, full_pred, _ = _stats("kr5", FULL)
    measured, predicted, ratio = _stats("kr5", plan)
    assert predicted < full_pred  # 30 poses are worth more than one sweep of 36 points (KR5: 0.82x)
    assert measured <= full
    assert 0.7 < ratio < 1.3


STREAM_POINTS = 360  # 3.6 s across the arc: the moving samples outnumber the two dwells'


def test_stream_as_good_as_evenly_spaced_points():
    stream = CampaignPlan(points=STREAM_POINTS, stream=True)
    even = CampaignPlan(points=STREAM_POINTS)
    seeds = range(5)
    for s in seeds:
        cal, campaign, _ = _run("kr5", stream, s)
        assert len(cal.rejected_lines) <= 2  # none of the dwells' 400 rows
        assert len(cal.thinned) == 6
        assert all(after < before for before, after in cal.thinned.values())
    m_stream, p_stream, _ = _stats("kr5", stream, seeds)
    m_even, p_even, _ = _stats("kr5", even, seeds)
    assert m_stream <= 1.1 * m_even
    # thinned, the stream carries what evenly spaced points do: the dwells count once
    assert 0.9 < p_stream / p_even < 1.1


def test_stream_of_36_points_no_outliers():
    cal, _, _ = _run("kr5", CampaignPlan(points=36, stream=True), 0)
    assert len(cal.rejected_lines) <= 2
    m_stream, _, _ = _stats("kr5", CampaignPlan(points=36, stream=True), range(2))
    m_even, _, _ = _stats("kr5", FULL, range(2))
    assert m_stream <= 1.1 * m_even


def test_millimetres_and_degrees_identify_as_si(tmp_path):
    robot = _robot("ur5")
    campaign = simulate(_truth("ur5", 0), CampaignPlan(noise=NOISE, poses=10, targets=3), seed=7)
    (tmp_path / "si").mkdir()
    (tmp_path / "mm").mkdir()
    si = _round_trip(campaign, robot, tmp_path / "si")
    mm = _round_trip(campaign, robot, tmp_path / "mm", units=("mm", "deg"))
    assert "# units: length=mm angle=deg" in (tmp_path / "mm" / "meas.csv").read_text()
    assert mm.units == ("mm", "deg")
    cal_si, cal_mm = calibrate(si, robot, noise=NOISE), calibrate(mm, robot, noise=NOISE)
    q = _held_out(robot)
    for t in range(3):
        assert np.abs(cal_si.predict(q, t) - cal_mm.predict(q, t)).max() < 1e-12
    for field in ("b", "a", "theta", "alpha"):
        assert np.abs(getattr(cal_si.identified.params, field) - getattr(cal_mm.identified.params, field)).max() < 1e-12


def test_coupled_readings_identify_as_the_uncoupled_twin(tmp_path):
    robot = _robot("kr5")
    truth = _truth("kr5", 2)
    plan = CampaignPlan(noise=NOISE, poses=10, lock=(0.0, -0.5, 0.8, 0.0, 0.4, 0.0))
    coupled = simulate(truth, dataclasses.replace(plan, coupling=((2, 1.0, 1),)), seed=9)
    plain = simulate(truth, plan, seed=9)
    assert np.array_equal(coupled.measurements.points, plain.measurements.points)  # the same draws
    (tmp_path / "c").mkdir()
    (tmp_path / "p").mkdir()
    meas_c = _round_trip(coupled, robot, tmp_path / "c")
    meas_p = _round_trip(plain, robot, tmp_path / "p")
    assert meas_c.couplings and not meas_p.couplings
    cal_c, cal_p = calibrate(meas_c, robot, noise=NOISE), calibrate(meas_p, robot, noise=NOISE)
    e_c, e_p = _rms(_errors(cal_c, coupled, truth)), _rms(_errors(cal_p, plain, truth))
    assert e_c == pytest.approx(e_p, rel=1e-6) and e_p < 2e-4
    # the encoder offsets are the controller's: joint 3's carries -1 x joint 2's model offset
    d = cal_c.encoder_offsets
    assert cal_c.reading_offsets[2] == pytest.approx(d[2] - d[1], abs=1e-12)
    # without the directive the reader refuses and names the likely coupling
    text = (tmp_path / "c" / "meas.csv").read_text().splitlines()
    stripped = tmp_path / "stripped.csv"
    stripped.write_text("\n".join(v for v in text if not v.startswith("# coupling:")) + "\n")
    with pytest.raises(MeasurementFileError, match=r"# coupling: joint_a3 \+= 1 \* joint_a2"):
        read_measurements(stripped, robot)
