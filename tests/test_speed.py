"""What the speed work must not change: the public names, the start-up imports, the
refinement's Jacobians and normal equations, and the rank test (against SciPy)."""

from __future__ import annotations

import subprocess
import sys
import time
from unittest import mock

import numpy as np
import pytest

from conftest import robot
from pincal.identification.circle_point import identify
from pincal.refinement import AxisModel
from pincal.refinement.linalg import pivoted_qr
from pincal.refinement.normal_equations import Problem
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.util.arrays import distinct, median, rows_by_value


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
    assert out.splitlines() == ["[]", "33 True"]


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
        "print(sorted(m for m in ('pinocchio', 'scipy', 'matplotlib', 'meshcat', 'lxml', 'pyarrow', 'pincal.refinement')"
        " if m in sys.modules))\n"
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
        f"status = main(['identify', {str(tmp_path / 'm.csv')!r}, '--robot', 'kr5', '--out', {str(tmp_path / 'out')!r}])\n"
        "print(status, sorted(m for m in ('scipy', 'matplotlib', 'meshcat', 'pyarrow', 'numpy.ma', 'concurrent.futures')"
        " if m in sys.modules))\n"
    )
    assert out.splitlines()[-1] == "0 []"


def test_normal_equations_are_the_same_to_the_bit_on_one_thread_or_several():
    from pincal.util import parallel

    model, meas = _model_and_rows(targets=1, rows=20_000)
    problem = Problem.build(meas, model)
    with mock.patch.object(parallel, "worker_count", return_value=1):
        one = problem.normal_equations(model, chunk=1000)
    with mock.patch.object(parallel, "worker_count", return_value=3):
        three = problem.normal_equations(model, chunk=1000)
    assert np.array_equal(one.information, three.information) and np.array_equal(one.gradient, three.gradient)
    assert one.cost == three.cost and np.array_equal(one.general_residuals, three.general_residuals)
    # And they are the sums of the rows' own Jacobians (the model's, row by row).
    x, jac = model.point_jacobian(problem.q, problem.target)
    flat = jac.reshape(-1, jac.shape[-1])
    poses = problem.group == meas.n_joints + 1
    assert np.allclose(three.information[-1], flat[np.repeat(poses, 3)].T @ flat[np.repeat(poses, 3)],
                       rtol=1e-9, atol=1e-12)
    assert np.allclose(three.general_residuals, x - problem.points, rtol=0, atol=1e-15)


def test_map_blocks_raises_the_first_error_and_keeps_the_order():
    from pincal.util.parallel import map_blocks

    assert map_blocks(lambda b: b * b, 50, workers=4) == [b * b for b in range(50)]

    def fails(b):
        if b in (7, 9):
            if b == 7:
                time.sleep(0.05)  # block 9 raises first in time; 7 is the one a loop would raise
            raise ValueError(f"block {b}")
        return b

    with pytest.raises(ValueError, match="block 7"):
        map_blocks(fails, 20, workers=3)


@pytest.mark.parametrize("seed", range(4))
def test_distinct_and_median_are_numpys(seed):
    rng = np.random.default_rng(seed)
    for n in (0, 1, 2, 3, 10, 11, 1000):
        values = rng.normal(size=n)
        if n:
            assert median(values) == np.median(values)
            assert np.isnan(median(np.append(values, np.nan)))
        labels = rng.integers(-2, 6, (n, 2))
        np.testing.assert_array_equal(distinct(labels), np.unique(labels))
    assert np.isnan(median([]))
    for values in (rng.integers(-2, 5, 300), np.repeat(rng.permutation(6) - 1, rng.integers(1, 9, 6)),
                   np.zeros(0, dtype=int)):
        spans = rows_by_value(values, skip=-1)
        assert sorted(spans) == [v for v in distinct(values).tolist() if v != -1]
        for v, rows in spans.items():
            np.testing.assert_array_equal(np.arange(len(values))[rows], np.flatnonzero(values == v))


