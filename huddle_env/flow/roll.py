"""Whole-cell translations of fields on a doubly periodic grid (the frame that follows the colony,
:mod:`huddle_env.sim.frame`).

A translation by whole cells is a permutation of the values: what stood at cell (i + k, j + l) stands at
(i, j), ``np.roll(a, (-k, -l))``. The solvers keep padded arrays, one ghost layer beyond the cells (u faces:
one more, the periodic duplicate face nx ≡ 0)::

    padded index  0     1     2   ...   n     n+1   (n+2 for the faces)
                 ghost cell0 cell1 ... cell(n-1) ghost
                 =n-1                           =0

On a periodic axis every padded entry is the value of interior index (I − 1) mod n, so the translated
padded array is ``a[1 + (I − 1 + k) mod n]`` for every I, ghosts included.
"""

from __future__ import annotations

import numpy as np


def roll_cells(field: np.ndarray, cells_x: int, cells_y: int) -> np.ndarray:
    """A (nx, ny) field translated by (−cells_x, −cells_y) cells: out[i, j] = field[(i + cells_x) mod nx,
    (j + cells_y) mod ny] (a new array)."""
    return np.roll(field, (-int(cells_x), -int(cells_y)), axis=(0, 1))


def roll_padded(padded: np.ndarray, cells_x: int, cells_y: int, shape: tuple[int, int]) -> np.ndarray:
    """A padded array (one ghost layer, interior from index 1) of period ``shape`` = (nx, ny) cells translated
    as :func:`roll_cells` translates the cells, ghosts included (a new C-contiguous array)."""
    out = padded
    for axis, (cells, period) in enumerate(zip((cells_x, cells_y), shape)):
        index = 1 + (np.arange(padded.shape[axis]) - 1 + int(cells)) % period
        out = np.take(out, index, axis=axis)
    return np.ascontiguousarray(out)
