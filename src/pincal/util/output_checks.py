"""What an output path may be: the checks made before a command writes anything.

An output must not be an input, hold one, be the current folder or one of its parents, the home
folder or the filesystem root (:func:`what_would_be_lost`); must not be a symbolic link; an
existing file is replaced only with ``force``, an existing folder only with ``force`` and only if
it holds a pincal result and nothing else (:mod:`pincal.util.marker`); the filesystem must have
room for what the command will write (:func:`reserve_space`). ``pincal.util.output`` applies them.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import OutputExistsError, OutputRefusedError, OutputSpaceError
from .marker import check_result

__all__ = [
    "FILE", "FOLDER", "Output", "check_apart", "check_existing", "check_writable", "force_word", "link_words",
    "missing_parents", "reserve_space", "what_would_be_lost",
]

FOLDER, FILE = "folder", "file"


@dataclass(frozen=True)
class Output:
    """An output a command will write.

    Attributes:
        path: Where.
        kind: ``"folder"`` or ``"file"``.
        option: The command-line option naming it (``"--out"``), for messages; ``""`` from Python.
    """

    path: Path
    kind: str = FOLDER
    option: str = ""


def force_word(output: Output) -> str:
    return "--force" if output.option else "force=True"


def what_would_be_lost(path: Path, inputs: Sequence[str | Path]) -> str | None:
    """What writing ``path`` would lose: ``"is the input meas.csv"``, ``"holds the current folder"``; or None."""
    real = Path(os.path.realpath(path))
    if real == Path(real.anchor):
        return "is the filesystem root"
    places = [(Path(os.path.realpath(p)), f"the input {p}") for p in inputs if p is not None and os.path.lexists(p)]
    with contextlib.suppress(OSError):
        places.append((Path(os.path.realpath(os.getcwd())), "the current folder"))
    with contextlib.suppress(RuntimeError, KeyError, OSError):
        places.append((Path(os.path.realpath(Path.home())), "your home folder"))
    for place, words in places:
        if real == place:
            return f"is {words}"
        if real in place.parents:
            return f"holds {words}"
        with contextlib.suppress(OSError):
            if os.path.isfile(path) and os.path.isfile(place) and os.path.samefile(path, place):
                return f"is {words} (a link to the same file)"
    return None


def link_words(path: Path) -> str:
    target = os.readlink(path)
    dangling = "" if os.path.exists(path) else ", which does not exist"
    return (f"is a symbolic link (to {target}{dangling}); pincal does not write through links: "
            "give the real path, or remove the link")


def missing_parents(path: Path, shown: Path) -> list[Path]:
    """The parent folders of ``path`` to make, outermost first; refuses a parent that is not a folder."""
    missing, parent = [], path.parent
    while not os.path.lexists(parent):
        missing.append(parent)
        parent = parent.parent
    if not parent.is_dir():
        raise OutputRefusedError(shown, f"{parent} is not a folder")
    return missing[::-1]


def check_existing(output: Output, path: Path, force: bool, empty_ok: bool) -> None:
    """Refuse ``path`` as it is now unless ``output`` may take its place."""
    if not os.path.lexists(path):
        return
    option, shown = output.option or "path", output.path
    if output.kind == FILE:
        if path.is_dir():
            raise OutputRefusedError(shown, f"is a folder, where a file goes: choose another {option}")
        if not path.is_file():
            raise OutputRefusedError(shown, f"is not a regular file: choose another {option}")
        if not force:
            raise OutputExistsError(shown, f"exists; pass {force_word(output)} to replace it")
        return
    if not path.is_dir():
        raise OutputRefusedError(shown, f"is a file, where a result folder goes: pincal does not replace it; "
                                 f"choose another {option}")
    with os.scandir(path) as entries:
        empty = next(entries, None) is None
    check = None if empty else check_result(path)
    if check is not None and not check.replaceable:
        raise OutputRefusedError(shown, f"exists and {check.reason}; {force_word(output)} replaces only a folder "
                                 f"holding a pincal result and nothing else: move them out or choose another {option}")
    if not (force or (empty and empty_ok)):
        what = " (an empty folder)" if empty else " (a pincal result)"
        raise OutputExistsError(shown, f"exists{what}; pass {force_word(output)} to replace it")
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputRefusedError(shown, "cannot be replaced: no write permission on it")


def check_apart(outputs: Sequence[Output], paths: Sequence[Path]) -> None:
    for i, (a, pa) in enumerate(zip(outputs, paths)):
        for b, pb in zip(outputs[i + 1:], paths[i + 1:]):
            if pa == pb or pa in pb.parents or pb in pa.parents:
                raise OutputRefusedError(pb, f"{b.option or 'this output'} and {a.option or 'another output'} "
                                         f"({pa}) overlap: give them paths apart")


def reserve_space(path: str | Path, total: int, largest: int | None = None) -> None:
    """Refuse now, before computing, what the filesystem of ``path`` cannot take.

    Args:
        path: An output (claimed: its folder exists).
        total: What will be written there [bytes], at least.
        largest: The largest single file of it [bytes] (default ``total``), against the file
            size limit (``ulimit -f``, RLIMIT_FSIZE).

    Raises:
        OutputSpaceError: less free space than ``total``, or a file size limit below ``largest``.
    """
    import resource

    folder = Path(os.path.abspath(path)).parent
    while not folder.is_dir():
        folder = folder.parent
    stat = os.statvfs(folder)
    free = stat.f_bavail * stat.f_frsize
    if free < total:
        raise OutputSpaceError(path, total, free)
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    largest = total if largest is None else largest
    if limit != resource.RLIM_INFINITY and limit < largest:
        raise OutputSpaceError(path, largest, limit, "file size")


def check_writable(path: str | Path, force: bool) -> Path:
    """``path`` as a Path; raises OutputExistsError if it exists and not ``force``, OutputRefusedError
    if it is a symbolic link."""
    path = Path(path)
    if os.path.islink(path):
        raise OutputRefusedError(path, link_words(path))
    if path.exists() and not force:
        raise OutputExistsError(path)
    return path
