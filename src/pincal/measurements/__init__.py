"""The measurement file (spec: pincal-measurements v1 and v2): the value, writing, reading.

Modules: ``value`` (the rows, ``Coupling``), ``write``, ``read`` (preamble,
then a parser, then units, couplings, sweeps, checks), ``preamble`` (version
line, header), ``directives`` (version 2's ``# units:``, ``# base:``,
``# coupling:``), ``_arrow``, ``_fast`` and ``_slow`` (the parsers), ``_fast2`` (the
vectorised parser of version 2 files), ``syntax`` (what they share: reading the file
a chunk at a time, the first line past the length limit refused as it comes),
``sweeps`` (version 2 sweeps, undeclared couplings), ``checks`` (units and geometry),
``plausible`` (a wild coordinate, sigmas in another unit, spans without overflow).

Reading has fast parsers and a slow one that must agree (the tests hold them to it):

- for a big file (8 MiB of rows or more) with pyarrow installed (it is not a
  dependency), the Arrow-first parser (``_arrow``): pyarrow's CSV reader
  parses every column, labels and targets dictionary-encoded (never Python
  strings), and a few vectorised passes over the parsed columns check what
  pyarrow does not (labels, empty cells only where allowed, finite values,
  positive sigmas, no lone CR). A comment or blank line among the rows makes
  it give up to:
- the byte-scanning fast path for well-formed files: the file is read once
  as bytes; line starts, sweep labels, the empty joint cells of base rows
  and the cell count are checked with numpy; the numbers are parsed by one
  call of a C parser, numpy's ``loadtxt`` (or pyarrow's, for big files). No
  Python code runs per row. At the slightest doubt (a byte it does not
  expect, a label it does not know, a cell count that does not add up, a
  value that is not finite) it gives up;
- a slow path, one line at a time, whose purpose is to name the first bad
  line and its cause. On a file the fast path merely found unusual (a stray
  whitespace-only line, a non-ASCII comment after the header) it returns
  the value the fast path would have.

Every parser reads a ``sigma`` column in metres, exactly: the cell's decimal
times the unit (``syntax.sigma_value``; the C parsers read ``<cell>e-3`` in a
file in mm). Then the same checks run on the rows whichever path read them:
units (``checks.check_units``) and geometry (``checks.check_degenerate``).
"""

from __future__ import annotations

from .checks import LIMIT_TOLERANCE, LOCK_TOLERANCE, check_degenerate, check_units
from .directives import parse_coupling
from .read import read_measurements
from .value import BASE, POSE, Coupling, Measurements
from .write import write_measurements

__all__ = [
    "BASE",
    "LIMIT_TOLERANCE",
    "LOCK_TOLERANCE",
    "POSE",
    "Coupling",
    "Measurements",
    "check_degenerate",
    "check_units",
    "parse_coupling",
    "read_measurements",
    "write_measurements",
]
