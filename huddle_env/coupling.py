"""Grid ↔ penguin coupling: the obstacle mask the wind sees, and what a penguin senses.

- :func:`solid_fraction` rasterises the penguins' body discs onto cell centres
  (the Brinkman solid fraction χ, docs/model.md, "Wind");
- :func:`exposure_ring` gives, per penguin, sample points just outside its
  body, where the wind it feels is measured (docs/model.md, "Exposure and heat loss"; the
  article: "averaged over the grid points adjacent to the penguin's body, not inside it").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from huddle_env.flow.grid import Grid
from huddle_env.flow.wind.sampling import face_velocity
from huddle_env.scene import default as _scene_default


@njit(cache=True)
def _rasterise_discs(x: np.ndarray, y: np.ndarray, radius: float, dx: float, nx: int, ny: int,
                     out: np.ndarray, width: float) -> None:
    out[:, :] = 0.0
    reach = radius + max(dx, width)
    for k in range(x.shape[0]):
        i0 = max(int(np.floor((x[k] - reach) / dx)), 0)
        i1 = min(int(np.floor((x[k] + reach) / dx)), nx - 1)
        j0 = max(int(np.floor((y[k] - reach) / dx)), 0)
        j1 = min(int(np.floor((y[k] + reach) / dx)), ny - 1)
        for i in range(i0, i1 + 1):
            cx = (i + 0.5) * dx - x[k]
            for j in range(j0, j1 + 1):
                cy = (j + 0.5) * dx - y[k]
                d = np.sqrt(cx * cx + cy * cy)
                phi = 0.5 + (radius - d) / width
                if phi > 0.0:
                    if phi > 1.0:
                        phi = 1.0
                    out[i, j] += phi
    for i in range(nx):
        for j in range(ny):
            if out[i, j] > 1.0:
                out[i, j] = 1.0


def solid_fraction(grid: Grid, positions: np.ndarray, radius: float, out: np.ndarray | None = None,
                   ramp_width: float = 0.0) -> np.ndarray:
    """Solid fraction χ ∈ [0, 1] of the body discs at cell centres, (nx, ny).

    Each disc contributes ``clip(1/2 + (r − d)/w, 0, 1)`` at a cell centre a
    distance d from the penguin: a linear ramp of width w = max(``ramp_width``,
    Δ) across the body edge — the same in metres on every grid finer than it,
    one cell on a coarser one (a narrower ramp could miss every cell centre) —
    so χ moves continuously with the penguins (no on/off flicker as a disc
    crosses a cell centre) and a disc's integral is π r² to O(w²/r²)
    relative. Overlapping contributions are summed and clipped at 1.

    :param grid: the grid.
    :param positions: (N, 2) body centres, m.
    :param radius: body radius r_p, m.
    :param out: optional (nx, ny) float64 buffer to fill.
    :param ramp_width: the ramp's width in metres (>= 0; 0 = one grid cell on every grid).
    """
    positions = np.asarray(positions, dtype=np.float64)
    if not (math.isfinite(ramp_width) and ramp_width >= 0.0):
        raise ValueError(f"ramp_width must be a finite width >= 0 in m (0 = one grid cell); got {ramp_width!r}")
    if out is None:
        out = np.empty(grid.shape, dtype=np.float64)
    _rasterise_discs(np.ascontiguousarray(positions[:, 0]), np.ascontiguousarray(positions[:, 1]),
                     float(radius), grid.spacing, grid.nx, grid.ny, out,
                     max(float(ramp_width), grid.spacing))
    return out


RING_POINTS = 8
#: cells between a body's edge and its exposure ring on the scene's default grid: the scene's
#: ``exposure_offset`` (m) through :func:`ring_offset_cells` (never closer than 2 cells)
DEFAULT_OFFSET_CELLS = max(_scene_default("exposure_offset"), 2.0 * _scene_default("grid_spacing")) / _scene_default("grid_spacing")


def exposure_ring(positions: np.ndarray, radius: float, spacing: float, n_points: int = RING_POINTS,
                  offset_cells: float = DEFAULT_OFFSET_CELLS) -> np.ndarray:
    """Sample points just outside each body: (N·n_points, 2), m.

    ``n_points`` points on a circle of radius ``r_p + offset_cells·Δ`` round each
    penguin. The penalised region of a body reaches beyond its geometric edge:
    χ > 0 at cell centres out to ``r_p + Δ/2`` (the one-cell ramp of
    :func:`solid_fraction`), and the faces next to those cells are damped too
    (out to ``r_p + Δ``); a bilinear sample reaches one more cell. So the
    first ring outside that halo is 2 cells out (at 1 cell every bird of a
    huddle read ~0 m/s, measured, docs/calibration.md); the simulation places
    it ``Penguins.exposure_offset`` m out, never closer than that
    (:func:`ring_offset_cells`).
    """
    ang = 2.0 * np.pi * (np.arange(n_points) + 0.5) / n_points
    ring = (radius + offset_cells * spacing) * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return (np.asarray(positions, dtype=np.float64)[:, None, :] + ring[None, :, :]).reshape(-1, 2)


def ring_average(values: np.ndarray, solid_at_points: np.ndarray, n_points: int = RING_POINTS) -> np.ndarray:
    """Average ring samples per penguin, weighting each point by its open (fluid) fraction 1 − χ.

    Points inside a neighbour's body count for little; a penguin fully
    enclosed by neighbours (all weights ~0) gets the plain mean of its ring,
    which is then itself ~0 (the penalised flow).
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1, n_points)
    w = np.clip(1.0 - np.asarray(solid_at_points, dtype=np.float64).reshape(-1, n_points), 0.0, 1.0)
    wsum = w.sum(axis=1)
    plain = v.mean(axis=1)
    weighted = (v * w).sum(axis=1) / np.maximum(wsum, 1e-12)
    return np.where(wsum > 1e-6, weighted, plain)


