"""The marker of a result folder: how pincal knows a folder holds its own result and nothing else.

Every folder pincal writes (``identify``'s and ``demo``'s ``--out``, ``simulate``'s ``--truth``,
``pincal.write_outputs``) gets, written last, a file ``.pincal-result`` (JSON)::

    {"format": "pincal-result 1", "pincal": "0.2.0", "command": "pincal identify",
     "argv": [...], "pid": 1234,
     "files": {"dh.csv": {"bytes": 2201, "sha256": "..."}, ...}}

listing every file written, with its size and SHA-256. ``--force`` replaces a folder only if
:func:`check_result` finds it replaceable: the marker is there and readable, and every entry of
the folder is a file it lists, unchanged (a file added since, or edited, or a link: not
replaceable, and named).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from .._version import __version__

__all__ = ["MARKER", "ResultCheck", "check_result", "read_marker", "write_marker"]

#: The marker's file name, in the result folder.
MARKER = ".pincal-result"
_FORMAT = "pincal-result 1"
#: Names listed in a refusal at most.
_NAMED = 5


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _entries(folder: Path) -> tuple[list[str], list[str]]:
    """(regular files, everything else: links, folders holding no file, devices), relative
    POSIX paths, the marker left out."""
    files, other = [], []
    for top, dirs, names in os.walk(folder, followlinks=False):
        base = Path(top).relative_to(folder)
        for name in dirs:
            if os.path.islink(os.path.join(top, name)):
                other.append((base / name).as_posix())
        for name in names:
            path = Path(top, name)
            rel = (base / name).as_posix()
            if rel == MARKER:
                continue
            (files if path.is_file() and not path.is_symlink() else other).append(rel)
        if not dirs and not names and base != Path("."):
            other.append(base.as_posix() + "/")
    return sorted(files), sorted(other)


def write_marker(folder: str | Path, command: str) -> Path:
    """Write ``folder``'s marker, listing every file in it (size, SHA-256); returns its path.

    ``command``: what wrote the folder (``"pincal identify"``).
    """
    folder = Path(folder)
    files, _ = _entries(folder)
    listing = {rel: {"bytes": (folder / rel).stat().st_size, "sha256": _digest(folder / rel)} for rel in files}
    data = {"format": _FORMAT, "pincal": __version__, "command": command, "argv": list(sys.argv),
            "pid": os.getpid(), "files": listing}
    path = folder / MARKER
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return path


def read_marker(folder: str | Path) -> dict | None:
    """``folder``'s marker as written, or ``None`` when there is none or it is not pincal's."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != _FORMAT or not isinstance(data.get("files"), dict):
        return None
    return data


@dataclass(frozen=True)
class ResultCheck:
    """What a folder holds, against its marker.

    Attributes:
        folder: The folder.
        marked: It has a marker pincal can read.
        foreign: Entries pincal did not write (relative paths; a folder ends with ``/``).
        changed: Files the marker lists whose content changed since.
        pid: The process that wrote the result (the marker's), or ``None``.
    """

    folder: Path
    marked: bool
    foreign: tuple[str, ...]
    changed: tuple[str, ...]
    pid: int | None = None

    @property
    def replaceable(self) -> bool:
        """A pincal result and nothing else: replacing it loses nothing pincal cannot write again."""
        return self.marked and not self.foreign and not self.changed

    @property
    def reason(self) -> str:
        """Why it is not replaceable, in words (``""`` when it is)."""
        if not self.marked:
            return "is not a pincal result (no readable .pincal-result marker in it)"
        parts = []
        if self.foreign:
            parts.append(f"holds {_names(self.foreign)}, which pincal did not write")
        if self.changed:
            them = "them" if len(self.changed) > 1 else "it"
            parts.append(f"{_names(self.changed)} changed since pincal wrote {them}")
        return "; ".join(parts)


def _names(items: tuple[str, ...]) -> str:
    shown = ", ".join(items[:_NAMED])
    return shown + (f" and {len(items) - _NAMED} more" if len(items) > _NAMED else "")


def check_result(folder: str | Path) -> ResultCheck:
    """Check ``folder`` (an existing folder) against its marker (module docstring)."""
    folder = Path(folder)
    marker = read_marker(folder)
    files, other = _entries(folder)
    if marker is None:
        return ResultCheck(folder, False, tuple(files + other), ())
    listed = marker["files"]
    foreign, changed = list(other), []
    for rel in files:
        entry = listed.get(rel)
        if not isinstance(entry, dict):
            foreign.append(rel)
        elif (folder / rel).stat().st_size != entry.get("bytes") or _digest(folder / rel) != entry.get("sha256"):
            changed.append(rel)
    pid = marker.get("pid")
    return ResultCheck(folder, True, tuple(sorted(foreign)), tuple(changed), pid if isinstance(pid, int) else None)
