"""Every bad input of ``pincal validate``: exit status 2, one line naming the file, the line and the
cause, nothing written. Held-out files: ``tests/data/bad_heldout`` (``make_bad_heldout.py``);
result folders: a good one copied and damaged here."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from helpers import DATA
from pincal.cli import main

BAD = DATA / "bad_heldout"
CASES = json.loads((BAD / "cases.json").read_text())


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """The results the corpus is given to: ``plain`` (good/kr5_sweeps.csv) and ``targets`` (three
    targets, a coupling)."""
    folder = tmp_path_factory.mktemp("results")
    campaign = folder / "targets.csv"
    assert main(["simulate", "--robot", "kr5", "--out", str(campaign), "--targets", "3", "--coupling",
                 "joint_a3 += 1 * joint_a2", "--points", "12", "--seed", "5"]) == 0
    for name, source in (("plain", DATA / "good" / "kr5_sweeps.csv"), ("targets", campaign)):
        assert main(["identify", str(source), "--robot", "kr5", "--out", str(folder / name)]) == 0
    return folder


def _refused(capsys, argv, *expected):
    status = main(argv)
    captured = capsys.readouterr()
    assert status == 2, captured.out
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    for text in expected:
        assert text in lines[0], lines[0]
    return lines[0]


def test_the_corpus_is_there():
    assert sorted(p.name for p in BAD.glob("*.csv")) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_bad_held_out_file_is_refused_in_one_line(results, tmp_path, capsys, name):
    case = CASES[name]
    path = BAD / name
    out = tmp_path / "v.json"
    where = f"{path}:{case['line']}:" if case["line"] is not None else f"{path}:"
    _refused(capsys, ["validate", str(results / case["result"]), str(path), "--json", str(out), "--plots",
                      str(tmp_path / "figures")], where, case["says"])
    assert list(tmp_path.iterdir()) == []


def test_the_refused_coupling_is_accepted_when_declared(results, tmp_path, capsys):
    """The file that lacks the result's coupling validates once --coupling declares it."""
    path = BAD / "missing_coupling.csv"
    assert main(["validate", str(results / "targets"), str(path), "--coupling", "joint_a3 += 1 * joint_a2"]) == 0
    assert "calibrated smr2" in capsys.readouterr().out


def _edit_json(key, value):
    def edit(folder):
        report = json.loads((folder / "report.json").read_text())
        report[key] = value(report[key]) if callable(value) else value
        (folder / "report.json").write_text(json.dumps(report))
    return edit


def _moved_base(pose):
    pose = np.array(pose)
    pose[:3, 3] += [1e-4, 0.0, 0.0]  # 0.1 mm: still rigid, no longer the calibration's
    return pose.tolist()


def _edited_origin(folder):
    urdf = folder / "calibrated.urdf"
    text = urdf.read_text()
    start = text.index('<joint name="joint_a3"')
    at = text.index('xyz="', start) + len('xyz="')
    urdf.write_text(text[:at] + "0.0001 " + text[at:].split(" ", 1)[1])


@pytest.mark.parametrize("edit, path, says", [
    (lambda d: shutil.rmtree(d), "", "not a folder"),
    (lambda d: (d / "report.json").unlink(), "report.json", "missing"),
    (lambda d: (d / "calibrated.urdf").unlink(), "calibrated.urdf", "missing"),
    (lambda d: (d / "report.json").write_text("{"), "report.json", "not JSON (line 1"),
    (_edit_json("device_pose_of_base", _moved_base), "", "disagree"),
    (_edited_origin, "", "disagree"),
    (_edit_json("nominal_registration", lambda r: {**r, "joint_axes": r["joint_axes"][:3]}), "report.json",
     "'nominal_registration'"),
    (_edit_json("prediction_check", lambda r: {**r, "readings_rad": "none"}), "report.json",
     "'prediction_check'"),
    (_edit_json("couplings", ["joint_a9 += 1 * joint_a2"]), "report.json", "'couplings'"),
    (_edit_json("base_frame", "floor"), "report.json", "'base_frame'"),
], ids=["no-folder", "no-report", "no-urdf", "report-not-json", "report-pose-edited", "urdf-edited",
        "nominal-garbled", "check-garbled", "coupling-garbled", "base-frame-garbled"])
def test_a_folder_that_is_not_a_result_is_refused_in_one_line(results, tmp_path, capsys, edit, path, says):
    copy = tmp_path / "result"
    shutil.copytree(results / "plain", copy)
    edit(copy)
    line = _refused(capsys, ["validate", str(copy), str(DATA / "good" / "kr5_sweeps.csv"), "--json",
                             str(tmp_path / "v.json")], f"{copy / path}".rstrip("/") + ":", says)
    assert "Traceback" not in line
    assert not (tmp_path / "v.json").exists()


def test_a_result_written_before_validation_is_validated_without_the_nominal_figure(results, tmp_path, capsys):
    copy = tmp_path / "result"
    shutil.copytree(results / "plain", copy)
    report = json.loads((copy / "report.json").read_text())
    for key in ("nominal_registration", "prediction_check", "base_frame"):
        del report[key]
    (copy / "report.json").write_text(json.dumps(report))
    out = tmp_path / "v.json"
    assert main(["validate", str(copy), str(DATA / "good" / "kr5_sweeps.csv"), "--json", str(out)]) == 0
    written = json.loads(out.read_text())
    assert written["nominal"] is None and "no 'nominal_registration'" in written["nominal_note"]
    assert written["calibrated"]["n"] == 51 and written["base_plane"] is None
    assert written["left_out"] == ["6 base rows: report.json does not say how the base was fixed"]
    assert "nominal: report.json has no 'nominal_registration'" in capsys.readouterr().out
