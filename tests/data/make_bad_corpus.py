"""Rebuild the corpus of the measurement-file tests (``tests/measurements/``).

    python tests/data/make_bad_corpus.py

writes ``good/kr5_sweeps.csv``, a valid file of a KUKA KR5 sixx R650-like arm
measured by a device about 1.5 m away (6 base points, 6 sweeps of 8 points
with non-zero locked joints, 3 pose points; micrometre/microradian
rounding, 20 µm noise), its variants in ``good/``, and in ``bad/`` one file
per cause a reader must refuse with its default arguments (and the KR5's
limits), each derived from the good one by editing the lines named in its
recipe. The line numbers there are those the tests
expect: the good file's layout is fixed (line 1 version, 2-3 comments,
4 header, 5-10 base, 11-58 sweeps a1..a6 of 8 lines each, 59-61 pose).

Self-contained on purpose (numpy only, its own forward kinematics): the
corpus must not change when pincal does. The files of the sigma column and of
the units diagnoses come from ``make_sigma_corpus.py`` beside it (written by this
script too).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
NAMES = [f"joint_a{i}" for i in range(1, 7)]
HEADER = ",".join(["sweep", *NAMES, "x", "y", "z"])
#: KR5 sixx R650 limits [deg].
LOWER_DEG = [-155, -180, -15, -350, -130, -350]
UPPER_DEG = [155, 65, 158, 350, 130, 350]
#: Classic DH rows (d, a, alpha) [m, rad] of a KR5-like arm; theta is the joint.
DH = [(0.335, 0.075, -np.pi / 2), (0.0, 0.270, 0.0), (0.0, 0.090, -np.pi / 2),
      (-0.295, 0.0, np.pi / 2), (0.0, 0.0, -np.pi / 2), (-0.080, 0.0, np.pi)]
#: The measured point on the flange fixture, off the last axis [m].
FIXTURE = np.array([0.043, -0.027, 0.061])
#: Locked configuration during sweeps [rad] (non-zero on purpose).
LOCKS = np.array([0.31, -1.21, 1.93, 0.42, 0.83, -0.52])
SWEEP_HALF_RANGE = 0.6  # [rad]
POINTS_PER_SWEEP = 8
FIRST_SWEEP_LINE = 11


def _fk(q: np.ndarray) -> np.ndarray:
    """(N, 3) fixture point in the robot base frame for (N, 6) joint angles [m]."""
    out = []
    for qi in q:
        t = np.eye(4)
        for (d, a, alpha), theta in zip(DH, qi):
            ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
            t = t @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                              [0, sa, ca, d], [0, 0, 0, 1]])
        out.append((t @ np.append(FIXTURE, 1.0))[:3])
    return np.array(out)


def _device_frame(points: np.ndarray) -> np.ndarray:
    """Robot-base points seen by a device 1.5 m away, turned 35° about z and tilted 3°."""
    a, b = np.radians(35.0), np.radians(3.0)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return points @ (rx @ rz).T + np.array([1.21, -0.64, -0.35])


def good_rows(rng: np.random.Generator) -> list[str]:
    """The data lines of the good file (base, 6 sweeps, pose), as text."""
    rows = []
    angles = np.radians(np.arange(6) * 60.0 + 10.0)
    radius = np.array([0.45, 0.6, 0.5, 0.55, 0.62, 0.48])
    base = np.c_[radius * np.cos(angles), radius * np.sin(angles), np.zeros(6)]
    for p in _device_frame(base) + rng.normal(0, 2e-5, (6, 3)):
        rows.append("base," + "," * 6 + ",".join(f"{v:.6f}" for v in p))
    for j, name in enumerate(NAMES):
        q = np.tile(LOCKS, (POINTS_PER_SWEEP, 1))
        q[:, j] += np.linspace(-SWEEP_HALF_RANGE, SWEEP_HALF_RANGE, POINTS_PER_SWEEP)
        q = np.round(q, 6)
        p = _device_frame(_fk(q)) + rng.normal(0, 2e-5, (POINTS_PER_SWEEP, 3))
        for qi, pi in zip(q, p):
            rows.append(",".join([name, *(f"{v:.6f}" for v in qi), *(f"{v:.6f}" for v in pi)]))
    q = np.round(LOCKS + rng.uniform(-0.4, 0.4, (3, 6)), 6)
    for qi, pi in zip(q, _device_frame(_fk(q)) + rng.normal(0, 2e-5, (3, 3))):
        rows.append(",".join(["pose", *(f"{v:.6f}" for v in qi), *(f"{v:.6f}" for v in pi)]))
    return rows


def good_lines() -> list[str]:
    """Every line of the good file (1-based line k is element k - 1)."""
    preamble = ["# pincal-measurements v1",
                "# robot: KUKA KR5 sixx R650 (simulated by tests/data/make_bad_corpus.py)",
                "# device: laser tracker 1.5 m from the base, noise 20 um"]
    return [*preamble, HEADER, *good_rows(np.random.default_rng(20240607))]


# ----------------------------------------------------------------------------- edits


def _cells(line: str) -> list[str]:
    return line.split(",")


def _set_cell(lines: list[str], line: int, column: str, value: str) -> list[str]:
    """``lines`` with the cell ``column`` of 1-based ``line`` set to ``value``."""
    out = list(lines)
    cells = _cells(out[line - 1])
    cells[_cells(HEADER).index(column)] = value
    out[line - 1] = ",".join(cells)
    return out


def _sweep_lines(j: int) -> range:
    """1-based lines of the sweep of joint index ``j``."""
    first = FIRST_SWEEP_LINE + j * POINTS_PER_SWEEP
    return range(first, first + POINTS_PER_SWEEP)


def _map_columns(lines: list[str], edit) -> list[str]:
    """Apply ``edit(cells) -> cells`` to the header and every data line."""
    return [line if line.startswith("#") else ",".join(edit(_cells(line))) for line in lines]


def _set_points(lines: list[str], at: range, points: np.ndarray, digits: int = 6) -> list[str]:
    out = list(lines)
    for line, p in zip(at, points):
        cells = _cells(out[line - 1])
        cells[-3:] = [f"{v:.{digits}f}" for v in p]
        out[line - 1] = ",".join(cells)
    return out


def _points(lines: list[str], at: range) -> np.ndarray:
    return np.array([[float(v) for v in _cells(lines[k - 1])[-3:]] for k in at])


def _scale_points(lines: list[str], factor: float) -> list[str]:
    def edit(cells):
        if cells[0] == "sweep":
            return cells
        return cells[:-3] + [f"{float(v) * factor:.6f}" for v in cells[-3:]]
    return _map_columns(lines, edit)


def _to_degrees(lines: list[str]) -> list[str]:
    def edit(cells):
        if cells[0] in ("sweep", "base"):
            return cells
        return [cells[0], *(f"{np.degrees(float(v)):.4f}" for v in cells[1:7]), *cells[7:]]
    return _map_columns(lines, edit)


def _comma_decimal(lines: list[str]) -> list[str]:
    return [line if line.startswith("#") else line.replace(",", ";").replace(".", ",")
            for line in lines]


def bad_files(lines: list[str]) -> dict[str, bytes]:
    """Each bad file's name and content, derived from the good ``lines``."""
    text = {}

    def put(name: str, new_lines: list[str], newline_at_end: bool = True) -> None:
        text[name] = ("\n".join(new_lines) + ("\n" if newline_at_end else "")).encode("utf-8")

    drop_a3 = _cells(HEADER).index("joint_a3")
    put("empty.csv", [], newline_at_end=False)
    put("only_comments.csv", lines[:3])
    put("header_only.csv", lines[:4])
    put("no_header.csv", lines[:3] + lines[4:])
    put("unsupported_version.csv", ["# pincal-measurements v3", *lines[1:]])
    put("missing_column.csv", _map_columns(lines, lambda c: c[:drop_a3] + c[drop_a3 + 1:]))
    put("misnamed_column.csv", [*lines[:3], HEADER.replace("joint_a3", "joint_3"), *lines[4:]])
    put("duplicate_column.csv", [*lines[:3], HEADER.replace("joint_a3", "joint_a2"), *lines[4:]])
    swap = _cells(HEADER).index("joint_a2"), _cells(HEADER).index("joint_a3")

    def swap_columns(cells):
        cells = list(cells)
        cells[swap[0]], cells[swap[1]] = cells[swap[1]], cells[swap[0]]
        return cells
    put("wrong_column_order.csv", _map_columns(lines, swap_columns))
    put("joint_not_in_chain.csv",
        lines[:19] + [lines[19].replace("joint_a2", "joint_a7", 1)] + lines[20:])
    put("empty_sweep_label.csv", lines[:19] + ["," + lines[19].split(",", 1)[1]] + lines[20:])
    put("nan_value.csv", _set_cell(lines, 22, "joint_a4", "nan"))
    put("inf_value.csv", _set_cell(lines, 30, "y", "inf"))
    put("overflow_value.csv", _set_cell(lines, 31, "z", "1e999"))
    put("text_in_number.csv", _set_cell(lines, 40, "x", "1.2O3"))
    put("empty_joint_cell.csv", _set_cell(lines, 33, "joint_a2", ""))
    put("empty_point_cell.csv", _set_cell(lines, 60, "z", ""))
    put("wrong_cell_count.csv", lines[:24] + [lines[24] + ",0.5"] + lines[25:])
    put("base_row_with_joints.csv", _set_cell(lines, 6, "joint_a1", "0.1"))
    put("missing_sweep.csv", [line for k, line in enumerate(lines, 1) if k not in _sweep_lines(4)])
    a3 = _sweep_lines(2)
    put("two_point_sweep.csv", [line for k, line in enumerate(lines, 1) if k not in a3[2:]])
    put("coincident_points.csv", _set_points(lines, _sweep_lines(3),
                                             np.tile(_points(lines, _sweep_lines(3))[:1], (8, 1))))
    ends = _points(lines, _sweep_lines(1))[[0, -1]]
    on_a_line = ends[0] + np.linspace(0, 1, 8)[:, None] * (ends[1] - ends[0])
    put("collinear_points.csv", _set_points(lines, _sweep_lines(1), on_a_line, digits=12))
    put("locked_joint_varies.csv", _set_cell(lines, 15, "joint_a3", "1.940000"))
    a6 = _sweep_lines(5)
    two_values = lines
    for k in a6:
        two_values = _set_cell(two_values, k, "joint_a6", "-0.920000" if k < a6[4] else "-0.120000")
    put("swept_joint_two_values.csv", two_values)
    put("comma_decimal.csv", _comma_decimal(lines))
    put("comma_decimal_values.csv", [*lines[:4], *(line.replace(".", ",") for line in lines[4:])])
    put("millimetres.csv", _scale_points(lines, 1000.0))
    put("degrees.csv", _to_degrees(lines))
    base = range(5, 11)
    ends = _points(lines, base)[[0, -1]]
    put("collinear_base.csv", _set_points(
        lines, base, ends[0] + np.linspace(0, 1, 6)[:, None] * (ends[1] - ends[0]), digits=12))
    put("coincident_base.csv", _set_points(lines, base, np.tile(_points(lines, base)[:1], (6, 1))))
    put("too_few_base.csv", lines[:4] + lines[8:])
    put("no_base.csv", lines[:4] + lines[10:])
    put("truncated_last_line.csv", lines[:-1] + [",".join(_cells(lines[-1])[:6])],
        newline_at_end=False)
    put("semicolon_row.csv", lines[:44] + [lines[44].replace(",", ";")] + lines[45:])
    put("semicolon_file.csv", [line if line.startswith("#") else line.replace(",", ";")
                               for line in lines])
    a5_limit = np.radians(UPPER_DEG[4])
    put("limit_slightly_beyond.csv", _set_cell(lines, 59, "joint_a5", f"{a5_limit + 0.002:.6f}"))
    put("locked_joint_follows_swept.csv", _follow(lines, HEADER))
    data = ("\n".join(lines) + "\n").encode("utf-8")
    latin1 = "# opérateur, device: laser".encode("latin-1")
    text["non_utf8.csv"] = data.replace(b"# device: laser", latin1)
    row45 = lines[44].encode("utf-8")
    text["non_utf8_data.csv"] = data.replace(row45, row45.replace(b"0.", b"0\xb7", 1))
    return text


