"""The ``pincal`` command line, one module per command: simulate, join, identify, validate, demo, plan, view,
compensate.

Each command module has ``add_parser(sub)``, ``outputs(args)`` and ``inputs(args)`` (what it
writes and reads, claimed before it starts: ``session``) and ``run(args) -> int``.
Exit status: 0 on success; 2 on bad input (measurement file, URDF, options,
existing output), a file system error (full, read-only, permissions, links) or memory exhausted,
with one line on stderr and no output left behind; 130 on Ctrl-C, 128 + the signal's number on
SIGTERM or SIGHUP, the same.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

# One BLAS thread unless the environment says otherwise (read when numpy loads, so set before it):
# the command's linear algebra is on matrices of about 30 columns, where OpenBLAS's threads cost
# more than they save, and on a busy machine far more (a 30 x 30 eigh: 0.1 ms alone, 20 ms with
# two threads on two busy cores). No effect where numpy was imported first (a library caller).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .._version import __version__  # noqa: E402
from ..errors import PincalWarning  # noqa: E402
from ..util.output import commit_outputs  # noqa: E402
from . import compensate, demo, identify, join, plan, simulate, validate, view  # noqa: E402
from .session import EXIT_BAD_INPUT, command_session, failure, unwinding_signals  # noqa: E402

__all__ = ["EXIT_BAD_INPUT", "main", "run"]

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
    command = COMMANDS[args.command]
    written: list = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("always", PincalWarning)
        warnings.showwarning = _show_warning
        try:
            outputs, inputs = _declared(command, "outputs", args), _declared(command, "inputs", args)
            with unwinding_signals(), command_session(args, outputs, inputs) as written:
                status = command.run(args)
                if status == 0:
                    commit_outputs()
                return status
        except BaseException as exc:
            ending = failure(args.command, exc, tuple(written))
            if ending is None:
                raise
            print(ending[0], file=sys.stderr)
            return ending[1]


def _declared(command, what: str, args) -> list:
    """A command's ``outputs(args)`` or ``inputs(args)``; none for a command that declares none
    (its writers still claim their outputs when they write: ``pincal.util.output``)."""
    function = getattr(command, what, None)
    return [] if function is None else function(args)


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
