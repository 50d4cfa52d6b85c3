"""``pincal view``: the page the command writes, from two URDFs or from a measurement file (the scene read
back from the page)."""

from __future__ import annotations

import argparse
import io

import numpy as np
import pytest

from helpers.viewer import LAYERS, decode_page, objects, transforms
from pincal import cli
from pincal.cli import view as view_command
from pincal.geometry.spatial import translation


def test_run_view_writes_the_page(kr5_case, tmp_path, capsys):
    nominal, _, path = kr5_case
    out = tmp_path / "cli.html"
    args = argparse.Namespace(
        nominal=nominal.urdf_path, calibrated=path, q=(0, -30, 30, 0, 40, 0),
        offset=0.5, html=out, animate=True, measurements=None,
    )
    assert view_command.run(args) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    commands = decode_page(out.read_text(encoding="utf-8"))
    assert any(c["type"] == "set_animation" for c in commands)
    with pytest.raises(Exception, match="2 values for 6 joints"):
        view_command.run(argparse.Namespace(nominal=nominal.urdf_path, calibrated=path, q=(1, 2), html=out))


def test_pincal_view_command_writes_the_page(kr5_case, tmp_path):
    """Through the CLI's own parser: ``pincal view NOMINAL CALIBRATED --q ... --offset ... --html ...``."""
    nominal, _, path = kr5_case
    out = tmp_path / "view.html"
    status = cli.main(["view", str(nominal.urdf_path), str(path), "--q", "0,-30,30,0,40,0",
                       "--offset", "0.5", "--html", str(out)])
    assert status == 0
    tf = transforms(decode_page(out.read_text(encoding="utf-8")))
    assert np.allclose(tf["/meshcat/nominal"], translation(0, 0.5, 0))


def test_run_view_draws_a_measurement_file(kr5_case, tmp_path):
    """``--measurements MEAS.csv``: the file is calibrated and drawn as the calibration layers."""
    from pincal.measurements import write_measurements

    nominal, cal, path = kr5_case
    meas = tmp_path / "meas.csv"
    write_measurements(cal.measurements, meas)
    out = tmp_path / "view.html"
    args = argparse.Namespace(nominal=nominal.urdf_path, calibrated=path, html=out, measurements=meas)
    log = io.StringIO()
    assert view_command.run(args, out=log) == 0
    assert f"wrote {out}" in log.getvalue()
    paths = objects(decode_page(out.read_text(encoding="utf-8")))
    assert {p.split("/")[2] for p in paths} == LAYERS
    assert np.allclose(transforms(decode_page(out.read_text(encoding="utf-8")))["/meshcat/nominal"], np.eye(4))


def test_view_takes_the_nominal_robot_by_name(kr5_case, tmp_path):
    """``pincal view --robot kr5 CALIBRATED --html``: the same scene as with the KR5's URDF path."""
    nominal, _, path = kr5_case
    by_name, by_path = tmp_path / "name.html", tmp_path / "path.html"
    assert cli.main(["view", "--robot", "KR5", str(path), "--offset", "0.5", "--html", str(by_name)]) == 0
    assert cli.main(["view", str(nominal.urdf_path), str(path), "--offset", "0.5", "--html", str(by_path)]) == 0
    named, pathed = (transforms(decode_page(p.read_text(encoding="utf-8"))) for p in (by_name, by_path))
    assert named.keys() == pathed.keys() and all(np.allclose(named[k], pathed[k]) for k in named)


def test_view_wants_the_nominal_robot_once(kr5_case, tmp_path, capsys):
    nominal, _, path = kr5_case
    out = tmp_path / "v.html"
    status = cli.main(["view", "--robot", "kr5", str(nominal.urdf_path), str(path), "--html", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and not out.exists()
    assert "give the nominal robot once" in err and "(got nominal, robot)" in err
