"""Exports rebuilt from the files written, against Pinocchio's forward kinematics."""

from __future__ import annotations

import csv

import numpy as np
import pinocchio as pin
import pytest

from helpers import DATA
from helpers.frames import configurations, frame_errors, pinocchio_frames, pose, rx, ry, rz, tr
from pincal.errors import RobotModelError
from pincal.exports import (
    modified_dh_table,
    standard_dh_table,
    ur_kinematics,
    write_exports,
)
from pincal.exports.urdf import chain_urdf, write_urdf
from pincal.robot.dh_table import TIP_LINK, load_robot_from_dh, read_dh_table
from pincal.robot.load import load_robot
from pincal.simulation import perturb_robot

TOL = 1e-9


def read_table(path):
    """(header, base (name, 4x4), joint rows [dict], tools {name: 4x4}) of an export CSV."""
    with open(path, newline="") as f:
        rows = list(csv.reader(line for line in f if not line.startswith("#")))
    header, body = rows[0], [dict(zip(rows[0], r)) for r in rows[1:]]

    def as_pose(r):
        return pose(*(float(r[k]) for k in ("x", "y", "z", "roll", "pitch", "yaw")))

    base = [(r["joint"], as_pose(r)) for r in body if r["kind"] == "base"]
    tools = {r["joint"]: as_pose(r) for r in body if r["kind"] == "tool"}
    joints = [r for r in body if r["kind"] in ("dh", "hayati")]
    assert len(base) == 1 and len(body) == 1 + len(joints) + len(tools)
    return header, base[0], joints, tools


def rebuild_standard(path, q):
    _, (_, base), joints, tools = read_table(path)
    current = base
    for row, qi in zip(joints, q):
        d, theta, a, alpha, beta = (float(row[k]) for k in ("d", "theta", "a", "alpha", "beta"))
        if row["kind"] == "hayati":
            assert d == 0.0
            current = current @ rz(theta + qi) @ tr(a, 0, 0) @ rx(alpha) @ ry(beta)
        else:
            current = current @ rz(theta + qi) @ tr(0, 0, d) @ tr(a, 0, 0) @ rx(alpha)
    return {name: current @ tool for name, tool in tools.items()}


def rebuild_modified(path, q):
    _, (_, base), joints, tools = read_table(path)
    current = base
    for row, qi in zip(joints, q):
        alpha, a, beta, theta, d = (float(row[k]) for k in ("alpha", "a", "beta", "theta", "d"))
        step = rx(alpha) @ tr(a, 0, 0)
        if row["kind"] == "hayati":
            step = step @ ry(beta)
        current = current @ step @ rz(theta + qi) @ tr(0, 0, d)
    return {name: current @ tool for name, tool in tools.items()}


@pytest.fixture(scope="module")
def calibrated_ur5(tmp_path_factory):
    """A perturbed UR5 written as a calibrated URDF (with measured_point) and loaded back."""
    real, _ = perturb_robot(load_robot("ur5"), translation=5e-3, rotation=np.deg2rad(1.0), seed=7)
    path = tmp_path_factory.mktemp("cal") / "calibrated.urdf"
    write_urdf(chain_urdf(real, real.chain(), np.array([0.05, 0.03, 0.08])), path)
    return load_robot(path)


def _table_robot(name, tmp_path):
    """A robot built from a DH table of tests/data/dh (``dh_<stem>``), or that robot perturbed and written
    back as a calibrated URDF (``calibrated_dh_<stem>``: the URDF keeps the table's comment)."""
    stem = name.split("dh_", 1)[1]
    convention = "modified" if stem.endswith("modified") else "classic"
    built = load_robot_from_dh(DATA / "dh" / f"{stem}.csv", convention, out_urdf=tmp_path / f"{stem}.urdf")
    if not name.startswith("calibrated_"):
        return built
    real, _ = perturb_robot(built, 1e-3, np.deg2rad(0.1), seed=9)
    path = tmp_path / f"{stem}_calibrated.urdf"
    write_urdf(chain_urdf(real, real.chain(), np.array([0.05, 0.03, 0.08])), path)
    return load_robot(path, tip=TIP_LINK)


def _robots(request):
    name = request.param
    if name == "calibrated_ur5":
        return request.getfixturevalue("calibrated_ur5")
    if "dh_" in name:
        return _table_robot(name, request.getfixturevalue("tmp_path"))
    if name.startswith("random_"):
        # Any geometry: every chain joint placement replaced by a random SE(3) (axis 1 anywhere).
        base = load_robot(name.split("_", 1)[1])
        model = base.model.copy()
        rng = np.random.default_rng(11)
        for jid in base.joint_ids:
            rotation = pin.exp3(rng.normal(size=3))
            model.jointPlacements[jid] = pin.SE3(rotation, rng.uniform(-0.3, 0.3, 3))
        return base.with_model(model)
    if name.endswith("_tool0"):
        return load_robot(name.split("_")[0], tip="tool0")
    if name.startswith("perturbed_"):
        return perturb_robot(load_robot(name.split("_", 1)[1]), 5e-3, np.deg2rad(2.0), seed=3)[0]
    return load_robot(name)


