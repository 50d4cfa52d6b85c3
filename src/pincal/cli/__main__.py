"""``python -m pincal.cli``: the ``pincal`` command."""

from . import run

run()
