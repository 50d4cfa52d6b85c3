"""Corrected URDF: round trip through Pinocchio's URDF parser, and nothing else changed."""

from __future__ import annotations

import difflib
import hashlib
import re
from datetime import datetime, timezone
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import pincal
from helpers import _calibrate, pinocchio_points, robot, urdf_measured_points
from pincal.errors import RobotModelError
from pincal.exports.urdf import MEASURED_POINT, write_calibrated_urdf, write_chain_urdf
from pincal.geometry.kinematics import SerialChain
from pincal.measurements import write_measurements
from pincal.robot.load import load_robot
from pincal.simulation import random_configurations, truth_chain

ROBOTS = ["kr5", "ur5", "ur10", "panda"]


def _truth_in_base(truth, campaign, cal, q):
    base = truth_chain(truth, campaign.point_in_last, cal).base
    inv = np.linalg.inv(base)
    return pinocchio_points(truth, q, campaign.point_in_last) @ inv[:3, :3].T + inv[:3, 3]


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("locks", ["zero", "random"])
def test_round_trip_noise_free(tmp_path, name, locks):
    nominal = robot(name)
    lock = None if locks == "zero" else tuple(np.random.default_rng(7).uniform(nominal.lower, nominal.upper) * 0.7)
    nominal, truth, campaign, cal = _calibrate(name, 0.0, seed=11, lock=lock)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    q = random_configurations(nominal, 1000, np.random.default_rng(12))
    err = np.linalg.norm(urdf_measured_points(path, nominal.joint_names, q) - _truth_in_base(truth, campaign, cal, q),
                         axis=1)
    assert err.max() < 1e-9


@pytest.mark.parametrize("name", ROBOTS)
def test_round_trip_noisy_far_better_than_nominal(tmp_path, name):
    nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=21)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    q = random_configurations(nominal, 1000, np.random.default_rng(22))
    truth_pts = _truth_in_base(truth, campaign, cal, q)
    calibrated = np.linalg.norm(urdf_measured_points(path, nominal.joint_names, q) - truth_pts, axis=1)
    nominal_err = np.linalg.norm(nominal.chain().points(q, cal.point_in_last) - truth_pts, axis=1)

    def rms(e):
        return np.sqrt(np.mean(e**2))

    print(f"{name}: nominal RMS {rms(nominal_err) * 1e3:.3f} mm, calibrated RMS {rms(calibrated) * 1e3:.4f} mm")
    assert rms(calibrated) * 20 < rms(nominal_err)


def _elements(tree):
    """Every element as (path, attributes, text) — a comparable snapshot."""
    out = []
    for el in tree.iter():
        if isinstance(el, etree._Comment):
            out.append(("comment", el.text))
            continue
        out.append((tree.getpath(el), dict(el.attrib), (el.text or "").strip()))
    return out


@pytest.mark.parametrize("name", ROBOTS)
def test_only_chain_origins_and_measured_point_change(tmp_path, name):
    nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=31)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    before = etree.parse(str(nominal.urdf_path), parser)
    after = etree.parse(str(path), parser)
    chain_origins = {
        before.getpath(j.find("origin")) for j in before.getroot().findall("joint")
        if j.get("name") in nominal.joint_names
    }
    old, new = _elements(before), _elements(after)
    # The new tree is the old one plus the measured_point link and joint at the end.
    added = new[len(old):]
    assert {a[0].rsplit("/", 1)[-1].split("[")[0] for a in added if a[0] != "comment"} == {
        "link", "joint", "parent", "child", "origin"}
    assert any(a[1].get("name") == MEASURED_POINT for a in added)
    changed = [o[0] for o, n in zip(old, new) if o != n]
    assert set(changed) == chain_origins
    # Chain joints keep their axes, limits, types; no <calibration> tag appears.
    assert after.getroot().findall(".//calibration") == before.getroot().findall(".//calibration")
    # Every written origin translation stays within 2 m.
    for joint in after.getroot().findall("joint"):
        origin = joint.find("origin")
        if origin is not None and origin.get("xyz"):
            assert np.linalg.norm([float(v) for v in origin.get("xyz").split()]) < 2.0


