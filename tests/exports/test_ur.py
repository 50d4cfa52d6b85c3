"""``ur_kinematics.yaml``: the factory layout, the calibrated tool0 whatever the tip, rebuilt as
ur_description chains it (an implementation of the macro here) against Pinocchio's forward
kinematics of the URDF."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml

from helpers import robot as load
from helpers.frames import configurations, frame_errors, pose, rz
from pincal.exports import UR_ENTRIES, ur_kinematics, write_exports
from pincal.exports.urdf import chain_urdf, write_urdf
from pincal.pipeline import calibrate, write_outputs
from pincal.robot.load import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate

TOL = 1e-9
KEYS = ("x", "y", "z", "roll", "pitch", "yaw")
#: ur_description's stock UR5 default_kinematics.yaml: the UR's DH table in that layout
#: (d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823).
STOCK_UR5 = {
    "shoulder": (0, 0, 0.089159, 0, 0, 0),
    "upper_arm": (0, 0, 0, np.pi / 2, 0, 0),
    "forearm": (-0.425, 0, 0, 0, 0, 0),
    "wrist_1": (-0.39225, 0, 0.10915, 0, 0, 0),
    "wrist_2": (0, -0.09465, 0, np.pi / 2, 0, 0),
    "wrist_3": (0, 0.0823, 0, np.pi / 2, np.pi, np.pi),
}


def read_ur_yaml(path):
    """({entry: (6,) values}, origins (6, 4, 4), hash, tool (4, 4)) of ur_kinematics.yaml, read as ROS
    tools read it (PyYAML: every value must be a float)."""
    text = path.read_text()
    doc = yaml.safe_load(text)["kinematics"]
    assert set(doc) == set(UR_ENTRIES) | {"hash"}
    for n in UR_ENTRIES:
        assert set(doc[n]) == set(KEYS) and all(isinstance(doc[n][k], float) for k in KEYS)
    values = {n: np.array([doc[n][k] for k in KEYS]) for n in UR_ENTRIES}
    origins = np.array([pose(*values[n]) for n in UR_ENTRIES])
    tool_line = next(line for line in text.splitlines() if line.startswith("# tool:"))
    tool = pose(*(float(v) for v in tool_line.split("=")[1].split()))
    return values, origins, doc["hash"], tool


def ur_macro(origins, q):
    """ur_description's chain: (6, 4, 4) joint frames before their turn, and wrist_3_link (= tool0)."""
    current = rz(np.pi)  # base_link -> base_link_inertia
    frames = []
    for origin, qi in zip(origins, q):
        current = current @ origin
        frames.append(current)
        current = current @ rz(qi)
    return np.array(frames), current


def urdf_frames(path, joint_names, q, names):
    """{name: (N, 4, 4)} frames of a URDF at readings ``q`` of ``joint_names``, in its base_link
    (Pinocchio's own URDF parser and forward kinematics: the oracle)."""
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    idx = [model.joints[model.getJointId(n)].idx_q for n in joint_names]
    base = model.getFrameId("base_link")
    out = {n: [] for n in names}
    for qi in q:
        full = pin.neutral(model)
        full[idx] = qi
        pin.framesForwardKinematics(model, data, full)
        for n in names:
            out[n].append((data.oMf[base].inverse() * data.oMf[model.getFrameId(n)]).homogeneous)
    return {n: np.array(v) for n, v in out.items()}


@pytest.mark.parametrize("tip", [None, "tool0", "ee_link"])
def test_nominal_ur5_exports_the_stock_numbers(tip, tmp_path):
    values, _, _, tool = read_ur_yaml(write_exports(load_robot("ur5", tip=tip), tmp_path)[2])
    for entry, stock in STOCK_UR5.items():
        np.testing.assert_allclose(values[entry], stock, rtol=0, atol=1e-9, err_msg=entry)
    assert max(frame_errors(tool, np.eye(4))) < TOL  # tool0 is ur_description's wrist_3_link


