"""xacro input and ROS-style packages: a xacro file expanded in-process, its packages found in
``--package-dir`` or ``ROS_PACKAGE_PATH``, the meshes resolved, every error in one line."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pincal.cli import main
from pincal.errors import PackageNotFoundError, RobotModelError
from pincal.robot.load import load_robot, parse_urdf_xml, resolve_package_uri
from pincal.robot.packages import absolute_mesh_uris

_STL = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.01 0 0\nvertex 0 0.01 0\nendloop\nendfacet\n"
        "endsolid t\n")

_XACRO_ARM = """<?xml version="1.0"?>
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="L" value="0.3"/>
  <xacro:macro name="seg" params="i parent xyz rpy axis">
    <link name="link_${i}">
      <visual><geometry><mesh filename="$(find mypkg)/meshes/link.stl"/></geometry></visual>
    </link>
    <joint name="j${i}" type="revolute">
      <parent link="${parent}"/><child link="link_${i}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/><axis xyz="${axis}"/>
      <limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>
    </joint>
  </xacro:macro>
  <link name="base"/>
  <xacro:seg i="1" parent="base" xyz="0 0 0.1" rpy="0 0 0" axis="0 0 1"/>
  <xacro:seg i="2" parent="link_1" xyz="0.05 0 ${L}" rpy="${pi/2} 0 0" axis="0 0 1"/>
  <xacro:seg i="3" parent="link_2" xyz="${L} 0.02 0" rpy="0 0.1 ${-L}" axis="0 1 0"/>
</robot>
"""


def _plain_arm(mesh: str) -> str:
    """The same arm as ``_XACRO_ARM``, written out by hand."""
    rows = [("1", "base", "0 0 0.1", "0 0 0", "0 0 1"),
            ("2", "link_1", "0.05 0 0.3", "1.5707963267948966 0 0", "0 0 1"),
            ("3", "link_2", "0.3 0.02 0", "0 0.1 -0.3", "0 1 0")]
    body = "".join(
        f"<link name='link_{i}'><visual><geometry><mesh filename='{mesh}'/></geometry></visual></link>"
        f"<joint name='j{i}' type='revolute'><parent link='{p}'/><child link='link_{i}'/>"
        f"<origin xyz='{xyz}' rpy='{rpy}'/><axis xyz='{axis}'/>"
        "<limit lower='-2.5' upper='2.5' effort='1' velocity='1'/></joint>"
        for i, p, xyz, rpy, axis in rows
    )
    return f"<robot name='arm'><link name='base'/>{body}</robot>"


@pytest.fixture
def workspace(tmp_path):
    """tmp/ws/mypkg: package.xml, urdf/arm.urdf.xacro, meshes/link.stl."""
    pkg = tmp_path / "ws" / "mypkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "package.xml").write_text("<package format='3'><name>mypkg</name></package>")
    (pkg / "meshes" / "link.stl").write_text(_STL)
    (pkg / "urdf" / "arm.urdf.xacro").write_text(_XACRO_ARM)
    return pkg


def _same_kinematics(r, plain_urdf_text):
    """Pinocchio forward kinematics of the loaded robot vs the plain URDF's, at random readings."""
    oracle = pin.buildModelFromXML(plain_urdf_text)
    data, odata = r.model.createData(), oracle.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-2.5, 2.5, 3)
        pin.forwardKinematics(r.model, data, r.full_configuration(q))
        pin.forwardKinematics(oracle, odata, q)
        for j in ("j1", "j2", "j3"):
            a, b = data.oMi[r.model.getJointId(j)], odata.oMi[oracle.getJointId(j)]
            np.testing.assert_allclose(a.homogeneous, b.homogeneous, atol=1e-12)


@pytest.mark.parametrize("where", ["ws", "package"])
def test_xacro_via_package_dir(workspace, monkeypatch, where):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    folder = workspace.parent if where == "ws" else workspace
    xacro_file = workspace / "urdf" / "arm.urdf.xacro"
    r = load_robot(xacro_file, package_dirs=[folder])
    assert r.name == "arm" and r.joint_names == ("j1", "j2", "j3")
    assert r.source_path == xacro_file and r.urdf_path.suffix == ".urdf" and r.urdf_path.is_file()
    assert str(folder) in r.package_dirs
    meshes = {m.get("filename") for m in parse_urdf_xml(r.urdf_path).getroot().iter("mesh")}
    assert meshes == {str(workspace / "meshes" / "link.stl")}
    _same_kinematics(r, _plain_arm(str(workspace / "meshes" / "link.stl")))
    assert r.with_model(r.model.copy()).source_path == xacro_file


@pytest.mark.parametrize("layout", ["holder", "nested"])
def test_xacro_via_ros_package_path(workspace, tmp_path, monkeypatch, layout):
    elsewhere = tmp_path / "empty"
    elsewhere.mkdir()
    holder = workspace.parent if layout == "holder" else tmp_path  # nested: tmp/ws/mypkg, 2 levels down
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"{elsewhere}:{holder}")
    r = load_robot(workspace / "urdf" / "arm.urdf.xacro")
    _same_kinematics(r, _plain_arm("unused.stl"))
    assert str(holder) in r.package_dirs