def sample_cells(grid: Grid, field: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a cell-centred field at points (n, 2) m; clamped at the edges."""
    points = np.asarray(points, dtype=np.float64)
    dx = grid.spacing
    fx = np.clip(points[:, 0] / dx - 0.5, 0.0, grid.nx - 1.0)
    fy = np.clip(points[:, 1] / dx - 0.5, 0.0, grid.ny - 1.0)
    i0 = np.minimum(fx.astype(np.int64), grid.nx - 2)
    j0 = np.minimum(fy.astype(np.int64), grid.ny - 2)
    tx, ty = fx - i0, fy - j0
    f = field
    return ((1 - tx) * (1 - ty) * f[i0, j0] + tx * (1 - ty) * f[i0 + 1, j0]
            + (1 - tx) * ty * f[i0, j0 + 1] + tx * ty * f[i0 + 1, j0 + 1])


def ramp_width_for_reach(reach: float, spacing: float) -> float:
    """Width (m) of the χ ramp of :func:`solid_fraction` whose penalised faces reach ``reach`` m beyond
    a body's edge: ``max(2·reach − Δ, Δ)``. A face's χ is the mean of its two cells' (the wind solver),
    so faces are penalised out to r + w/2 + Δ/2; this keeps that distance the same in metres on every
    grid fine enough, never a ramp narrower than a cell. ``reach`` = 0 gives a one-cell ramp on every grid."""
    if not (math.isfinite(reach) and reach >= 0.0):
        raise ValueError(f"reach must be a finite distance >= 0 in m (0 = a one-cell ramp); got {reach!r}")
    return max(2.0 * float(reach) - spacing, spacing)


def ring_offset_cells(offset: float, spacing: float) -> float:
    """Cells between a body's edge and its exposure ring for a ring ``offset`` m outside the edge:
    ``max(offset, 2Δ)/Δ`` — the distance in metres on every grid fine enough, and never closer than
    2 cells, the first grid points outside the penalised halo of a one-cell χ ramp
    (:func:`exposure_ring`); ``offset`` = 0 gives those 2 cells on every grid."""
    if not (math.isfinite(offset) and offset >= 0.0):
        raise ValueError(f"offset must be a finite distance >= 0 in m (0 = 2 grid cells); got {offset!r}")
    return max(float(offset), 2.0 * spacing) / spacing


def ring_offsets(radius: float, spacing: float, n_points: int = RING_POINTS,
                 offset_cells: float = DEFAULT_OFFSET_CELLS) -> np.ndarray:
    """(n_points, 2) offsets of the exposure ring from a body centre, m (the ring of :func:`exposure_ring`)."""
    ang = 2.0 * np.pi * (np.arange(n_points) + 0.5) / n_points
    return np.ascontiguousarray((radius + offset_cells * spacing) * np.stack([np.cos(ang), np.sin(ang)], axis=1))


@njit(cache=True)
def _ring_wind(x, offsets, up, vp, chi, dx, out_vel, out_speed):  # pragma: no cover - numba
    """Per penguin: the open-fraction-weighted ring means of u, v and |u| (see :func:`ring_wind`)."""
    nx, ny = chi.shape
    m = offsets.shape[0]
    for k in range(x.shape[0]):
        su = 0.0
        sv = 0.0
        ss = 0.0
        sw = 0.0
        pu = 0.0
        pv = 0.0
        ps = 0.0
        for q in range(m):
            px = x[k, 0] + offsets[q, 0]
            py = x[k, 1] + offsets[q, 1]
            uu, vv = face_velocity(up, vp, dx, px, py)  # the wind at the point, from the padded faces
            # solid fraction at the point (as sample_cells)
            fx = min(max(px / dx - 0.5, 0.0), nx - 1.0)
            fy = min(max(py / dx - 0.5, 0.0), ny - 1.0)
            ci = min(int(fx), nx - 2)
            cj = min(int(fy), ny - 2)
            tx = fx - ci
            ty = fy - cj
            c = ((1 - tx) * (1 - ty) * chi[ci, cj] + tx * (1 - ty) * chi[ci + 1, cj]
                 + (1 - tx) * ty * chi[ci, cj + 1] + tx * ty * chi[ci + 1, cj + 1])
            w = min(max(1.0 - c, 0.0), 1.0)
            sp = math.hypot(uu, vv)
            su += w * uu
            sv += w * vv
            ss += w * sp
            sw += w
            pu += uu
            pv += vv
            ps += sp
        if sw > 1e-6:
            out_vel[k, 0] = su / sw
            out_vel[k, 1] = sv / sw
            out_speed[k] = ss / sw
        else:  # enclosed by neighbours: the plain mean (itself ~0, the penalised flow)
            out_vel[k, 0] = pu / m
            out_vel[k, 1] = pv / m
            out_speed[k] = ps / m


def ring_wind(grid: Grid, positions: np.ndarray, offsets: np.ndarray, up: np.ndarray, vp: np.ndarray,
              chi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The wind each penguin feels, in one compiled pass: ((N, 2) mean velocity, (N,) mean speed), m/s.

    The same quantity as sampling the wind (bilinear from the faces) and χ (bilinear between cell
    centres) at :func:`exposure_ring` points and taking :func:`ring_average` of u, v and |u| —
    without the (N·n_points)-long temporaries. ``up``, ``vp`` are the wind's padded face arrays
    with their ghosts filled (``WindSolver._up``/``_vp`` after ``_apply_boundaries``).
    """
    x = np.ascontiguousarray(positions, dtype=np.float64)
    vel = np.empty((x.shape[0], 2))
    speed = np.empty(x.shape[0])
    _ring_wind(x, offsets, up, vp, chi, grid.spacing, vel, speed)
    return vel, speed
