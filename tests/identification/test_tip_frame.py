"""The tip link frame identified from three targets of a known fixture (``pincal.identification.tip_frame``).

Oracle: a simulated campaign whose truth is a perturbed robot with its tip
frame moved too, the fixture's designed target positions known exactly, and
Pinocchio's forward kinematics of the written URDF against the truth's.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pinocchio as pin
import pytest

from pincal.cli import main
from pincal.errors import FixtureFileError, PincalWarning
from pincal.exports.urdf import write_calibrated_urdf
from pincal.identification.tip_frame import Fixture, fit_tip_frame, read_fixture, tip_urdf_edit
from pincal.measurements import BASE, POSE, Measurements, write_measurements
from pincal.pipeline import calibrate
from pincal.robot.load import load_robot
from pincal.simulation import perturb_robot, random_device_in_root, sweep_angles
from pincal.util.noise import sample_noise

NAMES = ("smr1", "smr2", "smr3")
#: Designed target positions in the tip link frame [m] (a three-nest fixture).
DESIGNED = np.array([[0.05, 0.03, 0.08], [-0.04, 0.035, 0.08], [0.0, -0.045, 0.095]])
#: How the truth's tip fixed joint differs from the nominal one (v [m], ω [rad]).
TIP_TWIST = pin.Motion(np.array([4e-4, -3e-4, 5e-4]), np.deg2rad([0.1, -0.08, 0.12]))


def _campaign(truth, seed=0, points=18, noise=1e-5, poses=6):
    """Base points, one sweep per joint and a few poses; every configuration
    measured on each target (rows configuration-major); the device placement."""
    rng = np.random.default_rng(seed)
    n = truth.n_joints
    blocks, kinds = [], []
    for j in range(n):
        angles = sweep_angles(truth.lower[j], truth.upper[j], points)
        q = np.zeros((len(angles), n))
        q[:, j] = angles
        blocks.append(q)
        kinds.append(np.full(len(angles), j))
    blocks.append(rng.uniform(truth.lower / 2, truth.upper / 2, (poses, n)))
    kinds.append(np.full(poses, POSE))
    q, kind = np.vstack(blocks), np.concatenate(kinds)
    tip = truth.tip_placement()
    in_last = [tip.act(p) for p in DESIGNED]
    root = np.stack([truth.chain().points(q, p) for p in in_last], axis=1).reshape(-1, 3)
    n_base = 24
    radius, angle = rng.uniform(0.25, 0.6, n_base), rng.uniform(-np.pi, np.pi, n_base)
    base = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(n_base)])
    device = random_device_in_root(rng)
    every = np.vstack([base, root])
    points_device = (every - device[:3, 3]) @ device[:3, :3] + sample_noise(rng, every.shape, noise, "uniform")
    t = len(NAMES)
    meas = Measurements(
        joint_names=truth.joint_names,
        kind=np.concatenate([np.full(n_base, BASE), np.repeat(kind, t)]),
        q=np.vstack([np.full((n_base, n), np.nan), np.repeat(q, t, axis=0)]),
        points=points_device,
        source_lines=np.zeros(len(every), dtype=int),
        target=np.concatenate([np.full(n_base, -1), np.tile(np.arange(t), len(q))]),
        targets=NAMES,
    )
    return meas, device


#: A TCP two fixed joints from the KR5's last link (link_6 -> tool0 -> tcp): the
#: edited fixed joint's parent is not the last joint's frame.
TCP = """  <link name="tcp"/>
  <joint name="tool0-tcp" type="fixed">
    <parent link="tool0"/>
    <child link="tcp"/>
    <origin xyz="0.01 -0.02 0.15" rpy="0.3 -0.2 0.1"/>
  </joint>