def _follow(lines: list[str], header: str) -> list[str]:
    """``lines`` with joint_a3's reading following joint_a2's backwards in the a2 sweep (the
    controller counts joint 3 from the horizontal: reading_3 = model_3 - model_2)."""
    out = list(lines)
    columns = header.split(",")
    i2, i3 = columns.index("joint_a2"), columns.index("joint_a3")
    for k in _sweep_lines(1):
        cells = _cells(out[k - 1])
        cells[i3] = f"{LOCKS[2] - (float(cells[i2]) - LOCKS[1]):.6f}"
        out[k - 1] = ",".join(cells)
    return out


# ----------------------------------------------------------------------------- version 2

V2_HEADER = ",".join(["sweep", "target", *NAMES, "x", "y", "z"])


def v2_lines(lines: list[str]) -> list[str]:
    """The good file as version 2 in mm and degrees, target ``smr1``: the same layout
    (line 2 the units directive in place of the first comment, 4 the header)."""
    out = ["# pincal-measurements v2", "# units: length=mm angle=deg", lines[2], V2_HEADER]
    for line in lines[4:]:
        cells = _cells(line)
        label = cells[0]
        joints = ["" if label == "base" else repr(float(np.degrees(float(v)))) for v in cells[1:7]]
        points = [_mm(v) for v in cells[7:]]
        out.append(",".join([label, "" if label == "base" else "smr1", *joints, *points]))
    return out


