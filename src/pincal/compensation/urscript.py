"""URScript programs: their targets found in the text, and the text with only those numbers rewritten.

Targets: the first argument of every ``movej``, ``movel``, ``movep`` and ``servoj`` that is a
literal, a joint list ``[q1, ..., q6]`` [rad] or a pose ``p[x, y, z, rx, ry, rz]`` (metres and a
rotation vector [rad], in the robot's base frame), and every ``p[...]`` or joint list assigned
to a variable (``wp1 = p[...]``, ``global home = [...]``) that a move takes as its target. A
move to anything else (``pose_trans(...)``, a function's argument) is left as written and
listed, as are ``movec`` and every literal that is not a target (``set_tcp``'s pose, the offsets
given to ``pose_trans``). ``set_tcp(p[...])`` sets the TCP of the targets after it: the pose
relative to the flange (the URDF's ``tool0``).

Seeds: as the controller runs the program, each target's from the one before (text order, a
variable at its first move); the first pose from the nominal zero. Comments and strings are
skipped; every other byte is kept.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..util.units import NUMBER, parse_number
from .poses import pose, rotation_vector_near
from .targets import JOINTS, POSE, Kept, Target, TargetFileError, TargetProgram, format_number, line_at

__all__ = ["read_urscript", "rewrite_urscript"]

_MOVE = re.compile(r"\b(movej|movel|movep|servoj|movec)\s*\(")
_SET_TCP = re.compile(r"\bset_tcp\s*\(")
_ASSIGN = re.compile(r"^[ \t]*(?:(?:global|local)[ \t]+)?([A-Za-z_]\w*)[ \t]*=[ \t]*(p?\[)", re.M)
_NAME_ARG = re.compile(r"([A-Za-z_]\w*)\s*[,)]")
#: Decimals written: metres and radians to 1e-10 (the solver's tolerance is 1e-9).
DECIMALS = 10


def _mask(text: str) -> str:
    """``text`` with comments and string contents blanked (same length), so that offsets agree."""
    out, i, n = list(text), 0, len(text)
    while i < n:
        c = text[i]
        if c == "#":
            j = text.find("\n", i)
            j = n if j < 0 else j
            out[i:j] = " " * (j - i)
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out[i + 1:j] = " " * (j - i - 1)
            i = j + 1
        else:
            i += 1
    return "".join(out)


def _literal(code: str, start: int, path: Path, text: str) -> tuple[list[tuple[int, int]], int, bool]:
    """(spans of the elements, end offset, all are number literals) of the list whose ``[`` is at ``start``."""
    end = code.find("]", start)
    if end < 0:
        raise TargetFileError(path, line_at(text, start), "a '[' without its ']'")
    spans, pos, literal = [], start + 1, True
    for piece in code[start + 1:end].split(","):
        stripped = piece.strip()
        first = pos + len(piece) - len(piece.lstrip())
        spans.append((first, first + len(stripped)))
        literal = literal and NUMBER.fullmatch(stripped) is not None
        pos += len(piece) + 1
    return spans, end + 1, literal


def _values(text: str, spans, path: Path, what: str) -> np.ndarray:
    try:
        return np.array([parse_number(text[a:b]) for a, b in spans])
    except ValueError as exc:
        raise TargetFileError(path, line_at(text, spans[0][0]), f"{what}: {exc}") from None


def _target(text, code, bracket, name, order, n, path, tcp) -> Target | None:
    """The target of the literal at ``bracket`` (``p[`` or ``[``), or None if not all numbers."""
    is_pose = code[bracket] == "p"
    spans, _, literal = _literal(code, bracket + 1 if is_pose else bracket, path, text)
    line = line_at(text, bracket)
    size = 6 if is_pose else n
    if len(spans) != size:
        what = "a pose p[x, y, z, rx, ry, rz]" if is_pose else f"a joint list of the {n} joints"
        raise TargetFileError(path, line, f"malformed target {text[bracket:spans[-1][1] + 1]!r}: {len(spans)} "
                              f"values for {what}")
    if not literal:
        return None
    values = _values(text, spans, path, "malformed target")
    if not is_pose:
        return Target(name, 0, line, JOINTS, None, values, order=order, spans=tuple(spans), tcp=tcp,
                      old=tuple(values))
    return Target(name, 0, line, POSE, pose(values[:3], pin.exp3(values[3:])), None, seed="previous",
                  order=order, spans=tuple(spans), tcp=tcp, old=tuple(values))


def _tcps(text: str, code: str, path: Path) -> list[tuple[int, np.ndarray]]:
    """(offset, TCP offset (4, 4)) of every ``set_tcp(p[...])``, in text order."""
    out = []
    for m in _SET_TCP.finditer(code):
        at = m.end() + len(code[m.end():]) - len(code[m.end():].lstrip())
        if not code.startswith("p[", at):
            raise TargetFileError(path, line_at(text, at), "set_tcp of a pose that is not written out "
                                  "(p[...]): pincal cannot know the TCP")
        spans, _, literal = _literal(code, at + 1, path, text)
        if len(spans) != 6 or not literal:
            raise TargetFileError(path, line_at(text, at), "malformed set_tcp pose: expected p[x, y, z, rx, ry, rz]")
        values = _values(text, spans, path, "set_tcp")
        out.append((m.start(), pose(values[:3], pin.exp3(values[3:]))))
    return out


def _tcp_at(tcps, offset: int) -> np.ndarray:
    current = np.eye(4)
    for at, placement in tcps:
        if at < offset:
            current = placement
    return current


def read_urscript(path: str | Path, joint_names: tuple[str, ...], text: str | None = None) -> TargetProgram:
    """The targets of a URScript program (module docstring).

    Raises:
        TargetFileError: unreadable, a malformed target or ``set_tcp``, a joint list of the
            wrong length, no target (file, line and cause).
    """
    path = Path(path)
    if text is None:
        try:
            with open(path, encoding="utf-8", newline="") as f:  # line endings as they are
                text = f.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise TargetFileError(path, None, f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    code, n = _mask(text), len(joint_names)
    tcps = _tcps(text, code, path)
    found, kept, used = [], [], {}
    for m in _MOVE.finditer(code):
        command, at = m.group(1), m.end() + len(code[m.end():]) - len(code[m.end():].lstrip())
        if command == "movec":
            kept.append(Kept(0, line_at(text, m.start()), "movec", "a circular move: not compensated"))
            continue
        if code.startswith("p[", at) or code.startswith("[", at):
            target = _target(text, code, at, f"line {line_at(text, at)}", m.start(), n, path, _tcp_at(tcps, at))
            if target is None:
                kept.append(Kept(0, line_at(text, at), command, "a target computed in the script"))
            else:
                found.append(target)
            continue
        name = _NAME_ARG.match(code, at)
        if name is None:
            kept.append(Kept(0, line_at(text, at), command, "a target computed in the script"))
        else:
            used.setdefault(name.group(1), []).append((m.start(), command, line_at(text, at)))
    resolved = set()
    for m in _ASSIGN.finditer(code):
        variable, bracket = m.group(1), m.start(2)
        if variable not in used:
            continue
        later = [u[0] for u in used[variable] if u[0] > bracket] or [used[variable][0][0]]
        target = _target(text, code, bracket, variable, later[0], n, path, _tcp_at(tcps, later[0]))
        if target is not None:
            found.append(target)
            resolved.add(variable)
    for variable in sorted(set(used) - resolved):
        for _, command, line in used[variable]:
            kept.append(Kept(0, line, f"{command}({variable})", "not assigned a literal in the script"))
    if not found:
        raise TargetFileError(path, None, "no target: no movej, movel, movep or servoj to a literal joint list "
                              "or pose (p[...]), directly or through a variable")
    targets = tuple(sorted(found, key=lambda t: t.spans[0][0]))
    return TargetProgram("urscript", (path,), (text,), tuple(joint_names), targets,
                         tuple(sorted(kept, key=lambda k: k.line)), frame="base")


def rewrite_urscript(program: TargetProgram, changed, readings: np.ndarray, commanded: np.ndarray,
                     provenance: str) -> str:
    """The program's text with only the changed targets' numbers rewritten, and ``provenance`` as
    a comment line first.

    Args:
        program: The program read.
        changed: (N,) bool: the targets to rewrite.
        readings: (N, n) joint targets' readings to write [rad].
        commanded: (N, 4, 4) pose targets' poses to write, program frame [m].
        provenance: One line of text.
    """
    from ..exports.xmltext import apply_edits

    text, edits = program.texts[0], []
    for i, target in enumerate(program.targets):
        if not changed[i]:
            continue
        if target.kind == JOINTS:
            values = readings[i]
        else:
            rotation = rotation_vector_near(commanded[i][:3, :3], np.array(target.old[3:]))
            values = np.r_[commanded[i][:3, 3], rotation]
        edits += [(a, b, format_number(v, DECIMALS)) for (a, b), v in zip(target.spans, values)]
    newline = "\r\n" if "\r\n" in text else "\n"
    return f"# {provenance}{newline}" + apply_edits(text, edits)
