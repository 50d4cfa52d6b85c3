"""The house rules on imports: ``import pincal`` imports nothing heavy and keeps every public name,
and each command imports only what it needs."""

from __future__ import annotations

import subprocess
import sys

from helpers import robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate


def _python(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


def test_the_package_imports_nothing_heavy_and_keeps_every_public_name():
    out = _python(
        "import sys, pincal\n"
        "print(sorted(m for m in ('numpy', 'pinocchio', 'scipy', 'lxml') if m in sys.modules))\n"
        "import importlib\n"
        "for name in pincal.__all__:\n"
        "    obj = getattr(pincal, name)\n"
        "    mod = getattr(obj, '__module__', None)\n"
        "    assert name == '__version__' or getattr(importlib.import_module(mod), name) is obj, name\n"
        "print(len(pincal.__all__), sorted(pincal.__all__) == sorted(set(pincal.__all__)))\n"
    )
    assert out.splitlines() == ["[]", "37 True"]


def test_refine_and_identify_stay_the_functions_whatever_is_imported_first():
    out = _python(
        "import pincal.refinement.solver, pincal.identification.circle_point, pincal.pipeline\n"
        "import pincal\n"
        "from pincal import refine, identify\n"
        "print(callable(refine), callable(identify), pincal.refine is refine, pincal.identify is identify)\n"
    )
    assert out == "True True True True"


def test_the_cli_imports_only_what_a_command_needs():
    out = _python(
        "import sys, pincal.cli\n"
        "print(sorted(m for m in ('pinocchio', 'scipy', 'matplotlib', 'meshcat', 'lxml', 'pyarrow',"
        " 'pincal.refinement') if m in sys.modules))\n"
    )
    assert out == "[]"


def test_identify_on_a_small_file_imports_no_more_than_it_needs(tmp_path):
    """No SciPy, plotting, viewer, pyarrow (small file) or numpy.ma (its import is 17 ms)."""
    meas = simulate(perturb_robot(robot("kr5"), seed=1)[0], CampaignPlan(points=12), seed=2).measurements
    from pincal.measurements import write_measurements

    write_measurements(meas, tmp_path / "m.csv")
    out = _python(
        "import sys\n"
        "from pincal.cli import main\n"
        f"status = main(['identify', {str(tmp_path / 'm.csv')!r}, '--robot', 'kr5',"
        f" '--out', {str(tmp_path / 'out')!r}])\n"
        "print(status, sorted(m for m in ('scipy', 'matplotlib', 'meshcat', 'pyarrow', 'numpy.ma',"
        " 'concurrent.futures') if m in sys.modules))\n"
    )
    assert out.splitlines()[-1] == "0 []"
