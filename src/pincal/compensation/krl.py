"""KUKA KRL programs (a ``.src`` and its ``.dat``): their targets, and the texts with only those
numbers rewritten.

Targets: every ``PTP``, ``LIN``, ``SPTP`` and ``SLIN`` to an inline aggregate
(``PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}``, ``LIN {X 500, Y 0, Z 800, A 0, B 90, C 0}``) or to
a point declared in the ``.dat`` or the ``.src`` (``DECL E6POS XP1={X ..., S 6, T 27, E1 0...}``,
``E6AXIS``, ``POS``, ``AXIS``, ``FRAME``, or assigned ``XP1={...}``). Axis values are degrees
(``kuka.KUKA_AXES`` maps them to the URDF's readings); ``X Y Z`` millimetres and ``A B C``
degrees, ``Rz(A) Ry(B) Rx(C)``, in the robot's base frame (the URDF's ``base``, KUKA's
``$ROBROOT``). Only ``X Y Z A B C`` or ``A1``..``A6`` are rewritten: ``S``, ``T`` and the
external axes ``E1``..``E6`` stay, and a ``PTP`` point's ``S`` and ``T`` must be those of its
solution. Relative moves (``PTP_REL``, ``LIN_REL``), circular ones (``CIRC``), geometric
operators and system variables are left as written and listed, as is a point declared in
neither file (a global point of ``$config.dat``); a ``.src`` that refers to points without its
``.dat`` beside it is refused. Comments (``;``, folds included) and strings are skipped;
keywords and names are case-insensitive, as in KRL.

Seeds: as the program runs, each point's from the one before in the ``.src`` (a declared point
at its first move); the first Cartesian point from the nominal zero.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..util.units import NUMBER, parse_number
from .kuka import abc_near, abc_rotation, axis_readings, axis_values
from .poses import pose
from .targets import JOINTS, POSE, Kept, Target, TargetFileError, TargetProgram, format_number, line_at

__all__ = ["read_krl", "rewrite_krl"]

_MOTION = re.compile(r"^[ \t]*(S?PTP|S?LIN|S?CIRC|SPL|S?PTP_REL|S?LIN_REL|S?CIRC_REL)\b[ \t]*", re.I | re.M)
_DEFINITION = re.compile(r"^[ \t]*(?:DECL[ \t]+(?:GLOBAL[ \t]+)?(\w+)[ \t]+)?([A-Za-z_$][\w$]*)[ \t]*=[ \t]*\{",
                         re.I | re.M)
_COMPONENT = re.compile(r"[ \t]*([A-Za-z_]\w*)[ \t]+([^,]*?)[ \t]*(?:,|\Z)")
_NAME = re.compile(r"([A-Za-z_$][\w$]*)(?=[ \t\r\n]|\Z)")
POINT_TYPES = ("E6POS", "POS", "FRAME", "E6AXIS", "AXIS")
POSE_KEYS, AXIS_KEYS = ("X", "Y", "Z", "A", "B", "C"), ("A1", "A2", "A3", "A4", "A5", "A6")
#: The files' encoding, one character a byte (every byte kept).
ENCODING = "latin-1"
#: Decimals written: millimetres to 1e-6 (1 nm), degrees to 1e-8 (2e-10 rad).
MM_DECIMALS, DEG_DECIMALS = 6, 8


def _mask(text: str) -> str:
    """``text`` with comments (``;`` to the end of the line) and string contents blanked (same length)."""
    out, i, n = list(text), 0, len(text)
    while i < n:
        c = text[i]
        if c == ";":
            j = text.find("\n", i)
            j = n if j < 0 else j
            out[i:j] = " " * (j - i)
            i = j
        elif c == '"':
            j = text.find('"', i + 1)
            j = n if j < 0 else j
            out[i + 1:j] = " " * (j - i - 1)
            i = j + 1
        else:
            i += 1
    return "".join(out)


def _aggregate(text: str, code: str, start: int, path: Path) -> tuple[dict[str, tuple[int, int]], int]:
    """({KEY: value span}, end) of the aggregate whose ``{`` is at ``start`` (a ``TYPE:`` prefix skipped)."""
    end = code.find("}", start)
    if end < 0 or "\n" in code[start:end]:
        raise TargetFileError(path, line_at(text, start), "an aggregate '{' without its '}' on the line")
    body_start = start + 1
    prefix = re.match(r"[ \t]*\w+[ \t]*:", code[body_start:end])
    if prefix:
        body_start += prefix.end()
    out, pos = {}, body_start
    for m in _COMPONENT.finditer(code[body_start:end]):
        if m.start() != pos - body_start:
            break
        key = m.group(1).upper()
        if key in out:
            raise TargetFileError(path, line_at(text, start), f"{m.group(1)} given twice in the aggregate")
        out[key] = (body_start + m.start(2), body_start + m.end(2))
        pos = body_start + m.end()
    if code[pos:end].strip():
        raise TargetFileError(path, line_at(text, pos), f"malformed aggregate {text[start:end + 1]!r}: "
                              "expected components 'NAME value' separated by commas")
    return out, end + 1


def _number(text: str, span, path: Path, key: str) -> float:
    value = text[span[0]:span[1]]
    if not NUMBER.fullmatch(value.strip()):
        raise TargetFileError(path, line_at(text, span[0]), f"malformed point: {key} {value!r} is not a number")
    return parse_number(value)


def _flags(text: str, components: dict, path: Path) -> tuple[int, int] | None:
    """(S, T) of a pose aggregate, or None without them (``'B010'`` binary literals or integers)."""
    if "S" not in components or "T" not in components:
        return None
    out = []
    for key in ("S", "T"):
        value = text[slice(*components[key])].strip()
        binary = re.fullmatch(r"'B([01]+)'", value, re.I)
        if binary:
            out.append(int(binary.group(1), 2))
        elif value.isdigit():
            out.append(int(value))
        else:
            raise TargetFileError(path, line_at(text, components[key][0]), f"{key} {value!r} is not a status or "
                                  "turn number (an integer or 'B...')")
    return out[0], out[1]


def _point(text: str, code: str, brace: int, name: str, file: int, path: Path, joint_names) -> Target | None:
    """The target of the aggregate at ``brace``, or None if it is no point (an FDAT, a PDAT...)."""
    components, _ = _aggregate(text, code, brace, path)
    line = line_at(text, brace)
    for keys, what in ((AXIS_KEYS, "axes"), (POSE_KEYS, "Cartesian")):
        present = [k for k in keys if k in components]
        if present and len(present) < len(keys):
            missing = [k for k in keys if k not in components]
            raise TargetFileError(path, line, f"partial {what} aggregate (no {', '.join(missing)}): pincal "
                                  "compensates complete points only")
    if all(k in components for k in AXIS_KEYS):
        values = np.array([_number(text, components[k], path, k) for k in AXIS_KEYS])
        try:
            readings = axis_readings(values, joint_names)
        except ValueError as exc:
            raise TargetFileError(path, line, str(exc)) from None
        spans = tuple(components[k] for k in AXIS_KEYS)
        return Target(name, file, line, JOINTS, None, readings, spans=spans, old=tuple(values))
    if all(k in components for k in POSE_KEYS):
        values = np.array([_number(text, components[k], path, k) for k in POSE_KEYS])
        placement = pose(values[:3] * 1e-3, abc_rotation(values[3:]))
        spans = tuple(components[k] for k in POSE_KEYS)
        flags = _flags(text, components, path)
        return Target(name, file, line, POSE, placement, None, seed="previous", spans=spans, branch=flags,
                      branch_spans=() if flags is None else (components["S"], components["T"]), old=tuple(values))
    return None


def _definitions(codes) -> dict[str, list[tuple[int, int, str, str]]]:
    """{NAME: [(file, offset of its '{', name as written, declared type or ''), ...]} of every
    aggregate declared or assigned to a name in the files (points, and FDAT, PDAT... alike)."""
    out = {}
    for file, code in enumerate(codes):
        for m in _DEFINITION.finditer(code):
            kind = (m.group(1) or "").upper()
            out.setdefault(m.group(2).upper(), []).append((file, m.end() - 1, m.group(2), kind))
    return out


def _defined_point(texts, codes, paths, places, joint_names) -> Target:
    """The point a name of the program is defined as: once, a complete point."""
    (file, brace, name, kind), *others = places
    text, path = texts[file], paths[file]
    if others:
        again = others[0]
        raise TargetFileError(paths[again[0]], line_at(texts[again[0]], again[1]), f"{name} is defined twice "
                              f"(first in {path.name}, line {line_at(text, brace)}): which one is the target?")
    point = _point(text, codes[file], brace, name, file, path, joint_names) if kind in ("", *POINT_TYPES) else None
    if point is None:
        raise TargetFileError(path, line_at(text, brace), f"{kind or 'the aggregate'} {name} is no point: a move "
                              "goes to it")
    return point


def _dat_beside(src: Path) -> Path | None:
    for suffix in (".dat", ".DAT"):
        if src.with_suffix(suffix).is_file():
            return src.with_suffix(suffix)
    return None


def _read(path: Path) -> str:
    """The file's text, each byte one character (KUKA's editor writes Windows-1252: written back
    in the same encoding, every byte is kept), line endings as they are."""
    try:
        with open(path, encoding=ENCODING, newline="") as f:
            return f.read()
    except OSError as exc:
        raise TargetFileError(path, None, f"cannot read: {exc.strerror or exc}") from None


def _motions(texts, codes, paths, definitions, joint_names) -> tuple[dict, list[Kept]]:
    """({key: target}, motions kept) of the ``.src``'s moves, in its order."""
    text, code, src = texts[0], codes[0], paths[0]
    targets, kept = {}, []
    for m in _MOTION.finditer(code):
        command, at, line = m.group(1).upper(), m.end(), line_at(text, m.start())
        ptp = command.endswith("PTP")
        if command.endswith("_REL"):
            kept.append(Kept(0, line, command, "a relative move: not compensated"))
            continue
        if "CIRC" in command or command == "SPL":
            kept.append(Kept(0, line, command, "a circular or spline move: not compensated"))
            continue
        if code.startswith("{", at):
            point = _point(text, code, at, f"line {line}", 0, src, joint_names)
            if point is None:
                raise TargetFileError(src, line, f"{command} to an aggregate that is no point")
            targets[("inline", at)] = replace(point, order=m.start(), branch=point.branch if ptp else None)
            continue
        name = _NAME.match(code, at)
        if name is None or name.group(1).startswith("$"):
            what = "a system variable" if name is not None else "a target computed in the program"
            kept.append(Kept(0, line, f"{command} {code[at:].partition(chr(10))[0].strip()}", what))
            continue
        key = name.group(1).upper()
        if key in definitions:
            defined = _defined_point(texts, codes, paths, definitions[key], joint_names)
            point = targets.get(key) or replace(defined, order=m.start(), branch=None)
            if ptp and point.branch is None:
                point = replace(point, branch=defined.branch)
            targets[key] = point
        elif len(paths) == 1:
            raise TargetFileError(src, line, f"{command} {name.group(1)}: {name.group(1)} is not declared in "
                                  f"{src.name} and there is no {src.stem}.dat beside it: the program needs its .dat")
        else:
            kept.append(Kept(0, line, f"{command} {name.group(1)}", "declared in neither the .src nor the .dat "
                             "(a global point, e.g. of $config.dat)"))
    return targets, kept