"""


def _kr5_with_tcp(folder) -> str:
    path = folder / "kr5_tcp.urdf"
    path.write_text(load_robot("kr5").urdf_path.read_text().replace("</robot>", TCP + "</robot>"))
    return str(path)


def _truth(name, tip):
    robot = load_robot(name, tip=tip)
    truth, _ = perturb_robot(robot, seed=1)  # moves every chain joint placement, the KR5's tip frame with it
    if tip is not None:
        model = truth.model.copy()
        fid = model.getFrameId(tip, pin.FrameType.BODY)
        model.frames[fid].placement = model.frames[fid].placement * pin.exp6(TIP_TWIST)
        truth = truth.with_model(model)
    return robot, truth


@pytest.fixture(scope="module", params=[("kr5", None), ("ur5", "tool0"), ("kr5_tcp", "tcp")],
                ids=["kr5-link_6", "ur5-tool0", "kr5-tcp"])
def case(request, tmp_path_factory):
    name, tip = request.param
    if name == "kr5_tcp":
        name = _kr5_with_tcp(tmp_path_factory.mktemp("urdf"))
    robot, truth = _truth(name, tip)
    meas, device = _campaign(truth)
    cal = calibrate(meas, robot)
    fit = fit_tip_frame(cal, Fixture(NAMES, DESIGNED, (2, 3, 4)))
    targets = dict(zip(NAMES, cal.points_in_last))
    folder = tmp_path_factory.mktemp(robot.name)
    paths = {}
    for label, tip in (("nominal", None), ("fixture", fit)):
        paths[label] = folder / f"{label}.urdf"
        write_calibrated_urdf(cal, paths[label], targets=targets, tip=tip)
    return robot, truth, device, cal, fit, paths


def _frames(path_or_model, robot, q, names):
    """(N, len(names), 4, 4) Pinocchio placements of ``names`` in the model's root at readings ``q``."""
    model = pin.buildModelFromUrdf(str(path_or_model)) if not isinstance(path_or_model, pin.Model) else path_or_model
    data = model.createData()
    out = np.empty((len(q), len(names), 4, 4))
    for k, qc in enumerate(q):
        full = pin.neutral(model)
        full[robot.q_indices] = qc
        pin.framesForwardKinematics(model, data, full)
        out[k] = [data.oMf[model.getFrameId(n)].homogeneous for n in names]
    return out


def _rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def test_tip_frame_with_fixture_is_as_good_as_the_measured_points(case):
    robot, truth, device, cal, fit, paths = case
    q = np.random.default_rng(7).uniform(robot.lower, robot.upper, (25, robot.n_joints))
    point_names = [f"measured_point_{n}" for n in NAMES]
    truth_tip = np.linalg.inv(device) @ _frames(truth.model, truth, q, [robot.tip_frame])[:, 0]  # device frame
    truth_points = np.einsum("nij,tj->nti", truth_tip[:, :3, :3], DESIGNED) + truth_tip[:, None, :3, 3]
    errors = {}
    for label, path in paths.items():
        frames = cal.base_in_device @ _frames(path, robot, q, point_names + [robot.tip_frame])
        point_rms = _rms(np.linalg.norm(frames[:, :3, :3, 3] - truth_points, axis=2))
        tip = frames[:, 3]
        position = _rms(np.linalg.norm(tip[:, :3, 3] - truth_tip[:, :3, 3], axis=1))
        rotation = _rms([np.linalg.norm(pin.log3(a[:3, :3].T @ b[:3, :3])) for a, b in zip(tip, truth_tip)])
        errors[label] = (point_rms, position, rotation)
    (p_nom, tip_nom, rot_nom), (p_fix, tip_fix, rot_fix) = errors["nominal"], errors["fixture"]
    print(f"{robot.name} {robot.tip_frame}: targets RMS {p_fix * 1e3:.4f} mm; tip frame without fixture "
          f"{tip_nom * 1e3:.4f} mm {np.rad2deg(rot_nom):.4f} deg, "
          f"with {tip_fix * 1e3:.4f} mm {np.rad2deg(rot_fix):.5f} deg")
    assert p_fix == pytest.approx(p_nom, rel=1e-6)  # the measured points do not move
    assert p_fix < 2e-5
    assert tip_fix < 2 * p_fix
    assert np.rad2deg(rot_fix) < 0.01
    assert tip_nom > 30 * tip_fix and tip_nom > 1e-4  # the nominal tip offset's error, shown
    assert rot_nom > 10 * rot_fix


