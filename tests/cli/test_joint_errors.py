"""Joint errors through the commands: ``simulate --compliance/--harmonics/--payload``, ``identify
--joint-errors`` (auto included), ``joint_errors.json`` applied by another program (raw Pinocchio on
the written files) and by ``validate``; bad input refused with one line and nothing written."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from helpers import dh_urdf, random_dh_params
from pincal.cli import main
from pincal.robot.load import load_robot

PAYLOAD = "2@0,0,0.05"
ARM = ["--robot", "ur5", "--no-sweep", "all", "--base", "none", "--noise", "0.02"]
COMPLIANT = ["--compliance", "2=2e-5,3=3e-5,4=1.5e-5", "--payload", PAYLOAD]


def _split(path, train, held, count):
    """The first ``count`` data rows of ``path`` into ``train``, the rest into ``held`` (same header)."""
    lines = path.read_text().splitlines(keepends=True)
    head = [line for line in lines if line.startswith(("#", "sweep"))]
    rows = [line for line in lines if line not in head]
    train.write_text("".join(head + rows[:count]))
    held.write_text("".join(head + rows[count:]))


@pytest.fixture(scope="module")
def compliant(tmp_path_factory):
    """A compliant UR5 (2 kg payload, 80 + 80 poses): training and held-out files, the truth folder."""
    folder = tmp_path_factory.mktemp("compliant")
    assert main(["simulate", *ARM, *COMPLIANT, "--poses", "160", "--out", str(folder / "all.csv"),
                 "--truth", str(folder / "truth")]) == 0
    _split(folder / "all.csv", folder / "train.csv", folder / "held.csv", 80)
    return folder


def _identify(folder, name, *options):
    out = folder / name
    assert main(["identify", str(folder / "train.csv"), "--robot", "ur5", "--out", str(out), "--noise", "0.02",
                 *options]) == 0
    return out


def _held_rms(capsys, result, held) -> float:
    capsys.readouterr()
    assert main(["validate", str(result), str(held)]) == 0
    line = next(s for s in capsys.readouterr().out.splitlines() if s.startswith("calibrated"))
    return float(line.split()[2]) * 1e-3


def test_the_truth_file_holds_the_arm_simulated(compliant):
    """The truth's joint_errors.json holds the compliances given, the others 0, and the payload."""
    data = json.loads((compliant / "truth" / "joint_errors.json").read_text())
    got = {n: j["compliance_rad_per_Nm"] for n, j in data["joints"].items()}
    assert got == {"shoulder_pan_joint": None, "shoulder_lift_joint": 2e-5, "elbow_joint": 3e-5,
                   "wrist_1_joint": 1.5e-5, "wrist_2_joint": 0.0, "wrist_3_joint": 0.0}
    assert data["payload"]["mass_kg"] == 2.0 and data["payload"]["point_in_tip_m"] == [0.0, 0.0, 0.05]
    assert data["without_torque"] == ["shoulder_pan_joint"]


def test_compliance_reaches_the_noise_where_the_geometry_cannot(compliant, capsys):
    """Held out, through validate (which reads joint_errors.json): the compliance fit is at the
    device noise (uniform ±0.02 mm: 0.02 mm RMS in 3-D), the geometric one at least 5x worse."""
    rigid = _held_rms(capsys, _identify(compliant, "rigid"), compliant / "held.csv")
    joint = _held_rms(capsys, _identify(compliant, "joint", "--joint-errors", "compliance", "--payload", PAYLOAD),
                      compliant / "held.csv")
    assert joint < 0.03e-3 and rigid > 5 * joint, (rigid, joint)


