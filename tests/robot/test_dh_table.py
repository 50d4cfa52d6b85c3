"""Robots from DH tables: the KR5 and UR5 tables (derived from their URDFs, tests/data/dh/)
give the URDFs' kinematics to 1e-12; the CLI takes ``--dh`` and calibrates the built robot
to its predicted accuracy; every bad table is refused with its file, line and cause."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from helpers import DATA as TESTS_DATA
from helpers import robot, urdf_measured_points
from pincal.cli import main
from pincal.errors import DHTableError, RobotModelError
from pincal.measurements import read_measurements
from pincal.pipeline import calibrate
from pincal.robot.dh_table import (
    DEFAULT_LIMIT,
    TIP_LINK,
    dh_frames,
    load_robot_from_dh,
    read_dh_table,
)
from pincal.robot.load import load_robot
from pincal.simulation import (
    CampaignPlan,
    perturb_robot,
    random_configurations,
    simulate,
    truth_points,
)

DATA = TESTS_DATA / "dh"

#: Placement of DH frame 0 in each URDF's root frame (the tables' comments say why).
FRAME0 = {"kr5": pin.SE3(pin.utils.rotate("x", np.pi), np.array([0.0, 0.0, 0.4])), "ur5": pin.SE3.Identity()}

TABLES = [
    ("kr5", "kr5_classic_mm_deg.csv", "classic"),
    ("kr5", "kr5_modified.csv", "modified"),
    ("ur5", "ur5_classic.csv", "classic"),
    ("ur5", "ur5_modified.csv", "modified"),
]


def _built(tmp_path, table, convention):
    return load_robot_from_dh(DATA / table, convention, out_urdf=tmp_path / "nominal.urdf")


def _placements(rob, q):
    """Chain joint frames and the tip frame (n + 1) in the root frame, by Pinocchio."""
    data = rob.model.createData()
    pin.framesForwardKinematics(rob.model, data, rob.full_configuration(q))
    return [data.oMi[j] for j in rob.joint_ids] + [data.oMf[rob.model.getFrameId(rob.tip_frame)]]


@pytest.mark.parametrize("name, table, convention", TABLES)
def test_built_robot_moves_as_the_urdf(tmp_path, name, table, convention):
    """At 200 random readings, each URDF link frame is a constant transform of the
    built robot's (both on the same link): ``oMi_urdf(q) = F0 · oMi_dh(q) · K_i`` with
    K_i constant to 1e-12, and K_i puts the URDF's joint axis on the built joint's z axis."""
    ref, built = robot(name), _built(tmp_path, table, convention)
    assert built.joint_names == ref.joint_names and built.tip_frame == TIP_LINK
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, (200, ref.n_joints))
    first = None
    for qi in q:
        k = np.array([((FRAME0[name] * b).inverse() * r).homogeneous
                      for b, r in zip(_placements(built, qi), _placements(ref, qi))])
        first = k if first is None else first
        assert np.abs(k - first).max() < 1e-12
    for i, jid in enumerate(ref.joint_ids):
        axis = np.array(ref.model.joints[jid].shortname()[-1] == np.array(["X", "Y", "Z"]), dtype=float)
        assert np.allclose(first[i, :3, :3] @ axis, [0, 0, 1], atol=1e-12)
        assert np.allclose(first[i, :2, 3], 0, atol=1e-12)  # the URDF joint origin is on the built axis


@pytest.mark.parametrize("name, table, convention", TABLES)
def test_built_frames_are_the_tables_product(tmp_path, name, table, convention):
    """Classic: joint i's frame is frame_{i-1} · Rz(θ_i + q_i); modified: it is frame i;
    the flange is frame n; all from the table's own product of elementary transforms."""
    built, dh = _built(tmp_path, table, convention), read_dh_table(DATA / table, convention)
    for qi in np.random.default_rng(2).uniform(-np.pi, np.pi, (50, dh.n_joints)):
        frames = dh_frames(dh, qi)
        placements = _placements(built, qi)
        for i in range(dh.n_joints):
            if convention == "classic":
                expected = frames[i] @ pin.SE3(pin.utils.rotate("z", dh.theta[i] + qi[i]), np.zeros(3)).homogeneous
            else:
                expected = frames[i + 1]
            assert np.abs(placements[i].homogeneous - expected).max() < 1e-12
        assert np.abs(placements[-1].homogeneous - frames[-1]).max() < 1e-12


