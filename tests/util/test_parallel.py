"""``map_blocks``: every block's result, in order, and the first error raised."""

from __future__ import annotations

import time

import pytest


def test_map_blocks_raises_the_first_error_and_keeps_the_order():
    from pincal.util.parallel import map_blocks

    assert map_blocks(lambda b: b * b, 50, workers=4) == [b * b for b in range(50)]

    def fails(b):
        if b in (7, 9):
            if b == 7:
                time.sleep(0.05)  # block 9 raises first in time; 7 is the one a loop would raise
            raise ValueError(f"block {b}")
        return b

    with pytest.raises(ValueError, match="block 7"):
        map_blocks(fails, 20, workers=3)
