"""Every report of a calibration: dh.csv, report.json, printed tables, figures (figures imported on first use)."""

from .colors import AXIS_COLOR, BASE_COLOR, CALIBRATED_COLOR, NOMINAL_COLOR, SWEEP_COLORS, hex_color, rgba
from .report import (
    calibration_notes,
    calibration_table,
    dh_csv,
    plan_table,
    refinement_dict,
    refinement_summary,
    refinement_table,
    report_dict,
    std_table,
    table2,
    write_json,
)

__all__ = [
    "AXIS_COLOR",
    "BASE_COLOR",
    "CALIBRATED_COLOR",
    "calibration_notes",
    "calibration_table",
    "dh_csv",
    "hex_color",
    "NOMINAL_COLOR",
    "plan_table",
    "pose_errors",
    "position_error_histogram",
    "refinement_dict",
    "refinement_summary",
    "refinement_table",
    "report_dict",
    "rgba",
    "std_table",
    "SWEEP_COLORS",
    "sweep_residual_plot",
    "table2",
    "write_figures",
    "write_json",
]

#: The figures' names: imported on first use, so that reports without figures do not load matplotlib.
_PLOTS = ('position_error_histogram', 'pose_errors', 'sweep_residual_plot', 'write_figures')


def __getattr__(name: str):
    if name in _PLOTS:
        from . import plots

        return getattr(plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