def _mm(cell: str) -> str:
    """A metre value with 6 decimals as millimetres, exactly (the decimal point moved)."""
    sign, digits = ("-", cell[1:]) if cell.startswith("-") else ("", cell)
    whole, frac = digits.split(".")
    value = (whole + frac[:3]).lstrip("0") or "0"
    return f"{sign}{value}.{frac[3:]}"


def v2_si_lines(lines: list[str]) -> list[str]:
    """The good file as version 2 in SI with a target column (same layout)."""
    out = ["# pincal-measurements v2", lines[1], lines[2], V2_HEADER]
    for line in lines[4:]:
        label, rest = line.split(",", 1)
        out.append(f"{label},{'' if label == 'base' else 'smr1'},{rest}")
    return out


#: Targets of the rich version 2 file: two reflectors on the flange [m].
TARGETS = {"smr1": FIXTURE, "smr2": np.array([-0.052, 0.034, 0.071])}
#: The rich file's coupling: the controller counts joint_a3 from the horizontal.
RICH_COUPLING = "joint_a3 += 1 * joint_a2"


def rich_sweeps() -> list[tuple[str, int, np.ndarray, bool]]:
    """(label, joint, (m, 6) model angles [rad], points only) of the rich file's sweeps:
    a1 points only, a2 twice (two locks), a3..a5 once, a6 none; then 4 poses."""
    out = []
    for j, lock_shift, points_only in ((0, 0.0, True), (1, 0.0, False), (1, 0.25, False),
                                       (2, 0.0, False), (3, 0.0, False), (4, 0.0, False)):
        q = np.tile(LOCKS + lock_shift * (np.arange(6) == 2), (POINTS_PER_SWEEP, 1))
        q[:, j] += np.linspace(-SWEEP_HALF_RANGE, SWEEP_HALF_RANGE, POINTS_PER_SWEEP)
        out.append((NAMES[j], j, np.round(q, 6), points_only))
    poses = np.round(LOCKS + np.random.default_rng(5).uniform(-0.4, 0.4, (4, 6)), 6)
    out.append(("pose", -2, poses, False))
    return out