@pytest.fixture(scope="module", params=[None, "tool0"])
def calibrated_ur5(request, tmp_path_factory):
    """(result folder, tip) of a UR5 perturbed by 1 mm / 0.1°, simulated and identified with that tip."""
    nominal = load_robot("ur5", tip=request.param)
    real, _ = perturb_robot(nominal, translation=1e-3, rotation=np.deg2rad(0.1), seed=11)
    campaign = simulate(real, CampaignPlan(noise=1e-5), seed=12)
    out = tmp_path_factory.mktemp("ur5_result")
    write_outputs(calibrate(campaign.measurements, nominal), out)
    return out, request.param


def test_calibrated_yaml_reads_as_the_stock_numbers_with_small_changes(calibrated_ur5):
    out, _ = calibrated_ur5
    values, *_ = read_ur_yaml(out / "ur_kinematics.yaml")
    for entry, stock in STOCK_UR5.items():
        np.testing.assert_allclose(values[entry][:3], stock[:3], rtol=0, atol=5e-3, err_msg=entry)  # mm
        turn = np.angle(np.exp(1j * (values[entry][3:] - np.array(stock[3:]))))
        assert np.all(np.abs(turn) < np.deg2rad(0.5)), (entry, np.rad2deg(turn))  # tenths of a degree


def test_calibrated_yaml_chained_as_ur_description_is_the_urdf_tool0(calibrated_ur5):
    out, tip = calibrated_ur5
    _, origins, _, tool = read_ur_yaml(out / "ur_kinematics.yaml")
    urdf = out / "calibrated.urdf"
    names = load("ur5").joint_names
    q = configurations(load("ur5"), seed=5, count=50)
    truth = urdf_frames(urdf, names, q, ["tool0"])["tool0"]
    assert max(frame_errors(tool, np.eye(4))) < TOL, tip
    worst = np.zeros(2)
    for qi, expected in zip(q, truth):
        worst = np.maximum(worst, frame_errors(ur_macro(origins, qi)[1], expected))
    assert worst[0] < TOL and worst[1] < TOL, (tip, worst)


@pytest.fixture(scope="module")
def written_ur5(tmp_path_factory):
    """A perturbed UR5 written as a calibrated URDF (with measured_point) and loaded back."""
    real, _ = perturb_robot(load_robot("ur5"), translation=5e-3, rotation=np.deg2rad(1.0), seed=7)
    path = tmp_path_factory.mktemp("cal") / "calibrated.urdf"
    write_urdf(chain_urdf(real, real.chain(), np.array([0.05, 0.03, 0.08])), path)
    return load_robot(path)


@pytest.fixture(params=["ur5", "ur10", "perturbed_ur5", "written_ur5", "ur5_tool0", "ur5_ee_link"])
def ur_robot(request):
    name = request.param
    if name == "written_ur5":
        return request.getfixturevalue("written_ur5")
    if name.startswith("perturbed_"):
        return perturb_robot(load_robot("ur5"), 5e-3, np.deg2rad(2.0), seed=3)[0]
    if name.startswith("ur5_"):
        return load_robot("ur5", tip=name[4:])
    return load_robot(name)


def test_ur_yaml_rebuilt_as_ur_description_matches_pinocchio(ur_robot, tmp_path):
    """Every joint frame of the macro on its URDF axis; its wrist_3_link times the tool is tool0."""
    written = write_exports(ur_robot, tmp_path)
    assert [p.name for p in written] == ["dh_standard.csv", "dh_modified.csv", "ur_kinematics.yaml"]
    _, origins, digest, tool = read_ur_yaml(written[2])
    model = ur_robot.model
    data = model.createData()
    base_id = model.getFrameId("base_link", pin.FrameType.BODY)
    tool0 = model.getFrameId("tool0")
    worst = np.zeros(4)
    for q in configurations(ur_robot, seed=2):
        pin.framesForwardKinematics(model, data, ur_robot.full_configuration(q))
        base_inv = data.oMf[base_id].inverse()
        joint_frames, wrist_3 = ur_macro(origins, q)
        worst[:2] = np.maximum(worst[:2], frame_errors(wrist_3 @ tool, (base_inv * data.oMf[tool0]).homogeneous))
        for frame, jid in zip(joint_frames, ur_robot.joint_ids):
            oMi = base_inv * data.oMi[jid]
            axis = oMi.rotation @ ur_robot.chain().axes[ur_robot.joint_ids.index(jid)]
            worst[2] = max(worst[2], np.linalg.norm(frame[:3, 2] - axis))
            gap = frame[:3, 3] - oMi.translation
            worst[3] = max(worst[3], np.linalg.norm(gap - (gap @ axis) * axis))
    assert worst.max() < TOL, worst
    assert digest == ur_kinematics(ur_robot).hash
    assert max(frame_errors(tool, np.eye(4))) < TOL  # tool0 on axis 6: the macro's wrist_3_link is it