def test_written_urdf_puts_the_tip_where_identified_and_keeps_the_points(case):
    robot, truth, device, cal, fit, paths = case
    q = np.random.default_rng(8).uniform(robot.lower, robot.upper, (10, robot.n_joints))
    names = [f"measured_point_{n}" for n in NAMES] + [robot.tip_frame]
    nominal, fixture = (_frames(paths[k], robot, q, names) for k in ("nominal", "fixture"))
    np.testing.assert_allclose(fixture[:, :3, :3, 3], nominal[:, :3, :3, 3], rtol=0, atol=1e-9)
    last = cal.chain.joint_frames(q)[:, -1]  # the calibrated last joint frame, root = base frame B
    np.testing.assert_allclose(
        last, _frames(paths["nominal"], robot, q, [robot.model.names[robot.joint_ids[-1]]])[:, 0], rtol=0, atol=1e-9)
    identified = last @ fit.tip_in_last
    edit = tip_urdf_edit(robot, cal.chain.placements[-1], {}, fit.tip_in_last)
    tolerance = 1e-9 + edit.dropped_offset + edit.dropped_tilt * 0.2
    np.testing.assert_allclose(fixture[:, 3, :3, 3], identified[:, :3, 3], rtol=0, atol=tolerance)
    turn = [np.linalg.norm(pin.log3(a[:3, :3].T @ b[:3, :3])) for a, b in zip(fixture[:, 3], identified)]
    assert max(turn) <= edit.dropped_tilt + 1e-9
    if edit.fixed_joint is None:  # the KR5: a screw along the axis; what it leaves out is noise
        assert edit.dropped_offset < 2e-5 and np.rad2deg(edit.dropped_tilt) < 0.01
    else:
        assert edit.dropped_offset == 0.0 and edit.dropped_tilt == 0.0


def test_only_the_tip_origin_changes(case):
    robot, truth, device, cal, fit, paths = case

    def strip(text):
        return text.split("-->", 1)[1].splitlines()  # after the provenance comment

    nominal, fixture = (strip(paths[k].read_text()) for k in ("nominal", "fixture"))
    assert len(nominal) == len(fixture)
    changed = [(a.strip(), b.strip()) for a, b in zip(nominal, fixture) if a != b]
    assert all(a.startswith("<origin ") and b.startswith("<origin ") for a, b in changed)
    if robot.tip_frame != "link_6":  # one fixed joint's origin: the one whose child is the tip
        assert len(changed) == 1
        at = fixture.index(next(line for line in fixture if line.strip() == changed[0][1]))
        joint = {"tool0": "wrist_3_link-tool0_fixed_joint", "tcp": "tool0-tcp"}[robot.tip_frame]
        assert f'name="{joint}"' in "".join(fixture[at - 3:at + 3])
    else:  # KR5: joint_a6's origin, and the measured points re-expressed in its new frame
        assert len(changed) == 1 + len(NAMES)
        assert "<axis xyz=\"0 0 1\"/>" in paths["fixture"].read_text()
    assert "is identified from 3 targets" in paths["fixture"].read_text()
    assert "is not measured" in paths["nominal"].read_text()


def test_kabsch_recovers_a_known_placement_from_three_points():
    rng = np.random.default_rng(3)
    placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.1)

    class Cal:  # what fit_tip_frame reads of a calibration
        robot = load_robot("ur5", tip="tool0")
        chain = robot.chain()
        measurements = Measurements(("a",), np.zeros(1, int), np.zeros((1, 1)), np.zeros((1, 3)), np.zeros(1, int),
                                    targets=NAMES)
        points_in_last = np.array([placement.act(p) for p in DESIGNED])

    fit = fit_tip_frame(Cal, Fixture(NAMES[::-1], DESIGNED[::-1], (2, 3, 4)))
    np.testing.assert_allclose(fit.tip_in_last, placement.homogeneous, atol=1e-12)
    assert fit.rms < 1e-12 and np.linalg.det(fit.tip_in_last[:3, :3]) > 0
    Cal.points_in_last = Cal.points_in_last + [[0, 0, 0], [0, 0, 0], [1e-4, 0, 0]]  # a drawing 0.1 mm off
    assert 2e-5 < fit_tip_frame(Cal, Fixture(NAMES, DESIGNED, (2, 3, 4))).rms < 1e-4
    with pytest.raises(FixtureFileError, match="3 or more"):
        fit_tip_frame(Cal, Fixture(NAMES[:2], DESIGNED[:2], (2, 3)))
    line = np.array([[0, 0, 0.1], [0, 0, 0.2], [0, 1e-4, 0.3]])
    with pytest.raises(FixtureFileError, match="collinear"):
        fit_tip_frame(Cal, Fixture(NAMES, line, (2, 3, 4)))
    with pytest.raises(FixtureFileError, match="'smr9' is not measured") as info:
        fit_tip_frame(Cal, Fixture(("smr1", "smr9", "smr3"), DESIGNED, (2, 3, 4), "f.csv"))
    assert (info.value.path, info.value.line) == ("f.csv", 3)


