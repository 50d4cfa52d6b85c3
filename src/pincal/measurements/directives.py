"""Version 2 directives: ``# units:``, ``# base:``, ``# coupling:`` (and ``parse_coupling`` for the CLI)."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from ..errors import MeasurementFileError
from ..util.units import parse_units
from .value import Coupling

__all__ = ["Directives", "parse_coupling", "parse_directive", "DIRECTIVE"]

#: A comment line that is a directive: ``#``, spaces, a key, ``:`` (the rest is its value).
DIRECTIVE = re.compile(r"#[ \t]*(units|base|coupling)[ \t]*:(.*)\Z", re.S)
_COUPLING = re.compile(
    r"\s*(?P<joint>[^\s+=*]+)\s*\+=\s*(?P<factor>[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
    r"\s*\*\s*(?P<source>[^\s+=*]+)\s*\Z")


class Directives(NamedTuple):
    """What the directives of a version 2 file declare."""

    units: tuple[str, str] = ("m", "rad")
    base_device: bool = False
    couplings: tuple[Coupling, ...] = ()
    coupling_lines: tuple[int, ...] = ()  # the line of each coupling
    units_line: int | None = None
    base_line: int | None = None


def parse_coupling(text: str, joint_names: Sequence[str]) -> Coupling:
    """The coupling ``'J += K * I'`` (J, I joint names of the chain, K a finite number).

    Raises:
        ValueError: The text is malformed, names a joint outside the chain, or couples a joint to itself.
    """
    m = _COUPLING.match(text)
    if m is None:
        raise ValueError(f"malformed coupling {text.strip()!r}: expected 'J += K * I' (J, I joint names, K a number)")
    names = list(joint_names)
    for role in ("joint", "source"):
        if m.group(role) not in names:
            raise ValueError(f"coupling {text.strip()!r}: joint {m.group(role)!r} is not in the chain: "
                             f"{', '.join(names)}")
    factor = float(m.group("factor"))
    if not math.isfinite(factor):
        raise ValueError(f"coupling {text.strip()!r}: the factor is not finite")
    joint, source = names.index(m.group("joint")), names.index(m.group("source"))
    if joint == source:
        raise ValueError(f"coupling {text.strip()!r} couples joint {m.group('joint')!r} to itself")
    return Coupling(joint, factor, source)


def check_couplings(couplings: Sequence[Coupling], joint_names: Sequence[str]) -> str | None:
    """Why ``couplings`` cannot be applied together (a joint coupled twice, or a chain of
    couplings: a coupled joint that is the source of another), or None."""
    seen = {}
    for c in couplings:
        if c.joint in seen:
            return f"joint {joint_names[c.joint]!r} is coupled twice"
        seen[c.joint] = c
    for c in couplings:
        if c.source in seen:
            return (f"a chain of couplings: {joint_names[c.joint]!r} is coupled to "
                    f"{joint_names[c.source]!r}, itself coupled to {joint_names[seen[c.source].source]!r}"
                    "; give each model angle in readings directly")
    return None


def format_coupling(c: Coupling, joint_names: Sequence[str]) -> str:
    """The directive text ``J += K * I`` of a coupling (K as ``repr``, exact)."""
    return f"{joint_names[c.joint]} += {c.factor!r} * {joint_names[c.source]}"


def parse_directive(key: str, value: str, found: Directives, joint_names: Sequence[str],
                    path: str | Path, line: int) -> Directives:
    """``found`` with the directive ``# key: value`` of ``line`` added; refuse a bad one."""

    def refuse(reason: str):
        raise MeasurementFileError(path, line, reason)

    if key == "units":
        if found.units_line is not None:
            refuse(f"a second '# units:' directive (the first is on line {found.units_line})")
        try:
            units = parse_units(value)
        except ValueError as exc:
            refuse(f"'# units:': {exc}")
        return found._replace(units=units, units_line=line)
    if key == "base":
        if found.base_line is not None:
            refuse(f"a second '# base:' directive (the first is on line {found.base_line})")
        if value.strip() != "device":
            refuse(f"unknown value {value.strip()!r} in '# base:' (the only one is 'device')")
        return found._replace(base_device=True, base_line=line)
    try:
        coupling = parse_coupling(value, joint_names)
    except ValueError as e:
        refuse(str(e))
    problem = check_couplings((*found.couplings, coupling), joint_names)
    if problem:
        refuse(problem)
    return found._replace(couplings=(*found.couplings, coupling),
                          coupling_lines=(*found.coupling_lines, line))
