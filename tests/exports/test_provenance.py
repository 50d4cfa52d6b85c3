"""The provenance comment names the file the user gave: for xacro input, the xacro file, its SHA-256 and the
arguments, never the temporary expansion."""

from __future__ import annotations

import hashlib

from lxml import etree

from pincal.cli import main
from pincal.exports.provenance import PROVENANCE_MARKER

_XACRO = """<?xml version="1.0"?>
<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="reach" default="0.3"/>
  <xacro:property name="L" value="$(arg reach)"/>
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.05 0 ${L}" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="${L} 0.02 0" rpy="0 0.1 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
</robot>
"""


def _comment(urdf) -> str:
    tree = etree.parse(str(urdf))
    texts = [c.text for c in tree.getroot().itersiblings(preceding=True) if isinstance(c, etree._Comment)]
    texts += [c.text for c in tree.getroot().iter(etree.Comment)]
    [text] = [t for t in texts if PROVENANCE_MARKER in t]
    return " ".join(text.split())


def test_calibrated_urdf_of_a_xacro_names_the_xacro_its_hash_and_arguments(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "arm.urdf.xacro").write_text(_XACRO)
    robot = ["--urdf", "arm.urdf.xacro", "--allow-xacro", "--xacro-arg", "reach:=0.42"]
    assert main(["simulate", *robot, "--out", "m.csv", "--points", "12", "--base-points", "6"]) == 0
    assert main(["identify", "m.csv", *robot, "--out", "out"]) == 0
    capsys.readouterr()
    text = _comment(tmp_path / "out" / "calibrated.urdf")
    digest = hashlib.sha256((tmp_path / "arm.urdf.xacro").read_bytes()).hexdigest()
    assert f"Nominal, as in the expansion of arm.urdf.xacro (SHA-256 {digest}; xacro arguments reach:=0.42)" in text
    assert "arm-" not in text  # the temporary expansion, named arm-<hash>.urdf, is not mentioned

