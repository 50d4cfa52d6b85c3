"""``pincal view``: nominal and calibrated robots side by side in meshcat."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

import numpy as np

from ..errors import PincalError
from ..util.output import FILE, Output
from .options import (
    add_robot,
    floats,
    load_nominal,
    robot_inputs,
)


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="show nominal and calibrated robots side by side in meshcat",
                       description="Both robots in one meshcat scene (127.0.0.1 only), or a self-contained HTML page.")
    p.add_argument("nominal", type=Path, metavar="NOMINAL.urdf", nargs="?",
                   help="nominal URDF (or give --robot, --urdf or --dh)")
    p.add_argument("calibrated", type=Path, metavar="CALIBRATED.urdf")
    p.add_argument("--q", type=floats, metavar="DEG,...", help="joint readings to show [deg] (default zero)")
    p.add_argument("--offset", type=float, default=0.0, metavar="M",
                   help="shift the nominal robot along y [m] (default 0: overlaid)")
    p.add_argument("--html", type=Path, metavar="OUT.html", help="write a static page instead of serving")
    p.add_argument("--animate", action="store_true", help="sweep each joint in turn")
    p.add_argument("--measurements", type=Path, metavar="MEAS.csv",
                   help="also identify this file against the nominal robot and show its points, circles, axes "
                   "and DH frames")
    p.add_argument("--open", action="store_true", help="open the live page in a web browser")
    add_robot(p, required=False)
    p.add_argument("--force", action="store_true", help="replace an existing --html file")


def outputs(args) -> list[Output]:
    return [] if args.html is None else [Output(args.html, FILE, "--html")]


def inputs(args) -> list:
    return [args.nominal, args.calibrated, args.measurements, *robot_inputs(args)]


def _robots(args: argparse.Namespace):
    """The nominal robot (given once: NOMINAL.urdf, --robot, --urdf or --dh) and the calibrated one,
    its chain ending at the nominal robot's tip link."""
    from ..robot.load import load_robot

    given = [name for name in ("nominal", "robot", "urdf", "dh") if getattr(args, name, None) is not None]
    if len(given) != 1:
        raise PincalError("give the nominal robot once: NOMINAL.urdf, --robot NAME, --urdf PATH or --dh TABLE.csv"
                          + (f" (got {', '.join(given)})" if given else ""))
    nominal = load_nominal(argparse.Namespace(**{
        **vars(args), "robot": getattr(args, "robot", None), "dh": getattr(args, "dh", None),
        "urdf": args.nominal if args.nominal is not None else getattr(args, "urdf", None)}))
    package_dirs = getattr(args, "package_dir", None) or []
    return nominal, load_robot(args.calibrated, tip=nominal.tip_frame, package_dirs=package_dirs)


def run(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """``pincal view``; returns the exit status.

    ``args`` attributes (missing optional ones count as not given):
        nominal, calibrated: the two URDF paths; instead of ``nominal``, one of
            ``robot`` (a name), ``urdf`` or ``dh`` (with ``dh_convention``), as
            the other commands take them (``package_dir``, ``tip``,
            ``allow_xacro``, ``xacro_arg`` too).
        q: joint readings [deg] (sequence of n floats), or ``None`` for zero.
        offset: shift of the nominal robot along y [m].
        html: write the static page there instead of serving, or ``None``.
        animate: add the demo motion (each joint swings in turn).
        measurements: a measurement file; it is calibrated against the
            nominal robot as ``pincal identify`` does (outliers, refinement)
            and drawn as the points / circles / axes / frames layers.
        open: open the live page in the default browser.

    Serving blocks until Ctrl-C.
    """
    out = sys.stdout if out is None else out
    nominal, calibrated = _robots(args)
    calibration = None
    measurements = getattr(args, "measurements", None)
    if measurements is not None:
        from ..measurements import read_measurements
        from ..pipeline import calibrate
        from ..refinement.memory import check_refinement_memory

        check_refinement_memory(nominal.n_joints)
        calibration = calibrate(read_measurements(measurements, nominal), nominal)
    q = getattr(args, "q", None)
    if q is not None:
        if len(q) != nominal.n_joints:
            raise PincalError(f"--q: {len(q)} values for {nominal.n_joints} joints")
        q = np.deg2rad(np.asarray(q, dtype=float))
    errors = _joint_errors(Path(args.calibrated), nominal)
    note = "" if errors is None else (f"the calibrated robot is shown at its model angles: the readings plus the "
                                      f"joint errors ({errors.terms}) of joint_errors.json\n")
    html = getattr(args, "html", None)
    if html is not None:
        _write_page(args, (nominal, calibrated, calibration, q, errors), Path(html))
        out.write(note + f"wrote {html}\n")
        return 0
    view = _show(args, (nominal, calibrated, calibration, q, errors), None)
    out.write(note)
    out.write(f"meshcat: {view.url} (127.0.0.1 only; layers: {', '.join(view.layer_names)}); Ctrl-C to stop\n")
    out.flush()
    try:
        view.server.process.wait()
    except KeyboardInterrupt:
        pass
    finally:
        view.close()
    return 0


def _show(args, scene: tuple, html: Path | None):
    """The scene (nominal, calibrated robots, calibration, readings, joint errors) served, or recorded for
    the page ``html``; animated with ``--animate``."""
    from ..viewer import demo_motion, show_side_by_side

    nominal, calibrated, calibration, q, errors = scene
    view = show_side_by_side(
        nominal, calibrated, calibration=calibration, q=q,
        offset=float(getattr(args, "offset", 0.0) or 0.0), html=html,
        open=bool(getattr(args, "open", False)) and html is None,
        joint_errors=errors,
    )
    if getattr(args, "animate", False):
        view.animate(demo_motion(nominal), dt=1 / 30, repetitions=1)
        if html is not None:
            view.save_html(html)  # again, with the animation
    return view


def _joint_errors(calibrated: Path, nominal):
    """The ``joint_errors.json`` beside ``calibrated`` (its result folder's), on the nominal robot's gravity,
    or ``None`` (a rigid model)."""
    from ..exports.joint_errors_file import JOINT_ERRORS_JSON, read_joint_errors

    path = calibrated.parent / JOINT_ERRORS_JSON
    return read_joint_errors(path, nominal) if path.is_file() else None


def _write_page(args, scene: tuple, html: Path) -> None:
    """The static page, written whole to ``html`` (staged: ``pincal.util.output``)."""
    from ..util.output import atomic_file, commit_outputs, reserve_space

    reserve_space(html, 1 << 20)  # meshcat's page and scripts alone are over a megabyte
    with atomic_file(html) as tmp:
        _show(args, scene, tmp)
    commit_outputs([html])