@pytest.mark.parametrize("name", ROBOTS)
def test_meshes_still_resolve(tmp_path, name):
    nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=41)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path)
    model = pin.buildModelFromUrdf(str(path))
    geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, package_dirs=list(nominal.package_dirs))
    assert geom.ngeoms > 0
    for g in geom.geometryObjects:
        if g.meshPath:
            from pathlib import Path

            assert Path(g.meshPath).is_file(), g.meshPath


def _joint_rpy(path, name) -> np.ndarray:
    """(3,) the rpy numbers a URDF writes for joint ``name`` (urdf_parser_py: an independent reader)."""
    from urdf_parser_py.urdf import URDF

    return np.array(URDF.from_xml_string(path.read_bytes()).joint_map[name].origin.rpy, dtype=float)


@pytest.mark.parametrize("joint,turn", [
    ("joint_a1", (0.002, 0.0, 0.0)),  # the file says rpy="π 0 0": roll past π, written near π
    ("joint_a1", (-0.001, 0.003, -0.002)),
    ("joint_a5", (0.0, 0.002, 0.0)),  # rpy="0 π/2 0": pitch past π/2, the other triple
    ("joint_a5", (0.003, -0.002, 0.0)),
    ("joint_a3", (0.0, 0.0, 0.01)),  # rpy="0 0 0", 0.57°
])
def test_a_rotation_within_a_degree_is_written_in_the_files_branch(tmp_path, joint, turn):
    kr5 = robot("kr5")
    model = kr5.model.copy()
    jid = model.getJointId(joint)
    model.jointPlacements[jid] = model.jointPlacements[jid] * pin.SE3(pin.exp3(np.array(turn)), np.zeros(3))
    path = tmp_path / "calibrated.urdf"
    write_chain_urdf(kr5, kr5.with_model(model).chain(), path)
    old, new = _joint_rpy(kr5.urdf_path, joint), _joint_rpy(path, joint)
    assert np.abs(new - old).max() < 2 * np.abs(turn).max(), (old, new)  # small changes of the file's numbers
    again = pin.buildModelFromUrdf(str(path))
    assert np.allclose(again.jointPlacements[again.getJointId(joint)].rotation, model.jointPlacements[jid].rotation,
                       rtol=0, atol=1e-12)


def test_a_rotation_far_from_the_files_is_written_as_pinocchio_reads_it(tmp_path):
    kr5 = robot("kr5")
    model = kr5.model.copy()
    jid = model.getJointId("joint_a1")
    model.jointPlacements[jid] = model.jointPlacements[jid] * pin.SE3(pin.exp3(np.array([0.1, 0, 0])), np.zeros(3))
    path = tmp_path / "calibrated.urdf"
    write_chain_urdf(kr5, kr5.with_model(model).chain(), path)
    expected = pin.rpy.matrixToRpy(model.jointPlacements[jid].rotation)
    np.testing.assert_allclose(_joint_rpy(path, "joint_a1"), expected, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- minimal diff


WHEN = datetime(2026, 3, 4, 5, 6, 7, tzinfo=timezone.utc)
_VALUES = re.compile(r"""\b(xyz|rpy)(\s*=\s*)(["'])[^"']*\3""")


def _masked(line: str) -> str:
    """A line with its xyz/rpy values blanked: what must not change."""
    return _VALUES.sub(r"\1\2\3\3", line)


def _diff_blocks(before: str, after: str):
    """difflib opcodes on lines (ends kept), without the equal blocks."""
    a, b = before.splitlines(True), after.splitlines(True)
    ops = difflib.SequenceMatcher(None, a, b, autojunk=False).get_opcodes()
    return a, b, [op for op in ops if op[0] != "equal"]


def _chain_origin_lines(path, joint_names) -> set[int]:
    """0-based lines of the chain joints' <origin> start tags (lxml's sourceline: one-line tags)."""
    tree = etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True))
    return {j.find("origin").sourceline - 1 for j in tree.getroot().findall("joint") if j.get("name") in joint_names}