def _information(rank: int, p: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    root = rng.standard_normal((rank, p)) * np.logspace(0, -3, p)
    return root.T @ root


@pytest.mark.parametrize("seed", range(6))
def test_pivoted_qr_matches_scipy(seed):
    from scipy.linalg import qr

    rng = np.random.default_rng(seed)
    for a in (rng.standard_normal((30, 30)), rng.standard_normal((40, 12)), rng.standard_normal((8, 15)),
              _information(30, 30, seed)):
        _, r_ref, piv_ref = qr(a, pivoting=True, mode="economic")
        r, piv = pivoted_qr(a)
        assert np.array_equal(piv, piv_ref)
        assert np.allclose(np.abs(r), np.abs(r_ref), rtol=0, atol=1e-12 * np.abs(r_ref).max())
        assert np.allclose(a[:, piv].T @ a[:, piv], r.T @ r, rtol=0, atol=1e-12 * np.abs(a).max() ** 2)


@pytest.mark.parametrize("seed", range(6))
def test_pivoted_qr_finds_the_rank_and_the_columns_scipy_leaves_out(seed):
    from scipy.linalg import qr

    info = _information(24, 30, seed)
    values, vectors = np.linalg.eigh(info)
    root = np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T
    _, r_ref, piv_ref = qr(root, pivoting=True, mode="economic")
    r, piv = pivoted_qr(root)
    tol = 1e-7 * np.sqrt(values[-1])
    rank_ref, rank = int(np.sum(np.abs(np.diag(r_ref)) > tol)), int(np.sum(np.abs(np.diag(r)) > tol))
    assert rank == rank_ref == 24
    assert np.array_equal(np.sort(piv[rank:]), np.sort(piv_ref[rank_ref:]))


def _model_and_rows(targets: int, rows: int = 300):
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=5)
    meas = simulate(truth, CampaignPlan(noise=1e-5, poses=rows), seed=6).measurements
    model = AxisModel.from_calibration(identify(meas, nominal))
    if targets > 1:
        offsets = np.random.default_rng(7).uniform(-0.05, 0.05, (targets - 1, 3))
        model = AxisModel(model.directions, model.anchors, np.vstack([model.points, model.points[0] + offsets]),
                          model.plane_normal, model.plane_anchor)
    return model, meas


def test_columns_of_several_targets_match_finite_differences():
    model, meas = _model_and_rows(targets=3)
    q = meas.q[meas.kind == -2][:40]
    target = np.random.default_rng(8).integers(0, 3, len(q))
    x, jac, directions, anchors = model.columns(q, target)
    assert np.allclose(x.T, model.predict(q, target), atol=1e-14)
    h = 1e-6
    numeric = np.stack([(model.retract(e).predict(q, target) - model.retract(-e).predict(q, target)) / (2 * h)
                        for e in np.eye(model.n_params) * h], axis=0)  # (p, N, 3)
    assert np.abs(np.transpose(jac, (0, 2, 1)) - numeric).max() < 1e-8
    x2, jac2, none1, none2 = model.columns(q, target, axes=False)
    assert none1 is None and none2 is None and np.array_equal(x, x2) and np.array_equal(jac, jac2)
    # The moved axes: axis i where joints 1..i-1 have turned it, checked by turning the zero-reading axes.
    for i in range(1, model.n_joints):
        partial = AxisModel(model.directions[:i], model.anchors[:i], np.vstack([model.anchors[i],
                            model.anchors[i] + model.directions[i]]), model.plane_normal, model.plane_anchor)
        a = partial.predict(q[:, :i], 0)
        b = partial.predict(q[:, :i], 1)
        assert np.allclose(anchors[i].T, a, atol=1e-12) and np.allclose(directions[i].T, b - a, atol=1e-12)


def test_normal_equations_do_not_depend_on_the_chunk():
    model, meas = _model_and_rows(targets=1, rows=20000)
    problem = Problem.build(meas, model)
    whole, small = problem.normal_equations(model), problem.normal_equations(model, chunk=777)
    scale = np.abs(whole.information).max()
    assert np.abs(whole.information - small.information).max() < 1e-12 * scale
    assert np.abs(whole.gradient - small.gradient).max() < 1e-12 * np.abs(whole.gradient).max()
    assert whole.cost == pytest.approx(small.cost, rel=1e-12)
    # ... and equal the normal equations of the Jacobian formed row by row.
    x, jac = model.point_jacobian(problem.q)
    block = jac.transpose(2, 0, 1).reshape(model.n_params, -1)  # (p, 3N)
    general = whole.information[-1]
    assert np.abs(general - block @ block.T).max() < 1e-12 * np.abs(general).max()


def test_problem_rows_line_up_when_points_only_sweeps_are_out_of_joint_order():
    """General rows that span one range of the file but not in order (points-only sweeps of
    joints 1, 3, 2 in that file order, then the pose rows) are gathered, not taken as one slice."""
    nominal = robot("kr5")
    truth, _ = perturb_robot(nominal, seed=5)
    plan = CampaignPlan(noise=1e-5, points=12, points_only=(0, 1, 2), base_points=6, poses=20)
    meas = simulate(truth, plan, seed=6).measurements
    kind = meas.kind
    first = np.flatnonzero((kind == -1) | (kind >= 3))  # base rows and the sweeps with readings
    order = np.concatenate([first, *(np.flatnonzero(kind == j) for j in (0, 2, 1)), np.flatnonzero(kind == -2)])
    swapped = meas.subset(order)
    model = AxisModel.from_calibration(identify(meas, nominal))
    problem = Problem.build(swapped, model)
    rows = problem.rows
    assert rows[-1] - rows[0] + 1 == len(rows) and not (np.diff(rows) == 1).all()  # the trap
    np.testing.assert_array_equal(problem.q, swapped.q[rows])
    np.testing.assert_array_equal(problem.points, swapped.points[rows])
