"""The house's structure, checked from the source: layers in order and no import circle
(``pincal._layers``), no function over 60 lines without a reason, no file over 450 lines."""

from __future__ import annotations

import ast
import shutil

import pytest

from helpers import ROOT
from pincal import _layers

PACKAGE = ROOT / "src" / "pincal"
MAX_FUNCTION_LINES = 60
MAX_FILE_LINES = 450
#: A function may be longer when the comment just above its ``def`` (or its first decorator) says why.
WHOLE = "# Reads better whole:"


def _comment_above(lines: list[str], first: int) -> list[str]:
    """The comment lines right above line ``first`` (1-based), nearest last."""
    out, k = [], first - 2
    while k >= 0 and lines[k].strip().startswith("#"):
        out.insert(0, lines[k].strip())
        k -= 1
    return out


def test_the_layers_are_in_order_and_no_module_imports_itself_back():
    assert _layers.check() == []


@pytest.mark.parametrize("case", ["upward", "circle", "lazy upward"])
def test_the_layer_check_finds_what_breaks_the_rule(tmp_path, case):
    """The check can fail: an upward import, a circle and a lazy upward import in a copy are found."""
    copy = tmp_path / "pincal"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    if case == "upward":
        (copy / "geometry" / "lines.py").write_text((copy / "geometry" / "lines.py").read_text()
                                                    + "\nfrom ..reports import report  # noqa\n")
        expected = "pincal.geometry.lines imports pincal.reports.report (layer reports above geometry)"
    elif case == "lazy upward":
        (copy / "util" / "arrays.py").write_text((copy / "util" / "arrays.py").read_text()
                                                 + "\ndef f():\n    from ..robot import model  # noqa\n")
        expected = "pincal.util.arrays imports pincal.robot.model (layer robot above util)"
    else:
        (copy / "util" / "noise.py").write_text((copy / "util" / "noise.py").read_text()
                                                + "\nfrom .units import parse_units  # noqa\n")
        (copy / "util" / "units.py").write_text((copy / "util" / "units.py").read_text()
                                                + "\nfrom .noise import noise_sigma  # noqa\n")
        expected = "import circle: pincal.util.noise -> pincal.util.units -> pincal.util.noise"
    found = _layers.check(copy)
    assert any(v.startswith(expected) for v in found), found


def _long_functions(path):
    lines = path.read_text(encoding="utf-8").splitlines()
    for node in ast.walk(ast.parse("\n".join(lines))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES and not any(c.startswith(WHOLE) for c in _comment_above(lines, first)):
                yield f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length} lines)"


def test_no_function_is_over_60_lines_without_a_reason():
    assert [f for p in sorted(PACKAGE.rglob("*.py")) for f in _long_functions(p)] == []


def test_no_file_is_over_450_lines():
    long = {str(p.relative_to(ROOT)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_FILE_LINES}
    assert long == {}