def test_another_program_applies_the_file_with_pinocchio(compliant):
    """The formula of joint_errors.json, applied with Pinocchio alone on calibrated.urdf and the nominal
    URDF's gravity plus the payload, gives the points the calibration predicted (prediction_check)."""
    out = _identify(compliant, "applied", "--joint-errors", "compliance", "--payload", PAYLOAD)
    errors = json.loads((out / "joint_errors.json").read_text())
    report = json.loads((out / "report.json").read_text())
    nominal = pin.buildModelFromUrdf(str(load_robot("ur5").urdf_path))
    data = nominal.createData()
    names = list(errors["joints"])
    payload = errors["payload"]
    tip = nominal.frames[nominal.getFrameId(payload["tip_frame"], pin.FrameType.BODY)]
    lever = tip.placement.act(np.array(payload["point_in_tip_m"]))
    last = nominal.getJointId(names[-1])
    nominal.inertias[last] = nominal.inertias[last] + pin.Inertia(payload["mass_kg"], lever, np.zeros((3, 3)))
    calibrated = pin.buildModelFromUrdf(str(out / "calibrated.urdf"))
    cdata = calibrated.createData()
    frame = calibrated.getFrameId("measured_point")
    base = np.array(report["device_pose_of_base"])
    check = report["prediction_check"]
    for q, expected in zip(check["readings_rad"], check["device_points_m"]["measured_point"]):
        q = np.array(q)
        tau = pin.computeGeneralizedGravity(nominal, data, q)
        theta = q + np.array([(errors["joints"][n]["compliance_rad_per_Nm"] or 0.0) * tau[i]
                              for i, n in enumerate(names)])
        pin.framesForwardKinematics(calibrated, cdata, theta)
        point = base[:3, :3] @ cdata.oMf[frame].translation + base[:3, 3]
        assert np.linalg.norm(point - np.array(expected)) < 1e-9


def test_auto_keeps_the_rigid_model_of_a_rigid_arm_and_compliance_of_a_compliant_one(compliant, tmp_path, capsys):
    """The candidates' table printed and in report.json; the choice by the one-standard-error rule."""
    out = _identify(compliant, "auto", "--joint-errors", "auto", "--payload", PAYLOAD)
    choice = json.loads((out / "report.json").read_text())["joint_errors_choice"]
    assert choice["chosen"] == "compliance"
    assert [c["terms"] for c in choice["candidates"]] == ["none", "compliance", "harmonics", "compliance,harmonics"]
    assert "<- chosen" in capsys.readouterr().out
    assert main(["simulate", *ARM, "--poses", "80", "--out", str(tmp_path / "rigid.csv")]) == 0
    assert main(["identify", str(tmp_path / "rigid.csv"), "--robot", "ur5", "--out", str(tmp_path / "r"),
                 "--noise", "0.02", "--joint-errors", "auto"]) == 0
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["joint_errors_choice"]["chosen"] == "none" and "joint_errors" not in report
    assert not (tmp_path / "r" / "joint_errors.json").exists()


def test_harmonics_round_trip_noise_free(tmp_path):
    """Harmonics of two orders simulated noise-free are identified to 1e-9 relative."""
    meas = tmp_path / "h.csv"
    assert main(["simulate", "--robot", "kr5", "--no-sweep", "all", "--base", "none", "--noise", "0",
                 "--poses", "80", "--harmonics", "2=3e-4,-1e-4,5e-5,2e-5", "--harmonics", "5=-2e-4,1e-4",
                 "--out", str(meas), "--truth", str(tmp_path / "truth")]) == 0
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(tmp_path / "r"), "--noise", "0.001",
                 "--joint-errors", "harmonics:2", "--keep-outliers"]) == 0
    got = json.loads((tmp_path / "r" / "joint_errors.json").read_text())["joints"]
    assert got["joint_a2"]["harmonics"][0][1:] == pytest.approx([3e-4, -1e-4], rel=1e-9)
    assert got["joint_a2"]["harmonics"][1][1:] == pytest.approx([5e-5, 2e-5], rel=1e-9)
    assert got["joint_a5"]["harmonics"][0][1:] == pytest.approx([-2e-4, 1e-4], rel=1e-9)
    assert np.abs(got["joint_a3"]["harmonics"][0][1:]).max() < 1e-12


