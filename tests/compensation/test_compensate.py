"""Compensation (``pincal.compensation.compensate``): the nominal robot as its own calibration changes
no target in any format; compensated targets executed on the hidden truth through the nominal
controller's inverse kinematics land within the calibration's held-out error; couplings; refusals
by file, line and name; seeds, branches and TCP frames."""

from __future__ import annotations

import inspect
import json

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot, urdf_measured_points
from helpers.compensation import (
    DEVICE_POSE_OF_BASE,
    calibrated_result,
    frame_poses,
    krl_program,
    nominal_result,
    path_configurations,
    urscript_program,
)
from pincal.compensation import (
    LIMIT_MARGIN,
    Arm,
    LinearJointMap,
    TargetFileError,
    TargetRefusedError,
    compensate,
    program_texts,
    solve_ik,
)
from pincal.compensation.kuka import status_turn
from pincal.compensation.model import tool_placements
from pincal.exports.result_dir import ResultDirectoryError, load_result
from pincal.planning import plan_campaign
from pincal.simulation import CampaignPlan

KR5 = robot("kr5").joint_names


def _csv(path, rows, header, units="# units: length=mm angle=deg"):
    path.write_text("\n".join([units, ",".join(header), *(",".join(map(str, r)) for r in rows)]) + "\n")
    return path


def _pose_rows(poses, q=None, in_mm=True):
    rows = []
    for k, p in enumerate(poses):
        quat = pin.Quaternion(p[:3, :3])
        rows.append([f"t{k}", *(p[:3, 3] * (1e3 if in_mm else 1)), quat.w, quat.x, quat.y, quat.z,
                     *(() if q is None else np.rad2deg(q[k]))])
    return rows


def _round_trip_files(tmp_path, name):
    """{label: (target file, tcp, frame)} of every format, written from the nominal model."""
    q = path_configurations(name, 6, seed=31)
    files = {}
    pose_header = ["name", "x", "y", "z", "qw", "qx", "qy", "qz"]
    joints = list(robot(name).joint_names)
    root = frame_poses(robot(name), robot(name).tip_frame, q)
    files["csv poses, seeds"] = (_csv(tmp_path / "a.csv", _pose_rows(root, q), pose_header + joints), None, "root")
    files["csv positions"] = (_csv(tmp_path / "b.csv", [r[:4] for r in _pose_rows(root)], ["name", "x", "y", "z"]),
                              None, "root")
    files["csv joints"] = (_csv(tmp_path / "c.csv", [[f"j{k}", *np.rad2deg(qi)] for k, qi in enumerate(q)],
                                ["name", *robot(name).joint_names]), None, "root")
    device = np.array([DEVICE_POSE_OF_BASE @ m for m in root])
    files["csv device frame"] = (_csv(tmp_path / "d.csv", _pose_rows(device, q), pose_header + joints), None, "device")
    if name == "ur5":
        (tmp_path / "e.script").write_text(urscript_program("ur5", path_configurations("ur5", 8, seed=32)))
        files["urscript"] = (tmp_path / "e.script", None, "root")
    else:
        src, dat = krl_program(path_configurations("kr5", 5, seed=33))
        (tmp_path / "f.src").write_text(src)
        (tmp_path / "f.dat").write_text(dat)
        files["krl"] = (tmp_path / "f.src", None, "root")
    return files


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_the_nominal_robot_as_its_own_calibration_changes_no_target(tmp_path, nominal_folders, name):
    for label, (path, tcp, frame) in _round_trip_files(tmp_path, name).items():
        table = compensate(nominal_folders[name], path, tcp=tcp, frame=frame)
        assert set(table.status) == {"unchanged"}, label
        assert table.correction_m.max() < 1e-9 and table.correction_rad.max() < 1e-9, label
        oriented = [t.kind != "position" for t in table.program.targets]
        assert (table.residual_m < 1e-9).all() and (table.residual_rad[oriented] < 1e-9).all(), label
        texts = program_texts(table, "PROVENANCE")
        for old, new in zip(table.program.texts, texts):
            if table.program.format == "csv":
                continue  # a new table: its numbers are the targets' (below)
            assert [line for line in new.splitlines() if "PROVENANCE" not in line] == old.splitlines(), label
        if table.program.format == "csv":
            for t, commanded in zip(table.program.targets, table.commanded):
                if t.pose is not None:
                    np.testing.assert_allclose(commanded[:3, 3], t.pose[:3, 3], atol=1e-9, err_msg=label)


