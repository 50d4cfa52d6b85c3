"""The notebook: stored clean, and run on a measurement file as a user runs it (its one parameter cell edited).

nbmake runs ``notebooks/calibrate_kr5.ipynb`` as committed (a simulated
campaign, held-out poses); here it runs on a file without ``pose`` rows, where
it validates on held-out sweep points instead.
"""

from __future__ import annotations

import json

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

from helpers import DATA, ROOT, robot
from pincal import read_measurements

NOTEBOOK = ROOT / "notebooks" / "calibrate_kr5.ipynb"
GOOD = DATA / "good" / "kr5_sweeps.csv"
#: The file's device noise: Gaussian, σ 20 µm per coordinate (tests/data/make_bad_corpus.py).
FILE_SIGMA = 20e-6

#: Every test here is about the notebook (one runs it): ``--quick`` leaves them out.
pytestmark = pytest.mark.notebook


def _parameter_cell(nb) -> nbformat.NotebookNode:
    cells = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(cells) == 1 and nb.cells.index(cells[0]) <= 2  # one cell, at the top
    return cells[0]


def test_committed_notebook_has_one_parameter_cell_and_no_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    source = _parameter_cell(nb).source
    for line in ("MEASUREMENT_FILE = None", 'OUTPUT_DIR = Path("kr5_calibration")', "NOISE = None"):
        assert line in source
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in nb.cells if c.cell_type == "code")
    assert NOTEBOOK.stat().st_size < 40_000


def test_notebook_is_stored_without_outputs():
    """The notebook stays small in the repository: no outputs, no execution counts."""
    nb = json.loads(NOTEBOOK.read_text(encoding="utf-8"))
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code, "the notebook has no code cells"
    assert all(not c["outputs"] and c["execution_count"] is None for c in code)
    assert NOTEBOOK.stat().st_size < 50_000
    text = "".join("".join(c["source"]) for c in code)
    assert "assert " in text  # its cells check the key results


def test_notebook_runs_on_a_file_without_pose_rows(tmp_path):
    # kr5_sweeps.csv has 3 pose rows: a copy without them is the file without any.
    assert len(read_measurements(GOOD, robot("kr5")).pose_rows()) == 3
    lines = GOOD.read_text().splitlines(keepends=True)
    no_poses = tmp_path / "kr5_sweeps_no_poses.csv"
    no_poses.write_text("".join(line for line in lines if not line.startswith("pose,")))
    meas = read_measurements(no_poses, robot("kr5"))
    assert len(meas.pose_rows()) == 0 and len(meas) == 54

    nb = nbformat.read(NOTEBOOK, as_version=4)
    cell = _parameter_cell(nb)
    cell.source = cell.source.replace("MEASUREMENT_FILE = None", f"MEASUREMENT_FILE = {str(no_poses)!r}", 1)
    # What the run concluded, checked against what made the file.
    nb.cells.append(nbformat.v4.new_code_cell(
        "assert not SIMULATED and validation.startswith('every 4th point')\n"
        "assert len(held_out) == 12 and len(used) == 42 and len(used.pose_rows()) == 0\n"
        "print(fit.sigma_source, fit.sigma, rms(res_calibrated))"
    ))
    NotebookClient(nb, timeout=180, resources={"metadata": {"path": str(tmp_path)}}).execute()

    source, sigma, held_rms = nb.cells[-1].outputs[0].text.split()
    assert source == "residuals"
    assert 0.7 < float(sigma) / FILE_SIGMA < 1.3  # σ from the residuals: the file's noise
    assert 0.6 < float(held_rms) / FILE_SIGMA < 1.6  # held-out points predicted to the noise

    out = tmp_path / "kr5_calibration"
    names = {p.name for p in out.iterdir()}
    assert {"dh.csv", "report.json", "calibrated.urdf", ".pincal-result"} <= names
    assert (tmp_path / "kr5_calibration_view.html").stat().st_size > 1 << 20
    report = json.loads((out / "report.json").read_text())
    assert np.isclose(report["refinement"]["noise_sigma_m"], float(sigma))
