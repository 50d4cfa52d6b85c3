"""The colours the figures and the meshcat view share."""

from __future__ import annotations

from pincal.reports import colors, plots


def test_sweep_colours_match_the_plots():
    assert [colors.hex_color(c) for c in colors.SWEEP_COLORS] == list(plots.SWEEP_COLORS)
    assert colors.hex_color(colors.NOMINAL_COLOR) == plots.NOMINAL_COLOR
