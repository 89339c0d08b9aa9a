"""The wind at points: bilinear interpolation of the padded face velocities."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def face_velocity(up, vp, h, px, py):  # pragma: no cover - numba
    """Bilinear velocity (u, v), m/s, at the point (px, py), m, from the padded face arrays (ghosts included)."""
    nx = vp.shape[0] - 2
    ny = up.shape[1] - 2
    x = px / h
    y = py / h
    # u at (i, j + 1/2): padded index (i + 1, j + 1)
    s = x + 1.0
    t = y + 0.5
    i0 = min(max(int(np.floor(s)), 0), nx + 1)
    j0 = min(max(int(np.floor(t)), 0), ny)
    a = min(max(s - i0, 0.0), 1.0)
    b = min(max(t - j0, 0.0), 1.0)
    u = ((1 - a) * (1 - b) * up[i0, j0] + a * (1 - b) * up[i0 + 1, j0]
         + (1 - a) * b * up[i0, j0 + 1] + a * b * up[i0 + 1, j0 + 1])
    s = x + 0.5
    t = y + 1.0
    i0 = min(max(int(np.floor(s)), 0), nx)
    j0 = min(max(int(np.floor(t)), 0), ny + 1)
    a = min(max(s - i0, 0.0), 1.0)
    b = min(max(t - j0, 0.0), 1.0)
    v = ((1 - a) * (1 - b) * vp[i0, j0] + a * (1 - b) * vp[i0 + 1, j0]
         + (1 - a) * b * vp[i0, j0 + 1] + a * b * vp[i0 + 1, j0 + 1])
    return u, v


@njit(cache=True)
def sample_faces(up, vp, h, px, py, out):  # pragma: no cover - numba
    """Bilinear velocity at points (n, 2) m from the padded face arrays (ghosts included), into ``out``."""
    for k in range(px.shape[0]):
        out[k, 0], out[k, 1] = face_velocity(up, vp, h, px[k], py[k])
