"""The measurement file (spec: pincal-measurements v1): the value, writing, reading.

Modules: ``value`` (the rows), ``write``, ``read`` (preamble, header, then a
parser), ``_fast`` and ``_slow`` (the two parsers), ``syntax`` (what they
share), ``checks`` (units and geometry).

Reading has two parsers that must agree (the tests hold them to it):

- a fast path for well-formed files: the file is read once as bytes; line
  starts, sweep labels, the empty joint cells of base rows and the cell count
  are checked with numpy; the numbers are parsed by one call of a C parser,
  numpy's ``loadtxt`` (or pyarrow's CSV reader for big files, if pyarrow is
  installed: it is not a dependency). No Python code runs per row. At the
  slightest doubt (a byte it does not expect, a label it does not know, a
  cell count that does not add up, a value that is not finite) it gives up;
- a slow path, one line at a time, whose purpose is to name the first bad
  line and its cause. On a file the fast path merely found unusual (a stray
  whitespace-only line, a non-ASCII comment after the header) it returns
  the value the fast path would have.

Then the same checks run on the rows whichever path read them: units
(``checks.check_units``) and geometry (``checks.check_degenerate``).
"""

from __future__ import annotations


from .checks import check_degenerate, check_units
from .read import read_measurements
from .value import BASE, POSE, Measurements
from .write import write_measurements

__all__ = [
    "BASE",
    "POSE",
    "Measurements",
    "check_degenerate",
    "check_units",
    "read_measurements",
    "write_measurements",
]