def test_a_tool0_off_axis_6_is_the_nearest_turn_and_slide_and_a_tool():
    """A tool0 tilted off axis 6 (a fixture-identified tip): wrist_3_link on axis 6 at its foot, turned
    as near it as a turn about the axis allows; the tool is what is left."""
    ur5 = load_robot("ur5", tip="tool0")
    model = ur5.model.copy()
    frame = model.frames[model.getFrameId("tool0")]
    frame.placement = frame.placement * pin.SE3(pin.exp3(np.array([0.02, -0.03, 0.4])), np.array([0.004, -0.002, 0.01]))
    model.frames[model.getFrameId("tool0")] = frame
    tool = ur_kinematics(ur5.with_model(model)).tool
    assert abs(tool[2, 3]) < 1e-12 and max(frame_errors(tool, np.eye(4))) > 1e-3
    angle = frame_errors(tool, np.eye(4))[1]
    for phi in np.linspace(-np.pi, np.pi, 721):
        assert angle <= frame_errors(rz(phi) @ tool, np.eye(4))[1] + 1e-12


def test_ur_hash_is_deterministic_and_follows_the_parameters(tmp_path):
    ur5 = load_robot("ur5")
    first = read_ur_yaml(write_exports(ur5, tmp_path / "a")[2])[2]
    again = read_ur_yaml(write_exports(load_robot("ur5"), tmp_path / "b")[2])[2]
    moved = perturb_robot(ur5, 1e-6, 0.0, seed=1)[0]
    other = read_ur_yaml(write_exports(moved, tmp_path / "c")[2])[2]
    assert first == again and first.startswith("calib_")
    assert other != first
    assert read_ur_yaml(write_exports(load_robot("ur10"), tmp_path / "d")[2])[2] != first


def _ur_description_urdf(values, path):
    """A URDF in ur_description's layout: base_link -> base_link_inertia Rz(π), z axes, no tool0."""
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


def test_a_urdf_in_the_factory_layout_comes_back_unchanged(tmp_path):
    """Exported values written as a URDF in ur_description's layout and exported again: the same
    origins, and without a tool0 the tip link (wrist_3_link) stands for it."""
    kin = ur_kinematics(perturb_robot(load_robot("ur5"), 5e-3, 0.02, seed=4)[0])
    again = ur_kinematics(load_robot(_ur_description_urdf(kin.values, tmp_path / "ur.urdf")))
    for a, b in zip(kin.origins, again.origins):
        assert max(frame_errors(a, b)) < 1e-12
    assert again.tool_name == "wrist_3_link" and max(frame_errors(again.tool, np.eye(4))) < 1e-12


def test_yaml_values_stay_floats_for_yaml_readers(tmp_path):
    # repr(1e-05) is "1e-05" and 0 is "0", which YAML 1.1 readers (PyYAML, xacro) take as a string, an int.
    values = np.array(list(STOCK_UR5.values()), dtype=float)
    values[0, 0], values[2, 1] = 1e-05, -2e-12
    robot = load_robot(_ur_description_urdf(values, tmp_path / "ur.urdf"))
    path = write_exports(robot, tmp_path / "out")[2]
    read, *_ = read_ur_yaml(path)  # asserts floats
    assert read["shoulder"][0] == 1e-05 and read["shoulder"][1] == 0.0 and "x: 1.0e-05," in path.read_text()
    assert read["forearm"][1] == pytest.approx(-2e-12, rel=1e-5, abs=0)