def test_limits_units_and_defaults(tmp_path):
    kr5 = robot("kr5")
    for table, convention in (("kr5_classic_mm_deg.csv", "classic"), ("kr5_modified.csv", "modified")):
        built = _built(tmp_path, table, convention)
        assert np.allclose(built.lower, kr5.lower, atol=1e-12) and np.allclose(built.upper, kr5.upper, atol=1e-12)
    dh = read_dh_table(DATA / "kr5_classic_mm_deg.csv")
    assert dh.limits_given and dh.a[1] == pytest.approx(0.6, abs=1e-15) and dh.theta[2] == -np.pi / 2
    ur5 = read_dh_table(DATA / "ur5_modified.csv", "modified")
    assert not ur5.limits_given
    assert np.all(ur5.lower == -DEFAULT_LIMIT) and np.all(ur5.upper == DEFAULT_LIMIT)


def test_byte_order_mark_and_odd_file_names(tmp_path):
    path = tmp_path / "my robot & co.csv"
    path.write_text("\ufeff" + "# units: length=mm\njoint,d,theta,a,alpha\nj1,100,0,200,0\nj2,0,0,300,0\n",
                    encoding="utf-8")
    built = load_robot_from_dh(path, out_urdf=tmp_path / "nominal.urdf")
    assert built.name == "my robot & co" and built.model.name == "my_robot___co"
    assert built.reach == pytest.approx(np.hypot(0.1, 0.2) + 0.3)  # joint 2 at (0.2, 0, 0.1), flange 0.3 on


def test_urdf_says_it_was_generated_and_is_the_only_file(tmp_path):
    _built(tmp_path, "ur5_classic.csv", "classic")
    assert [p.name for p in tmp_path.iterdir()] == ["nominal.urdf"]
    text = (tmp_path / "nominal.urdf").read_text()
    assert "Generated by pincal from the classic DH table ur5_classic.csv" in text
    model = pin.buildModelFromUrdf(str(tmp_path / "nominal.urdf"))
    assert all(inertia.mass > 0 for inertia in model.inertias[1:])
    geometry = pin.buildGeomFromUrdf(model, str(tmp_path / "nominal.urdf"), pin.GeometryType.VISUAL)
    assert geometry.ngeoms >= 6


@pytest.mark.parametrize("table, convention", [
    ("kr5_classic_mm_deg.csv", "classic"), ("ur5_modified.csv", "modified"), ("irb140_classic_mm_deg.csv", "classic"),
])
def test_noise_free_round_trip(tmp_path, table, convention):
    nominal = _built(tmp_path, table, convention)
    truth, _ = perturb_robot(nominal, seed=5)
    campaign = simulate(truth, CampaignPlan(noise=0.0), seed=6)
    cal = calibrate(campaign.measurements, nominal)
    q = random_configurations(nominal, 200, np.random.default_rng(7))
    err = np.linalg.norm(cal.predict(q) - truth_points(truth, campaign.point_in_last, cal, q), axis=1)
    assert err.max() < 1e-9


@pytest.mark.parametrize("table, convention", [("kr5_classic_mm_deg.csv", "classic"), ("kr5_modified.csv", "modified")])
def test_cli_simulate_identify_reaches_the_predicted_accuracy(tmp_path, table, convention):
    """``simulate --dh`` then ``identify --dh``: the calibrated URDF's measured point at
    held-out readings is off the truth by the RMS report.json predicts."""
    dh = ["--dh", str(DATA / table), "--dh-convention", convention]
    meas, truth_dir, out = tmp_path / "meas.csv", tmp_path / "truth", tmp_path / "out"
    assert main(["simulate", *dh, "--out", str(meas), "--truth", str(truth_dir), "--noise", "0.01", "--seed", "4"]) == 0
    assert main(["identify", str(meas), *dh, "--out", str(out), "--noise", "0.01"]) == 0
    written = {"calibrated.urdf", "dh.csv", "dh_modified.csv", "dh_standard.csv", "nominal.urdf", "report.json"}
    assert {p.name for p in out.iterdir()} == written | {".pincal-result"}
    nominal = load_robot(out / "nominal.urdf", tip=TIP_LINK)
    report = json.loads((out / "report.json").read_text())
    predicted = report["refinement"]["predicted_position_error_m"]["rms"]
    # The oracle: the truth URDF simulate wrote, under the base convention of the same calibration.
    perturbation = json.loads((truth_dir / "perturbation.json").read_text())
    truth = load_robot(truth_dir / "truth.urdf", tip=TIP_LINK)
    point = np.array(perturbation["point_in_last_joint_m"])
    meas_data = read_measurements(meas, nominal)
    cal = calibrate(meas_data, nominal, noise=1e-5)
    q = random_configurations(nominal, 300, np.random.default_rng(8))
    truth_pts = truth_points(truth, point, cal, q)
    rms = np.sqrt(np.mean(np.sum(
        (urdf_measured_points(out / "calibrated.urdf", nominal.joint_names, q) - truth_pts) ** 2, 1)))
    nominal_rms = np.sqrt(np.mean(np.sum((nominal.chain().points(q, point) - truth_pts) ** 2, 1)))
    print(f"{table}: RMS {rms * 1e3:.5f} mm, predicted {predicted * 1e3:.5f} mm, nominal {nominal_rms * 1e3:.3f} mm")
    assert 0.5 < rms / predicted < 2.0
    assert rms * 100 < nominal_rms