def _check_minimal_diff(nominal_text, written, origin_lines, n_frames, comment_after):
    """Only origin lines change (values only), plus the comment and the frame block."""
    a, b, ops = _diff_blocks(nominal_text, written)
    replaced, inserted = set(), []
    for tag, i1, i2, j1, j2 in ops:
        assert tag in ("replace", "insert"), (tag, a[i1:i2])
        if tag == "replace":  # difflib may fold an insertion after the last origin line in
            assert i2 - i1 <= j2 - j1 and set(range(i1, i2)) <= origin_lines, (a[i1:i2], b[j1:j2])
            for old, new in zip(a[i1:i2], b[j1:j2]):
                assert _masked(old) == _masked(new) and "<origin" in old
            replaced |= set(range(i1, i2))
            i1, j1 = i2, j1 + i2 - i1
        if j2 > j1:
            inserted.append((i1, "".join(b[j1:j2])))
    assert replaced == origin_lines
    assert len(inserted) == 2
    (at_comment, comment), (at_block, block) = inserted
    assert at_comment == comment_after and comment.startswith("<!--") and comment.rstrip().endswith("-->")
    assert a[at_block].strip() == "</robot>"
    assert block.count("<link ") == n_frames and block.count("</joint>") == n_frames
    return comment, block


@pytest.mark.parametrize("name", ["kr5", "ur5", "panda"])
def test_written_urdf_is_a_minimal_diff(tmp_path, name):
    nominal, truth, campaign, cal = _calibrate(name, 1e-5, seed=61)
    source = tmp_path / "sweeps--run-.csv"  # '--' is illegal in XML comments
    write_measurements(campaign.measurements, source)
    path = tmp_path / "calibrated.urdf"
    write_calibrated_urdf(cal, path, source=source, when=WHEN)
    before_bytes, after_bytes = nominal.urdf_path.read_bytes(), path.read_bytes()
    before, after = before_bytes.decode(), after_bytes.decode()
    assert after_bytes.endswith(b"\n") == before_bytes.endswith(b"\n")
    assert before.splitlines()[0].startswith("<?xml") and after.splitlines()[0] == before.splitlines()[0]
    lines = _chain_origin_lines(nominal.urdf_path, nominal.joint_names)
    comment, block = _check_minimal_diff(before, after, lines, 1, comment_after=1)
    # Provenance: version, file name, its hash, date, what stayed nominal.
    text = " ".join(comment.split())
    assert f"pincal {pincal.__version__}" in text and "2026-03-04T05:06:07Z" in text
    assert hashlib.sha256(source.read_bytes()).hexdigest() in text and "sweeps- -run-.csv" in text
    assert f"tip link {nominal.tip_frame}" in text and "nominal relative to the measured point" in text
    assert "--" not in comment[4:-4] and all(n in text for n in nominal.joint_names)
    # The block is indented like the file's top-level elements and their children.
    top_indent = re.match(r"\s*", before.splitlines()[etree.parse(str(nominal.urdf_path)).getroot()[-1].sourceline - 1])
    block_lines = block.splitlines()
    assert block_lines[0] == f'{top_indent.group()}<link name="{MEASURED_POINT}"/>'
    assert block_lines[-1] == f"{top_indent.group()}</joint>"
    # Pinocchio reads it, and its kinematics are the calibration's.
    q = random_configurations(nominal, 200, np.random.default_rng(62))
    np.testing.assert_allclose(urdf_measured_points(path, nominal.joint_names, q), cal.predict(q), atol=1e-10, rtol=0)


