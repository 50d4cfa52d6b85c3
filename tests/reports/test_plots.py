"""Figures are written, say what they show, and leave pyplot alone."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from helpers import robot
from pincal.identification.circle_point import identify
from pincal.measurements import POSE
from pincal.reports import plots
from pincal.simulation import CampaignPlan, perturb_robot, simulate


@pytest.fixture(scope="module")
def case():
    """(calibration with 100 held-out pose rows, the simulated campaign, the real robot)."""
    nominal = robot("kr5")
    real, _ = perturb_robot(nominal, seed=11)
    campaign = simulate(real, CampaignPlan(points=24, poses=100, noise=1e-5), seed=12)
    return identify(campaign.measurements, nominal), campaign, real


def assert_png(path: Path, min_size=(600, 300)) -> None:
    assert path.is_file()
    with Image.open(path) as img:
        assert img.format == "PNG"
        assert img.size[0] >= min_size[0] and img.size[1] >= min_size[1]
        # Not a blank canvas: many distinct colours.
        assert len(img.convert("RGB").getcolors(maxcolors=1 << 20) or ()) > 50


def test_histogram_is_written_with_both_models(tmp_path):
    rng = np.random.default_rng(0)
    nominal, calibrated = rng.uniform(1e-3, 5e-3, 200), rng.uniform(5e-6, 3e-5, 200)
    fig = plots.position_error_histogram(nominal, calibrated, tmp_path / "h.png")
    assert_png(tmp_path / "h.png")
    (ax,) = fig.axes
    assert ax.get_xscale() == "log"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0].startswith("nominal: RMS") and labels[1].startswith("calibrated: RMS")
    assert f"{np.sqrt(np.mean((calibrated * 1e3) ** 2)):.3g} mm" in labels[1]
    with pytest.raises(ValueError):
        plots.position_error_histogram(nominal, [])


def test_residual_plot_shows_every_sweep_and_the_base(case, tmp_path):
    cal = case[0]
    fig = plots.sweep_residual_plot(cal, tmp_path / "r.png")
    assert_png(tmp_path / "r.png")
    left, right = fig.axes
    assert [line.get_label() for line in left.get_lines()] == list(cal.robot.joint_names)
    ticks = [t.get_text() for t in right.get_xticklabels()]
    assert ticks == [*cal.robot.joint_names, "base plane"]
    bars = [p.get_height() for p in right.patches]
    assert np.allclose(bars[:-1], [c.rms * 1e6 for *_, c in cal.circles()])


def test_pose_errors_against_the_truth(case):
    """At the held-out poses: calibrated error at the noise level, nominal error far above it."""
    cal, campaign, real = case
    nominal, calibrated = plots.pose_errors(cal)
    assert nominal.shape == calibrated.shape == (100,)
    # Oracle: the real robot's exact points in the device frame, from the simulation's truth.
    meas = cal.measurements
    rows = meas.pose_rows()
    root = real.chain().points(meas.q[rows], campaign.point_in_last)
    pose = campaign.device_in_root
    exact = (root - pose[:3, 3]) @ pose[:3, :3]
    assert np.abs(meas.points[rows] - exact).max() <= 1e-5 + 1e-12  # the ±10 µm noise
    # pose_errors measures against the noisy points: within the noise of the error to the truth.
    to_truth = np.linalg.norm(cal.predict_device(meas.q[rows]) - exact, axis=1)
    assert np.abs(calibrated - to_truth).max() <= np.sqrt(3) * 1e-5 + 1e-12
    assert to_truth.max() < 30e-6
    assert np.sqrt(np.mean(nominal**2)) > 20 * np.sqrt(np.mean(calibrated**2))
    empty = plots.pose_errors(cal_without_poses(cal))
    assert empty[0].shape == empty[1].shape == (0,)


def cal_without_poses(cal):
    meas = cal.measurements
    return dataclasses.replace(cal, measurements=meas.subset(meas.kind != POSE))


def test_write_figures(case, tmp_path):
    cal = case[0]
    written = plots.write_figures(cal, tmp_path)
    assert [p.name for p in written] == [plots.RESIDUALS_PNG, plots.HISTOGRAM_PNG]
    for path in written:
        assert_png(path)
    # Without pose rows there is nothing held out: the residuals only.
    (tmp_path / "no_poses").mkdir()
    only = plots.write_figures(cal_without_poses(cal), tmp_path / "no_poses")
    assert [p.name for p in only] == [plots.RESIDUALS_PNG]


def test_figures_leave_pyplot_alone(case):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    plots.sweep_residual_plot(case[0])
    plots.position_error_histogram([1e-3], [1e-5])
    assert plt.get_fignums() == before


def test_pincal_identify_plots_writes_the_figures(case, tmp_path):
    """``pincal identify MEAS.csv --robot kr5 --out DIR --plots`` writes both PNG figures into DIR."""
    cli = pytest.importorskip("pincal.cli")
    from pincal.measurements import write_measurements

    _, campaign, _ = case
    meas = tmp_path / "meas.csv"
    write_measurements(campaign.measurements, meas)
    out = tmp_path / "out"
    assert cli.main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--plots"]) == 0
    for name in (plots.RESIDUALS_PNG, plots.HISTOGRAM_PNG):
        assert_png(out / name)
