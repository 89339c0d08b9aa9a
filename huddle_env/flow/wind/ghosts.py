"""Boundary and ghost faces of the padded velocity and pressure arrays, from the side specs (the side codes, the ghost fill, the periodic synchronisation)."""

from __future__ import annotations

import numpy as np
from numba import njit

from huddle_env.flow.boundaries import Inflow, Outflow, Wall

WALL, SLIP, INFLOW, OUTFLOW, PERIODIC = 0, 1, 2, 3, 4


def boundary_code(spec) -> int:
    if isinstance(spec, Wall):
        return SLIP if spec.slip else WALL
    if isinstance(spec, Inflow):
        return INFLOW
    if isinstance(spec, Outflow):
        return OUTFLOW
    return PERIODIC


# --------------------------------------------------------------------------- kernels


@njit(cache=True)
def fill_ghosts(up, vp, codes, wall_speed, prof_w, prof_e, prof_s, prof_n):
    """Boundary faces and ghost faces of the padded velocity arrays from the side codes.

    ``codes``/``wall_speed`` ordered west, east, south, north; ``prof_*`` the
    inflow speed into the domain along each side (unused unless Inflow).
    """
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    cw, ce, cs, cn = codes[0], codes[1], codes[2], codes[3]
    # --- x-direction: normal u faces and ghost columns (all rows of the padded arrays)
    for J in range(1, ny + 1):
        if cw == INFLOW:
            up[1, J] = prof_w[J - 1]
        elif cw == WALL or cw == SLIP:
            up[1, J] = 0.0
        if ce == INFLOW:
            up[nx + 1, J] = -prof_e[J - 1]
        elif ce == WALL or ce == SLIP:
            up[nx + 1, J] = 0.0
        if cw == PERIODIC:
            up[nx + 1, J] = up[1, J]
            up[0, J] = up[nx, J]
            up[nx + 2, J] = up[2, J]
        else:
            up[0, J] = up[1, J] if cw == OUTFLOW else up[2, J]
            up[nx + 2, J] = up[nx + 1, J] if ce == OUTFLOW else up[nx, J]
    for J in range(0, ny + 3):
        a = vp[1, J]
        if cw == WALL:
            vp[0, J] = 2.0 * wall_speed[0] - a
        elif cw == SLIP or cw == OUTFLOW:
            vp[0, J] = a
        elif cw == INFLOW:
            vp[0, J] = -a
        else:
            vp[0, J] = vp[nx, J]
        b = vp[nx, J]
        if ce == WALL:
            vp[nx + 1, J] = 2.0 * wall_speed[1] - b
        elif ce == SLIP or ce == OUTFLOW:
            vp[nx + 1, J] = b
        elif ce == INFLOW:
            vp[nx + 1, J] = -b
        else:
            vp[nx + 1, J] = vp[1, J]
    # --- y-direction: normal v faces and ghost rows (all columns, so corners are filled)
    for I in range(0, nx + 2):
        if I >= 1 and I <= nx:
            if cs == INFLOW:
                vp[I, 1] = prof_s[I - 1]
            elif cs == WALL or cs == SLIP:
                vp[I, 1] = 0.0
            if cn == INFLOW:
                vp[I, ny + 1] = -prof_n[I - 1]
            elif cn == WALL or cn == SLIP:
                vp[I, ny + 1] = 0.0
        if cs == PERIODIC:
            vp[I, ny + 1] = vp[I, 1]
            vp[I, 0] = vp[I, ny]
            vp[I, ny + 2] = vp[I, 2]
        else:
            vp[I, 0] = vp[I, 1] if cs == OUTFLOW else vp[I, 2]
            vp[I, ny + 2] = vp[I, ny + 1] if cn == OUTFLOW else vp[I, ny]
    for I in range(0, nx + 3):
        a = up[I, 1]
        if cs == WALL:
            up[I, 0] = 2.0 * wall_speed[2] - a
        elif cs == SLIP or cs == OUTFLOW:
            up[I, 0] = a
        elif cs == INFLOW:
            up[I, 0] = -a
        else:
            up[I, 0] = up[I, ny]
        b = up[I, ny]
        if cn == WALL:
            up[I, ny + 1] = 2.0 * wall_speed[3] - b
        elif cn == SLIP or cn == OUTFLOW:
            up[I, ny + 1] = b
        elif cn == INFLOW:
            up[I, ny + 1] = -b
        else:
            up[I, ny + 1] = up[I, 1]


def far_indices(size: int, n: int, periodic: bool) -> np.ndarray:
    """(size, 2) int64: padded indices I − 2 and I + 2 along one axis of a padded array of ``size``
    entries (padded index = unique index + 1, ``n`` unique entries), wrapped on a periodic axis,
    clamped to the array otherwise."""
    idx = np.arange(size)[:, None] + np.array([-2, 2])[None, :]
    if periodic:
        return ((idx - 1) % n + 1).astype(np.int64)
    return np.clip(idx, 0, size - 1).astype(np.int64)


@njit(cache=True)
def sync_periodic(up, vp, px, py):
    """Copy the first face of a periodic axis onto the last (they are the same face)."""
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    if px:
        for J in range(up.shape[1]):
            up[nx + 1, J] = up[1, J]
    if py:
        for I in range(vp.shape[0]):
            vp[I, ny + 1] = vp[I, 1]