def _truth_tcp(case, readings):
    """(N, 3) the truth's measured point at ``readings``, device frame."""
    return case.truth_points_in_device(readings)


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_compensated_targets_executed_on_the_truth_land_within_the_held_out_error(tmp_path, calibrated_cases, name):
    case = calibrated_cases[name]
    result = load_result(case.folder)
    rng = np.random.default_rng(41)
    held = rng.uniform(case.nominal.lower, case.nominal.upper, (1000, case.nominal.n_joints))
    held_out = np.sqrt(np.mean(np.sum((result.predict_device(held) - _truth_tcp(case, held)) ** 2, axis=1)))
    nominal = Arm(case.nominal, LinearJointMap.of_couplings((), case.nominal.n_joints))
    tcp = tool_placements(Arm(result.robot, nominal.joint_map), nominal, "measured_point")[1]
    seeds = path_configurations(name, 20, seed=42, step=40.0, clear=10.0)
    targets = np.array([result.base_in_device @ nominal.tcp_pose(q, tcp) for q in seeds])
    path = _csv(tmp_path / "t.csv", _pose_rows(targets, seeds),
                ["name", "x", "y", "z", "qw", "qx", "qy", "qz", *case.nominal.joint_names])
    table = compensate(case.folder, path, tcp="measured_point", frame="device")
    root = np.linalg.inv(result.base_in_device)
    executed = np.array([solve_ik(nominal, root @ c, tcp, s).readings for c, s in zip(table.commanded, seeds)])
    plain = np.array([solve_ik(nominal, root @ t, tcp, s).readings for t, s in zip(targets, seeds)])
    error = np.linalg.norm(_truth_tcp(case, executed) - targets[:, :3, 3], axis=1)
    before = np.linalg.norm(_truth_tcp(case, plain) - targets[:, :3, 3], axis=1)
    assert np.sqrt(np.mean(error ** 2)) <= 1.3 * held_out
    assert np.sqrt(np.mean(before ** 2)) > 1e-3 and held_out < 2e-5


def test_couplings_are_the_readings_the_controller_commands(tmp_path):
    """A result with J3 += 1 * J2: the readings written put the calibrated URDF's TCP, at the model
    angles the coupling gives, where the nominal model's is at the input's angles (Pinocchio's oracle)."""
    case = calibrated_result(tmp_path / "coupled", "kr5", seed=5,
                             plan=CampaignPlan(noise=1e-5, coupling=((2, 1.0, 1),)))
    assert load_result(case.folder).couplings
    q = path_configurations("kr5", 4, seed=51)
    readings = q.copy()
    readings[:, 2] = q[:, 2] - q[:, 1]  # what the controller shows at those model angles
    path = _csv(tmp_path / "j.csv", [[f"j{k}", *np.rad2deg(r)] for k, r in enumerate(readings)], ["name", *KR5])
    table = compensate(case.folder, path, tcp="measured_point")
    model = table.readings.copy()
    model[:, 2] += model[:, 1]
    got = urdf_measured_points(case.folder / "calibrated.urdf", KR5, model)
    point = load_result(case.folder).points_in_last[0]
    wanted = robot("kr5").chain().points(q, point)
    np.testing.assert_allclose(got, wanted, atol=1e-9)


def test_a_joint_errors_file_the_report_does_not_name_is_refused(tmp_path, nominal_folders):
    folder = nominal_result(tmp_path / "r", "kr5")
    (folder / "joint_errors.json").write_text("{}")
    path = _csv(tmp_path / "j.csv", [["a", 0, -90, 90, 0, 30, 0]], ["name", *KR5])
    with pytest.raises(ResultDirectoryError, match="joint_errors.json: report.json names no joint errors"):
        compensate(folder, path)