def _refused(capsys, argv, tmp_path, where):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert not where.exists()
    return err[0]


@pytest.mark.parametrize("options, says", [
    (["--joint-errors", "bogus"], "unknown joint error term 'bogus'"),
    (["--joint-errors", "compliance", "--payload", "-1"], "positive number of kilograms"),
    (["--joint-errors", "compliance", "--payload", "2@0,0"], "three finite numbers"),
    (["--joint-errors", "harmonics", "--payload", "2"], "--payload is used by compliance"),
    (["--no-refine", "--joint-errors", "compliance"], "leave --no-refine out"),
])
def test_bad_options_are_refused_before_reading(compliant, tmp_path, capsys, options, says):
    argv = ["identify", str(compliant / "train.csv"), "--robot", "ur5", "--out", str(tmp_path / "r"), *options]
    assert says in _refused(capsys, argv, tmp_path, tmp_path / "r")


def test_a_payload_without_inertials_is_refused_and_the_inertia_free_form_taken(tmp_path, capsys):
    """A DH-table robot has no inertials: --payload is refused; compliance takes the inertia-free form."""
    urdf = tmp_path / "dh.urdf"
    urdf.write_text(dh_urdf(random_dh_params(np.random.default_rng(4))))
    meas = tmp_path / "m.csv"
    assert main(["simulate", "--urdf", str(urdf), "--no-sweep", "all", "--poses", "60", "--base", "none",
                 "--out", str(meas)]) == 0
    argv = ["identify", str(meas), "--urdf", str(urdf), "--out", str(tmp_path / "r"), "--joint-errors",
            "compliance", "--payload", "2"]
    assert "has no inertials to combine it with" in _refused(capsys, argv, tmp_path, tmp_path / "r")
    assert main(argv[:-2]) == 0
    assert "(inertia-free)" in capsys.readouterr().out
    data = json.loads((tmp_path / "r" / "joint_errors.json").read_text())
    assert data["compliance_form"] == "inertia-free" and any(j["gravity_terms"] for j in data["joints"].values())


@pytest.mark.parametrize("edit, says", [
    (lambda d: d["joints"]["elbow_joint"].update(compliance_rad_per_Nm="x"), "not a finite number"),
    (lambda d: d.update(terms="stiffness"), "unknown joint error term"),
    (lambda d: d["joints"].update(nonsense={}), "not joints of the chain"),
    (lambda d: d.update(version=7), "version 1"),
    (lambda d: d["joints"]["elbow_joint"].update(compliance_rad_per_Nm=1e-4), "joint_errors.json and report.json "
                                                                               "disagree"),
])
def test_an_edited_joint_errors_file_is_refused_by_validate(compliant, tmp_path, capsys, edit, says):
    import shutil

    out = tmp_path / "r"
    shutil.copytree(_identify(compliant, f"edited{abs(hash(says))}", "--joint-errors", "compliance", "--payload",
                              PAYLOAD), out)
    data = json.loads((out / "joint_errors.json").read_text())
    edit(data)
    (out / "joint_errors.json").write_text(json.dumps(data))
    capsys.readouterr()
    argv = ["validate", str(out), str(compliant / "held.csv"), "--json", str(tmp_path / "v.json")]
    assert says in _refused(capsys, argv, tmp_path, tmp_path / "v.json")



def test_simulating_compliance_needs_real_inertials(tmp_path, capsys):
    """A DH table's URDF holds placeholder masses: no gravity to bend the simulated arm with."""
    table = tmp_path / "arm.csv"
    table.write_text("joint,d,theta,a,alpha\nj1,0.4,0,0.1,1.5707963\nj2,0,0,0.5,0\nj3,0,0,0.1,1.5707963\n")
    argv = ["simulate", "--dh", str(table), "--out", str(tmp_path / "m.csv"), "--compliance", "2=1e-5"]
    assert "arm has no inertials" in _refused(capsys, argv, tmp_path, tmp_path / "m.csv")
