"""What every command shares around its work: its outputs claimed before it starts, its work
folder, signals turned into a clean unwind, and one line for every way it can fail.

- Before a command loads anything, its outputs are claimed (``pincal.util.output``: checked,
  locked, leftovers of killed runs resolved) and the work folders of dead runs in ``$TMPDIR``
  removed; its own work folder (``args.work_dir``) is removed when it ends, however it ends.
- SIGINT (Ctrl-C), SIGTERM and SIGHUP unwind the command (every staging folder and file
  removed); further ones are ignored until the unwind is done. SIGXFSZ is ignored, so that a
  write beyond ``ulimit -f`` fails (EFBIG) instead of killing the process.
- Every failure is one line on stderr: a pincal error, an ``OSError`` (the path and its cause),
  memory exhausted: exit 2; Ctrl-C: 130; SIGTERM, SIGHUP: 128 + the signal's number.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import PincalError
from ..util.locks import make_work_folder, remove_stale_work_folders, remove_work_folder
from ..util.output import claim_outputs, committed, output_path

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "Terminated", "command_session", "failure", "unwinding_signals"]

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

_STOPPING = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Terminated(BaseException):
    """A SIGTERM or SIGHUP, raised where the main thread is so that every ``finally`` runs.

    Attributes:
        signum: The signal's number.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(signal.Signals(signum).name)


def _stop(signum: int, frame) -> None:
    for s in _STOPPING:  # the unwind runs whole: a second Ctrl-C would leave staging behind
        signal.signal(s, signal.SIG_IGN)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


@contextmanager
def unwinding_signals() -> Iterator[None]:
    """Install the handlers (module docstring) for the block; the previous ones come back after.
    Outside the main thread (where Python runs handlers) nothing is installed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (*_STOPPING, signal.SIGXFSZ)}
    for s in _STOPPING:
        signal.signal(s, _stop)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        yield
    finally:
        for s, handler in previous.items():
            if handler is not None:  # None: installed outside Python, left as it is
                signal.signal(s, handler)


@contextmanager
def command_session(args, outputs, inputs) -> Iterator[list[Path]]:
    """Claim ``outputs`` (``pincal.util.output.Output``s) of the command ``args.command`` reading
    ``inputs``, and give it a work folder (``args.work_dir``), for the block. Yields a list that
    holds, once the block is left, the outputs it had moved into place."""
    remove_stale_work_folders()
    work = make_work_folder("work")
    args.work_dir = work
    written: list[Path] = []
    try:
        with claim_outputs(outputs, force=bool(getattr(args, "force", False)), inputs=inputs,
                           command=f"pincal {args.command}"):
            try:
                yield written
            finally:
                written.extend(committed())
    finally:
        remove_work_folder(work)


def failure(command: str, exc: BaseException, written: tuple = ()) -> tuple[str, int] | None:
    """(the one line on stderr, the exit status) of ``exc`` ending ``pincal command``; ``None``
    for an exception that is not a way a command can end (a bug: its traceback is shown).
    ``written``: the outputs already in place when it ended."""
    if isinstance(exc, PincalError):
        return f"pincal {command}: error: {exc}", EXIT_BAD_INPUT
    if isinstance(exc, OSError):
        return f"pincal {command}: error: {_os_error(exc)}", EXIT_BAD_INPUT
    if isinstance(exc, MemoryError):
        detail = f": {exc}" if str(exc) else ""
        return f"pincal {command}: error: out of memory{detail}", EXIT_BAD_INPUT
    done = "after writing " + ", ".join(str(p) for p in written) if written else "nothing written"
    if isinstance(exc, KeyboardInterrupt):
        return f"pincal {command}: interrupted (Ctrl-C); {done}", EXIT_INTERRUPTED
    if isinstance(exc, Terminated):
        return f"pincal {command}: stopped by {exc}; {done}", 128 + exc.signum
    return None


def _os_error(exc: OSError) -> str:
    """``PATH: cause`` of an OSError, staging names shown as the output's (``out/dh.csv``)."""
    cause = exc.strerror or str(exc)
    if not exc.filename:
        return cause
    where = output_path(exc.filename)
    if exc.filename2:
        where += f" -> {output_path(exc.filename2)}"
    return f"{where}: {cause}"