@pytest.mark.parametrize("row, match", [
    (["far", 3000, 0, 1000], "target far: out of reach of the nominal model"),
    (["below", 300, 0, -900], "out of reach of the nominal model"),
])
def test_a_target_that_cannot_be_compensated_is_refused_by_line_and_name_or_skipped(tmp_path, calibrated_cases,
                                                                                 row, match):
    folder = calibrated_cases["kr5"].folder
    good = frame_poses(robot("kr5"), "link_6", path_configurations("kr5", 1, seed=61))[0][:3, 3] * 1e3
    path = _csv(tmp_path / "t.csv", [["good", *good], row], ["name", "x", "y", "z"])
    with pytest.raises(TargetRefusedError, match=match) as caught:
        compensate(folder, path)
    assert caught.value.line == 4 and caught.value.name == row[0] and caught.value.path == str(path)
    table = compensate(folder, path, skip_unreachable=True)
    assert table.status[0] == "compensated" and table.status[1].startswith("skipped: ")
    assert any(note.startswith(f"skipped {row[0]} (t.csv:4)") for note in table.notes)
    np.testing.assert_allclose(table.commanded[1][:3, 3], np.array(row[1:]) * 1e-3)


@pytest.mark.parametrize("values, match", [
    ([0, -90, 157.5, 0, 30, 0], "joint_a3 at 157\\.\\d+ deg is within the margin"),
    ([0, -90, 90, 0, 0.5, 0], "0\\.\\d+ deg from a singular configuration \\(closer than 2 deg\\)"),
])
def test_joint_targets_near_a_limit_or_a_singularity_are_refused(tmp_path, calibrated_cases, values, match):
    path = _csv(tmp_path / "j.csv", [["a", *values]], ["name", *KR5])
    with pytest.raises(TargetRefusedError, match=match):
        compensate(calibrated_cases["kr5"].folder, path)


def test_the_limit_margin_is_plans():
    assert LIMIT_MARGIN == inspect.signature(plan_campaign).parameters["margin"].default


def test_a_target_without_seed_starts_from_the_nominal_zero_and_says_so(tmp_path, calibrated_cases):
    q = path_configurations("kr5", 1, seed=71)[0]
    position = frame_poses(robot("kr5"), "link_6", q)[0][:3, 3] * 1e3
    table = compensate(calibrated_cases["kr5"].folder, _csv(tmp_path / "p.csv", [["hole", *position]],
                                                            ["name", "x", "y", "z"]))
    assert table.status == ("compensated",)
    note = [n for n in table.notes if n.startswith("hole (p.csv:3): no seed; from the ")]
    assert len(note) == 1 and "the nominal solution is [" in note[0]
    shown = np.deg2rad([float(v) for v in note[0].split("[")[1].split("]")[0].split(",")])
    np.testing.assert_allclose(shown, table.nominal_readings[0], atol=1e-5)  # the branch it took, as readings


def test_a_measured_point_tcp_of_a_result_with_targets_is_the_rows(tmp_path):
    nominal = robot("ur5")
    folder = nominal_result(tmp_path / "r", "ur5")
    from pincal.exports.urdf import write_chain_urdf

    points = {"smr1": [0.05, 0.03, 0.08], "smr2": [0.0, -0.04, 0.09]}
    write_chain_urdf(nominal, nominal.chain(), folder / "calibrated.urdf", targets={k: np.array(v) for k, v in
                                                                                   points.items()})
    report = json.loads((folder / "report.json").read_text())
    report["targets_in_last_link_m"] = points
    (folder / "report.json").write_text(json.dumps(report))
    q = path_configurations("ur5", 2, seed=81)
    rows = []
    for name, qi in zip(points, q):
        rows.append([name, *(frame_poses(nominal, "wrist_3_link", qi)[0] @ np.r_[points[name], 1])[:3] * 1e3])
    path = _csv(tmp_path / "t.csv", rows, ["name", "x", "y", "z"])
    table = compensate(folder, path, tcp="measured_point")
    assert table.tcp[0] == "measured_point_smr1, measured_point_smr2" and set(table.status) == {"unchanged"}
    bad = _csv(tmp_path / "u.csv", [["hole", *rows[0][1:]]], ["name", "x", "y", "z"])
    with pytest.raises(TargetFileError, match="this row is 'hole': name it after one"):
        compensate(folder, bad, tcp="measured_point")


def test_a_script_that_sets_its_tcp_takes_no_tcp_option(tmp_path, nominal_folders):
    offset = np.eye(4)
    offset[2, 3] = 0.1
    path = tmp_path / "s.script"
    path.write_text(urscript_program("ur5", path_configurations("ur5", 8, seed=91), tcp_offset=offset))
    with pytest.raises(TargetFileError, match="sets its TCP \\(set_tcp\\) and --tcp tool0 names one too"):
        compensate(nominal_folders["ur5"], path, tcp="tool0")
    assert set(compensate(nominal_folders["ur5"], path).status) == {"unchanged"}


