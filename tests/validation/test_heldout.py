"""A result on held-out rows (``pincal.validation.heldout``): targets matched by name, coupled
readings, what is left out, against Pinocchio on the written URDF."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers import robot, urdf_measured_points
from pincal.errors import MeasurementFileError
from pincal.exports.result_dir import load_result
from pincal.measurements import Coupling, read_measurements, write_measurements
from pincal.pipeline import calibrate, write_outputs
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.validation import validate_result

COUPLING = Coupling(2, 1.0, 1)  # joint_a3 += 1 * joint_a2


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """A KR5 result (three targets, coupled readings, base plane), and a held-out campaign of the
    same truth and device (other locks, poses, points-only joint 4, coupled readings)."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=3)
    training = simulate(truth, CampaignPlan(noise=1e-5, points=18, targets=3, coupling=((2, 1.0, 1),)), seed=4)
    folder = tmp_path_factory.mktemp("heldout") / "result"
    folder.mkdir()
    write_outputs(calibrate(training.measurements, nominal), folder)
    plan = CampaignPlan(noise=1e-5, points=10, targets=3, poses=15, points_only=(3,), coupling=((2, 1.0, 1),),
                        lock=(0.3, -0.4, 0.5, 0.6, -0.7, 0.8))
    held = simulate(truth, plan, seed=9, device_in_root=training.device_in_root)
    return load_result(folder), held, folder


def _file(meas, path):
    write_measurements(meas, path)
    return read_measurements(path, robot("kr5"))


def test_targets_are_matched_by_name_and_predicted_by_their_frames(case, tmp_path):
    result, held, folder = case
    meas = held.measurements
    # The held-out file measured smr2 and smr3 only: its target 0 is the result's target 1.
    renamed = _file(meas.subset(meas.target != 0), tmp_path / "held.csv")
    assert renamed.targets == ("smr2", "smr3")
    meas = renamed
    v = validate_result(result, renamed)
    rows = v.rows
    pose = result.base_in_device
    names = result.joint_names
    assert list(v.calibrated.per_target) == ["smr2", "smr3"]
    for name in ("smr2", "smr3"):
        mine = np.array(meas.targets)[meas.target[rows]] == name
        root = urdf_measured_points(folder / "calibrated.urdf", names, meas.q[rows][mine], f"measured_point_{name}")
        errors = np.linalg.norm(meas.points[rows][mine] - (root @ pose[:3, :3].T + pose[:3, 3]), axis=1)
        assert v.calibrated.per_target[name].rms == pytest.approx(np.sqrt(np.mean(errors**2)), abs=1e-12)
        assert v.calibrated.per_target[name].n == int(mine.sum())
    assert v.nominal.overall.rms > 10 * v.calibrated.overall.rms
    # Joint 4's sweep holds points only: left out and counted; base rows against the plane.
    points_only = int((meas.kind == 3).sum())
    assert v.left_out == (f"{points_only} points-only sweep rows (the swept joint's reading is unknown: no model "
                          "predicts the point)",)
    assert len(rows) == int((meas.kind != -1).sum()) - points_only
    assert v.base_plane.n == len(meas.base_rows()) and v.base_plane.max < 1e-4


def test_coupled_readings_are_the_results_model_angles(case, tmp_path):
    """The file holds controller readings with the result's coupling: its model angles are
    predicted, not its readings."""
    result, held, _ = case
    meas = held.measurements
    v = validate_result(result, _file(meas, tmp_path / "held.csv"))
    q = meas.q[v.rows]  # model angles (simulate applies the coupling)
    assert not np.allclose(meas.readings(q), q)
    errors = np.linalg.norm(meas.points[v.rows] - result.predict_device(q, meas.target[v.rows]), axis=1)
    np.testing.assert_allclose(v.calibrated.errors, errors, atol=1e-12)
    uncoupled = dataclasses.replace(meas, couplings=())
    with pytest.raises(MeasurementFileError, match=r"its couplings \(none\) are not those"):
        validate_result(result, uncoupled)


def test_base_rows_without_a_base_plane_are_left_out(tmp_path):
    nominal = robot("ur5")
    truth, _ = perturb_robot(nominal, seed=1)
    training = simulate(truth, CampaignPlan(noise=1e-5, points=12, base="none"), seed=2)
    write_outputs(calibrate(training.measurements, nominal), tmp_path)
    held = simulate(truth, CampaignPlan(noise=1e-5, points=8, base_points=5), seed=3,
                    device_in_root=training.device_in_root).measurements
    v = validate_result(load_result(tmp_path), held)
    assert v.base_plane is None
    assert v.left_out == ("5 base rows: the result has no identified base plane (calibrated without base "
                          "information)",)
