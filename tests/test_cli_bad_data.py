"""Every bad measurement file: exit status 2, one line naming the file, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from pincal.cli import main

BAD = sorted((Path(__file__).parent / "data" / "bad").glob("*.csv"))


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
    from pincal.robots import load_robot

    robot = load_robot("kr5")
    good = Path(__file__).parent / "data" / "good" / "kr5_sweeps.csv"
    meas = read_measurements(good, robot.joint_names)
    path = tmp_path / "decimetres.csv"
    write_measurements(replace(meas, points=10 * meas.points), path)
    out = tmp_path / "out"
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "4 x the reach" in err[0]
    assert not out.exists()