def test_default_source_is_the_measurement_file(tmp_path):
    nominal, truth, campaign, cal = _calibrate("kr5", 1e-5, seed=63)
    source = tmp_path / "kr5.csv"
    write_measurements(campaign.measurements, source)
    cal = dataclasses_replace(cal, measurements=dataclasses_replace(cal.measurements, source=str(source)))
    write_calibrated_urdf(cal, tmp_path / "a.urdf")
    assert hashlib.sha256(source.read_bytes()).hexdigest() in (tmp_path / "a.urdf").read_text()
    write_calibrated_urdf(dataclasses_replace(cal, measurements=campaign.measurements), tmp_path / "b.urdf")
    assert "not read from a file (no hash)" in " ".join((tmp_path / "b.urdf").read_text().split())


def dataclasses_replace(obj, **changes):
    import dataclasses

    return dataclasses.replace(obj, **changes)


def test_recalibrating_a_calibrated_urdf_replaces_comment_and_frame(tmp_path):
    nominal, truth, campaign, cal = _calibrate("ur5", 1e-5, seed=64)
    first = tmp_path / "first.urdf"
    write_calibrated_urdf(cal, first, when=WHEN)
    again = load_robot(first)
    assert again.joint_names == nominal.joint_names
    cal2 = SimpleNamespace(robot=again, joint_errors=None, chain=truth.chain(), point_in_last=cal.point_in_last * 1.01,
                           measurements=SimpleNamespace(source="<memory>", targets=(), base_frame="plane"))
    second = tmp_path / "second.urdf"
    write_calibrated_urdf(cal2, second, when=datetime(2027, 1, 1, tzinfo=timezone.utc))
    text = second.read_text()
    assert text.count("Calibrated by pincal") == 1 and "2027-01-01T00:00:00Z" in text
    assert text.count(f'<link name="{MEASURED_POINT}"/>') == 1
    # Against the first file: the comment's date line, the origins, the point's line.
    a, b, ops = _diff_blocks(first.read_text(), text)
    comment_end = next(i for i, line in enumerate(a) if "-->" in line)
    changed = [i for tag, i1, i2, j1, j2 in ops for i in range(i1, i2)]
    assert all("<origin" in a[i] or 1 <= i <= comment_end for i in changed), [a[i] for i in changed]
    assert 1 in changed and all(tag == "replace" for tag, *_ in ops)
    model = pin.buildModelFromUrdf(str(second))
    frame = model.frames[model.getFrameId(MEASURED_POINT)]
    np.testing.assert_allclose(frame.placement.translation, cal2.point_in_last, atol=1e-15)


# A URDF written by hand: single quotes, a multi-line origin with rpy first, a
# comment holding an origin tag inside a chain joint, a joint without origin,
# an origin without rpy, a visual origin that must stay.
SYNTHETIC = """<?xml version='1.0' encoding='UTF-8'?>
<!-- hand-written test robot -->
<robot name='synthetic'>
\t<link name='base'>
\t\t<visual><origin xyz='9 9 9'/><geometry><box size='0.1 0.1 0.1'/></geometry></visual>
\t</link>
\t<link name='l1'/>
\t<link name='l2'/>
\t<link name='l3'/>
\t<joint name='j1' type='revolute'>
\t\t<!-- was: <origin xyz="1 2 3"/> -->
\t\t<origin
\t\t    rpy='0.1 0.2 0.3'
\t\t    xyz='0 0 0.5' />
\t\t<parent link='base'/> <child link='l1'/>
\t\t<axis xyz='0 0 1'/><limit lower='-3' upper='3' effort='1' velocity='1'/>
\t</joint>
\t<joint name='j2' type='revolute'>
\t\t<parent link='l1'/>
\t\t<child link='l2'/>
\t\t<axis xyz='0 1 0'/><limit lower='-3' upper='3' effort='1' velocity='1'/>
\t</joint>
\t<joint name="j3" type="revolute">
\t\t<origin xyz="0.3 0 0"/>
\t\t<parent link="l2"/>
\t\t<child link="l3"/>
\t\t<axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
\t</joint>
</robot>"""


