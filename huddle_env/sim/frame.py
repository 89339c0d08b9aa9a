"""The frame that follows the colony on open ice (``Scene.follow_colony``; docs/model.md, "Open ice").

Open ice has no boundary a bird can meet, but its grid is finite: the birds are kept inside the physical
field (``Domain.body_bounds``) by a hard limit, a fence no open ice has. A colony that walks downwind
would end pressed against it. The domain is periodic both ways, so the model can move its frame with the
colony instead: when the centre of the birds' bounding box is more than ``follow_distance`` from the
centre of ``body_bounds`` along x (or y), every field is translated by the whole cells nearest that
distance (``np.roll`` on the periodic grid: huddle_env.flow.roll) and every bird by the same distance, so
that the colony is back at the centre. :attr:`Simulation.frame_offset` adds the shifts up: the ground
position of a bird is its position + ``frame_offset``.

What is exact: the translation of a periodic field by whole cells is a permutation of its values, so the
wind, the air, the obstacle mask and the birds are the same state, moved (on a fully periodic field, with
no fringe band, a run that follows its colony is the run that does not, translated, to round-off:
tests/test_frame.py). What is not: the fringe band stays where it is, so the colony's place against the band
changes at each shift; the band sits far downstream of the field's centre in the far-field flow, where the
translation moves wake and ambient air of the physical field into it.

The bounding box, not the centroid, sets the shift: birds inside ``body_bounds`` whose box is moved to within
half a cell of the centre stay inside them, where a shift of the centroid would move a straggler upwind of
the colony out of the field.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the simulation imports this module
    from huddle_env.sim.simulation import Simulation


def follow_cells(positions: np.ndarray, bounds: tuple[float, float, float, float], spacing: float,
                 distance: float) -> tuple[int, int]:
    """The whole cells (along x, along y) the frame shifts by to bring the colony back to the centre of
    ``bounds``: 0 along an axis where the centre of the birds' bounding box is within ``distance`` of the
    centre of ``bounds``; else the whole cells nearest the offset (never more than keeps every bird inside
    ``bounds``, a guard against round-off: the nearest cells keep a box of birds inside ``bounds`` inside).
    A positive count moves the birds by −count cells (the colony stood east, or north, of the centre).

    :param positions: (N, 2) body centres, m (inside ``bounds``).
    :param bounds: (x0, x1, y0, y1), m: where the birds' centres may be.
    :param spacing: grid spacing Δ, m.
    :param distance: the trigger distance, m (>= 0).
    """
    if len(positions) == 0:
        return 0, 0
    cells = []
    for axis, (lo, hi) in enumerate((bounds[:2], bounds[2:])):
        p = positions[:, axis]
        first, last = float(p.min()), float(p.max())
        off = 0.5 * (first + last) - 0.5 * (lo + hi)
        if abs(off) <= distance:
            cells.append(0)
            continue
        k = int(round(off / spacing))
        k = min(k, max(0, math.floor((first - lo) / spacing)))  # the westmost (southmost) bird stays inside
        k = max(k, min(0, math.ceil((last - hi) / spacing)))  # and the eastmost (northmost)
        cells.append(k)
    return cells[0], cells[1]


def shift_frame(sim: Simulation, cells_x: int, cells_y: int) -> None:
    """Translate the whole state of ``sim`` by (−cells_x, −cells_y) cells: the wind's and the air's fields
    rolled on the periodic grid, the obstacle mask with them, every position the simulation keeps (the
    birds, where the wind last saw them, the Verlet list's build) moved by the same distance, and the
    distance added to ``sim.frame_offset``. What a step computes from them (exposure, drives) is
    unchanged: it depends on the birds' places in the fields and on one another."""
    if cells_x == 0 and cells_y == 0:
        return
    h = sim.grid.spacing
    dx, dy = cells_x * h, cells_y * h
    move = np.array([dx, dy])
    sim.positions = sim.positions - move
    sim._chi[...] = np.roll(sim._chi, (-cells_x, -cells_y), axis=(0, 1))
    if sim.wind is not None:
        sim.wind.roll(cells_x, cells_y)
        sim._refreshed_at = sim._refreshed_at - move
    sim.heat.roll(cells_x, cells_y)
    sim._bodies.translate(-dx, -dy)
    sim.frame_offset = sim.frame_offset + move
    sim.frame_shifts += 1


def follow_colony(sim: Simulation) -> None:
    """Shift the frame of ``sim`` if its colony has strayed more than ``follow_distance`` from the centre of
    its field (:func:`follow_cells`, :func:`shift_frame`)."""
    d = sim.scene.domain
    kx, ky = follow_cells(sim.positions, d.body_bounds(sim.scene.penguins.body_radius), sim.grid.spacing,
                          d.follow_distance)
    shift_frame(sim, kx, ky)