def test_a_ptp_point_takes_the_branch_its_s_and_t_name(tmp_path, calibrated_cases):
    """The point before is on one wrist branch, the PTP asks the other by S and T: the nominal solution
    (and the compensated one) is on the branch asked (the oracle: the flags of those readings)."""
    nominal = Arm(robot("kr5"), LinearJointMap.of_couplings((), 6))
    q = path_configurations("kr5", 2, seed=101)
    flipped = q[1] + np.deg2rad([0, 0, 0, 180, 0, 180])
    flipped[4] = -q[1][4]
    flipped[[3, 5]] -= np.where(flipped[[3, 5]] > np.pi, 2 * np.pi, 0)
    src, dat = krl_program(np.array([q[0], flipped, q[1], q[1], q[1]]))
    (tmp_path / "b.src").write_text(src)
    (tmp_path / "b.dat").write_text(dat)
    table = compensate(calibrated_cases["kr5"].folder, tmp_path / "b.src")
    xp1 = [t.name for t in table.program.targets].index("XP1")
    asked = table.program.targets[xp1].branch
    assert status_turn(nominal, table.nominal_readings[xp1]) == asked == status_turn(nominal, flipped)
    assert status_turn(nominal, table.readings[xp1]) == asked
    np.testing.assert_allclose(table.nominal_readings[xp1], flipped, atol=1e-4)  # 3 decimals written


def test_a_joint_error_map_plugs_into_the_calibrated_arm(tmp_path, nominal_folders):
    """The seam a joint-error model uses: its map in the calibrated Arm. With the nominal geometry and
    a sinusoidal joint error, the readings written put Pinocchio's TCP, at the mapped angles, on the
    targets; the nominal controller's targets change by what the error moves."""
    from helpers.compensation import SinusoidalJointMap
    from pincal.compensation import controller_arms

    result = load_result(nominal_folders["kr5"])
    calibrated, nominal = controller_arms(result)
    joint_map = SinusoidalJointMap(6)
    q = path_configurations("kr5", 4, seed=111)
    path = _csv(tmp_path / "j.csv", [[f"j{k}", *np.rad2deg(qi)] for k, qi in enumerate(q)], ["name", *KR5])
    table = compensate(result, path, arms=(Arm(calibrated.robot, joint_map), nominal))
    assert set(table.status) == {"compensated"}
    for qi, readings in zip(q, table.readings):
        reached = frame_poses(robot("kr5"), "link_6", joint_map.angles(readings))[0]
        wanted = frame_poses(robot("kr5"), "link_6", qi)[0]
        np.testing.assert_allclose(reached, wanted, atol=1e-9)


@pytest.mark.parametrize("name", ["kr5", "ur5"])
def test_windows_line_endings_and_other_bytes_are_kept(tmp_path, calibrated_cases, name):
    """A program with CRLF line endings (KUKA's editor writes them) and non-ASCII bytes in a comment:
    only the targets' numbers and the provenance line differ, byte for byte."""
    if name == "kr5":
        src, dat = krl_program(path_configurations("kr5", 5, seed=121))
        files = {"c.src": src.replace("; start", "; Stra\xdfe \xb0"), "c.dat": dat}
        encoding = "latin-1"
    else:
        files = {"c.script": urscript_program("ur5", path_configurations("ur5", 8, seed=122)).replace(
            "# last", "# dernier \u00e9tat")}
        encoding = "utf-8"
    for file, text in files.items():
        (tmp_path / file).write_bytes(text.replace("\n", "\r\n").encode(encoding))
    table = compensate(calibrated_cases[name].folder, tmp_path / next(iter(files)))
    assert table.changed.all()
    for (file, text), new in zip(files.items(), program_texts(table, "PROVENANCE")):
        old_lines = text.replace("\n", "\r\n").encode(encoding).split(b"\r\n")
        new_lines = [line for line in new.encode(encoding).split(b"\r\n") if b"PROVENANCE" not in line]
        assert len(new_lines) == len(old_lines) and b"\n" not in b"".join(new_lines)
        changed = {k + 1 for k, (a, b) in enumerate(zip(old_lines, new_lines)) if a != b}
        assert changed == {t.line for t in table.program.targets if table.program.paths[t.file].name == file}
