"""The corpus files of the sigma column (spec v2) and of the units diagnoses (the row named), for
``tests/measurements/``; written by ``python tests/data/make_bad_corpus.py`` with the rest.

Derived from the good file of ``make_bad_corpus`` (same layout: line 4 the header, 5-10 base,
11-58 sweeps, 59-61 pose), numpy only as it is.
"""

from __future__ import annotations

import numpy as np
from make_bad_corpus import HEADER, V2_HEADER, _cells, _set_cell, v2_lines


def sigma_texts() -> list[str]:
    """The sigma of each data row of the good file (57 rows), as written in metres: a tracker's
    8-40 µm to 0.1 µm, every other one with an exponent (``2.13e-05``), the rest positional."""
    values = np.round(np.random.default_rng(17).uniform(8e-6, 4e-5, 57), 7)
    return [f"{v:.2e}" if k % 2 else f"{v:.7f}" for k, v in enumerate(values)]


def _decimal_times_1000(text: str) -> str:
    """A decimal's text times 1000, exactly, without exponent (``2.13e-05`` -> ``0.0213``)."""
    mantissa, _, power = text.partition("e")
    whole, _, frac = mantissa.partition(".")
    digits, point = whole + frac, len(whole) + int(power or 0) + 3
    if point <= 0:
        return "0." + "0" * -point + digits.lstrip("0")
    digits = digits.ljust(point, "0")
    return (digits[:point].lstrip("0") or "0") + ("." + digits[point:] if digits[point:] else "")


def v2_sigma_lines(lines: list[str]) -> list[str]:
    """The good file as version 2 in SI with a sigma column (same layout: line 4 the header)."""
    return ["# pincal-measurements v2", lines[1], lines[2], HEADER + ",sigma",
            *(f"{row},{s}" for row, s in zip(lines[4:], sigma_texts()))]


def v2_sigma_mm_lines(lines: list[str], exponent_every: int = 0) -> list[str]:
    """The mm/deg version 2 file (target smr1) with the sigmas of ``v2_sigma_lines`` in mm, the
    decimal point moved (the same numbers: read in metres, the two files' sigmas agree to the
    bit); with ``exponent_every``, every so many rows written with an exponent (``2.13E-2``)."""
    v2 = v2_lines(lines)
    out = [*v2[:3], V2_HEADER + ",sigma"]
    for k, (row, s) in enumerate(zip(v2[4:], sigma_texts())):
        mm = _decimal_times_1000(s)
        if exponent_every and k % exponent_every == 0:
            mm = f"{float(mm) * 10:.15g}E-1"
        out.append(f"{row},{mm}")
    return out


def _with_sigma(rows: list[str], line: int, text: str) -> list[str]:
    out = list(rows)
    out[line - 1] = out[line - 1].rsplit(",", 1)[0] + "," + text
    return out


def bad_files(lines: list[str]) -> dict[str, bytes]:
    """Bad files of the sigma column and of the units diagnoses (which row is named)."""
    mm, si = v2_sigma_mm_lines(lines), v2_sigma_lines(lines)
    text = {}

    def put(name: str, new_lines: list[str]) -> None:
        text[name] = ("\n".join(new_lines) + "\n").encode("utf-8")

    put("v2_sigma_empty.csv", _with_sigma(mm, 30, ""))
    put("v2_sigma_zero.csv", _with_sigma(mm, 31, "0"))
    put("v2_sigma_negative.csv", _with_sigma(mm, 32, "-0.021"))
    put("v2_sigma_nan.csv", _with_sigma(mm, 33, "nan"))
    put("v2_sigma_overflow.csv", _with_sigma(mm, 34, "1e999"))
    put("v2_sigma_text.csv", _with_sigma(mm, 35, "0.0x1"))
    put("v2_sigma_in_v1.csv", ["# pincal-measurements v1", *si[1:]])
    header = HEADER.replace(",x,y,z", ",sigma,x,y,z")
    put("v2_sigma_not_last.csv", [*si[:3], header, *si[4:]])
    put("v2_sigma_too_large.csv", _with_sigma(mm, 40, "250"))
    metres = [*mm[:4], *(row.rsplit(",", 1)[0] + "," + s for row, s in zip(mm[4:], sigma_texts()))]
    put("v2_sigma_metres_in_mm.csv", _with_sigma(metres, 44, "0.000005"))
    # The units diagnoses name the row that holds the bad value.
    put("wild_coordinate.csv", _set_cell(lines, 40, "x", "1e308"))
    put("wild_joint_value.csv", _set_cell(lines, 30, "joint_a2", "1e308"))
    put("locked_joint_odd_first_row.csv", _set_cell(lines, 11, "joint_a3", "1.940000"))
    v2 = v2_lines(lines)
    columns = V2_HEADER.split(",")

    def set_v2(k: int, column: str, value: str) -> list[str]:
        out = list(v2)
        cells = _cells(out[k - 1])
        cells[columns.index(column)] = value
        out[k - 1] = ",".join(cells)
        return out

    put("v2_wild_coordinate_mm.csv", set_v2(33, "z", "-1e308"))
    put("v2_sweep_first_row_empty.csv", set_v2(19, "joint_a2", ""))
    one_filled = list(v2)  # joint_a2's sweep (lines 19-26) points only but for line 24
    for k in range(19, 27):
        if k != 24:
            one_filled[k - 1] = set_v2(k, "joint_a2", "")[k - 1]
    put("v2_sweep_one_row_filled.csv", one_filled)
    put("v2_wild_joint_value.csv", set_v2(30, "joint_a2", "1e308"))
    return text


def good_files(lines: list[str]) -> dict[str, bytes]:
    """The good sigma files: SI, mm (the same sigmas, the decimal point moved), mm with exponents."""
    return {
        "kr5_v2_sigma.csv": ("\n".join(v2_sigma_lines(lines)) + "\n").encode(),
        "kr5_v2_sigma_mm.csv": ("\n".join(v2_sigma_mm_lines(lines)) + "\n").encode(),
        "kr5_v2_sigma_mm_exponents.csv": ("\n".join(v2_sigma_mm_lines(lines, exponent_every=5)) + "\n").encode(),
    }
