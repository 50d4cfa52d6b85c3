"""``pincal.write_outputs`` from Python: the folder complete or absent, and the CLI's rules on what
it may replace (an empty folder; with ``force``, a pincal result alone; never the inputs)."""

from __future__ import annotations

import json

import pytest

from helpers import robot
from pincal.errors import OutputExistsError, OutputRefusedError
from pincal.identification.circle_point import identify
from pincal.measurements import read_measurements, write_measurements
from pincal.pipeline import write_outputs
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.util.marker import MARKER

WRITTEN = ["calibrated.urdf", "dh.csv", "dh_modified.csv", "dh_standard.csv", "report.json"]


@pytest.fixture(scope="module")
def cal_from_file(tmp_path_factory):
    """A circle point calibration of a KR5 measurement file, and the file."""
    nominal = robot("kr5")
    folder = tmp_path_factory.mktemp("meas")
    write_measurements(simulate(perturb_robot(nominal, seed=1)[0], CampaignPlan(points=12), seed=2).measurements,
                       folder / "meas.csv")
    return identify(read_measurements(folder / "meas.csv", nominal), nominal), folder / "meas.csv"


def test_a_new_or_empty_folder_gets_every_file_and_the_marker(cal_from_file, tmp_path):
    cal, _ = cal_from_file
    (tmp_path / "empty").mkdir()
    for out in (tmp_path / "new", tmp_path / "empty"):
        written = write_outputs(cal, out)
        assert sorted(p.name for p in written) == WRITTEN and all(p.parent == out for p in written)
        assert sorted(p.name for p in out.iterdir()) == sorted([*WRITTEN, MARKER])
        assert sorted(json.loads((out / MARKER).read_text())["files"]) == WRITTEN
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "new"]


def test_a_previous_result_is_replaced_only_with_force(cal_from_file, tmp_path):
    cal, _ = cal_from_file
    out = tmp_path / "out"
    write_outputs(cal, out)
    (out / "dh.csv").write_text("stale but pincal's\n")
    with pytest.raises(OutputRefusedError, match="dh.csv changed since pincal wrote it"):
        write_outputs(cal, out, force=True)
    write_outputs(cal, tmp_path / "again")
    (out / "dh.csv").write_bytes((tmp_path / "again" / "dh.csv").read_bytes())  # as pincal wrote it
    with pytest.raises(OutputExistsError, match="force=True"):
        write_outputs(cal, out)
    write_outputs(cal, out, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again", "out"]


def test_a_folder_holding_anything_else_is_never_replaced(cal_from_file, tmp_path):
    cal, meas = cal_from_file
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    for force in (False, True):
        with pytest.raises(OutputRefusedError, match="not a pincal result"):
            write_outputs(cal, out, force=force)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    with pytest.raises(OutputRefusedError, match="holds the input"):  # the measurement file's folder
        write_outputs(cal, meas.parent, force=True)
    assert meas.is_file()