def _perturbed(chain: SerialChain, seed: int) -> SerialChain:
    rng = np.random.default_rng(seed)
    moved = [p @ pin.exp6(pin.Motion(rng.normal(0, 0.01, 6))).homogeneous for p in chain.placements]
    return SerialChain(np.array(moved), chain.axes)


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
@pytest.mark.parametrize("final", ["", "\n"])
def test_synthetic_urdf_only_real_tags_change(tmp_path, newline, final):
    nominal_text = SYNTHETIC.replace("\n", newline) + final.replace("\n", newline)
    src = tmp_path / "synthetic.urdf"
    src.write_bytes(nominal_text.encode())
    robot = load_robot(src)
    assert robot.joint_names == ("j1", "j2", "j3")
    chain = _perturbed(robot.chain(), 5)
    point = np.array([0.01, 0.02, 0.03])
    out = tmp_path / "out.urdf"
    write_chain_urdf(robot, chain, out, point_in_last=point, comment=" test -- comment ")
    written = out.read_bytes().decode()
    assert written.endswith("</robot>" + final.replace("\n", newline))
    assert ("\r\n" in written) == (newline == "\r\n") and written.count("\n") == written.count(newline)
    a, b, ops = _diff_blocks(nominal_text.replace("\r\n", "\n"), written.replace("\r\n", "\n"))
    # The lines of j1's three-line origin tag and j3's origin change, values only.
    j1 = [i for i, line in enumerate(a) if "<origin" in line and "was:" not in line][1:]
    assert a[j1[0]].strip() == "<origin" and "xyz='0 0 0.5'" in a[j1[0] + 2]
    origin_lines = {j1[0] + 1, j1[0] + 2, a.index('\t\t<origin xyz="0.3 0 0"/>\n')}
    replaced, inserted = set(), {}
    for tag, i1, i2, j1_, j2_ in ops:
        assert tag in ("replace", "insert")
        if tag == "replace":
            replaced |= set(range(i1, i2))
            for old, new in zip(a[i1:i2], b[j1_:j2_], strict=True):
                # j3's origin had no rpy: one is appended, with the tag's quotes.
                assert _masked(new) in (_masked(old), _masked(old).replace('"/>', '" rpy=""/>'))
        else:
            inserted[i1] = b[j1_:j2_]
    assert replaced <= origin_lines and a.index('\t\t<origin xyz="0.3 0 0"/>\n') in replaced
    assert '\t\t<!-- was: <origin xyz="1 2 3"/> -->\n' in b  # the comment's tag stays
    (j3_line,) = [line for line in b if line.startswith('\t\t<origin xyz="') and "rpy=" in line]
    assert re.fullmatch(r'\t\t<origin xyz="[^"]+" rpy="[^"]+"/>\n', j3_line)
    # j2 gets an origin as its first child, indented like its children, in the file's quotes.
    j2_at = a.index("\t<joint name='j2' type='revolute'>\n") + 1
    assert re.fullmatch(r"\t\t<origin xyz='[^']+' rpy='[^']+'/>\n", "".join(inserted.pop(j2_at)))
    # The comment (no '--') after the declaration; the frame block before </robot>, tabs and single quotes.
    assert "".join(inserted.pop(1)) == "<!-- test - - comment -->\n"
    close = len(a) - 1
    assert a[close].startswith("</robot>")
    block = inserted.pop(close)
    assert not inserted
    assert block == [
        f"\t<link name='{MEASURED_POINT}'/>\n",
        f"\t<joint name='{MEASURED_POINT}_joint' type='fixed'>\n",
        "\t\t<parent link='l3'/>\n",
        f"\t\t<child link='{MEASURED_POINT}'/>\n",
        "\t\t<origin xyz='0.01 0.02 0.03' rpy='0 0 0'/>\n",
        "\t</joint>\n",
    ]
    # Pinocchio: the joint placements are the chain's, the visual origin is untouched.
    model = pin.buildModelFromUrdf(str(out))
    for name, placement in zip(robot.joint_names, chain.placements):
        np.testing.assert_allclose(model.jointPlacements[model.getJointId(name)].homogeneous, placement, atol=1e-15)
    np.testing.assert_allclose(model.frames[model.getFrameId(MEASURED_POINT)].placement.translation, point)
    assert "<visual><origin xyz='9 9 9'/>" in written


