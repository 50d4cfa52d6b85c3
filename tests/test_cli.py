"""The ``pincal`` command line, in process through ``main(argv)``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pincal.cli import main


@pytest.fixture(scope="module")
def kr5_files(tmp_path_factory):
    """A simulated KR5 measurement file and its truth."""
    folder = tmp_path_factory.mktemp("kr5")
    meas = folder / "meas.csv"
    status = main(["simulate", "--robot", "kr5", "--out", str(meas), "--truth", str(folder / "truth"),
                   "--noise", "0.01", "--lock", "random", "--seed", "3"])
    assert status == 0
    return meas, folder / "truth"


def test_simulate_writes_measurements_and_truth(kr5_files):
    meas, truth = kr5_files
    lines = meas.read_text().splitlines()
    assert lines[0] == "# pincal-measurements v1"
    header = next(line for line in lines if not line.startswith("#"))
    assert header == "sweep,joint_a1,joint_a2,joint_a3,joint_a4,joint_a5,joint_a6,x,y,z"
    assert sum(line.startswith("joint_a3,") for line in lines) == 36
    assert sum(line.startswith("base,") for line in lines) == 36
    data = json.loads((truth / "perturbation.json").read_text())
    assert set(data["perturbation"]["twists"]) == {f"joint_a{i}" for i in range(1, 7)}
    assert (truth / "truth.urdf").is_file()


def test_identify_writes_outputs(kr5_files, tmp_path, capsys):
    meas, _ = kr5_files
    out = tmp_path / "out"
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]) == 0
    written = ["dh.csv", "report.json", "calibrated.urdf", "dh_standard.csv", "dh_modified.csv"]
    assert sorted(p.name for p in out.iterdir()) == sorted(written)
    report = json.loads((out / "report.json").read_text())
    assert [s["joint"] for s in report["sweeps"]] == [f"joint_a{i}" for i in range(1, 7)]
    for entry in report["sweeps"]:
        (sweep,) = entry["circles"]  # one target
        assert sweep["points"] == 36 and entry["weighting"] == "every row weighs one"
        # ±0.01 mm uniform noise: the residuals are of that size, far below a millimetre.
        assert 1e-6 < sweep["fit_rms_m"] < 3e-5
    dh = (out / "dh.csv").read_text().splitlines()
    assert dh[0].startswith("row,kind,b_nominal,b,theta_nominal,theta")
    assert len(dh) == 1 + 1 + 6
    printed = capsys.readouterr().out
    assert "joint_a1" in printed and "θ °" in printed
    assert f"wrote {out}/: {', '.join(written)}" in printed  # every file, listed


def test_identify_urdf_path_equals_robot_name(kr5_files, tmp_path):
    meas, _ = kr5_files
    from pincal.robot.load import load_robot

    urdf = load_robot("kr5").urdf_path
    assert main(["identify", str(meas), "--urdf", str(urdf), "--out", str(tmp_path / "a"), "--no-refine"]) == 0
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(tmp_path / "b"), "--no-refine"]) == 0
    assert (tmp_path / "a" / "dh.csv").read_text() == (tmp_path / "b" / "dh.csv").read_text()


def test_existing_output_needs_force(kr5_files, tmp_path, capsys):
    meas, _ = kr5_files
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0]
    assert (out / "keep.txt").read_text() == "mine"
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine", "--force"]) == 0
    assert not (out / "keep.txt").exists() and (out / "calibrated.urdf").is_file()


def test_failure_leaves_no_output(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("# pincal-measurements v1\nsweep,x,y,z\n")
    out = tmp_path / "out"
    assert main(["identify", str(bad), "--robot", "kr5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.csv"]


def test_unknown_robot_is_one_line(tmp_path, capsys):
    assert main(["plan", "--robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown robot" in err[0]


@pytest.mark.parametrize("command", ["simulate", "identify", "demo", "plan", "view"])
def test_help_is_complete(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "usage: pincal " + command in text
    for action_line in text.splitlines():
        if action_line.strip().startswith("--") and "  " in action_line.strip():
            assert len(action_line.strip().split("  ", 1)[1].strip()) > 3


def test_top_level_help_lists_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for command in ("simulate", "identify", "demo", "plan", "view"):
        assert command in text


@pytest.mark.parametrize("content,cause", [
    (None, "no such URDF"),
    ("<robot name='x'><link name='a'></robot>", "malformed XML"),
    ("<robot name='r'><link name='l0'/><link name='l1'/><joint name='j1' type='prismatic'><parent link='l0'/>"
     "<child link='l1'/><axis xyz='0 0 1'/><limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>",
     "revolute"),
])
def test_bad_urdf_is_one_line(kr5_files, tmp_path, capsys, content, cause):
    meas, _ = kr5_files
    urdf = tmp_path / "robot.urdf"
    if content is not None:
        urdf.write_text(content)
    out = tmp_path / "out"
    assert main(["identify", str(meas), "--urdf", str(urdf), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and cause in err[0] and str(urdf) in err[0]
    assert not out.exists()


def test_lock_tolerance_option(tmp_path, capsys):
    bad = Path(__file__).parent / "data" / "bad" / "locked_joint_varies.csv"
    assert main(["identify", str(bad), "--robot", "kr5", "--out", str(tmp_path / "a"), "--no-refine"]) == 2
    assert "lock tolerance 0.0002 rad" in capsys.readouterr().err
    assert main(["identify", str(bad), "--robot", "kr5", "--out", str(tmp_path / "b"), "--no-refine",
                 "--lock-tolerance", "0.02"]) == 0


def test_the_console_script_exits_with_the_status_and_every_line_written(kr5_files, tmp_path):
    """``run`` skips the interpreter's teardown: the piped output must still all be there,
    and the exit status be main's (0, or 2 with one line on stderr)."""
    import subprocess
    import sys

    meas, _ = kr5_files
    command = [sys.executable, "-m", "pincal.cli", "identify", str(meas), "--robot", "kr5"]
    done = subprocess.run([*command, "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.rstrip().splitlines()[-1].startswith(f"wrote {tmp_path / 'out'}")
    assert (tmp_path / "out" / "report.json").is_file()
    again = subprocess.run([*command, "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert again.returncode == 2 and again.stdout == ""
    assert len(again.stderr.strip().splitlines()) == 1 and "error" in again.stderr
