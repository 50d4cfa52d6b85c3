"""A result folder read back (``pincal.exports.result_dir``): its predictions against Pinocchio's
forward kinematics of the written URDF and against the calibration that wrote it; bad folders."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from helpers import pinocchio_points, robot, urdf_measured_points
from pincal import calibrate, write_outputs
from pincal.exports.result_dir import ResultDirectoryError, load_nominal, load_result
from pincal.measurements import Coupling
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


def _copy_with_report(folder, tmp_path, **changes):
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    report = json.loads((copy / "report.json").read_text())
    report.update(changes)
    (copy / "report.json").write_text(json.dumps(report))
    return copy


def _same_chain(a, b):
    np.testing.assert_allclose(a.chain().placements, b.chain().placements, atol=0)
    assert a.joint_names == b.joint_names and a.tip_frame == b.tip_frame


def test_the_nominal_robot_is_the_urdf_the_report_names(results):
    cal, folder = results["ur5"]
    nominal = load_nominal(load_result(folder))
    assert nominal.urdf_path == cal.robot.urdf_path
    _same_chain(nominal, robot("ur5"))


def test_the_folders_nominal_urdf_comes_first(results, tmp_path):
    copy = _copy_with_report(results["kr5"][1], tmp_path, urdf="/nowhere/kr5.urdf")
    shutil.copyfile(robot("kr5").urdf_path, copy / "nominal.urdf")
    nominal = load_nominal(load_result(copy))
    assert nominal.urdf_path == copy / "nominal.urdf"
    _same_chain(nominal, robot("kr5"))


def test_a_moved_urdf_of_pincals_robot_is_found_by_name(results, tmp_path):
    copy = _copy_with_report(results["kr5"][1], tmp_path, urdf="/another/machine/urdf/kr5_arc.urdf")
    _same_chain(load_nominal(load_result(copy)), robot("kr5"))


@pytest.mark.parametrize("changes, source, match", [
    ({"urdf": "/another/machine/my_kr5.urdf"}, None, "my_kr5.urdf, is not there and the folder holds no nominal"),
    ({"urdf": None}, None, "no 'urdf'"),
    ({}, "ur5", "not the nominal robot of .*: tip link .link_6. is not in the model"),
    ({}, "panda", "not the nominal robot of .*: tip link .link_6. is not in the model"),
])
def test_a_nominal_robot_that_cannot_be_found_or_is_not_the_chain_is_refused(results, tmp_path, changes, source,
                                                                             match):
    copy = _copy_with_report(results["kr5"][1], tmp_path, **changes)
    with pytest.raises(ResultDirectoryError, match=match):
        load_nominal(load_result(copy), source)


def test_the_couplings_are_read_from_the_report(results, tmp_path):
    result = load_result(_copy_with_report(results["kr5"][1], tmp_path, couplings=["joint_a3 += 1.0 * joint_a2"]))
    assert result.couplings == (Coupling(2, 1.0, 1),)
    assert load_result(results["kr5"][1]).couplings == ()
    bad = load_result(_copy_with_report(results["kr5"][1], tmp_path / "b", couplings=["joint_a9 += 1 * joint_a2"]))
    with pytest.raises(ResultDirectoryError, match="'couplings': coupling .* joint 'joint_a9' is not in the chain"):
        _ = bad.couplings


def _joint_a6_axis_y(text):
    head, tail = text.split('<joint name="joint_a6"', 1)
    return head + '<joint name="joint_a6"' + tail.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1 0"/>', 1)


@pytest.mark.parametrize("edit, match", [
    (_joint_a6_axis_y, "joint 'joint_a6' turns about \\[0.0, 1.0, 0.0\\]"),
    (lambda t: t.replace('lower="-2.2689280275926285"', 'lower="-2.0"'), "joint 'joint_a5' has limits \\[-2, "),
])
def test_a_nominal_urdf_whose_chain_is_not_the_calibrated_one_is_refused(results, tmp_path, edit, match):
    copy = _copy_with_report(results["kr5"][1], tmp_path)
    text = robot("kr5").urdf_path.read_text()
    assert edit(text) != text
    (copy / "nominal.urdf").write_text(edit(text))
    with pytest.raises(ResultDirectoryError, match=match):
        load_nominal(load_result(copy))


def test_what_validation_needs_is_read_back(results):
    from pincal.exports.result_keys import check_readings
    from pincal.validation import register_nominal

    for cal, folder in results.values():
        result = load_result(folder)
        registered = register_nominal(cal)
        nominal = result.nominal
        np.testing.assert_array_equal(nominal.chain.placements, cal.robot.chain().placements)
        np.testing.assert_array_equal(nominal.chain.axes, cal.robot.chain().axes)
        np.testing.assert_array_equal(nominal.base_in_device, registered.base_in_device)
        np.testing.assert_array_equal(nominal.points_in_last, registered.points_in_last)
        assert (nominal.rows, nominal.rms) == (registered.rows, registered.rms)
        q = np.random.default_rng(2).uniform(cal.robot.lower, cal.robot.upper, (10, cal.robot.n_joints))
        root = pinocchio_points(cal.robot, q, registered.points_in_last[0])  # the nominal URDF, by Pinocchio
        pose = registered.base_in_device
        np.testing.assert_allclose(nominal.predict_device(q, 0), root @ pose[:3, :3].T + pose[:3, 3], atol=1e-12)
        assert result.base_frame == cal.measurements.base_frame and result.couplings == ()
        readings = check_readings(cal.robot.lower, cal.robot.upper)
        assert readings.shape == (3, cal.robot.n_joints)
        assert ((readings >= cal.robot.lower) & (readings <= cal.robot.upper)).all()


def test_a_folder_edited_since_it_was_written_is_refused(results, tmp_path):
    """The URDF and the report no longer predict what the calibration did: a joint origin edited,
    or the device pose moved by 0.1 mm (still a rigid placement)."""
    def moved(d):
        report = json.loads((d / "report.json").read_text())
        report["device_pose_of_base"][0][3] += 1e-4
        (d / "report.json").write_text(json.dumps(report))

    def edited(d):
        urdf = d / "calibrated.urdf"
        text = urdf.read_text()
        at = text.index('xyz="', text.index('<joint name="joint_a2"')) + len('xyz="')
        urdf.write_text(text[:at] + "0.0002 " + text[at:].split(" ", 1)[1])

    for edit in (moved, edited):
        copy = _broken(results["kr5"][1], tmp_path / edit.__name__, edit)
        with pytest.raises(ResultDirectoryError, match="calibrated.urdf and report.json disagree.* mm from where"):
            load_result(copy)


def test_a_report_written_before_validation_still_loads(results, tmp_path):
    def older(d):
        report = json.loads((d / "report.json").read_text())
        for key in ("nominal_registration", "prediction_check", "base_frame"):
            del report[key]
        (d / "report.json").write_text(json.dumps(report))

    result = load_result(_broken(results["kr5"][1], tmp_path, older))
    assert result.nominal is None and result.base_frame is None
    assert "no 'nominal_registration'" in result.nominal_note
