"""The obstacle mask on the MAC grid: which faces the penalisation acts on and their solid fraction, how
blocked the channel is (along the grid columns and along the narrowest open cut), the pressure a body leaves
behind in the cells it vacates, and the penalisation's force per cell."""

from __future__ import annotations

import heapq

import numpy as np
from numba import njit

from huddle_env.flow.wind.projection import refill_sweeps


@njit(cache=True)
def narrowest_open_path(open_width):  # pragma: no cover - numba
    """Least total of ``open_width`` (na, nc) over the 8-connected paths of cells from ``[:, 0]`` to
    ``[:, nc − 1]`` (Dijkstra from every cell of ``[:, 0]``): the narrowest open cross-section that a
    flow along the first axis must pass (an 8-connected chain of closed cells blocks the 4-connected
    flux of the faces)."""
    na, nc = open_width.shape
    dist = np.full((na, nc), np.inf)
    heap = [(0.0, 0, 0)]
    heap.pop()
    for i in range(na):
        dist[i, 0] = open_width[i, 0]
        heapq.heappush(heap, (open_width[i, 0], i, 0))
    while len(heap) > 0:
        d, i, j = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        if j == nc - 1:
            return d
        for ii in range(max(i - 1, 0), min(i + 2, na)):
            for jj in range(max(j - 1, 0), min(j + 2, nc)):
                nd = d + open_width[ii, jj]
                if nd < dist[ii, jj]:
                    dist[ii, jj] = nd
                    heapq.heappush(heap, (nd, ii, jj))
    return np.inf


def penalised_faces(chi: np.ndarray, periodic_x: bool, periodic_y: bool, ilo: int, ihi: int, jlo: int,
                    jhi: int) -> tuple[np.ndarray, ...]:
    """The faces the penalisation acts on (solid fraction > 0 on the face) with that fraction, for the mask
    ``chi`` (nx, ny): ``(fi_u, fj_u, chi_u, fi_v, fj_v, chi_v)``. A face's fraction is the mean of its two
    cells (one cell at a non-periodic boundary face); only faces the solver computes count (``ilo..ihi``,
    ``jlo..jhi``: not prescribed boundary faces, not the duplicate periodic face)."""
    nx, ny = chi.shape
    cu = np.empty((nx + 1, ny))
    cu[1:-1] = 0.5 * (chi[:-1] + chi[1:])
    if periodic_x:
        cu[0] = cu[-1] = 0.5 * (chi[-1] + chi[0])
    else:
        cu[0], cu[-1] = chi[0], chi[-1]
    cv = np.empty((nx, ny + 1))
    cv[:, 1:-1] = 0.5 * (chi[:, :-1] + chi[:, 1:])
    if periodic_y:
        cv[:, 0] = cv[:, -1] = 0.5 * (chi[:, -1] + chi[:, 0])
    else:
        cv[:, 0], cv[:, -1] = chi[:, 0], chi[:, -1]
    iu_hi = nx - 1 if periodic_x else ihi
    jv_hi = ny - 1 if periodic_y else jhi
    mu = np.zeros_like(cu, dtype=bool)
    mu[ilo:iu_hi + 1] = cu[ilo:iu_hi + 1] > 0
    mv = np.zeros_like(cv, dtype=bool)
    mv[:, jlo:jv_hi + 1] = cv[:, jlo:jv_hi + 1] > 0
    fi_u, fj_u = (a.astype(np.int64) for a in np.nonzero(mu))
    fi_v, fj_v = (a.astype(np.int64) for a in np.nonzero(mv))
    return fi_u, fj_u, cu[mu].copy(), fi_v, fj_v, cv[mv].copy()


def column_blockage(chi: np.ndarray, spacing: float, lengths: tuple[float, float]) -> tuple[float, float]:
    """(side length / open width of the most blocked straight grid column) across x and across y, χ counted
    as the closed fraction of a cell: cheap, and never above :func:`cut_blockage`."""
    open_x = float((1.0 - chi).sum(axis=1).min()) * spacing  # open width of the most blocked column
    open_y = float((1.0 - chi).sum(axis=0).min()) * spacing
    lx, ly = lengths
    return ly / max(open_x, 1e-3 * spacing), lx / max(open_y, 1e-3 * spacing)


