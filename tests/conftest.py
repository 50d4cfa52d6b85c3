"""Fixtures and hooks: random DH chains as URDFs, the simulated campaigns tests in several folders
share, the notebook marker on nbmake's items, and ``--quick``.

The helper functions (robots loaded once, Pinocchio oracles, the reader's fast paths) are in
``helpers`` (tests/helpers/), imported as ``from helpers import ...``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from helpers import dh_urdf, random_dh_params, robot
from pincal.exports.urdf import write_calibrated_urdf
from pincal.identification.circle_point import identify
from pincal.robot.load import Robot, load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate

warnings.filterwarnings("ignore", category=DeprecationWarning, module="zmq")

#: What ``--quick`` leaves out: tests marked with these markers (declared in pyproject.toml).
QUICK_DESELECTS = ("slow", "browser", "notebook")


def pytest_addoption(parser):
    parser.addoption("--quick", action="store_true",
                     help="deselect the slow, browser and notebook tests (a developer's quick run; CI runs all)")


def pytest_collection_modifyitems(config, items):
    """Mark nbmake's notebook items ``notebook``; with ``--quick``, deselect the slow, browser and notebook tests."""
    for item in items:
        if item.path.suffix == ".ipynb":
            item.add_marker(pytest.mark.notebook)
    if not config.getoption("--quick"):
        return
    kept, deselected = [], []
    for item in items:
        marked = any(item.get_closest_marker(name) for name in QUICK_DESELECTS)
        (deselected if marked else kept).append(item)
    if deselected:
        config.hook.pytest_deselected(items=deselected)
        items[:] = kept


@pytest.fixture
def random_chain(tmp_path):
    """Factory: a Robot built from random DH rows, written as a URDF in tmp_path."""

    def make(seed: int, n: int = 6) -> Robot:
        path = tmp_path / f"random_dh_{seed}.urdf"
        path.write_text(dh_urdf(random_dh_params(np.random.default_rng(seed), n)))
        return load_robot(path)

    return make


@pytest.fixture(scope="module")
def kr5_case(tmp_path_factory):
    """(nominal robot, calibration, calibrated URDF path) of a perturbed KR5 (tests/viewer/, tests/cli/test_view.py)."""
    nominal = robot("kr5")
    real, _ = perturb_robot(nominal, seed=4)
    campaign = simulate(real, CampaignPlan(points=24, noise=1e-5), seed=5)
    cal = identify(campaign.measurements, nominal)
    path = tmp_path_factory.mktemp("view") / "kr5_calibrated.urdf"
    write_calibrated_urdf(cal, path)
    return nominal, cal, path


@pytest.fixture(scope="session")
def nominal_folders(tmp_path_factory):
    """{robot: a result folder whose calibrated robot is the nominal one} (tests/compensation/, tests/cli/)."""
    from helpers.compensation import nominal_result

    base = tmp_path_factory.mktemp("nominal_results")
    return {name: nominal_result(base / name, name) for name in ("kr5", "ur5")}


@pytest.fixture(scope="session")
def calibrated_cases(tmp_path_factory):
    """{robot: a perturbed robot calibrated from a simulated campaign: result folder, truth, campaign}
    (tests/compensation/, tests/cli/)."""
    from helpers.compensation import calibrated_result

    base = tmp_path_factory.mktemp("calibrated_results")
    return {name: calibrated_result(base / name, name) for name in ("kr5", "ur5")}
