"""The scripts in ``examples/`` run as a user runs them, and do what they say."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pinocchio as pin

from helpers import ROOT

EXAMPLES = ROOT / "examples"


def run(script: str, *args: str, cwd: Path) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_every_example_is_tested():
    tested = {"calibrate_file.py", "simulate_and_check.py", "view_side_by_side.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_calibrate_file_writes_a_urdf_pinocchio_loads(tmp_path):
    out = run("calibrate_file.py", cwd=tmp_path)
    assert "converged" in out
    urdf = tmp_path / "kr5_result" / "calibrated.urdf"
    model = pin.buildModelFromUrdf(str(urdf))
    assert model.existFrame("measured_point")
    assert (tmp_path / "kr5_result" / "dh.csv").is_file() and (tmp_path / "kr5_result" / "report.json").is_file()


def test_simulate_and_check_reaches_its_prediction(tmp_path):
    out = run("simulate_and_check.py", cwd=tmp_path)
    nominal, calibrated, predicted = map(float, re.search(
        r"nominal RMS ([\d.]+) mm, calibrated RMS ([\d.]+) mm, predicted ([\d.]+) mm", out).groups())
    assert calibrated < nominal / 10
    assert 0.6 < calibrated / predicted < 1.6


def test_view_writes_a_page(tmp_path):
    page = tmp_path / "view.html"
    assert f"wrote {page}" in run("view_side_by_side.py", str(page), cwd=tmp_path)
    assert "MeshCat" in page.read_text(encoding="utf-8")