def rich_lines() -> list[str]:
    """A version 2 file with what version 1 cannot hold: two targets (smr2 not seen on every
    row), a points-only sweep, two sweeps of a joint, a joint without a sweep, a coupling, the
    device registered to the base (points in the root frame), no base rows."""
    rng = np.random.default_rng(11)
    out = ["# pincal-measurements v2", "# base: device", f"# coupling: {RICH_COUPLING}",
           "# robot: KUKA KR5 sixx R650 (simulated by tests/data/make_bad_corpus.py)", V2_HEADER]
    for label, j, q, points_only in rich_sweeps():
        for i, qi in enumerate(q):
            reading = qi.copy()
            reading[2] = qi[2] - qi[1]
            for name, fixture in TARGETS.items():
                if name == "smr2" and label != "pose" and i == 3:
                    continue  # line of sight
                p = _fk_point(qi, fixture) + rng.normal(0, 2e-5, 3)
                joints = ["" if (points_only and c == j) else f"{v:.6f}" for c, v in enumerate(reading)]
                out.append(",".join([label, name, *joints, *(f"{v:.6f}" for v in p)]))
    return out


def _fk_point(q: np.ndarray, fixture: np.ndarray) -> np.ndarray:
    global FIXTURE
    kept, FIXTURE = FIXTURE, fixture
    try:
        return _fk(q[None])[0]
    finally:
        FIXTURE = kept