def test_several_targets_and_unchanged_origins(tmp_path):
    """Named targets get one frame each; origins the chain does not change keep their text."""
    nominal = robot("panda")
    points = {"sphere_a": np.array([0.01, 0.0, 0.1]), "sphere_b": np.array([-0.02, 0.03, 0.12])}
    cal = SimpleNamespace(robot=nominal, joint_errors=None, chain=nominal.chain(), point_in_last=np.zeros(3),
                          measurements=SimpleNamespace(source="<memory>", targets=(), base_frame="plane"))
    path = tmp_path / "targets.urdf"
    write_calibrated_urdf(cal, path, targets=points, when=WHEN)
    before, after = nominal.urdf_path.read_text(), path.read_text()
    a, b, ops = _diff_blocks(before, after)
    assert [tag for tag, *_ in ops] == ["insert", "insert"]  # the comment and the frames, nothing else
    assert "measured point frames measured_point_sphere_a, measured_point_sphere_b" in " ".join(after.split())
    assert f'"{MEASURED_POINT}"' not in after
    model = pin.buildModelFromUrdf(str(path))
    last = model.getJointId(nominal.joint_names[-1])
    for target, point in points.items():
        frame = model.frames[model.getFrameId(f"{MEASURED_POINT}_{target}")]
        assert frame.parentJoint == last
        np.testing.assert_allclose(frame.placement.translation, point, atol=1e-15)
        assert model.existFrame(f"{MEASURED_POINT}_{target}_joint")
    with pytest.raises(ValueError, match="target name"):
        write_calibrated_urdf(cal, tmp_path / "bad.urdf", targets={"a b": np.zeros(3)})
    with pytest.raises(ValueError, match=r"\(3,\) point"):
        write_calibrated_urdf(cal, tmp_path / "bad.urdf", targets={"a": np.zeros(2)})
    assert not (tmp_path / "bad.urdf").exists()


def test_text_that_does_not_parse_to_the_intended_tree_is_not_written(tmp_path, monkeypatch):
    import pincal.exports.urdf as urdf_module

    nominal, truth, campaign, cal = _calibrate("kr5", 1e-5, seed=65)
    path = tmp_path / "calibrated.urdf"
    path.write_text("previous\n")
    real = urdf_module._edit_text
    monkeypatch.setattr(urdf_module, "_edit_text", lambda *a: real(*a).replace('rpy="0 0 0"', 'rpy="0 0 1"', 1))
    with pytest.raises(RobotModelError, match="intended tree"):
        write_calibrated_urdf(cal, path)
    assert path.read_text() == "previous\n" and sorted(p.name for p in tmp_path.iterdir()) == ["calibrated.urdf"]


def test_random_dh_one_line_joints(random_chain, tmp_path):
    """helpers.dh_urdf's URDFs: single quotes, a whole joint on one line, no top-level indentation."""
    nominal = random_chain(3)
    chain = _perturbed(nominal.chain(), 6)
    path = tmp_path / "out.urdf"
    write_chain_urdf(nominal, chain, path, point_in_last=np.array([0.1, 0.0, 0.0]), comment=" c ")
    before, after = nominal.urdf_path.read_text(), path.read_text()
    _check_minimal_diff(before, after, _chain_origin_lines(nominal.urdf_path, nominal.joint_names), 1, 1)
    assert f"<link name='{MEASURED_POINT}'/>\n<joint name='{MEASURED_POINT}_joint' type='fixed'>\n  <parent" in after
    model = pin.buildModelFromUrdf(str(path))
    for name, placement in zip(nominal.joint_names, chain.placements):
        np.testing.assert_allclose(model.jointPlacements[model.getJointId(name)].homogeneous, placement, atol=1e-15)