def read_krl(path: str | Path, joint_names: tuple[str, ...], text: str | None = None) -> TargetProgram:
    """The targets of a KRL ``.src`` and of the ``.dat`` beside it (module docstring).

    Raises:
        TargetFileError: unreadable, a malformed or partial point, a point defined twice, a
            point the ``.src`` names without its ``.dat``, axis values of a chain not KUKA's,
            no target (file, line and cause).
    """
    src = Path(path)
    dat = _dat_beside(src)
    paths = (src,) if dat is None else (src, dat)
    texts = (_read(src) if text is None else text, *(() if dat is None else (_read(dat),)))
    codes = tuple(_mask(t) for t in texts)
    definitions = _definitions(codes)
    targets, kept = _motions(texts, codes, paths, definitions, joint_names)
    if not targets:
        raise TargetFileError(src, None, "no target: no PTP or LIN to a point (an aggregate or a declared "
                              "E6POS, POS, FRAME, E6AXIS or AXIS)")
    ordered = tuple(sorted(targets.values(), key=lambda t: (t.file, t.spans[0][0])))
    return TargetProgram("krl", paths, texts, tuple(joint_names), ordered, tuple(kept), frame="base",
                         encoding=ENCODING)


def _header_end(text: str) -> int:
    """Offset after the leading ``&`` lines (``&ACCESS``, ``&REL``...): where a comment may go."""
    pos = 0
    while text.startswith("&", pos):
        end = text.find("\n", pos)
        if end < 0:
            return len(text)
        pos = end + 1
    return pos