@pytest.fixture(params=[
    "kr5", "ur5", "panda", "perturbed_kr5", "perturbed_panda", "calibrated_ur5", "random_panda", "random_kr5",
    "dh_irb140_classic_mm_deg", "dh_kr5_modified", "calibrated_dh_irb140_classic_mm_deg", "calibrated_dh_ur5_modified",
])
def robot(request):
    return _robots(request)


def test_dh_tables_rebuilt_from_files_match_pinocchio(robot, tmp_path):
    written = write_exports(robot, tmp_path)
    assert [p.name for p in written[:2]] == ["dh_standard.csv", "dh_modified.csv"]
    _, (root, _), joints, tools = read_table(written[0])
    assert [r["joint"] for r in joints] == list(robot.joint_names)
    assert root == standard_dh_table(robot).root
    expected_tools = [robot.tip_frame] + (["measured_point"] if robot.model.existFrame("measured_point") else [])
    assert list(tools) == expected_tools
    worst = np.zeros(2)
    for q in configurations(robot):
        truth = pinocchio_frames(robot, q, expected_tools)
        for rebuilt in (rebuild_standard(written[0], q), rebuild_modified(written[1], q)):
            for name in expected_tools:
                worst = np.maximum(worst, frame_errors(rebuilt[name], truth[name]))
    assert worst[0] < TOL and worst[1] < TOL


def test_near_parallel_pairs_are_hayati_rows(tmp_path):
    written = write_exports(load_robot("ur5"), tmp_path)
    _, _, joints, _ = read_table(written[0])
    assert [r["kind"] for r in joints] == ["dh", "hayati", "hayati", "dh", "dh", "dh"]
    _, _, joints, _ = read_table(written[1])
    # Modified row i states β_{i-1} of the parallel pair (i-1, i).
    assert [r["kind"] for r in joints] == ["dh", "dh", "hayati", "hayati", "dh", "dh"]
    # The nominal UR5's classic lengths: a2, a3, d1.
    std = standard_dh_table(load_robot("ur5"))
    assert std.a[1] == pytest.approx(0.425, abs=1e-12) and std.a[2] == pytest.approx(0.39225, abs=1e-12)
    assert std.d[0] == pytest.approx(0.089159, abs=1e-12)


def test_tables_are_read_only():
    table = standard_dh_table(load_robot("kr5"))
    for array in (table.d, table.base, table.tools, modified_dh_table(table).theta):
        with pytest.raises(ValueError):
            array[0] = 1.0


def _table_rows(path, header_columns):
    """{column: (n,)} of the joint rows of an export file."""
    _, _, joints, _ = read_table(path)
    return {c: np.array([float(r[c]) for r in joints]) for c in header_columns}


@pytest.mark.parametrize("stem", ["irb140_classic_mm_deg", "kr5_classic_mm_deg", "ur5_modified", "kr5_modified"])
def test_a_table_robot_is_exported_in_its_tables_signs_and_zeros(stem, tmp_path):
    """Built from its DH table, a robot's export in the table's convention is the table itself (base and
    tool the identity); calibrated, small changes of it; the files say whose signs they follow."""
    convention = "modified" if stem.endswith("modified") else "classic"
    table = read_dh_table(DATA / "dh" / f"{stem}.csv", convention)
    columns = ("d", "theta", "a", "alpha")
    for name, tolerance in ((f"dh_{stem}", (1e-12, 1e-12)), (f"calibrated_dh_{stem}", (3e-3, np.deg2rad(0.5)))):
        written = write_exports(_table_robot(name, tmp_path), tmp_path / name)
        path = written[0] if convention == "classic" else written[1]
        assert f"# signs and zeros: those of the DH table {stem}.csv" in path.read_text()
        rows = _table_rows(path, columns)
        for c in columns:
            bound = tolerance[0] if c in ("d", "a") else tolerance[1]
            np.testing.assert_allclose(rows[c], getattr(table, c), rtol=0, atol=bound, err_msg=f"{name} {c}")
        if name.startswith("dh_"):
            _, (_, base), _, tools = read_table(path)
            assert max(frame_errors(base, np.eye(4))) < 1e-12 and max(frame_errors(tools[TIP_LINK], np.eye(4))) < 1e-12
    assert "# signs: pincal's" in write_exports(load_robot("kr5"), tmp_path / "kr5")[0].read_text()


@pytest.mark.parametrize("name", ["kr5", "panda"])
def test_non_ur_robot_gets_no_yaml(name, tmp_path):
    written = write_exports(load_robot(name), tmp_path)
    assert [p.name for p in written] == ["dh_standard.csv", "dh_modified.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dh_modified.csv", "dh_standard.csv"]
    with pytest.raises(RobotModelError, match="not a UR arm"):
        ur_kinematics(load_robot(name))
