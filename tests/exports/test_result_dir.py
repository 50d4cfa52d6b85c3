"""A result folder read back (``pincal.exports.result_dir``): its predictions against Pinocchio's
forward kinematics of the written URDF and against the calibration that wrote it; bad folders."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from helpers import robot, urdf_measured_points
from pincal import calibrate, write_outputs
from pincal.exports.result_dir import ResultDirectoryError, load_result
from pincal.simulation import CampaignPlan, perturb_robot, simulate


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = {}
    for name, plan in (("kr5", CampaignPlan()), ("ur5", CampaignPlan(targets=3, base="none", poses=10))):
        nominal = robot(name)
        truth, _ = perturb_robot(nominal, seed=1)
        cal = calibrate(simulate(truth, plan, seed=2).measurements, nominal)
        folder = tmp_path_factory.mktemp(name) / "result"
        folder.mkdir()
        write_outputs(cal, folder)
        out[name] = (cal, folder)
    return out


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_a_result_predicts_what_its_urdf_and_its_calibration_predict(results, name):
    cal, folder = results[name]
    result = load_result(folder)
    assert result.joint_names == cal.robot.joint_names
    q = np.random.default_rng(5).uniform(cal.robot.lower, cal.robot.upper, (30, cal.robot.n_joints))
    for t, target in enumerate(result.target_names):
        frame = "measured_point" if not target else f"measured_point_{target}"
        root = urdf_measured_points(folder / "calibrated.urdf", result.joint_names, q, frame=frame)
        pose = result.base_in_device
        np.testing.assert_allclose(result.predict_device(q, t), root @ pose[:3, :3].T + pose[:3, 3], atol=1e-12)
        np.testing.assert_allclose(result.predict_device(q, t), cal.predict_device(q, t), atol=1e-12)


def _broken(folder, tmp_path, edit):
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    edit(copy)
    return copy


@pytest.mark.parametrize("edit, match", [
    (lambda d: (d / "report.json").unlink(), "report.json: missing"),
    (lambda d: (d / "calibrated.urdf").unlink(), "calibrated.urdf: missing"),
    (lambda d: (d / "report.json").write_text("{not json"), r"not JSON \(line 1"),
    (lambda d: (d / "report.json").write_text('{"format": "something else"}'), "not a pincal report"),
    (lambda d: (d / "report.json").write_text(json.dumps(
        {**json.loads((d / "report.json").read_text()), "device_pose_of_base": [[2, 0, 0, 0], [0, 1, 0, 0],
                                                                                [0, 0, 1, 0], [0, 0, 0, 1]]})),
     "not a rigid placement"),
    (lambda d: (d / "calibrated.urdf").write_text(
        (d / "calibrated.urdf").read_text().replace('"measured_point"', '"elsewhere"')), "no frame 'measured_point'"),
])
def test_a_folder_that_is_not_a_readable_result_is_named(results, tmp_path, edit, match):
    copy = _broken(results["kr5"][1], tmp_path, edit)
    with pytest.raises(ResultDirectoryError, match=match):
        load_result(copy)


def test_a_missing_folder_is_named(tmp_path):
    with pytest.raises(ResultDirectoryError, match="not a folder"):
        load_result(tmp_path / "nowhere")
