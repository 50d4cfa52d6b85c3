"""The ``pincal`` command line, one module per command: simulate, join, identify, validate, demo, plan, view,
compensate.

Each command module has ``add_parser(sub)`` and ``run(args) -> int``.
Exit status: 0 on success; 2 on bad input (measurement file, URDF, options,
existing output), with one line on stderr and no output left behind.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import warnings
from pathlib import Path

# One BLAS thread unless the environment says otherwise (read when numpy loads, so set before it):
# the command's linear algebra is on matrices of about 30 columns, where OpenBLAS's threads cost
# more than they save, and on a busy machine far more (a 30 x 30 eigh: 0.1 ms alone, 20 ms with
# two threads on two busy cores). No effect where numpy was imported first (a library caller).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .._version import __version__  # noqa: E402
from ..errors import PincalError, PincalWarning  # noqa: E402
from . import compensate, demo, identify, join, plan, simulate, validate, view  # noqa: E402

__all__ = ["EXIT_BAD_INPUT", "main", "run"]

EXIT_BAD_INPUT = 2

#: The subcommands, in the order ``pincal --help`` lists them.
COMMANDS = {"simulate": simulate, "join": join, "identify": identify, "validate": validate, "demo": demo,
            "plan": plan, "view": view, "compensate": compensate}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pincal",
        description="Kinematic calibration of serial revolute robots by circle point analysis "
        "with dual-vector line geometry, on Pinocchio.",
    )
    parser.add_argument("--version", action="version", version=f"pincal {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS.values():
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``pincal`` with ``argv`` (default: the process arguments); returns the exit status."""
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("always", PincalWarning)
        warnings.showwarning = _show_warning
        try:
            with tempfile.TemporaryDirectory(prefix="pincal-") as work:
                args.work_dir = Path(work)
                return COMMANDS[args.command].run(args)
        except PincalError as exc:
            print(f"pincal {args.command}: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"pincal: warning: {message}", file=sys.stderr)


def run() -> None:
    """The ``pincal`` console script: ``main()``, then exit without the interpreter's teardown.

    Tearing down numpy, Pinocchio and the command's objects takes about 40 ms
    (an eighth of a small command) and does nothing a finished command needs:
    every output was written and closed. The exit handlers still run and the
    standard streams are flushed (a failed flush exits 120, as Python's does).
    """
    import atexit

    status = main()
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        os._exit(120)
    os._exit(status)
