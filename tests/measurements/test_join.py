"""``pincal join``: device exports joined into a measurement file, exactly, or refused.

The exports are written here from a simulated campaign (the oracle: its SI
values, formatted by the test as a tracker and a robot log would write
them); the refusals come from the corpus ``tests/data/bad_join`` made by
``tests/data/make_bad_join.py``.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from helpers import DATA
from helpers import robot as load
from pincal.cli import main
from pincal.measurements import Coupling, read_measurements, write_measurements
from pincal.measurements.join import join_exports, read_joint_log, read_point_export
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan, perturb_robot, simulate

CORPUS = DATA / "bad_join"
CASES = json.loads((CORPUS / "cases.json").read_text())
MM_DEG = ["--length-unit", "mm", "--angle-unit", "deg"]


@pytest.fixture(scope="module")
def campaign():
    """A simulated KR5 campaign: base points, a sweep per joint, poses (SI, in memory)."""
    kr5 = load("kr5")
    truth, _ = perturb_robot(kr5, seed=3)
    plan = CampaignPlan(points=10, base_points=6, poses=4, lock=tuple(np.radians([10, -80, 100, 20, 40, -30])))
    return simulate(truth, plan, seed=3).measurements


def _q_cells(meas, to_unit) -> list[list[str]]:
    return [["" if math.isnan(v) else repr(to_unit(v)) for v in q] for q in meas.q.tolist()]


def _p_cells(meas, scale: float) -> list[list[str]]:
    return [[repr(v * scale) for v in p] for p in meas.points.tolist()]


def write_exports(directory: Path, meas, *, si: bool = False, named: bool = False, shuffle: bool = False,
                  sep: str = ";", header: bool = True, target: bool = False):
    """Write a joint log and a point export of ``meas``; return their paths and the expected cells.

    mm and deg unless ``si``; the points file is Spatial-Analyzer-like (a header,
    ``P1;x;y;z;;;;``) unless ``sep``/``header`` say otherwise.
    """
    q = _q_cells(meas, float if si else math.degrees)
    p = _p_cells(meas, 1.0 if si else 1000.0)
    labels = [meas.sweep_name(k) for k in meas.kind.tolist()]
    names = [f"P{i + 1}" for i in range(len(meas))]
    columns = ["sweep", *(["target"] if target else []), *(["name"] if named else []), *meas.joint_names]
    rows = [",".join([s, *([("" if s == "base" else "smr1")] if target else []), *([n] if named else []), *c])
            for s, n, c in zip(labels, names, q)]
    joints = directory / "joints.csv"
    joints.write_text("\n".join([",".join(columns), *rows]) + "\n")
    order = np.random.default_rng(0).permutation(len(meas)) if shuffle else np.arange(len(meas))
    trail = sep * 4 if sep != " " else ""
    lines = ([sep.join(["Point", "X", "Y", "Z"])] if header else []) + [
        sep.join([names[i], *p[i]]) + trail for i in order]
    points = directory / "points.txt"
    points.write_text("\n".join(lines) + "\n")
    return joints, points, labels, q, p


def _data_rows(path: Path) -> list[list[str]]:
    lines = path.read_text().splitlines()
    return [line.split(",") for line in lines[lines.index(_header(lines)) + 1:]]


def _header(lines: list[str]) -> str:
    return next(line for line in lines if line.startswith("sweep,"))


def _join(joints, points, out, *options) -> int:
    return main(["join", str(joints), str(points), "--out", str(out), "--robot", "kr5", *options])


def test_join_by_order_copies_millimetres_and_degrees_as_written(campaign, tmp_path, capsys):
    joints, points, labels, q, p = write_exports(tmp_path, campaign)
    out = tmp_path / "meas.csv"
    assert _join(joints, points, out, *MM_DEG) == 0
    assert "joined by order" in capsys.readouterr().out
    lines = out.read_text().splitlines()
    assert lines[0] == "# pincal-measurements v2"
    assert lines[1] == "# units: length=mm angle=deg"
    for path in (joints, points):
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        assert any(line.startswith("# source:") and str(path) in line and digest in line for line in lines)
    assert _header(lines) == "sweep," + ",".join(campaign.joint_names) + ",x,y,z"
    assert all(line.startswith("#") for line in lines[:lines.index(_header(lines))])
    rows = _data_rows(out)
    assert [r[0] for r in rows] == labels
    assert [r[1:7] for r in rows] == q  # the strings the log holds: repr(degrees)
    assert [r[7:] for r in rows] == p  # the strings the export holds: repr(1000 x metres)
    values = np.array([[float(c) if c else np.nan for c in r[1:]] for r in rows])
    np.testing.assert_allclose(np.radians(values[:, :6]), campaign.q, rtol=1e-12, atol=0)
    np.testing.assert_allclose(values[:, 6:] / 1000, campaign.points, rtol=1e-12, atol=0)


def test_join_by_name_on_a_shuffled_export_equals_join_by_order(campaign, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    write_exports(tmp_path / "a", campaign)
    joints, points, *_ = write_exports(tmp_path / "b", campaign, named=True, shuffle=True)
    assert points.read_text().splitlines()[1].split(";")[0] != "P1"  # shuffled indeed
    assert _join(tmp_path / "a" / "joints.csv", tmp_path / "a" / "points.txt", tmp_path / "a.csv", *MM_DEG) == 0
    assert _join(joints, points, tmp_path / "b.csv", *MM_DEG) == 0
    assert _data_rows(tmp_path / "b.csv") == _data_rows(tmp_path / "a.csv")
    assert "# joined by name" in (tmp_path / "b.csv").read_text()


def test_si_join_read_by_v1_reader_calibrates_identically(campaign, tmp_path):
    """Metres and radians, the v2 lines left out: the v1 reader reads the very floats
    of the simulated file, and the calibration is the same."""
    kr5 = load("kr5")
    original = tmp_path / "sim.csv"
    write_measurements(campaign, original)
    joints, points, *_ = write_exports(tmp_path, campaign, si=True)
    out = tmp_path / "joined.csv"
    assert _join(joints, points, out) == 0
    lines = out.read_text().splitlines()
    assert lines[:2] == ["# pincal-measurements v2", "# units: length=m angle=rad"]
    v1 = tmp_path / "joined_v1.csv"
    v1.write_text("\n".join(lines[2:]) + "\n")
    a, b = read_measurements(original, kr5), read_measurements(v1, kr5)
    np.testing.assert_array_equal(a.kind, b.kind)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.points, b.points)
    cal_a, cal_b = calibrate(a, kr5), calibrate(b, kr5)
    np.testing.assert_allclose(cal_b.chain.placements, cal_a.chain.placements, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("sep,header,crlf", [
    (";", True, False), (";", False, False), ("\t", True, False), (",", True, True), (" ", True, False),
])
def test_separators_header_line_ends(campaign, tmp_path, sep, header, crlf):
    (tmp_path / "ref").mkdir()
    ref_j, ref_p, *_ = write_exports(tmp_path / "ref", campaign)
    assert _join(ref_j, ref_p, tmp_path / "ref.csv", *MM_DEG) == 0
    joints, points, *_ = write_exports(tmp_path, campaign, sep=sep, header=header)
    text = points.read_text()
    lines = text.splitlines()
    # Comments, blank lines and a byte-order mark are skipped; CRLF line ends are read.
    text = "\n".join(["// exported by the tracker", lines[0], "", "# a comment", *lines[1:], "   "]) + "\n"
    if crlf:
        text = text.replace("\n", "\r\n")
    points.write_bytes(b"\xef\xbb\xbf" + text.encode())
    export = read_point_export(points)
    assert export.separator == sep and len(export) == len(campaign)
    assert _join(joints, points, tmp_path / "meas.csv", *MM_DEG) == 0
    assert _data_rows(tmp_path / "meas.csv") == _data_rows(tmp_path / "ref.csv")


def test_targets_and_points_only_sweep_pass_through(campaign, tmp_path):
    kr5 = load("kr5")
    joints, points, labels, q, p = write_exports(tmp_path, campaign, target=True)
    a2 = kr5.joint_names.index("joint_a2")
    lines = joints.read_text().splitlines()
    for i, label in enumerate(labels):
        if label == "joint_a2":  # a points-only sweep: nobody logged the swept joint
            cells = lines[i + 1].split(",")
            cells[2 + a2] = ""
            lines[i + 1] = ",".join(cells)
            q[i][a2] = ""
    joints.write_text("\n".join(lines) + "\n")
    out = tmp_path / "meas.csv"
    assert _join(joints, points, out, *MM_DEG) == 0
    assert _header(out.read_text().splitlines()) == "sweep,target," + ",".join(kr5.joint_names) + ",x,y,z"
    rows = _data_rows(out)
    assert [r[1] for r in rows] == ["" if s == "base" else "smr1" for s in labels]
    assert [r[2:8] for r in rows] == q
    assert sum(r[0] == "joint_a2" and r[2 + a2] == "" for r in rows) == 10


def test_library_value_carries_si(campaign, tmp_path):
    kr5 = load("kr5")
    joints, points, *_ = write_exports(tmp_path, campaign)
    joined = join_exports(read_joint_log(joints, kr5.joint_names), read_point_export(points),
                          length_unit="mm", angle_unit="deg", lower=kr5.lower, upper=kr5.upper, reach=kr5.reach)
    np.testing.assert_allclose(joined.points, campaign.points, rtol=1e-12, atol=0)
    np.testing.assert_allclose(joined.q, campaign.q, rtol=1e-12, atol=0)
    assert len(joined) == len(campaign) and not joined.by_name
    with pytest.raises(ValueError):
        join_exports(read_joint_log(joints, kr5.joint_names), read_point_export(points), length_unit="cm")


# --------------------------------------------------------------------------- refusals


def test_corpus_good_pair_joins(tmp_path):
    good = CORPUS / "good"
    for log in ("joints.csv", "named_joints.csv"):
        out = tmp_path / f"{log}.meas"
        assert _join(good / log, good / "points.txt", out, *MM_DEG) == 0
        ref = read_measurements(CORPUS.parent / "good" / "kr5_sweeps.csv", load("kr5").joint_names)
        rows = _data_rows(out)
        values = np.array([[float(c) if c else np.nan for c in r[1:]] for r in rows])
        np.testing.assert_allclose(values[:, 6:] / 1000, ref.points, rtol=1e-12)
        # The log holds 6 decimals of a degree: within half a unit of the last one.
        np.testing.assert_allclose(np.radians(values[:, :6]), ref.q, rtol=0, atol=np.radians(0.5e-6) * 1.001)


def test_corpus_is_there():
    assert len(CASES) >= 25 and all((CORPUS / c / "joints.csv").exists() for c in CASES)


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_exits_2_with_one_line_naming_file_and_line(case, tmp_path, capsys):
    spec = CASES[case]
    src = CORPUS / case
    before = {p.name: p.read_bytes() for p in src.iterdir()}
    out = tmp_path / "meas.csv"
    status = _join(src / "joints.csv", src / "points.txt", out, *spec["options"])
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert f"{src / spec['file']}:{spec['line']}: " in lines[0], lines[0]
    assert spec["says"] in lines[0], lines[0]
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary left
    assert {p.name: p.read_bytes() for p in src.iterdir()} == before


def test_existing_output_needs_force(campaign, tmp_path, capsys):
    joints, points, *_ = write_exports(tmp_path, campaign)
    out = tmp_path / "meas.csv"
    out.write_text("precious\n")
    assert _join(joints, points, out, *MM_DEG) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(out) in err[0] and "--force" in err[0]
    assert out.read_text() == "precious\n"
    assert _join(joints, points, out, *MM_DEG, "--force") == 0
    assert out.read_text().startswith("# pincal-measurements v2\n")


def test_refused_join_leaves_existing_output_untouched(tmp_path, capsys):
    src = CORPUS / "comma_decimal"
    out = tmp_path / "meas.csv"
    out.write_text("precious\n")
    assert _join(src / "joints.csv", src / "points.txt", out, *MM_DEG, "--force") == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert out.read_text() == "precious\n" and sorted(tmp_path.iterdir()) == [out]


def test_output_over_an_input_is_refused(tmp_path, capsys):
    for name in ("joints.csv", "points.txt"):
        shutil.copy(CORPUS / "good" / name, tmp_path / name)
    before = (tmp_path / "points.txt").read_bytes()
    assert _join(tmp_path / "joints.csv", tmp_path / "points.txt", tmp_path / "points.txt", *MM_DEG,
                 "--force") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "input" in err[0]
    assert (tmp_path / "points.txt").read_bytes() == before


def test_missing_input_file(tmp_path, capsys):
    assert _join(tmp_path / "nope.csv", CORPUS / "good" / "points.txt", tmp_path / "m.csv", *MM_DEG) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.csv" in err[0] and "cannot read" in err[0]
    assert not (tmp_path / "m.csv").exists()


@pytest.mark.parametrize("edit,says", [
    (lambda cells: cells.__setitem__(1, ""), "empty target"),
    (lambda cells: cells.__setitem__(1, "smr 1"), "is not a name"),
])
def test_bad_target_refused(campaign, tmp_path, capsys, edit, says):
    joints, points, labels, *_ = write_exports(tmp_path, campaign, target=True)
    lines = joints.read_text().splitlines()
    row = labels.index("joint_a3")
    cells = lines[row + 1].split(",")
    edit(cells)
    lines[row + 1] = ",".join(cells)
    joints.write_text("\n".join(lines) + "\n")
    out = tmp_path / "meas.csv"
    assert _join(joints, points, out, *MM_DEG) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{joints}:{row + 2}: " in err[0] and says in err[0], err
    assert not out.exists()


def test_target_on_a_base_row_refused(campaign, tmp_path, capsys):
    joints, points, labels, *_ = write_exports(tmp_path, campaign, target=True)
    text = joints.read_text()
    joints.write_text(text.replace("\nbase,,", "\nbase,smr1,", 1))
    assert _join(joints, points, tmp_path / "meas.csv", *MM_DEG) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{joints}:{labels.index('base') + 2}: target 'smr1' on a base row" in err[0]


def test_semicolon_joint_log_is_named_as_such(tmp_path, capsys):
    joints = tmp_path / "joints.csv"
    joints.write_text((CORPUS / "good" / "joints.csv").read_text().replace(",", ";"))
    assert _join(joints, CORPUS / "good" / "points.txt", tmp_path / "m.csv", *MM_DEG) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{joints}:1: " in err[0] and "comma-separated" in err[0]


def test_numbers_are_copied_verbatim_not_reformatted(tmp_path):
    """Trailing zeros, a plus sign and an exponent survive: the join never parses and reprints."""
    good = CORPUS / "good"
    joints, points = tmp_path / "joints.csv", tmp_path / "points.txt"
    j = (good / "joints.csv").read_text().splitlines()
    p = (good / "points.txt").read_text().splitlines()
    cells = j[8].split(",")
    cells[1] += "00"  # -16.615776 -> -16.61577600
    j[8] = ",".join(cells)
    p[8] = ";".join(["P8", "1.764444000e3", "-554.5080", "+366.202", "", ""])
    joints.write_text("\n".join(j) + "\n")
    points.write_text("\n".join(p) + "\n")
    out = tmp_path / "meas.csv"
    assert _join(joints, points, out, *MM_DEG) == 0
    row = _data_rows(out)[7]
    assert row[1] == cells[1] and row[7:] == ["1.764444000e3", "-554.5080", "+366.202"]


def test_any_chain_by_urdf(random_chain, tmp_path):
    """The columns are the chain's joints, whatever the robot: a random 5-joint DH arm."""
    arm = random_chain(7, n=5)
    meas = simulate(arm, CampaignPlan(points=6, base_points=4), seed=7).measurements
    joints, points, labels, q, p = write_exports(tmp_path, meas)
    out = tmp_path / "meas.csv"
    assert main(["join", str(joints), str(points), "--out", str(out), "--urdf", str(arm.urdf_path), *MM_DEG]) == 0
    assert _header(out.read_text().splitlines()) == "sweep,j1,j2,j3,j4,j5,x,y,z"
    rows = _data_rows(out)
    assert [r[1:6] for r in rows] == q and [r[6:] for r in rows] == p


