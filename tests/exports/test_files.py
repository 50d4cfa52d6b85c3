"""Exports rebuilt from the files written, against Pinocchio's forward kinematics."""

from __future__ import annotations

import csv

import numpy as np
import pinocchio as pin
import pytest
import yaml

from pincal.errors import RobotModelError
from pincal.exports import (
    modified_dh_table,
    standard_dh_table,
    ur_kinematics,
    write_exports,
)
from pincal.exports.urdf import chain_urdf, write_urdf
from pincal.robot.load import load_robot
from pincal.simulation import perturb_robot

TOL = 1e-9
N_CONF = 200


# Independent elementary transforms (not pincal.geometry.dh's).
def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def tr(x, y, z):
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def pose(x, y, z, roll, pitch, yaw):
    """URDF xyz rpy: translation, then Rz(yaw) Ry(pitch) Rx(roll)."""
    return tr(x, y, z) @ rz(yaw) @ ry(pitch) @ rx(roll)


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


def frame_errors(a, b):
    """(position [m], rotation [rad]) distance between two placements."""
    return np.linalg.norm(a[:3, 3] - b[:3, 3]), np.linalg.norm(pin.log3(a[:3, :3].T @ b[:3, :3]))


def pinocchio_frames(robot, q, names):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.full_configuration(q))
    return {n: data.oMf[robot.model.getFrameId(n)].homogeneous for n in names}


def configurations(robot, seed=1):
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (N_CONF, robot.n_joints))


@pytest.fixture(scope="module")
def calibrated_ur5(tmp_path_factory):
    """A perturbed UR5 written as a calibrated URDF (with measured_point) and loaded back."""
    real, _ = perturb_robot(load_robot("ur5"), translation=5e-3, rotation=np.deg2rad(1.0), seed=7)
    path = tmp_path_factory.mktemp("cal") / "calibrated.urdf"
    write_urdf(chain_urdf(real, real.chain(), np.array([0.05, 0.03, 0.08])), path)
    return load_robot(path)


def _robots(request):
    name = request.param
    if name == "calibrated_ur5":
        return request.getfixturevalue("calibrated_ur5")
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
])
def robot(request):
    return _robots(request)


@pytest.fixture(params=["ur5", "ur10", "perturbed_ur5", "calibrated_ur5", "ur5_tool0"])
def ur_robot(request):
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


def read_ur_yaml(path):
    """(origins (6, 4, 4), hash, tool (4, 4)) of ur_kinematics.yaml."""
    text = path.read_text()
    doc = yaml.safe_load(text)["kinematics"]
    names = ["shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3"]
    assert set(doc) == set(names) | {"hash"}
    keys = ("x", "y", "z", "roll", "pitch", "yaw")
    for n in names:
        assert set(doc[n]) == set(keys) and all(isinstance(doc[n][k], float) for k in keys)
    origins = np.array([pose(*(doc[n][k] for k in keys)) for n in names])
    tool_line = next(line for line in text.splitlines() if line.startswith("# tool:"))
    tool = pose(*(float(v) for v in tool_line.split("=")[1].split()))
    return origins, doc["hash"], tool


def ur_macro(origins, q):
    """ur_description's chain: (6, 4, 4) joint frames before their turn, and wrist_3_link."""
    current = rz(np.pi)  # base_link -> base_link_inertia
    frames = []
    for origin, qi in zip(origins, q):
        current = current @ origin
        frames.append(current)
        current = current @ rz(qi)
    return np.array(frames), current


def test_ur_yaml_rebuilt_as_ur_description_matches_pinocchio(ur_robot, tmp_path):
    written = write_exports(ur_robot, tmp_path)
    assert [p.name for p in written] == ["dh_standard.csv", "dh_modified.csv", "ur_kinematics.yaml"]
    origins, digest, tool = read_ur_yaml(written[2])
    model = ur_robot.model
    data = model.createData()
    base_id = model.getFrameId("base_link", pin.FrameType.BODY)
    tip_id = model.getFrameId(ur_robot.tip_frame)
    worst = np.zeros(4)
    for q in configurations(ur_robot, seed=2):
        pin.framesForwardKinematics(model, data, ur_robot.full_configuration(q))
        base_inv = data.oMf[base_id].inverse()
        joint_frames, wrist_3 = ur_macro(origins, q)
        worst[:2] = np.maximum(worst[:2], frame_errors(wrist_3 @ tool, (base_inv * data.oMf[tip_id]).homogeneous))
        for frame, jid in zip(joint_frames, ur_robot.joint_ids):
            oMi = base_inv * data.oMi[jid]
            axis = oMi.rotation @ ur_robot.chain().axes[ur_robot.joint_ids.index(jid)]
            worst[2] = max(worst[2], np.linalg.norm(frame[:3, 2] - axis))
            gap = frame[:3, 3] - oMi.translation
            worst[3] = max(worst[3], np.linalg.norm(gap - (gap @ axis) * axis))
    assert worst.max() < TOL, worst
    assert digest == ur_kinematics(ur_robot).hash


