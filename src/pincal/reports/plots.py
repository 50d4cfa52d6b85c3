"""Figures of a calibration: position errors and per-sweep circle residuals.

Figures are ``matplotlib.figure.Figure`` objects made without pyplot, so
nothing here touches pyplot's global state or needs a display: saving goes
through the Agg canvas. In a notebook (``%matplotlib inline``) a returned
figure shows as the cell's result. SI units in the arguments; millimetres,
micrometres and degrees only on the axes.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..util.arrays import distinct
from . import colors
from .colors import hex_color

if TYPE_CHECKING:
    from ..identification.calibration import Calibration
    from ..measurements import Measurements

__all__ = [
    "position_error_histogram",
    "pose_errors",
    "sweep_residual_plot",
    "write_figures",
]

#: Colours shared with the meshcat view (``colors``), as matplotlib takes them.
NOMINAL_COLOR = hex_color(colors.NOMINAL_COLOR)
CALIBRATED_COLOR = hex_color(colors.CALIBRATED_COLOR)
SWEEP_COLORS = tuple(hex_color(c) for c in colors.SWEEP_COLORS)
BASE_COLOR = hex_color(colors.BASE_COLOR)

#: File names ``write_figures`` uses.
HISTOGRAM_PNG = "position_errors.png"
RESIDUALS_PNG = "sweep_residuals.png"


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else float("nan")


def _save(fig: Figure, path: str | Path | None) -> None:
    if path is not None:
        fig.savefig(Path(path), dpi=120)


def position_error_histogram(
    err_nominal_m: np.ndarray,
    err_calibrated_m: np.ndarray,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """Histogram of the position errors of the nominal and calibrated models.

    The two error sets usually lie orders of magnitude apart, so the bins
    are logarithmic; each legend entry gives the RMS and the largest error.

    Args:
        err_nominal_m: (N,) position errors of the nominal model [m].
        err_calibrated_m: (M,) position errors of the calibrated model [m].
        path: Also write the figure there (PNG by the suffix).
        title: Figure title; default names the number of poses.
    """
    nominal = np.asarray(err_nominal_m, dtype=float).ravel() * 1e3
    calibrated = np.asarray(err_calibrated_m, dtype=float).ravel() * 1e3
    if len(nominal) == 0 or len(calibrated) == 0:
        raise ValueError("position_error_histogram needs at least one error of each model")
    both = np.concatenate([nominal, calibrated])
    positive = both[both > 0]
    low = positive.min() if len(positive) else 1e-6
    bins = np.geomspace(low / 1.2, max(both.max(), low) * 1.2, 60)
    fig = _new_figure(7.0, 3.6)
    ax = fig.add_subplot()
    for values, color, name in (
        (nominal, NOMINAL_COLOR, "nominal"),
        (calibrated, CALIBRATED_COLOR, "calibrated"),
    ):
        label = f"{name}: RMS {_rms(values):.3g} mm, max {values.max():.3g} mm"
        ax.hist(np.maximum(values, bins[0]), bins=bins, color=color, alpha=0.6, label=label)
        ax.axvline(_rms(values), color=color, linestyle="--", linewidth=1.2)
    ax.set_xscale("log")
    ax.set_xlabel("position error of the measured point [mm] (log scale; dashed: RMS)")
    ax.set_ylabel("poses")
    ax.set_title(title or f"Position error at {len(nominal)} held-out poses")
    ax.set_ylim(top=ax.get_ylim()[1] * 1.3)  # room for the legend
    ax.legend(loc="upper center", frameon=False)
    ax.grid(True, which="major", alpha=0.3)
    _save(fig, path)
    return fig


def sweep_residual_plot(cal: Calibration, path: str | Path | None = None) -> Figure:
    """The circle fit residuals of every sweep, and the base plane's.

    Left: each point's orthogonal distance to its sweep's circle [µm]
    against the swept joint's reading [deg]. Right: RMS (bar) and largest
    (tick) residual per sweep, and of the base points to the base plane.

    Args:
        cal: The calibration.
        path: Also write the figure there (PNG by the suffix).
    """
    meas = cal.measurements
    fig = _new_figure(10.0, 3.8)
    left, right = fig.subplots(1, 2, width_ratios=(2.2, 1.0))
    rms, worst, colors = [], [], []
    labels = []
    for k, (name, j, rows, circle) in enumerate(cal.circles()):
        color = SWEEP_COLORS[k % len(SWEEP_COLORS)]
        # Points only: along the circle, from its first point.
        q = np.rad2deg(meas.q[rows, j] if circle.readings else _angles_on(circle, meas.points[rows]))
        res = circle.residuals * 1e6
        order = np.argsort(q)
        labels.append(name)
        left.plot(q[order], res[order], "o-", color=color, linewidth=0.6, markersize=2.5, alpha=0.85, label=name)
        rms.append(circle.rms * 1e6)
        worst.append(circle.max_residual * 1e6)
        colors.append(color)
    left.set_xlabel("reading of the swept joint (points only: angle on the circle) [deg]")
    left.set_ylabel("distance to the fitted circle [µm]")
    left.set_title(f"Circle fit residuals ({cal.method} fit)")
    left.legend(fontsize="small", ncol=2, frameon=False)
    left.grid(True, alpha=0.3)

    if len(cal.base_residuals):
        labels = labels + ["base plane"]
        rms.append(_rms(cal.base_residuals) * 1e6)
        worst.append(float(np.abs(cal.base_residuals).max()) * 1e6)
        colors.append(BASE_COLOR)
    x = np.arange(len(labels))
    right.bar(x, rms, color=colors, alpha=0.8, label="RMS")
    right.scatter(x, worst, marker="_", s=200, color="black", label="max", zorder=3)
    right.set_xticks(x, labels, rotation=45, ha="right", fontsize="small")
    right.set_ylabel("residual [µm]")
    right.set_title("Per sweep")
    right.legend(fontsize="small", frameon=False)
    right.grid(True, axis="y", alpha=0.3)
    _save(fig, path)
    return fig


def pose_errors(cal: Calibration, meas: Measurements | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Position errors [m] of the nominal and calibrated models at ``pose`` rows.

    Both models are placed with the identified device pose and measured
    point, so the errors are those of the joint geometry alone.

    Args:
        cal: The calibration.
        meas: Held-out measurements whose pose rows to use; default the
            calibration's own (circle point identification does not use
            them, but the refinement in ``pipeline.calibrate`` fits them).

    Returns:
        (nominal (P,), calibrated (P,)), empty if there are no pose rows.
    """
    meas = cal.measurements if meas is None else meas
    rows = meas.pose_rows()
    if len(rows) == 0:
        return np.zeros(0), np.zeros(0)
    q, measured, target = meas.q[rows], meas.points[rows], meas.target[rows]
    pose = cal.base_in_device
    nominal = np.empty((len(rows), 3))
    for t in distinct(target):  # each target's point as identified, on the nominal chain
        nominal[target == t] = cal.robot.chain().points(q[target == t], cal.points_in_last[t])
    nominal = nominal @ pose[:3, :3].T + pose[:3, 3]
    calibrated = cal.predict_device(q, target)
    return (
        np.linalg.norm(nominal - measured, axis=1),
        np.linalg.norm(calibrated - measured, axis=1),
    )


def write_figures(cal: Calibration, directory: str | Path) -> list[Path]:
    """Write the figures of ``cal`` as PNG files into ``directory``; returns their paths.

    ``sweep_residuals.png`` always; ``position_errors.png`` when the
    measurements have pose rows (errors by ``pose_errors``).
    """
    directory = Path(directory)
    written = [directory / RESIDUALS_PNG]
    sweep_residual_plot(cal, written[0])
    nominal, calibrated = pose_errors(cal)
    if len(nominal):
        fitted = cal.refinement is not None
        title = f"Position error at the {len(nominal)} measured poses" + (
            " (used by the refinement)" if fitted else " (held out)"
        )
        written.append(directory / HISTOGRAM_PNG)
        position_error_histogram(nominal, calibrated, written[-1], title=title)
    return written


def _angles_on(circle, points: np.ndarray) -> np.ndarray:
    """(N,) angles [rad] of ``points`` about ``circle``'s normal, from its zero direction."""
    u = circle.zero_direction
    v = np.cross(circle.normal, u)
    d = points - circle.center
    return np.arctan2(d @ v, d @ u)
