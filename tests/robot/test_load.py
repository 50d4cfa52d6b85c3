"""Robot loading: names (each against its URDF), URDF paths, the chain, and refusal of bad URDFs.

xacro input and ROS-style packages are tested in tests/robot/test_xacro.py.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

from helpers import robot
from pincal.cli import main
from pincal.errors import RobotModelError
from pincal.robot.load import load_robot, robot_names


def test_kr5_chain_and_limits():
    r = robot("kr5")
    assert r.joint_names == tuple(f"joint_a{i}" for i in range(1, 7))
    np.testing.assert_allclose(np.rad2deg(r.lower), [-155, -180, -15, -350, -130, -350])
    np.testing.assert_allclose(np.rad2deg(r.upper), [155, 65, 158, 350, 130, 350])
    # The flange (tool0) sits 0.115 m beyond joint a6 along its axis.
    model, data = r.model, r.model.createData()
    pin.framesForwardKinematics(model, data, r.full_configuration(np.zeros(6)))
    flange = data.oMf[model.getFrameId("tool0")].translation
    a6 = data.oMi[r.joint_ids[-1]]
    axis = a6.rotation[:, 2]
    np.testing.assert_allclose(abs((flange - a6.translation) @ axis), 0.115, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.cross(flange - a6.translation, axis)), 0, atol=1e-12)


def test_kr5_meshes_resolve_from_installed_package():
    r = robot("kr5")
    geom = pin.buildGeomFromUrdf(r.model, str(r.urdf_path), pin.GeometryType.VISUAL, package_dirs=list(r.package_dirs))
    assert geom.ngeoms == 7
    assert all("rtbdata" in g.meshPath for g in geom.geometryObjects)


@pytest.mark.parametrize("name,n,tip", [
    ("ur5", 6, "wrist_3_link"), ("ur10", 6, "wrist_3_link"), ("panda", 7, "panda_link7"),
])
def test_example_robot_data_arms(name, n, tip):
    r = robot(name)
    assert r.n_joints == n and r.tip_frame == tip


def test_panda_fingers_stay_out_of_the_chain():
    r = robot("panda")
    assert all("finger" not in j for j in r.joint_names)
    assert r.model.nq == 9


def test_tip_option_and_path_loading():
    path = robot("ur5").urdf_path
    r = load_robot(path, tip="tool0")
    assert r.tip_frame == "tool0" and r.n_joints == 6


def test_missing_urdf(tmp_path):
    with pytest.raises(RobotModelError, match="no such URDF"):
        load_robot(tmp_path / "nope.urdf")


def test_malformed_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(RobotModelError, match="malformed XML"):
        load_robot(bad)


def test_entities_are_refused(tmp_path):
    evil = tmp_path / "evil.urdf"
    evil.write_text(
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        "<robot name='r'><link name='a'>&x;</link></robot>"
    )
    with pytest.raises(RobotModelError, match="entity"):
        load_robot(evil)


@pytest.mark.parametrize("kind", ["prismatic", "continuous"])
def test_unsupported_joint_in_chain(tmp_path, kind):
    urdf = tmp_path / f"{kind}.urdf"
    limit = "<limit lower='-1' upper='1' effort='1' velocity='1'/>"
    urdf.write_text(
        "<robot name='r'><link name='l0'/><link name='l1'/><link name='l2'/>"
        f"<joint name='j1' type='revolute'><parent link='l0'/><child link='l1'/><axis xyz='0 0 1'/>{limit}</joint>"
        f"<joint name='j2' type='{kind}'><parent link='l1'/><child link='l2'/><origin xyz='0.3 0 0'/>"
        f"<axis xyz='0 0 1'/>{limit}</joint>"
        "</robot>"
    )
    with pytest.raises(RobotModelError, match=f"j2.*{kind}.*revolute"):
        load_robot(urdf, tip="l2")


def test_tip_not_in_model():
    with pytest.raises(RobotModelError, match="tip link 'nowhere'"):
        load_robot("kr5", tip="nowhere")


def test_unknown_name():
    with pytest.raises(RobotModelError, match="unknown robot"):
        load_robot("no_such_robot")


# --- Names: pincal's own table, each checked against its URDF ---------------------------------


#: name -> (URDF file name, <robot name="..."> in it, chain joints). Written from the
#: files themselves, independently of pincal's table: a wrong loader fails here.
EXPECTED_URDF = {
    "kr5": ("kr5_arc.urdf", "kuka_kr5_arc", 6),
    "panda": ("panda.urdf", "panda", 7),
    "panda_collision": ("panda_collision.urdf", "panda", 7),
    "so100": ("so100.urdf", "so_arm100", 5),
    "so101": ("so101.urdf", "so101_new_calib", 5),
    "ur3": ("ur3_robot.urdf", "ur3", 6),
    "ur3_gripper": ("ur3_gripper.urdf", "ur3", 6),
    "ur3_limited": ("ur3_joint_limited_robot.urdf", "ur3", 6),
    "ur5": ("ur5_robot.urdf", "ur5", 6),
    "ur5_gripper": ("ur5_gripper.urdf", "ur5", 6),
    "ur5_limited": ("ur5_joint_limited_robot.urdf", "ur5", 6),
    "ur10": ("ur10_robot.urdf", "ur10", 6),
    "ur10_limited": ("ur10_joint_limited_robot.urdf", "ur10", 6),
    "xarm7": ("xarm7.urdf", "UF_ROBOT", 7),
    "z1": ("z1.urdf", "z1_description", 6),
}


def test_every_accepted_name_is_in_the_expected_table():
    assert sorted(EXPECTED_URDF) == robot_names()


@pytest.mark.parametrize("name", sorted(EXPECTED_URDF))
def test_each_name_loads_the_urdf_it_names(name):
    file_name, robot_name, n = EXPECTED_URDF[name]
    r = robot(name)
    assert r.urdf_path.name == file_name
    assert etree.parse(str(r.urdf_path)).getroot().get("name") == robot_name
    assert r.n_joints == n
    kinds = {j.get("name"): j.get("type") for j in etree.parse(str(r.urdf_path)).getroot().findall("joint")}
    assert all(kinds[j] == "revolute" for j in r.joint_names)


@pytest.mark.parametrize("name,upper_arm", [("ur3", 0.24365), ("ur5", 0.425), ("ur10", 0.612)])
def test_ur_upper_arm_length_is_the_datasheet_one(name, upper_arm):
    # Universal Robots' DH tables: a2 = -0.24365 (UR3), -0.425 (UR5), -0.612 (UR10) m.
    r = robot(name)
    model, data = r.model, r.model.createData()
    pin.forwardKinematics(model, data, r.full_configuration(np.zeros(r.n_joints)))
    shoulder, elbow = (data.oMi[j] for j in r.joint_ids[1:3])
    along = shoulder.rotation.T @ (elbow.translation - shoulder.translation)
    assert abs(along[2]) == pytest.approx(upper_arm, abs=1e-9)


def test_z1_and_so_arms_leave_the_gripper_joint_out():
    assert robot("z1").joint_names[-1] == "joint6" and robot("z1").tip_frame == "link06"
    assert robot("so100").joint_names[-1] == "wrist_roll"


@pytest.mark.parametrize("name", ["KR5", "UR5", "Panda", "UR3"])
def test_names_match_in_any_case(name):
    r = load_robot(name)
    assert r.name == name.lower()
    assert r.urdf_path == robot(name.lower()).urdf_path


@pytest.mark.parametrize(
    "name,suggested",
    [("kr6", ["kr5"]), ("KR6", ["kr5"]), ("ur55", ["ur5"]), ("ur7", ["ur5", "ur3"]), ("pandas", ["panda"])],
)
def test_unknown_names_suggest_the_closest_arms(name, suggested):
    with pytest.raises(RobotModelError) as info:
        load_robot(name)
    text = str(info.value)
    assert "\n" not in text and "did you mean" in text
    for s in suggested:
        assert re.search(rf"\b{s}\b", text)
    assert "anymal" not in text and "talos" not in text and len(text) < 200


@pytest.mark.parametrize("name", ["go1", "talos", "anymal", "tiago"])
def test_upstream_non_arms_are_refused_by_name(name):
    with pytest.raises(RobotModelError, match="not among the arms") as info:
        load_robot(name)
    assert "--urdf" in str(info.value)


def test_cli_unknown_robot_is_one_line_exit_2(capsys):
    assert main(["plan", "--robot", "kr6"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "kr6: unknown robot; did you mean kr5?" in err


@pytest.mark.parametrize("name", ["ur3e", "ur5e", "UR10e", "ur16e", "ur20"])
def test_ur_e_series_names_say_how_to_give_their_urdf(name):
    """example-robot-data 5.0.0 ships no e-series: its loaders and files hold UR3, UR5 and UR10 only."""
    import example_robot_data.robots_loader as erd
    from example_robot_data.robots_loader import getModelPath

    assert not [n for n in dir(erd) if n.lower().startswith(name.lower())]
    files = (Path(getModelPath("ur_description/urdf/ur5_robot.urdf")) / "ur_description" / "urdf").iterdir()
    assert not [p for p in files if p.name.startswith(name.lower())]
    with pytest.raises(RobotModelError) as info:
        load_robot(name)
    text = str(info.value)
    assert "\n" not in text and "has no model of this Universal Robots arm" in text
    assert "--urdf" in text and "--allow-xacro" in text and f"ur_type:={name.lower()}" in text


def test_cli_ur5e_is_one_line_exit_2(tmp_path, capsys):
    assert main(["simulate", "--robot", "ur5e", "--out", str(tmp_path / "never.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no model of this Universal Robots arm" in err
    assert "--xacro-arg ur_type:=ur5e" in err
    assert not (tmp_path / "never.csv").exists()