def test_a_joint_frame_tip_off_its_axis_is_warned_about():
    kr5 = load_robot("kr5")  # tip link_6: the last joint's frame, axis z
    screw = pin.SE3(pin.exp3(np.array([0, 0, 0.7])), np.array([0, 0, 0.01]))

    class Cal:
        robot, chain = kr5, kr5.chain()
        measurements = Measurements(("a",), np.zeros(1, int), np.zeros((1, 1)), np.zeros((1, 3)), np.zeros(1, int),
                                    targets=NAMES)
        points_in_last = np.array([screw.act(p) for p in DESIGNED])

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(fit_tip_frame(Cal, Fixture(NAMES, DESIGNED, (2, 3, 4))).tip_in_last,
                                   screw.homogeneous, atol=1e-12)
    tilted = screw * pin.SE3(pin.exp3(np.deg2rad([0.1, 0, 0])), np.zeros(3))
    Cal.points_in_last = np.array([tilted.act(p) for p in DESIGNED])
    with pytest.warns(PincalWarning, match=r"0\.100 deg tilted from the joint axis"):
        fit_tip_frame(Cal, Fixture(NAMES, DESIGNED, (2, 3, 4)))


def test_read_fixture_units_and_errors(tmp_path):
    good = tmp_path / "fixture.csv"
    good.write_text("# three nests\n# units: length=mm\ntarget,x,y,z\n\n"
                    "smr1,50,30,80\nsmr2,-40,35,80\n# x\nsmr3,0,-45,95\n")
    fixture = read_fixture(good)
    assert fixture.names == NAMES and fixture.lines == (5, 6, 8)
    np.testing.assert_allclose(fixture.points, DESIGNED, rtol=0, atol=1e-15)
    bad = {
        "target,x,y\nsmr1,1,2\n": (1, "header"),
        "target,x,y,z\nsmr1,1,2,zz\n": (2, "'zz' is not a number"),
        "target,x,y,z\nsmr1,1,2,3\nsmr1,1,2,4\n": (3, "given twice"),
        "# units: length=in\ntarget,x,y,z\n": (1, "unknown length unit"),
        "# units: length=mm angle=grad\ntarget,x,y,z\n": (1, "unknown angle unit"),
        "target,x,y,z\n# units: length=mm\nsmr1,1,2,3\n": (2, "before the header"),
        "target,x,y,z\nsmr 1,1,2,3\n": (2, "target name"),
        "target,x,y,z\nsmr1,1,2,3,4\n": (2, "4 cells"),
        "target,x,y,z\nsmr1,1,nan,3\n": (2, "not a finite number"),
        "target,x,y,z\n": (None, "no target rows"),
    }
    for text, (line, words) in bad.items():
        good.write_text(text)
        with pytest.raises(FixtureFileError, match=words) as info:
            read_fixture(good)
        assert (info.value.path, info.value.line) == (str(good), line), text


def test_cli_identify_with_and_without_fixture(tmp_path, capsys):
    robot, truth = _truth("ur5", "tool0")
    meas, _ = _campaign(truth, points=12, poses=0)
    write_measurements(meas, tmp_path / "meas.csv")
    fixture = tmp_path / "fixture.csv"
    fixture.write_text("# units: length=mm\ntarget,x,y,z\n" + "".join(
        f"{n},{x * 1e3:g},{y * 1e3:g},{z * 1e3:g}\n" for n, (x, y, z) in zip(NAMES, DESIGNED)))
    common = ["identify", str(tmp_path / "meas.csv"), "--robot", "ur5", "--tip", "tool0", "--no-refine"]
    assert main(common + ["--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "tip link tool0 is not measured: its frame stays nominal" in out and "--fixture" in out
    assert main(common + ["--out", str(tmp_path / "b"), "--fixture", str(fixture)]) == 0
    out = capsys.readouterr().out
    assert "tip frame tool0 is identified from 3 targets of the fixture fixture.csv" in out
    assert "identified from 3 targets" in (tmp_path / "b" / "calibrated.urdf").read_text()
    report_a, report_b = (json.loads((tmp_path / d / "report.json").read_text()) for d in "ab")
    assert report_a["tip_frame"]["identified"] is False and "--fixture" in report_a["tip_frame"]["note"]
    assert report_b["tip_frame"]["identified"] is True and report_b["tip_frame"]["targets"] == list(NAMES)
    assert report_b["tip_frame"]["fit_rms_m"] < 1e-4
    fixture.write_text("target,x,y,z\nsmr1,0.05,0.03,0.08\nsmr2,-0.04,0.035,0.08\n")
    assert main(common + ["--out", str(tmp_path / "c"), "--fixture", str(fixture)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "3 or more" in err and not (tmp_path / "c").exists()
