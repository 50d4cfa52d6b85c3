"""The README stays in step with the code: layout, commands, demo numbers."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys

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


@pytest.mark.slow  # five commands in fresh interpreters: about 5 s
def test_using_it_on_your_robot_runs_as_printed(tmp_path):
    """The workflow block, command by command, in a fresh folder beside the repository's urdf/."""
    venv_pincal = ".venv/bin/pincal"
    assert all(".venv" in c for c in _quickstart_commands())  # where the Quickstart installs
    (tmp_path / "urdf").symlink_to(ROOT / "urdf")
    env = dict(os.environ, MPLBACKEND="Agg")
    commands = _section_commands("Using it on your robot")
    assert [shlex.split(c)[1] for c in commands] == ["plan", "simulate", "identify", "view"]
    for command in commands:
        args = shlex.split(command, comments=True)
        assert args[0] == venv_pincal, command
        if args[1] == "view":  # the two robots side by side, not overlaid
            assert float(args[args.index("--offset") + 1]) >= 0.3
        run = subprocess.run([sys.executable, "-m", "pincal.cli", *args[1:]], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, f"{command}\n{run.stderr}"
    for name in ("meas.csv", "truth", "result/calibrated.urdf", "result/dh.csv", "view.html"):
        assert (tmp_path / name).exists(), name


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
