"""The README stays in step with the code: layout, commands, demo numbers."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _quickstart_commands() -> list[str]:
    section = re.search(r"^## Quickstart$(.*?)^## ", README, re.M | re.S).group(1)
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    return [line.strip() for block in blocks for line in block.splitlines() if line.strip()]


def test_quickstart_has_two_commands_and_ci_runs_the_second():
    commands = _quickstart_commands()
    assert len(commands) == 2
    assert commands[0].endswith("pincal demo")
    assert commands[1] in (ROOT / ".ci" / "run").read_text()


def test_layout_lists_every_module():
    package = ROOT / "src" / "pincal"
    modules = {p.name for p in package.glob("*.py")} - {"__init__.py"}
    modules |= {p.parent.name + "/" for p in package.glob("*/__init__.py")}
    listed = set(re.findall(r"^\s+(\w+\.py|\w+/)\s", README, re.M))
    assert modules == listed


def test_demo_numbers_in_readme_are_what_the_demo_prints():
    from pincal.simulation.demo import run_demo

    printed = run_demo()
    quoted = re.search(r"```console\n\$ pincal demo\n(.*?)```", README, re.S).group(1)
    for line in quoted.splitlines():
        if line.strip() and line != "...":
            assert line in printed.splitlines(), line
