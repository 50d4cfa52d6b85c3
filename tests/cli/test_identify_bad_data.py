"""Every bad measurement file: exit status 2, one line naming the file, nothing written."""

from __future__ import annotations

import csv
from dataclasses import replace

import numpy as np
import pytest

from helpers import DATA
from pincal.cli import main

BAD = sorted((DATA / "bad").glob("*.csv"))


def test_corpus_is_there():
    assert len(BAD) >= 20


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_file_exits_2_with_one_line(path, tmp_path, capsys):
    out = tmp_path / "out"
    before = path.read_bytes()
    status = main(["identify", str(path), "--robot", "kr5", "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert str(path) in lines[0] and "Traceback" not in captured.err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
    assert path.read_bytes() == before  # the input is never modified


def test_decimetres_refused_by_the_robots_reach(tmp_path, capsys):
    """A file in decimetres spans 18 m: under the 50 m any-robot bound, but
    beyond four reaches of the KR5, which the CLI passes to the reader."""
    from dataclasses import replace

    from pincal.measurements import read_measurements, write_measurements
    from pincal.robot.load import load_robot

    robot = load_robot("kr5")
    good = DATA / "good" / "kr5_sweeps.csv"
    meas = read_measurements(good, robot.joint_names)
    path = tmp_path / "decimetres.csv"
    write_measurements(replace(meas, points=10 * meas.points), path)
    out = tmp_path / "out"
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "4 x the reach" in err[0]
    assert not out.exists()


def test_limit_tolerance_option(tmp_path, capsys):
    path = DATA / "bad" / "limit_slightly_beyond.csv"
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(tmp_path / "a"), "--no-refine"]) == 2
    assert "pass --limit-tolerance" in capsys.readouterr().err
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(tmp_path / "b"), "--no-refine",
                 "--limit-tolerance", "0.003"]) == 0


def test_coupling_option_reads_controller_readings(tmp_path, capsys):
    """A v1 file of controller readings (joint_a3 counted from the horizontal) with
    --coupling identifies as the file of model angles does: the same dh.csv."""
    from pincal.measurements import Coupling, read_measurements, write_measurements

    names = tuple(f"joint_a{i}" for i in range(1, 7))
    good = DATA / "good" / "kr5_sweeps.csv"
    meas = read_measurements(good, names)
    readings = replace(meas, couplings=(Coupling(2, 1.0, 1),)).readings(meas.q)
    coupled = replace(meas, q=readings)
    path = tmp_path / "readings.csv"
    write_measurements(coupled, path)  # version 1: readings, no directive
    out_a, out_b = tmp_path / "a", tmp_path / "b"
    assert main(["identify", str(good), "--robot", "kr5", "--out", str(out_a), "--no-refine"]) == 0
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(out_b), "--no-refine"]) == 2
    assert "coupling" in capsys.readouterr().err
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(out_b), "--no-refine",
                 "--coupling", "joint_a3 += 1 * joint_a2"]) == 0
    a, b = (list(csv.reader((out / "dh.csv").open())) for out in (out_a, out_b))
    assert a[0] == b[0] and len(a) == len(b)
    offset = a[0].index("encoder_offset")
    model_offsets = np.array([float(row[offset]) for row in a[2:]])
    for cells_a, cells_b in zip(a[1:], b[1:]):  # the same model to rounding (reading + reading, not q)
        assert cells_a[:2] == cells_b[:2] and cells_a[-1] == cells_b[-1]  # row, kind; note
        del cells_a[offset], cells_b[offset]
        assert [v == "" for v in cells_a] == [v == "" for v in cells_b]  # no nominal of the measured point
        np.testing.assert_allclose([float(v) for v in cells_b[2:-1] if v], [float(v) for v in cells_a[2:-1] if v],
                                   rtol=1e-9, atol=1e-12)
    # The encoder offsets are the controller's: joint_a3's reading absorbs joint_a2's offset.
    expected = model_offsets.copy()
    expected[2] -= model_offsets[1]
    got = np.array([float(row[offset]) for row in list(csv.reader((out_b / "dh.csv").open()))[2:]])
    np.testing.assert_allclose(got, expected, atol=1e-9)


@pytest.mark.parametrize("options", [
    ["--coupling", "joint_a3 = joint_a2"], ["--coupling", "joint_a9 += 1 * joint_a2"],
    ["--coupling", "joint_a3 += 1 * joint_a2", "--coupling", "joint_a2 += 1 * joint_a1"],
    ["--limit-tolerance", "-1"],
])
def test_bad_coupling_option_exits_2(tmp_path, capsys, options):
    good = DATA / "good" / "kr5_sweeps.csv"
    assert main(["identify", str(good), "--robot", "kr5", "--out", str(tmp_path / "a"), *options]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and options[0] in err[0]
    assert not (tmp_path / "a").exists()