def test_ur_tool_is_the_nearest_turn_and_slide_along_axis_6():
    # Old-layout UR5 tool0: on axis 6 at the flange, z along the axis: ur_description's wrist_3_link is it.
    assert max(frame_errors(ur_kinematics(load_robot("ur5", tip="tool0")).tool, np.eye(4))) < 1e-9
    # Any tip: the tool's offset is normal to axis 6 and no turn about the axis makes its rotation smaller.
    robot = perturb_robot(load_robot("ur5", tip="ee_link"), 5e-3, 0.05, seed=5)[0]
    tool = ur_kinematics(robot).tool
    assert abs(tool[2, 3]) < 1e-12
    angle = frame_errors(tool, np.eye(4))[1]
    for phi in np.linspace(-np.pi, np.pi, 721):
        assert angle <= frame_errors(rz(phi) @ tool, np.eye(4))[1] + 1e-12


def test_ur_hash_is_deterministic_and_follows_the_parameters(tmp_path):
    ur5 = load_robot("ur5")
    first = read_ur_yaml(write_exports(ur5, tmp_path / "a")[2])[1]
    again = read_ur_yaml(write_exports(load_robot("ur5"), tmp_path / "b")[2])[1]
    moved = perturb_robot(ur5, 1e-6, 0.0, seed=1)[0]
    other = read_ur_yaml(write_exports(moved, tmp_path / "c")[2])[1]
    assert first == again and first.startswith("calib_")
    assert other != first
    assert read_ur_yaml(write_exports(load_robot("ur10"), tmp_path / "d")[2])[1] != first


def _ur_description_urdf(values, path):
    """A URDF in ur_description's layout: base_link -> base_link_inertia Rz(π), z axes."""
    links = ["base_link", "base_link_inertia", "shoulder_link", "upper_arm_link", "forearm_link",
             "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
              "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    body = [f'<link name="{n}"/>' for n in links]
    body.append('<joint name="base_link-base_link_inertia" type="fixed"><parent link="base_link"/>'
                '<child link="base_link_inertia"/><origin xyz="0 0 0" rpy="0 0 3.141592653589793"/></joint>')
    for k, (name, v) in enumerate(zip(joints, values)):
        v = [float(x) for x in v]
        body.append(
            f'<joint name="{name}" type="revolute"><parent link="{links[k + 1]}"/><child link="{links[k + 2]}"/>'
            f'<origin xyz="{v[0]!r} {v[1]!r} {v[2]!r}" rpy="{v[3]!r} {v[4]!r} {v[5]!r}"/>'
            '<axis xyz="0 0 1"/><limit lower="-6.28" upper="6.28" effort="1" velocity="1"/></joint>')
    path.write_text('<robot name="ur">' + "".join(body) + "</robot>")
    return path


def test_a_urdf_in_ur_description_layout_comes_back_unchanged(tmp_path):
    kin = ur_kinematics(perturb_robot(load_robot("ur5"), 5e-3, 0.02, seed=4)[0])
    again = ur_kinematics(load_robot(_ur_description_urdf(kin.values, tmp_path / "ur.urdf")))
    origins = kin.origins
    for a, b in zip(origins, again.origins):
        assert max(frame_errors(a, b)) < 1e-12
    assert max(frame_errors(again.tool, np.eye(4))) < 1e-12


def test_yaml_values_stay_floats_for_yaml_readers(tmp_path):
    # repr(1e-05) is "1e-05", which YAML 1.1 readers (PyYAML, xacro) take as a string.
    values = ur_kinematics(load_robot("ur5")).values.copy()
    values[0, 0], values[2, 1], values[3, 5] = 1e-05, -2e-20, 3e+16
    robot = load_robot(_ur_description_urdf(values, tmp_path / "ur.urdf"))
    origins, _, _ = read_ur_yaml(write_exports(robot, tmp_path / "out")[2])  # asserts floats
    assert origins[0][0, 3] == 1e-05 and origins[2][1, 3] == -2e-20


@pytest.mark.parametrize("name", ["kr5", "panda"])
def test_non_ur_robot_gets_no_yaml(name, tmp_path):
    written = write_exports(load_robot(name), tmp_path)
    assert [p.name for p in written] == ["dh_standard.csv", "dh_modified.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dh_modified.csv", "dh_standard.csv"]
    with pytest.raises(RobotModelError, match="not a UR arm"):
        ur_kinematics(load_robot(name))
