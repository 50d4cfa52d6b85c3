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
    r = load_robot(xacro_file, package_dirs=[folder], allow_xacro=True)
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
    r = load_robot(workspace / "urdf" / "arm.urdf.xacro", allow_xacro=True)
    _same_kinematics(r, _plain_arm("unused.stl"))
    assert str(holder) in r.package_dirs


def test_cli_plan_on_a_xacro(workspace, monkeypatch, capsys):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    empty = workspace.parent / "nothing"
    rc = main(["plan", "--urdf", str(workspace / "urdf" / "arm.urdf.xacro"), "--allow-xacro",
               "--package-dir", str(empty), "--package-dir", str(workspace.parent),
               "--points", "12", "--base-points", "12"])
    out = capsys.readouterr().out
    assert rc == 0
    assert re.match(r"pincal plan: arm: \d+ sweeps of 12 points over", out)
    assert re.search(r"^j3 +12 ", out, re.M)


def test_missing_package_is_one_line_exit_2(workspace, monkeypatch, capsys):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    rc = main(["plan", "--urdf", str(workspace / "urdf" / "arm.urdf.xacro"), "--allow-xacro",
               "--package-dir", str(workspace / "urdf")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "package 'mypkg' not found in --package-dir or ROS_PACKAGE_PATH" in err
    assert str(workspace / "urdf") in err


def test_missing_package_error_carries_data(workspace, monkeypatch):
    monkeypatch.setenv("ROS_PACKAGE_PATH", "/no/such/folder")
    with pytest.raises(PackageNotFoundError) as info:
        load_robot(workspace / "urdf" / "arm.urdf.xacro", allow_xacro=True)
    assert info.value.package == "mypkg" and info.value.searched == ("/no/such/folder",)


@pytest.mark.parametrize(
    "body,cause",
    [("<xacro:nope/>", "nope"), ("<link name='${undefined_thing}'/>", "undefined_thing"), ("<link name='a'>", "")],
)
def test_xacro_errors_are_one_line(tmp_path, body, cause):
    bad = tmp_path / "bad.xacro"
    bad.write_text(f"<robot name='r' xmlns:xacro='http://www.ros.org/wiki/xacro'>{body}</robot>")
    with pytest.raises(RobotModelError, match="xacro cannot expand it") as info:
        load_robot(bad, allow_xacro=True)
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
    with pytest.raises(RobotModelError, match="holds xacro macros.*\\.xacro suffix.*--allow-xacro"):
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
    robot_args = ["--urdf", "ws/mypkg/urdf/arm.urdf.xacro", "--allow-xacro", "--package-dir", "ws"]  # relative paths
    assert main(["simulate", *robot_args, "--out", "m.csv", "--points", "12", "--base-points", "12"]) == 0
    assert main(["identify", "m.csv", *robot_args, "--out", "out"]) == 0
    calibrated = load_robot(tmp_path / "out" / "calibrated.urdf")
    assert calibrated.joint_names == ("j1", "j2", "j3")
    meshes = {m.get("filename") for m in parse_urdf_xml(calibrated.urdf_path).getroot().iter("mesh")}
    assert meshes == {str(workspace / "meshes" / "link.stl")}


# --- A xacro file is a program: run only when asked -------------------------------------------

_PAYLOAD = """<?xml version="1.0"?>
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="read" value="${xacro.load_yaml('{secret}')}"/>
  <link name="base_${read['key']}"/><link name="l1"/>
  <joint name="j1" type="revolute"><parent link="base_${read['key']}"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.fixture
def payload(tmp_path, monkeypatch):
    """A xacro file that reads another file (``xacro.load_yaml``), and a record of xacro's runs."""
    import xacro

    secret = tmp_path / "secret.yaml"
    secret.write_text("key: s3cr3t\n")
    path = tmp_path / "arm.urdf.xacro"
    path.write_text(_PAYLOAD.replace("{secret}", str(secret)))
    runs = []
    process = xacro.process_file

    def spy(*args, **kwargs):
        runs.append(args[0])
        return process(*args, **kwargs)

    monkeypatch.setattr(xacro, "process_file", spy)
    return path, runs


def test_xacro_is_a_program_so_it_is_refused_unless_allowed(payload):
    """Without allow_xacro, xacro never runs and the refusal says why; allowed, the file reads another file."""
    path, runs = payload
    with pytest.raises(RobotModelError) as info:
        load_robot(path)
    assert "xacro evaluates the Python" in str(info.value) and "--allow-xacro" in str(info.value)
    assert runs == []
    r = load_robot(path, allow_xacro=True)
    assert runs == [str(path.absolute())]
    assert r.model.frames[r.model.getFrameId("base_s3cr3t")].type == pin.FrameType.BODY  # what allowing means


@pytest.mark.parametrize("command", ["plan", "simulate", "identify", "join", "view"])
def test_every_command_taking_urdf_refuses_xacro_without_the_option(payload, tmp_path, monkeypatch, capsys,
                                                                    command):
    path, runs = payload
    (tmp_path / "m.csv").write_text("sweep,j1,x,y,z\n")
    (tmp_path / "p.txt").write_text("P1;0;0;0\n")
    monkeypatch.chdir(tmp_path)
    argv = {"plan": ["plan"], "simulate": ["simulate", "--out", "out.csv"],
            "identify": ["identify", "m.csv", "--out", "out"], "join": ["join", "m.csv", "p.txt", "--out", "out.csv"],
            "view": ["view", "cal.urdf", "--html", "out.html"]}[command]
    assert main([*argv, "--urdf", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--allow-xacro" in err and "evaluates the Python" in err
    assert runs == [] and not any(p.name.startswith("out") for p in tmp_path.iterdir())


_ARGS_ARM = """<?xml version="1.0"?>
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="length" default="0.3"/>
  <xacro:arg name="tilt" default="0"/>
  <link name="base"/><link name="l1"/><link name="l2"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
    <origin xyz="0 0 $(arg length)" rpy="$(arg tilt) 0 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>
"""


def test_xacro_args_reach_the_file(tmp_path):
    path = tmp_path / "arm.urdf.xacro"
    path.write_text(_ARGS_ARM)
    r = load_robot(path, allow_xacro=True, xacro_args=(("length", "0.55"), ("tilt", "0.25")))
    assert r.xacro_args == (("length", "0.55"), ("tilt", "0.25"))
    plain = _ARGS_ARM.replace("$(arg length)", "0.55").replace("$(arg tilt)", "0.25")
    oracle = pin.buildModelFromXML(re.sub(r"<xacro:arg [^>]*/>", "", plain))
    np.testing.assert_allclose(r.model.jointPlacements[2].homogeneous, oracle.jointPlacements[2].homogeneous,
                               atol=1e-15)
    assert load_robot(path, allow_xacro=True).model.jointPlacements[2].translation[2] == pytest.approx(0.3)


@pytest.mark.parametrize("argv,words", [
    (["--allow-xacro", "--xacro-arg", "length=0.5"], "--xacro-arg: expected name:=value, got 'length=0.5'"),
    (["--allow-xacro", "--xacro-arg", "length:=1", "--xacro-arg", "length:=2"], "'length' given twice"),
    (["--xacro-arg", "length:=0.5"], "--xacro-arg: the arguments of a xacro file; it is expanded only with"),
])
def test_bad_xacro_args_are_one_line_exit_2(tmp_path, capsys, argv, words):
    path = tmp_path / "arm.urdf.xacro"
    path.write_text(_ARGS_ARM)
    assert main(["plan", "--urdf", str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_xacro_args_on_a_plain_urdf_are_refused(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_plain_arm("x.stl"))
    with pytest.raises(RobotModelError, match="not a .xacro file"):
        load_robot(urdf, allow_xacro=True, xacro_args=(("a", "1"),))
    with pytest.raises(RobotModelError, match="a robot name, not a .xacro file"):
        load_robot("kr5", allow_xacro=True, xacro_args=(("a", "1"),))


# --- package:// stays inside its package ----------------------------------------------------------


@pytest.mark.parametrize("uri", [
    "package://mypkg/../../secret.txt",
    "package://mypkg/meshes/../../../secret.txt",
    "package://mypkg//etc/hostname",
    "package://../secret.txt",
    "package://./meshes/link.stl",
])
def test_package_uris_cannot_leave_the_package(workspace, monkeypatch, uri):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    (workspace.parent.parent / "secret.txt").write_text("secret")
    with pytest.raises(RobotModelError) as info:
        resolve_package_uri(uri, [workspace.parent])
    assert "leaves the package folder" in str(info.value) or "is not a package name" in str(info.value)
    inside = resolve_package_uri("package://mypkg/urdf/../meshes/link.stl", [workspace.parent])  # may wander inside
    assert inside.resolve() == workspace / "meshes" / "link.stl"


def test_the_viewer_refuses_a_mesh_outside_its_package(workspace, tmp_path, monkeypatch, capsys):
    """``pincal view`` on a URDF whose mesh climbs out of its package: exit 2, one line, no page."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    (workspace.parent / "outside.stl").write_text(_STL)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(_plain_arm("package://mypkg/../outside.stl"))
    out = tmp_path / "v.html"
    assert main(["view", str(urdf), str(urdf), "--package-dir", str(workspace.parent), "--html", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "leaves the package folder of 'mypkg'" in err and not out.exists()
