"""The README stays in step with the code: layout, commands, demo numbers."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys

import numpy as np
import pytest

from helpers import ROOT

README = (ROOT / "README.md").read_text(encoding="utf-8")


def _quickstart_commands() -> list[str]:
    section = re.search(r"^## Quickstart$(.*?)^## ", README, re.M | re.S).group(1)
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    return [line.strip() for block in blocks for line in block.splitlines() if line.strip()]


def _section_commands(title: str) -> list[str]:
    section = re.search(rf"^## {re.escape(title)}$(.*?)^## ", README, re.M | re.S).group(1)
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [line.strip() for line in block.splitlines() if line.strip()]


def _run_pincal(command: str, cwd) -> subprocess.CompletedProcess:
    """One README command line, ``.venv/bin/pincal`` as the Quickstart installs it, in a fresh interpreter."""
    args = shlex.split(command, comments=True)
    assert args[0] == ".venv/bin/pincal", command
    env = dict(os.environ, MPLBACKEND="Agg")
    run = subprocess.run([sys.executable, "-m", "pincal.cli", *args[1:]], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, f"{command}\n{run.stderr}"
    return run


def test_every_bash_block_calls_pincal_as_the_quickstart_installs_it():
    calls = [line.split()[0] for block in re.findall(r"```bash\n(.*?)```", README, re.S)
             for line in block.splitlines() if re.match(r"\S*pincal ", line)]
    assert len(calls) >= 7 and set(calls) == {".venv/bin/pincal"}


@pytest.mark.slow  # seven commands in fresh interpreters: about 8 s
def test_using_it_on_your_robot_then_real_campaigns_run_as_printed(tmp_path):
    """The workflow block, command by command, in a fresh folder; then, in the same folder (as a reader
    follows the README), the "Real campaigns" block, which must not stumble on the first block's outputs."""
    assert all(".venv" in c for c in _quickstart_commands())  # where the Quickstart installs
    commands = _section_commands("Using it on your robot")
    assert [shlex.split(c)[1] for c in commands] == ["plan", "simulate", "identify", "view"]
    for command in commands:
        args = shlex.split(command, comments=True)
        if args[1] == "view":  # the two robots side by side, not overlaid
            assert float(args[args.index("--offset") + 1]) >= 0.3
        _run_pincal(command, tmp_path)
    for name in ("meas.csv", "truth", "result/calibrated.urdf", "result/dh.csv", "view.html"):
        assert (tmp_path / name).exists(), name
    before = (tmp_path / "result" / "dh.csv").read_bytes()
    for command in _section_commands("Real campaigns"):
        _run_pincal(command, tmp_path)
    assert (tmp_path / "result" / "dh.csv").read_bytes() == before  # the first block's result untouched


def test_from_your_devices_block_joins_the_sample_files(tmp_path):
    """The join block on examples/join/: every joined point is the export's, millimetres declared (the export
    parsed here by hand), then identified."""
    from pincal.measurements import read_measurements
    from pincal.robot.load import load_robot

    (tmp_path / "examples").symlink_to(ROOT / "examples")
    commands = _section_commands("From your devices")
    assert [shlex.split(c)[1] for c in commands] == ["join", "identify"]
    for command in commands:
        _run_pincal(command, tmp_path)
    lines = [line for line in (ROOT / "examples" / "join" / "points.txt").read_text().splitlines()
             if line.startswith("P")]
    exported = np.array([[float(v) for v in line.split(";")[1:4]] for line in lines]) * 1e-3
    joined = read_measurements(tmp_path / "joined.csv", load_robot("kr5"))
    np.testing.assert_allclose(joined.points, exported, rtol=0, atol=1e-12)
    assert (tmp_path / "joined_result" / "calibrated.urdf").is_file()


@pytest.mark.slow
@pytest.mark.notebook
def test_the_notebook_runs_as_the_readme_says(tmp_path):
    """The README's notebook command, on a copy of the notebook (its outputs go beside it)."""
    [command] = re.findall(r"^\.venv/bin/jupyter .*$", README, re.M)
    args = shlex.split(command)
    (tmp_path / "notebooks").mkdir()
    shutil.copy(ROOT / args[-1], tmp_path / args[-1])
    assert args[:2] == [".venv/bin/jupyter", "execute"]  # jupyter execute: nbclient's jupyter-execute
    runner = "import sys; from nbclient.cli import main; sys.argv[0] = 'jupyter-execute'; sys.exit(main())"
    run = subprocess.run([sys.executable, "-c", runner, *args[2:]], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600, env=dict(os.environ, MPLBACKEND="Agg"))
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "notebooks" / "kr5_calibration" / "calibrated.urdf").is_file()
    assert (tmp_path / "notebooks" / "kr5_calibration_view.html").is_file()  # beside the result, not in it