@pytest.mark.parametrize("named", [False, True])
def test_joined_millimetres_and_degrees_identify_as_the_si_file(campaign, tmp_path, named):
    """The mm/deg export of a Spatial-Analyzer-like tracker and a joint log in degrees,
    joined by order or by name, read by the v2 reader: the same identification as the SI file."""
    kr5 = load("kr5")
    original = tmp_path / "sim.csv"
    write_measurements(campaign, original)
    joints, points, *_ = write_exports(tmp_path, campaign, named=named, shuffle=named)
    out = tmp_path / "joined.csv"
    assert _join(joints, points, out, *MM_DEG) == 0
    a, b = read_measurements(original, kr5), read_measurements(out, kr5)
    np.testing.assert_allclose(b.q, a.q, rtol=1e-12, atol=0)
    np.testing.assert_allclose(b.points, a.points, rtol=1e-12, atol=0)
    cal_a, cal_b = calibrate(a, kr5), calibrate(b, kr5)
    np.testing.assert_allclose(cal_b.chain.placements, cal_a.chain.placements, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cal_b.points_in_last, cal_a.points_in_last, rtol=1e-12, atol=1e-12)


def test_join_writes_the_coupling_directive(campaign, tmp_path):
    """``--coupling`` on join: the directive is in the file, and the reader applies it."""
    kr5 = load("kr5")
    readings = replace(campaign, couplings=(Coupling(2, 1.0, 1),)).readings(campaign.q)
    controller = replace(campaign, q=readings)  # what a FANUC-style controller logs
    joints, points, *_ = write_exports(tmp_path, controller, si=True)
    out = tmp_path / "joined.csv"
    assert _join(joints, points, out, "--coupling", "joint_a3 += 1 * joint_a2") == 0
    assert "# coupling: joint_a3 += 1.0 * joint_a2" in out.read_text().splitlines()
    read = read_measurements(out, kr5)
    np.testing.assert_allclose(read.q, campaign.q, rtol=0, atol=1e-12)  # the model's angles back
    assert main(["join", str(joints), str(points), "--out", str(tmp_path / "x.csv"), "--robot", "kr5",
                 "--coupling", "joint_a3 = joint_a2"]) == 2