def cut_blockage(chi: np.ndarray, spacing: float, lengths: tuple[float, float]) -> tuple[float, float]:
    """(side length / narrowest open cross-section) across x and across y, each ≥ 1 without obstacles.

    The cross-section is the least open width (Δ per cell with χ = 0: every face of a cell with χ > 0 is
    penalised, and at the default η a penalised face is closed to the flow) over the 8-connected paths of
    cells from one side to the opposite one (:func:`narrowest_open_path`), not only the straight grid
    columns: a wall of bodies slanting across the channel forces the inflow through its gaps as a straight
    one does. With a periodic axis the path need not close on itself across the seam: a narrower (never
    wider) width than the narrowest closed loop."""
    lx, ly = lengths
    open_width = np.where(chi == 0.0, spacing, 0.0)
    open_x = float(narrowest_open_path(open_width))  # south to north: crossed by the west-east flow
    open_y = float(narrowest_open_path(np.ascontiguousarray(open_width.T)))
    return ly / max(open_x, 1e-3 * spacing), lx / max(open_y, 1e-3 * spacing)


def refill_vacated_pressure(p: np.ndarray, old: np.ndarray, new: np.ndarray, bound: float, sweeps: int) -> None:
    """Give the cells the solid has left (χ > 0 in ``old``, 0 in ``new``), and every mostly fluid cell
    (χ < 0.5) holding a pressure above ``bound`` (Pa), the pressure of their fluid neighbours, in place in
    ``p`` (nx, ny).

    Inside a penalised body the incremental pressure is whatever balances the Brinkman term (against an
    inflow: ~1e4 Pa, a thousand times ρU²); left in a cell that turns fluid, its gradient would kick the next
    step by hundreds of m/s. Each sweep assigns to every vacated cell the mean of its already-valid
    4-neighbours (fluid before, or filled), so the field is continued smoothly from the fluid side."""
    vacated = (old > 0.0) & (new == 0.0)
    # cells the solid has mostly (not wholly) left that still hold a penalty pressure, and fluid pockets the
    # bodies trapped against the inflow: the same pressure, the same kick once opened
    vacated |= (new < 0.5) & (np.abs(p) > bound)
    if not vacated.any():
        return
    valid = (old == 0.0) & ~vacated & (np.abs(p) <= bound)
    refill_sweeps(p, valid, vacated.copy(), int(sweeps))


def cell_force_density(force_u: np.ndarray, force_v: np.ndarray, faces: tuple[np.ndarray, ...],
                       shape: tuple[int, int], periodic_x: bool, periodic_y: bool) -> np.ndarray:
    """The penalised faces' forces per unit volume (N/m³) on the cells, (nx, ny, 2): each face's value split
    half-half between its two cells (a boundary face gives all of it to its one cell; a periodic face is
    shared by the first and last cell). ``faces`` = ``(fi_u, fj_u, fi_v, fj_v)``."""
    nx, ny = shape
    fi_u, fj_u, fi_v, fj_v = faces
    fu = np.zeros((nx + 1, ny))
    fu[fi_u, fj_u] = force_u
    fv = np.zeros((nx, ny + 1))
    fv[fi_v, fj_v] = force_v
    out = np.empty((nx, ny, 2))
    out[..., 0] = 0.5 * (fu[:-1] + fu[1:])
    out[..., 1] = 0.5 * (fv[:, :-1] + fv[:, 1:])
    if periodic_x:
        out[-1, :, 0] += 0.5 * fu[0]
    else:
        out[0, :, 0] += 0.5 * fu[0]
        out[-1, :, 0] += 0.5 * fu[-1]
    if periodic_y:
        out[:, -1, 1] += 0.5 * fv[:, 0]
    else:
        out[:, 0, 1] += 0.5 * fv[:, 0]
        out[:, -1, 1] += 0.5 * fv[:, -1]
    return out