def v2_bad_files(lines: list[str]) -> dict[str, bytes]:
    """Bad version 2 files, each derived from the mm/deg version 2 file (same layout)."""
    v2 = v2_lines(lines)
    text = {}

    def put(name: str, new_lines: list[str]) -> None:
        text[name] = ("\n".join(new_lines) + "\n").encode("utf-8")

    def with_line(k: int, line: str) -> list[str]:  # the new line becomes 1-based line k
        return [*v2[:k - 1], line, *v2[k - 1:]]

    def set_cell(rows: list[str], k: int, column: str, value: str) -> list[str]:
        out = list(rows)
        cells = _cells(out[k - 1])
        cells[V2_HEADER.split(",").index(column)] = value
        out[k - 1] = ",".join(cells)
        return out

    put("v2_unknown_length_unit.csv", [v2[0], "# units: length=cm angle=deg", *v2[2:]])
    put("v2_unknown_units_key.csv", [v2[0], "# units: length=mm angle=deg temperature=20", *v2[2:]])
    put("v2_unknown_base.csv", with_line(3, "# base: floor"))
    put("v2_units_twice.csv", with_line(3, "# units: length=mm"))
    put("v2_base_twice.csv", [*with_line(3, "# base: device")[:3], "# base: device",
                              *with_line(3, "# base: device")[3:]])
    put("v2_directive_after_header.csv", [*v2[:6], "# coupling: joint_a3 += 1 * joint_a2", *v2[6:]])
    put("v2_coupling_malformed.csv", with_line(3, "# coupling: joint_a3 = joint_a2"))
    put("v2_coupling_not_in_chain.csv", with_line(3, "# coupling: joint_a7 += 1 * joint_a2"))
    put("v2_coupling_itself.csv", with_line(3, "# coupling: joint_a3 += 1 * joint_a3"))
    put("v2_coupling_twice.csv", [*with_line(3, "# coupling: joint_a3 += 1 * joint_a2")[:3],
                                  "# coupling: joint_a3 += 0.5 * joint_a1", *v2[2:]])
    put("v2_coupling_chain.csv", [*with_line(3, "# coupling: joint_a3 += 1 * joint_a2")[:3],
                                  "# coupling: joint_a2 += 0.5 * joint_a1", *v2[2:]])
    put("v2_base_device_with_base_rows.csv", with_line(3, "# base: device"))
    partly = v2
    for k in list(_sweep_lines(1))[:4]:
        partly = set_cell(partly, k, "joint_a2", "")
    put("v2_sweep_partly_empty.csv", partly)
    put("v2_missing_target.csv", set_cell(v2, 30, "target", ""))
    put("v2_malformed_target.csv", set_cell(v2, 30, "target", "smr 1"))
    put("v2_target_on_base_row.csv", set_cell(v2, 6, "target", "smr1"))
    put("v2_target_in_v1.csv", ["# pincal-measurements v1", *v2_si_lines(lines)[1:]])
    put("v2_locked_joint_follows_swept.csv", _follow(v2_si_lines(lines), V2_HEADER))
    si = v2_si_lines(lines)
    put("v2_undeclared_millimetres.csv", [*si[:4], *_scale_points(si[4:], 1000.0)])
    put("v2_metres_declared_mm.csv", [si[0], "# units: length=mm", *si[2:]])
    put("v2_locked_joint_varies.csv", set_cell(v2, 15, "joint_a3", repr(float(np.degrees(1.94)))))
    return text