def test_plan_and_view_take_a_table(tmp_path, capsys):
    assert main(["plan", "--dh", str(DATA / "ur5_modified.csv"), "--dh-convention", "modified", "--points", "12"]) == 0
    assert "ur5_modified: 6 sweeps of 12 points" in capsys.readouterr().out
    pytest.importorskip("meshcat")
    built = _built(tmp_path, "kr5_classic_mm_deg.csv", "classic")
    page = tmp_path / "view.html"
    assert main(["view", str(built.urdf_path), "--dh", str(DATA / "kr5_classic_mm_deg.csv"), "--html", str(page)]) == 0
    assert page.stat().st_size > 1000
    assert main(["view", str(built.urdf_path), "--html", str(page)]) == 2


HEADER = "joint,d,theta,a,alpha"
ROW = "j1,0.1,0,0.2,1.5"


@pytest.mark.parametrize("text, line, cause", [
    ("joint,d,theta,a\nj1,0,0,0\n", 1, "expected 'joint,d,theta,a,alpha'"),
    ("joint,d,theta,a,alfa\nj1,0,0,0,0\n", 1, "header 'joint,d,theta,a,alfa'"),
    ("joint,alpha,a,theta,d\nj1,0,0,0,0\n", 1, "--dh-convention modified"),
    (f"{HEADER},lower\nj1,0,0,0,0,-1\n", 1, "both lower and upper"),
    (f"{HEADER}\nj1,0,zero,0,0\n", 2, "column 'theta': 'zero' is not a number"),
    (f"{HEADER}\n{ROW}\nj2,nan,0,0,0\n", 3, "column 'd': 'nan' is not a finite number"),
    (f"{HEADER}\nj1,0,0,inf,0\n", 2, "'inf' is not a finite number"),
    (f"{HEADER}\n{ROW}\n# a comment\nj1,0,0,0,0\n", 4, "joint 'j1' already named at line 2"),
    (f"{HEADER}\n1st,0,0,0,0\n", 2, "joint name '1st'"),
    (f"{HEADER}\n<j>,0,0,0,0\n", 2, "joint name '<j>'"),
    (f"{HEADER}\n,0,0,0,0\n", 2, "joint name ''"),
    (f"{HEADER}\n{ROW}\nflange,0,0,0,0\n", 3, "joint name 'flange' is taken"),
    (f"{HEADER}\nlink_1,0,0,0,0\n", 2, "joint name 'link_1' is taken"),
    (f"{HEADER},lower,upper\nj1,0,0,0,0,1,1\n", 2, "lower limit 1 is not below upper 1"),
    (f"{HEADER}\nj1,0,0,0\n", 2, "4 fields, the header has 5"),
    ("# only a comment\n\n", None, "the table is empty"),
    (f"# units: length=mm angle=deg\n{HEADER}\n", 2, "no joint rows"),
    (f"# units: length=in\n{HEADER}\n{ROW}\n", 1, "unknown length unit 'in'"),
    (f"# units: angle=grad\n{HEADER}\n{ROW}\n", 1, "unknown angle unit 'grad'"),
    (f"# units: length=m time=s\n{HEADER}\n{ROW}\n", 1, "unknown key 'time=s'"),
    (f"# units: length\n{HEADER}\n{ROW}\n", 1, "'length' is not key=value"),
    (f"# units: length=m length=mm\n{HEADER}\n{ROW}\n", 1, "'length' given twice"),
    (f"# units:\n{HEADER}\n{ROW}\n", 1, "empty units line"),
    (f"# units: length=mm\n# units: angle=deg\n{HEADER}\n{ROW}\n", 2, "second units line (first at line 1)"),
    (f"{HEADER}\n# units: length=mm\n{ROW}\n", 2, "units line must come before the header"),
    # Units judged from the values: a link over 10 m, an angle over a full turn, a limit over two.
    (f"{HEADER},lower,upper\nj1,290,0,0,-90,-180,180\nj2,0,-90,270,0,-180,180\n", 2,
     "column 'd' = 290 is read as 290 m (no '# units:' line: metres and radians), a link longer than any "
     "serial arm's (10 m): the table looks like millimetres and degrees: add the line "
     "'# units: length=mm angle=deg' before the header"),
    (f"{HEADER}\nj1,0.29,0,0,-90\n", 2, "column 'alpha' = -90 is read as -90 rad (no '# units:' line: metres "
     "and radians), more than a full turn (2π rad): the table looks like degrees: add the line "
     "'# units: length=m angle=deg'"),
    (f"{HEADER},lower,upper\nj1,0.29,0,0,1.5,-170,170\n", 2, "column 'lower' = -170 is read as -170 rad"),
    (f"# units: length=m\n{HEADER}\nj1,0.29,0,0,0\nj2,0,0,425,0\n", 4, "declared at line 1), a link longer "
     "than any serial arm's (10 m): the table looks like millimetres: write the units line "
     "'# units: length=mm angle=rad'"),
    (f"# units: length=mm angle=deg\n{HEADER}\nj1,0.29,0,0,90\nj2,0,0,0.425,0\n", 1,
     "declared millimetres, but the offsets add up to 0.715 mm: no arm is that small; the values look like "
     "metres: declare length=m"),
    (f"# units: length=mm\n{HEADER}\nj1,29000,0,0,0\n", 3, "is read as 29 m (declared at line 1), a link "
     "longer than any serial arm's (10 m) in mm or any unit pincal reads"),
])
def test_bad_tables_are_refused_with_file_line_and_cause(tmp_path, capsys, text, line, cause):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(DHTableError) as info:
        read_dh_table(path)
    assert (info.value.path, info.value.line) == (str(path), line) and cause in info.value.reason
    assert isinstance(info.value, RobotModelError)
    assert main(["plan", "--dh", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    where = f"{path}:{line}: " if line is not None else f"{path}: "
    assert len(err) == 1 and where in err[0] and cause in err[0]


def test_a_table_in_millimetres_and_degrees_without_its_units_line_runs_nothing(tmp_path, capsys):
    """The KR5 table without its ``# units:`` line: simulate, plan and identify refuse it in one line
    with the line to add, and write nothing."""
    table = tmp_path / "kr5.csv"
    table.write_text("\n".join(line for line in (DATA / "kr5_classic_mm_deg.csv").read_text().splitlines()
                               if not line.startswith("# units:")) + "\n")
    meas = tmp_path / "meas.csv"
    meas.write_text("# pincal-measurements v1\n")
    for argv in (["simulate", "--dh", str(table), "--out", str(tmp_path / "sim.csv")],
                 ["plan", "--dh", str(table)],
                 ["identify", str(meas), "--dh", str(table), "--out", str(tmp_path / "out")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"{table}:6: column 'a' = 180 is read as 180 m" in err[0], err
        assert "add the line '# units: length=mm angle=deg' before the header" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kr5.csv", "meas.csv"]


def test_missing_table_and_nothing_left_behind(tmp_path, capsys):
    missing = tmp_path / "none.csv"
    assert main(["identify", str(missing), "--dh", str(missing), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{missing}: no such DH table file" in err[0]
    assert list(tmp_path.iterdir()) == []
    bad = tmp_path / "bad.csv"
    bad.write_text(f"{HEADER}\nj1,0,0,x,0\n")
    with pytest.raises(DHTableError):
        load_robot_from_dh(bad, out_urdf=tmp_path / "nominal.urdf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_dh_excludes_the_other_robot_options(capsys):
    with pytest.raises(SystemExit) as info:
        main(["plan", "--dh", str(DATA / "ur5_classic.csv"), "--robot", "ur5"])
    assert info.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


@pytest.mark.parametrize("name, table, convention", TABLES)
def test_link_shapes_reach_the_next_joint(tmp_path, name, table, convention):
    """Each link's cylinders run from its joint to the next one: some cylinder end sits on
    the next joint's origin, and one cylinder lies along the joint axis."""
    built = _built(tmp_path, table, convention)
    model = built.model
    geometry = pin.buildGeomFromUrdf(model, str(built.urdf_path), pin.GeometryType.VISUAL)
    ends = {j: [] for j in built.joint_ids}
    along_axis = set()
    for obj in geometry.geometryObjects:
        if obj.parentJoint not in ends:
            continue
        half = obj.geometry.halfLength
        z = obj.placement.rotation[:, 2]
        ends[obj.parentJoint] += [obj.placement.translation + s * half * z for s in (-1, 1)]
        if abs(abs(z[2]) - 1) < 1e-12 and np.allclose(obj.placement.translation, 0):
            along_axis.add(obj.parentJoint)
    assert along_axis == set(built.joint_ids)
    for this, following in zip(built.joint_ids[:-1], built.joint_ids[1:]):
        target = model.jointPlacements[following].translation
        if np.linalg.norm(target) > 0.05:
            assert min(np.linalg.norm(e - target) for e in ends[this]) < 1e-12