def _listed_arms() -> list[str]:
    """The arms of the README's "Names" bullet, its "and variants" expanded to the table's names extending one."""
    from pincal.robot.load import robot_names

    bullet = re.search(r"^- \*\*Names\*\*: `--robot` takes pincal's own table of arms \((.*?)\)", README,
                       re.M | re.S).group(1)
    listed = re.findall(r"`([a-z0-9_]+)`", bullet)
    variants = [n for n in robot_names() if any(n.startswith(f"{a}_") for a in listed)] if "variants" in bullet else []
    return sorted({*listed, *variants})


def _pairwise(points) -> np.ndarray:
    """(N, N) distances between points (N, 3): what any placement of the device leaves unchanged."""
    return np.linalg.norm(points[:, None] - points[None], axis=2)


def _frame_points(urdf, joint_names, q) -> np.ndarray:
    """(N, 3) the ``measured_point`` frame of a written URDF at readings q (N, n), by Pinocchio alone."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data, fid = model.createData(), model.getFrameId("measured_point", pin.FrameType.BODY)
    idx = [model.joints[model.getJointId(n)].idx_q for n in joint_names]
    out = []
    for qi in q:
        full = pin.neutral(model)
        full[idx] = qi
        pin.framesForwardKinematics(model, data, full)
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


@pytest.mark.slow  # four commands on every arm: about 3 s an arm
@pytest.mark.parametrize("name", _listed_arms())
def test_using_it_on_your_robot_runs_on_every_listed_arm(name, tmp_path, monkeypatch, capsys):
    """The workflow block with the arm's name for kr5 and 8 points a sweep, in process; the calibrated URDF
    then reproduces the truth's measured point (distances between its positions at random readings, by
    Pinocchio on truth/truth.urdf and result/calibrated.urdf) far better than the nominal robot."""
    from helpers import pinocchio_points, robot
    from pincal.cli import main
    from pincal.robot.load import robot_names

    assert _listed_arms() == robot_names()  # the list is the table: the loop covers every arm
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    few = {"plan": ["--points", "8"], "simulate": ["--points", "8", "--base-points", "3"]}
    for command in _section_commands("Using it on your robot"):
        args = [a.replace("kr5", name) if a == "kr5" else a for a in shlex.split(command, comments=True)[1:]]
        args = [a if a != "36" else "8" for a in args] + few.get(args[0], [])
        status = main(args)
        assert status == 0, f"{name}: {' '.join(args)}\n{capsys.readouterr().err}"
    assert (tmp_path / "view.html").stat().st_size > 10_000
    nominal = robot(name)
    q = np.random.default_rng(0).uniform(nominal.lower, nominal.upper, (40, nominal.n_joints))
    truth = _pairwise(_frame_points(tmp_path / "truth" / "truth.urdf", nominal.joint_names, q))
    calibrated = _pairwise(_frame_points(tmp_path / "result" / "calibrated.urdf", nominal.joint_names, q))
    fixture = nominal.tip_placement().act(np.array([0.05, 0.03, 0.08]))  # simulate's default --fixture
    as_nominal = _pairwise(pinocchio_points(nominal, q, fixture))
    error, nominal_error = np.abs(calibrated - truth).max(), np.abs(as_nominal - truth).max()
    assert error < 0.05 * nominal_error, (error, nominal_error)


def test_quickstart_has_two_commands_and_ci_runs_the_second():
    commands = _quickstart_commands()
    assert len(commands) == 2
    assert commands[0].endswith("pincal demo")
    assert commands[1] in (ROOT / ".ci" / "run").read_text()


def test_layout_lists_every_module():
    package = ROOT / "src" / "pincal"
    modules = {p.name for p in package.glob("*.py")}
    modules |= {p.parent.name + "/" for p in package.glob("*/__init__.py")}
    listed = set(re.findall(r"^\s+(\w+\.py|\w+/)\s", README, re.M))
    assert modules == listed


def test_demo_numbers_in_readme_are_what_the_demo_prints():
    from pincal.demo import run_demo

    printed = run_demo()
    quoted = re.search(r"```console\n\$ pincal demo\n(.*?)```", README, re.S).group(1)
    for line in quoted.splitlines():
        if line.strip() and line != "...":
            assert line in printed.splitlines(), line
