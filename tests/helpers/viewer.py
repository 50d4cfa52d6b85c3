"""The viewer tests' scene reader: the meshcat commands of a static page, decoded (tests/viewer/,
tests/cli/test_view.py)."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest

# The static page holds meshcat's msgpack commands: without umsgpack, the tests importing this are skipped.
umsgpack = pytest.importorskip("umsgpack")

LAYERS = {"nominal", "calibrated", "points", "circles", "axes", "frames"}
Q = np.deg2rad([10.0, -30.0, 30.0, 20.0, 40.0, -15.0])


def decode_page(page: str) -> list[dict]:
    """The meshcat commands of a static page, in order."""
    blobs = re.findall(r'pincalCommand\("([A-Za-z0-9+/=]+)"\)', page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def objects(commands: list[dict]) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


def transforms(commands: list[dict]) -> dict[str, np.ndarray]:
    return {
        c["path"]: np.array(c["matrix"], dtype=float).reshape(4, 4).T
        for c in commands if c["type"] == "set_transform"
    }