def test_cli_plan_on_a_xacro(workspace, monkeypatch, capsys):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    empty = workspace.parent / "nothing"
    rc = main(["plan", "--urdf", str(workspace / "urdf" / "arm.urdf.xacro"),
               "--package-dir", str(empty), "--package-dir", str(workspace.parent),
               "--points", "12", "--base-points", "12"])
    out = capsys.readouterr().out
    assert rc == 0
    assert out.startswith("pincal plan: arm: 12 points a sweep")
    assert re.search(r"^j3 +12 ", out, re.M)


def test_missing_package_is_one_line_exit_2(workspace, monkeypatch, capsys):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    rc = main(["plan", "--urdf", str(workspace / "urdf" / "arm.urdf.xacro"), "--package-dir", str(workspace / "urdf")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "package 'mypkg' not found in --package-dir or ROS_PACKAGE_PATH" in err
    assert str(workspace / "urdf") in err


def test_missing_package_error_carries_data(workspace, monkeypatch):
    monkeypatch.setenv("ROS_PACKAGE_PATH", "/no/such/folder")
    with pytest.raises(PackageNotFoundError) as info:
        load_robot(workspace / "urdf" / "arm.urdf.xacro")
    assert info.value.package == "mypkg" and info.value.searched == ("/no/such/folder",)


@pytest.mark.parametrize(
    "body,cause",
    [("<xacro:nope/>", "nope"), ("<link name='${undefined_thing}'/>", "undefined_thing"), ("<link name='a'>", "")],
)
def test_xacro_errors_are_one_line(tmp_path, body, cause):
    bad = tmp_path / "bad.xacro"
    bad.write_text(f"<robot name='r' xmlns:xacro='http://www.ros.org/wiki/xacro'>{body}</robot>")
    with pytest.raises(RobotModelError, match="xacro cannot expand it") as info:
        load_robot(bad)
    assert "\n" not in str(info.value) and cause in str(info.value) and str(bad) in str(info.value)


def test_missing_xacro_file(tmp_path):
    with pytest.raises(RobotModelError, match="no such xacro file"):
        load_robot(tmp_path / "none.urdf.xacro")


@pytest.mark.parametrize(
    "text",
    [
        _XACRO_ARM,  # namespace declared: <xacro:property> elements
        _XACRO_ARM.replace(' xmlns:xacro="http://www.ros.org/wiki/xacro"', ""),  # undeclared prefix
        "<robot name='r'><link name='${name}'/></robot>",  # a xacro expression only
    ],
)
def test_urdf_holding_xacro_gets_the_hint(tmp_path, text):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    with pytest.raises(RobotModelError, match="holds xacro macros.*\\.xacro suffix"):
        load_robot(urdf)


def test_package_uri_resolution(workspace, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    stl = workspace / "meshes" / "link.stl"
    assert resolve_package_uri("package://mypkg/meshes/link.stl", [workspace.parent]) == stl
    assert resolve_package_uri("package://mypkg/meshes/link.stl", [workspace]) == stl
    with pytest.raises(PackageNotFoundError, match="package 'otherpkg' not found in --package-dir or ROS_PACKAGE_PATH"):
        resolve_package_uri("package://otherpkg/meshes/link.stl", [workspace.parent])
    with pytest.raises(RobotModelError, match="has no file 'meshes/none.stl'"):
        resolve_package_uri("package://mypkg/meshes/none.stl", [workspace.parent])
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(workspace.parent))
    assert resolve_package_uri("package://mypkg/meshes/link.stl", []) == stl


def test_package_dirs_let_pinocchio_find_the_meshes(workspace, tmp_path, monkeypatch):
    """A URDF with package:// meshes elsewhere: Robot.package_dirs is what Pinocchio needs."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    urdf = tmp_path / "elsewhere" / "arm.urdf"
    urdf.parent.mkdir()
    urdf.write_text(_plain_arm("package://mypkg/meshes/link.stl"))
    for folder in (workspace.parent, workspace):  # a folder of packages; the package itself
        r = load_robot(urdf, package_dirs=[folder])
        geom = pin.buildGeomFromUrdf(r.model, str(r.urdf_path), pin.GeometryType.VISUAL,
                                     package_dirs=list(r.package_dirs))
        assert {Path(g.meshPath).resolve() for g in geom.geometryObjects} == {
            (workspace / "meshes" / "link.stl").resolve()}
    tree = absolute_mesh_uris(parse_urdf_xml(urdf), [workspace])
    assert {m.get("filename") for m in tree.getroot().iter("mesh")} == {
        str((workspace / "meshes" / "link.stl").resolve())}


def test_xacro_robot_through_simulate_and_identify(workspace, tmp_path, monkeypatch, capsys):
    """The URDF writer re-reads Robot.urdf_path: the expansion must be a file with absolute mesh paths."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.chdir(workspace.parent.parent)
    robot_args = ["--urdf", "ws/mypkg/urdf/arm.urdf.xacro", "--package-dir", "ws"]  # relative paths
    assert main(["simulate", *robot_args, "--out", "m.csv", "--points", "12", "--base-points", "12"]) == 0
    assert main(["identify", "m.csv", *robot_args, "--out", "out"]) == 0
    calibrated = load_robot(tmp_path / "out" / "calibrated.urdf")
    assert calibrated.joint_names == ("j1", "j2", "j3")
    meshes = {m.get("filename") for m in parse_urdf_xml(calibrated.urdf_path).getroot().iter("mesh")}
    assert meshes == {str(workspace / "meshes" / "link.stl")}
