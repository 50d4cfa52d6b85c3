"""Rebuild the ``pincal join`` corpus of ``tests/measurements/test_join.py``.

    python tests/data/make_bad_join.py

From ``good/kr5_sweeps.csv`` (6 base points, 6 sweeps of 8, 3 poses) it
writes ``bad_join/good/``: the joint log in degrees (``joints.csv``: line 1
the header, row r on line r + 2; the same with a ``name`` column,
``named_joints.csv``) and a Spatial-Analyzer-style export in millimetres
(``points.txt``: a header line, then ``P1;x;y;z;;;;`` ..., point r on line
r + 2). Then one directory per cause the join must refuse, each a copy of
the good pair with one edit, and ``bad_join/cases.json``: per case the
options, and the file, line and words the one-line error must hold.

Self-contained on purpose (numpy only): the corpus must not change when pincal does.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "bad_join"
NAMES = [f"joint_a{i}" for i in range(1, 7)]
UNITS = ["--length-unit", "mm", "--angle-unit", "deg"]


def _good() -> tuple[list[str], list[list[str]], list[list[str]]]:
    """(sweep labels, joint cells [deg], point cells [mm]) of the good file's rows."""
    lines = (HERE / "good" / "kr5_sweeps.csv").read_text().splitlines()[4:]
    labels, joints, points = [], [], []
    for line in lines:
        cells = line.split(",")
        labels.append(cells[0])
        joints.append(["" if not c else f"{np.degrees(float(c)):.6f}" for c in cells[1:7]])
        points.append([f"{float(c) * 1000:.3f}" for c in cells[7:]])
    return labels, joints, points


def _joints(labels, joints, named: bool = False, names=None) -> list[str]:
    names = names or [f"P{r + 1}" for r in range(len(labels))]
    head = ",".join(["sweep", *(["name"] if named else []), *NAMES])
    return [head] + [",".join([s, *([n] if named else []), *q]) for s, n, q in zip(labels, names, joints)]


def _points(points, names=None, sep=";") -> list[str]:
    names = names or [f"P{r + 1}" for r in range(len(points))]
    return [sep.join(["Name", "X [mm]", "Y [mm]", "Z [mm]", "", "", ""])] + [
        sep.join([n, *p, "", "", "", ""]) for n, p in zip(names, points)]


def _edit(lines: list[str], line: int, text: str | None) -> list[str]:
    """``lines`` with 1-based ``line`` replaced by ``text`` (removed if None)."""
    out = list(lines)
    if text is None:
        del out[line - 1]
    else:
        out[line - 1] = text
    return out


def _cell(line: str, k: int, value: str, sep: str = ",") -> str:
    """``line`` with its cell ``k`` (0-based) replaced by ``value``."""
    cells = line.split(sep)
    cells[k] = value
    return sep.join(cells)


def _farthest(points) -> int:
    """The line of the point farthest from the centre of the cloud's bounding box."""
    xyz = np.array(points, dtype=float)
    centre = (xyz.min(axis=0) + xyz.max(axis=0)) / 2
    return int(np.argmax(np.linalg.norm(xyz - centre, axis=1))) + 2


