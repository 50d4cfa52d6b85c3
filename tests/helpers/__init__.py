"""Helpers the tests share: robots loaded once, random DH chains as URDFs, Pinocchio oracles, the
reader's fast paths, the folders the tests read.

Every test folder imports them as ``from helpers import ...`` (``tests/`` is on the path:
``pythonpath`` in pyproject.toml's pytest options); fixtures and hooks live in the conftest files.
Thematic helpers are in ``helpers.measurements``, ``helpers.viewer`` and ``helpers.compensation``.
"""

from __future__ import annotations

import functools
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np
import pinocchio as pin

from pincal.measurements import _fast, syntax
from pincal.measurements import read as reader
from pincal.pipeline import calibrate
from pincal.robot.load import load_robot
from pincal.robot.model import Robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate

#: The repository (README.md, examples/, notebooks/, src/).
ROOT = Path(__file__).resolve().parents[2]
#: The tests' data files (tests/data: the measurement corpus, DH tables, the join corpus, an independent sample).
DATA = ROOT / "tests" / "data"


@functools.cache
def robot(name: str) -> Robot:
    """A nominal robot, loaded once per test session."""
    return load_robot(name)


def dh_urdf(params: np.ndarray, name: str = "random_dh") -> str:
    """URDF text of a revolute chain from classic DH rows (d, θ, a, α) [m, rad]:
    joint i's frame is previous · Rz(θ) Tz(d) Tx(a) Rx(α), axis z."""
    links = ["<link name='link_0'/>"]
    joints = []
    for i, (d, theta, a, alpha) in enumerate(params):
        m = pin.SE3(pin.utils.rotate("z", theta), np.array([0, 0, d])) * pin.SE3(
            pin.utils.rotate("x", alpha), np.array([a, 0, 0])
        ) if i else pin.SE3(pin.utils.rotate("z", theta), np.array([0, 0, d]))
        rpy = pin.rpy.matrixToRpy(m.rotation)
        xyz = m.translation
        links.append(f"<link name='link_{i + 1}'/>")
        joints.append(
            f"<joint name='j{i + 1}' type='revolute'><parent link='link_{i}'/><child link='link_{i + 1}'/>"
            f"<origin xyz='{' '.join(repr(float(v)) for v in xyz)}' rpy='{' '.join(repr(float(v)) for v in rpy)}'/>"
            "<axis xyz='0 0 1'/><limit lower='-3.1' upper='3.1' effort='1' velocity='1'/></joint>"
        )
    return f"<?xml version='1.0'?>\n<robot name='{name}'>\n" + "\n".join(links + joints) + "\n</robot>\n"


def random_dh_params(rng: np.random.Generator, n: int = 6) -> np.ndarray:
    """(n, 4) DH rows mixing parallel (α = 0), intersecting (a = 0) and skew pairs."""
    rows = []
    for i in range(n):
        kind = ("parallel", "intersecting", "skew")[i % 3] if i else "skew"
        d = rng.uniform(-0.3, 0.3)
        theta = rng.uniform(-np.pi, np.pi)
        a = 0.0 if kind == "intersecting" else rng.uniform(0.1, 0.5)
        alpha = 0.0 if kind == "parallel" else rng.choice([-1, 1]) * rng.uniform(0.3, 2.8)
        rows.append((d if i else 0.3, theta, a, alpha))
    return np.array(rows)


def pinocchio_points(robot: Robot, q: np.ndarray, point_in_last: np.ndarray) -> np.ndarray:
    """(N, 3) root-frame measured point from Pinocchio's forward kinematics (the oracle)."""
    model = robot.model
    data = model.createData()
    out = []
    for qi in np.atleast_2d(q):
        pin.forwardKinematics(model, data, robot.full_configuration(qi))
        out.append(data.oMi[robot.joint_ids[-1]].act(point_in_last))
    return np.array(out)


def urdf_measured_points(path, joint_names, q: np.ndarray, frame: str = "measured_point") -> np.ndarray:
    """(N, 3) the origin of ``frame`` (default ``measured_point``) of a written URDF at readings ``q``
    (N, n) of ``joint_names``, by Pinocchio's own URDF parser and forward kinematics (the oracle)."""
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    fid = model.getFrameId(frame)
    idx = [model.joints[model.getJointId(n)].idx_q for n in joint_names]
    out = []
    for qi in q:
        full = pin.neutral(model)
        full[idx] = qi
        pin.framesForwardKinematics(model, data, full)
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


def pinocchio_axes(robot: Robot, q: np.ndarray | None = None):
    """Joint axes (directions (n, 3), points (n, 3)) from Pinocchio's joint Jacobian (world frame)."""
    model = robot.model
    data = model.createData()
    qi = np.zeros(robot.n_joints) if q is None else q
    full = robot.full_configuration(qi)
    pin.computeJointJacobians(model, data, full)
    jac = pin.getJointJacobian(model, data, robot.joint_ids[-1], pin.ReferenceFrame.WORLD)
    dirs, points = [], []
    for jid in robot.joint_ids:
        col = jac[:, model.joints[jid].idx_v]
        w, v = col[3:], col[:3]
        # World-frame twist of a revolute joint: v = -w x p = p x w; closest point p = w x v / |w|^2.
        dirs.append(w / np.linalg.norm(w))
        points.append(np.cross(w, v) / (w @ w))
    return np.array(dirs), np.array(points)


# --------------------------------------------------------------------------- the reader's fast paths

#: The fast paths: the byte scan with numpy's loadtxt always; if pyarrow is installed, the byte
#: scan with pyarrow's numbers ("pyarrow") and the Arrow-first parser of big files ("arrow").
BACKENDS = ["loadtxt", *(["pyarrow", "arrow"] if _fast.pyarrow_module() is not None else [])]


@contextmanager
def numbers_by(backend: str):
    """Make the fast path be ``backend`` (``BACKENDS``) whatever the file size; with "arrow", the
    Arrow-first parser is tried first and the byte scan with pyarrow's numbers is its fallback."""
    if backend == "loadtxt":
        with mock.patch.object(_fast, "pyarrow_module", return_value=None):
            yield
    elif backend == "pyarrow":
        with mock.patch.object(_fast, "PYARROW_MIN_BYTES", 0), \
                mock.patch.object(reader, "parse_arrow", side_effect=syntax.Fallback):
            yield
    else:
        with mock.patch.object(_fast, "PYARROW_MIN_BYTES", 0):
            yield


# --------------------------------------------------------------------------- calibrated campaigns


def _calibrate(name, noise, seed, lock=None):
    """(nominal, truth, campaign, calibration) of a perturbed ``name`` (exports/test_urdf.py, geometry/test_dh.py)."""
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=seed)
    campaign = simulate(truth, CampaignPlan(noise=noise, lock=lock), seed=seed + 1)
    return nominal, truth, campaign, calibrate(campaign.measurements, nominal)


@functools.cache
def _robot(name):
    """A nominal robot, loaded once (test_campaign_variants.py, simulation/test_simulate.py, cli/test_simulate.py)."""
    return load_robot(name)


@functools.cache
def _truth(name, seed):
    """The perturbed "real" robot of ``seed``, made once."""
    return perturb_robot(_robot(name), seed=seed)[0]