def _flag_text(old: str, value: int) -> str:
    """``value`` written as ``old`` was: an integer, or a ``'B...'`` literal of at least as many digits."""
    binary = re.fullmatch(r"'([Bb])([01]+)'", old.strip())
    if binary is None:
        return str(value)
    return f"'{binary.group(1)}{value:0{len(binary.group(2))}b}'"


def rewrite_krl(program: TargetProgram, changed, readings: np.ndarray, commanded: np.ndarray,
                provenance: str, flags=None) -> tuple[str, ...]:
    """The program's texts (``.src``, ``.dat``) with only the changed points' numbers rewritten
    and ``provenance`` as a comment after each file's ``&`` header lines.

    Args:
        program: The program read.
        changed: (N,) bool: the targets to rewrite.
        readings: (N, n) axis points' readings to write [rad].
        commanded: (N, 4, 4) Cartesian points' poses to write, program frame [m].
        provenance: One line of text.
        flags: (N,) the (S, T) of the readings written, or None: written where they differ from the
            point's own.
    """
    from ..exports.xmltext import apply_edits

    edits = [[] for _ in program.texts]
    for i, target in enumerate(program.targets):
        if not changed[i]:
            continue
        if target.kind == JOINTS:
            texts = [format_number(v, DEG_DECIMALS) for v in axis_values(readings[i], program.joint_names)]
        else:
            abc = abc_near(commanded[i][:3, :3], np.array(target.old[3:]))
            texts = [format_number(v, MM_DECIMALS) for v in commanded[i][:3, 3] * 1e3]
            texts += [format_number(v, DEG_DECIMALS) for v in abc]
        edits[target.file] += [(a, b, t) for (a, b), t in zip(target.spans, texts)]
        if flags is not None and flags[i] is not None and target.branch_spans and flags[i] != target.branch:
            text = program.texts[target.file]
            edits[target.file] += [(a, b, _flag_text(text[a:b], v)) for (a, b), v in zip(target.branch_spans, flags[i])]
    out = []
    for text, file_edits in zip(program.texts, edits):
        newline = "\r\n" if "\r\n" in text else "\n"
        at = _header_end(text)
        out.append(apply_edits(text, [*file_edits, (at, at, f"; {provenance}{newline}")]))
    return tuple(out)