def good_variants(lines: list[str]) -> dict[str, bytes]:
    """Valid files: the good one, and the same rows laid out differently."""
    data_rows = lines[4:]
    order = np.random.default_rng(7).permutation(len(data_rows))
    shuffled = [data_rows[k] for k in order]
    with_extras = [lines[0], "", *lines[1:4], "# comment after the header", *lines[4:30], "",
                   "# another one", *lines[30:]]
    return {
        "kr5_sweeps.csv": ("\n".join(lines) + "\n").encode(),
        "kr5_sweeps_shuffled.csv": ("\n".join([*lines[:4], *shuffled]) + "\n").encode(),
        "kr5_sweeps_crlf.csv": ("\r\n".join(lines) + "\r\n").encode(),
        "kr5_sweeps_no_final_newline.csv": "\n".join(lines).encode(),
        "kr5_sweeps_blank_lines_and_comments.csv": ("\n".join(with_extras) + "\n").encode(),
        "kr5_sweeps_bom.csv": b"\xef\xbb\xbf" + ("\n".join(lines) + "\n").encode(),
        "kr5_sweeps_jitter.csv": ("\n".join(_jitter(lines)) + "\n").encode(),
        "kr5_v2_mm_deg.csv": ("\n".join(v2_lines(lines)) + "\n").encode(),
        "kr5_v2_si.csv": ("\n".join(v2_si_lines(lines)) + "\n").encode(),
        "kr5_v2_rich.csv": ("\n".join(rich_lines()) + "\n").encode(),
    }


def _jitter(lines: list[str]) -> list[str]:
    """The good file with ±2e-5 rad of encoder jitter on every joint reading of the sweeps."""
    rng = np.random.default_rng(3)
    out = list(lines)
    for k in range(FIRST_SWEEP_LINE, FIRST_SWEEP_LINE + 6 * POINTS_PER_SWEEP):
        cells = _cells(out[k - 1])
        cells[1:7] = [f"{float(v) + rng.uniform(-2e-5, 2e-5):.6f}" for v in cells[1:7]]
        out[k - 1] = ",".join(cells)
    return out


def main() -> None:
    import make_sigma_corpus  # the sigma column and the units diagnoses, beside (it imports this)

    lines = good_lines()
    for folder, files in (("good", {**good_variants(lines), **make_sigma_corpus.good_files(lines)}),
                          ("bad", {**bad_files(lines), **v2_bad_files(lines), **make_sigma_corpus.bad_files(lines)})):
        (HERE / folder).mkdir(exist_ok=True)
        for name, content in files.items():
            (HERE / folder / name).write_bytes(content)


if __name__ == "__main__":
    main()
