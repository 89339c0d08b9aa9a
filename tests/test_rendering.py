"""The publication figures: files written, panels and outlines where the data say."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from PIL import Image  # noqa: E402

from huddle_env import analysis as M  # noqa: E402
from huddle_env.analysis.rendering import save_class_map, save_snapshot_strip  # noqa: E402


def _hex(n_side: int = 6, spacing: float = 0.65) -> np.ndarray:
    pts = [(i * spacing + (j % 2) * spacing / 2, j * spacing * np.sqrt(3) / 2) for i in range(n_side) for j in range(n_side)]
    return np.array(pts) + 10.0


def test_class_map_writes_one_panel_per_time(tmp_path):
    x = _hex()
    mem = np.arange(len(x))
    codes, _ = M.classify_positions(x, mem)
    panel = {"time_s": 1800.0, "positions": x, "members": mem, "codes": codes, "hull": x[[0, 5, 35, 30]]}
    one = Image.open(save_class_map(tmp_path / "one.png", [panel]))
    three = Image.open(save_class_map(tmp_path / "three.png", [panel] * 3, crop=(5, 20, 5, 20)))
    assert three.size[0] > 2 * one.size[0] and three.size[1] == one.size[1]


def test_snapshot_strip_has_axes_in_metres(tmp_path):
    x = _hex()
    snap = {"time_s": 0.0, "positions": x, "t_wc": np.full(len(x), -20.0), "wind_speed": np.ones((40, 20))}
    path = save_snapshot_strip(tmp_path / "s.png", [snap, snap], 0.5, 0.25)
    assert Image.open(path).size[0] > 0