def main() -> None:
    labels, joints, points = _good()
    good_j, good_n, good_p = _joints(labels, joints), _joints(labels, joints, named=True), _points(points)
    last = len(good_p)  # the last point's line
    far = _farthest(points)
    p9 = good_p[8]  # point 8 (line 9), a sweep of joint_a1
    metres = [good_p[0]] + [";".join([f"P{r + 1}", *(f"{float(c) / 1000:.6f}" for c in p), "", "", ""])
                            for r, p in enumerate(points)]
    cases = {
        # case: (joints lines, points lines, options, file at fault, line, words of the reason)
        "fewer_points": (good_j, good_p[:-1], UNITS, "joints.csv", last, "has no point"),
        "more_points": (good_j, good_p + ["P99;1500.0;-300.0;400.0;;;;"], UNITS, "points.txt", last + 1,
                        "has no row"),
        "bad_number": (good_j, _edit(good_p, 9, _cell(p9, 1, "1764.4.4", ";")), UNITS,
                       "points.txt", 9, "is not a number"),
        "nan_point": (good_j, _edit(good_p, 9, "P8;nan;-554.508;366.202"), UNITS, "points.txt", 9, "not a finite"),
        "overflow_joint": (_edit(good_j, 9, _cell(good_j[8], 2, "1e999")), good_p, UNITS, "joints.csv", 9,
                           "not a finite"),
        "five_fields": (good_j, _edit(good_p, 9, "P8;1764.444;-554.508;366.202;0.012"), UNITS, "points.txt", 9,
                        "5 fields"),
        "three_fields": (good_j, _edit(good_p, 9, "P8;1764.444;-554.508"), UNITS, "points.txt", 9, "3 fields"),
        "empty_field": (good_j, _edit(good_p, 9, "P8;1764.444;;366.202;;"), UNITS, "points.txt", 9,
                        "field 3 is empty"),
        "other_separator": (good_j, _edit(good_p, 9, "P8,1764.444,-554.508,366.202"), UNITS, "points.txt", 9,
                            "separated by ';'"),
        "comma_decimal": (good_j, [line.replace(".", ",") for line in good_p], UNITS, "points.txt", 2,
                          "comma decimal"),
        "millimetres_declared_metres": (good_j, good_p, ["--angle-unit", "deg"], "points.txt", far,
                                        "--length-unit mm"),
        "metres_declared_millimetres": (good_j, metres, UNITS, "points.txt", far, "--length-unit m"),
        "degrees_declared_radians": (good_j, good_p, ["--length-unit", "mm"], "joints.csv", 8,
                                     "--angle-unit deg"),
        "beyond_limits": (_edit(good_j, 9, _cell(good_j[8], 2, "172.0")), good_p,
                          UNITS, "joints.csv", 9, "beyond its limits"),
        "unknown_sweep": (_edit(good_j, 9, good_j[8].replace("joint_a1", "joint_a7", 1)), good_p, UNITS,
                          "joints.csv", 9, "'joint_a7' is neither"),
        "base_row_with_joint": (_edit(good_j, 3, "base,10.0,,,,,"), good_p, UNITS, "joints.csv", 3,
                                "base row with a joint value"),
        "empty_locked_cell": (_edit(good_j, 9, _cell(good_j[8], 3, "")), good_p, UNITS, "joints.csv", 9,
                              "joint_a3 is empty"),
        "wrong_cell_count": (_edit(good_j, 9, good_j[8] + ",0.0"), good_p, UNITS, "joints.csv", 9,
                             "8 cells, the header has 7"),
        "unknown_column": (_edit(good_j, 1, good_j[0].replace("joint_a6", "joint_6")), good_p, UNITS,
                           "joints.csv", 1, "'joint_6' is neither"),
        "missing_column": ([line.rsplit(",", 1)[0] for line in good_j], good_p, UNITS, "joints.csv", 1,
                           "no column 'joint_a6'"),
        "duplicate_column": (_edit(good_j, 1, good_j[0].replace("joint_a6", "joint_a5")), good_p, UNITS,
                             "joints.csv", 1, "'joint_a5' twice"),
        "points_not_utf8": (good_j, _edit(good_p, 1, "Name;X [\xb5m];Y;Z"), UNITS, "points.txt", 1, "not UTF-8"),
        "points_header_only": (good_j, good_p[:1], UNITS, "points.txt", 1, "header only"),
        "missing_name": (_edit(good_n, 9, good_n[8].replace("P8", "P80", 1)), good_p, UNITS, "joints.csv", 9,
                         "'P80' is not in"),
        "duplicate_row_name": (_edit(good_n, 9, good_n[8].replace("P8", "P7", 1)), good_p, UNITS,
                               "joints.csv", 9, "'P7' repeats line 8"),
        "duplicate_point_name": (good_n, _edit(good_p, 9, p9.replace("P8", "P7", 1)), UNITS, "points.txt", 9,
                                 "'P7' repeats line 8"),
        "unnamed_points": (good_n, good_p + ["P98;1500.0;-300.0;400.0", "P99;1500.0;-300.0;401.0"], UNITS,
                           "points.txt", last + 1, "2 point(s) named by no row"),
        "empty_name": (_edit(good_n, 9, good_n[8].replace("P8", "", 1)), good_p, UNITS, "joints.csv", 9,
                       "empty name"),
    }
    if OUT.exists():
        shutil.rmtree(OUT)
    (OUT / "good").mkdir(parents=True)
    for name, lines in (("joints.csv", good_j), ("named_joints.csv", good_n), ("points.txt", good_p)):
        (OUT / "good" / name).write_text("\n".join(lines) + "\n", encoding="utf-8")
    manifest = {}
    for case, (j, p, options, at, line, says) in cases.items():
        (OUT / case).mkdir()
        (OUT / case / "joints.csv").write_text("\n".join(j) + "\n", encoding="utf-8")
        encoding = "latin-1" if case == "points_not_utf8" else "utf-8"
        (OUT / case / "points.txt").write_bytes(("\n".join(p) + "\n").encode(encoding))
        manifest[case] = {"options": options, "file": at, "line": line, "says": says}
    (OUT / "cases.json").write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
