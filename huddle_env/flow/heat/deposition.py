"""Heat between the birds and the grid: the metabolic heat deposited round each bird, the air temperature sampled at points."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from huddle_env.flow.grid import Grid


@nb.njit(cache=True, inline="always")
def _cell_weight(i, j, x, y, r2, dx, nsub, smooth):
    """Share of a disc of radius² r2 at (x, y) in cell (i, j): sub-grid points inside
    (disc) or the biweight summed over them (smooth)."""
    x0 = i * dx
    y0 = j * dx
    # nearest and farthest points of the cell from the centre
    nxp = min(max(x, x0), x0 + dx) - x
    nyp = min(max(y, y0), y0 + dx) - y
    if nxp * nxp + nyp * nyp >= r2:
        return 0.0
    fxp = max(abs(x - x0), abs(x - x0 - dx))
    fyp = max(abs(y - y0), abs(y - y0 - dx))
    if not smooth and fxp * fxp + fyp * fyp < r2:
        return float(nsub * nsub)  # wholly inside the disc
    h = dx / nsub
    w = 0.0
    for a in range(nsub):
        sx = x0 + (a + 0.5) * h - x
        for b in range(nsub):
            sy = y0 + (b + 0.5) * h - y
            d2 = sx * sx + sy * sy
            if d2 < r2:
                if smooth:
                    q = 1.0 - d2 / r2
                    w += q * q
                else:
                    w += 1.0
    return w


@nb.njit(cache=True, inline="always")
def _centre_weights(f, n, periodic):
    """(i0, i1, w) of the bilinear weights along one axis at the cell-centre coordinate f (cells):
    wrapped on a periodic axis, clamped to the outermost centres otherwise."""
    if periodic:
        fl = np.floor(f)
        i0 = int(fl) % n
        return i0, (i0 + 1) % n, f - fl
    f = min(max(f, 0.0), n - 1.0)
    i0 = min(int(np.floor(f)), n - 2)
    return i0, i0 + 1, f - i0


@nb.njit(cache=True)
def sample_centres(T, px, py, dx, per_x, per_y, out):
    """Bilinear interpolation of T between cell centres at the points (px, py), m: clamped to the
    outermost centres, wrapped on a periodic side (see :meth:`HeatSolver.sample`)."""
    nx, ny = T.shape
    for k in range(px.shape[0]):
        i0, i1, wx = _centre_weights(px[k] / dx - 0.5, nx, per_x)
        j0, j1, wy = _centre_weights(py[k] / dx - 0.5, ny, per_y)
        out[k] = ((1 - wx) * ((1 - wy) * T[i0, j0] + wy * T[i0, j1])
                  + wx * ((1 - wy) * T[i1, j0] + wy * T[i1, j1]))


@nb.njit(cache=True)
def _deposit(positions, power, radius, dx, nx, ny, smooth, out):
    """Spread each power (W) over a disc / biweight kernel; out in W/m² (accumulated)."""
    area = dx * dx
    lx = nx * dx
    ly = ny * dx
    n = positions.shape[0]
    for k in range(n):
        p = power[k]
        if p == 0.0:
            continue
        x = min(max(positions[k, 0], 0.0), lx)
        y = min(max(positions[k, 1], 0.0), ly)
        r = radius[k]
        i0 = min(max(int(math.floor(x / dx)), 0), nx - 1)
        j0 = min(max(int(math.floor(y / dx)), 0), ny - 1)
        total = 0.0
        ia = ib = ja = jb = 0
        r2 = r * r
        # sub-grid points per cell side: ≥ 4 across the radius, at most 16
        nsub = min(max(int(math.ceil(4.0 * dx / r)), 1), 16) if r > 0.0 else 1
        if r > 0.0:
            ia = max(int(math.floor((x - r) / dx)), 0)
            ib = min(int(math.floor((x + r) / dx)), nx - 1)
            ja = max(int(math.floor((y - r) / dx)), 0)
            jb = min(int(math.floor((y + r) / dx)), ny - 1)
            for i in range(ia, ib + 1):
                for j in range(ja, jb + 1):
                    total += _cell_weight(i, j, x, y, r2, dx, nsub, smooth)
        if total <= 0.0:  # radius below the sub-grid: the containing cell takes it all
            out[i0, j0] += p / area
            continue
        scale = p / (total * area)
        for i in range(ia, ib + 1):
            for j in range(ja, jb + 1):
                w = _cell_weight(i, j, x, y, r2, dx, nsub, smooth)
                if w > 0.0:
                    out[i, j] += w * scale


# --------------------------------------------------------------------------- API


def positive_finite(name: str, value, allow_zero: bool = False, allow_inf: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {value!r}") from None
    ok = (x >= 0 if allow_zero else x > 0) and (np.isfinite(x) or (allow_inf and x == math.inf))
    if not ok:
        what = "≥ 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {what}{' (inf allowed)' if allow_inf else ' and finite'}; "
                         f"got {value!r}")
    return x


def deposit_heat(grid: Grid, positions, power_w, radius, out: np.ndarray | None = None,
                 kernel: str = "disc") -> np.ndarray:
    """Heat source q (W/m², (nx, ny)) of penguins spread over discs of the given radius.

    Each penguin's power is spread over the cells its disc covers, weighted by
    the covered area (counted on a sub-grid of n × n points per cell, n =
    ceil(4Δ/R) clipped to 1–16, so ≥ 4 points across the radius; cells wholly
    inside count fully; ``kernel="smooth"`` weights by the biweight
    (1 − r²/R²)² instead),
    and renormalised over the cells inside the domain, so that every penguin
    deposits exactly its power: Σ q dA = Σ power to round-off, at the domain
    edge and for any radius. A radius too small to cover a sub-grid point (or
    0) puts the power into the containing cell. Positions outside the domain
    are clamped to its edge.

    :param positions: (n, 2) penguin positions, m.
    :param power_w: (n,) or scalar heat released per penguin, W.
    :param radius: (n,) or scalar kernel radius, m (article: the body, 0.25 m... h/2).
    :param out: optional (nx, ny) float64 array to write into (overwritten).
    :return: q, (nx, ny) W/m².
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"positions must have shape (n, 2) (m); got {pos.shape}")
    n = pos.shape[0]
    if not np.all(np.isfinite(pos)):
        raise ValueError("positions must be finite (m)")
    power = np.asarray(power_w, dtype=np.float64)
    if power.ndim == 0:
        power = np.full(n, float(power))
    if power.shape != (n,):
        raise ValueError(f"power_w must be a scalar or have shape ({n},) (W); got {power.shape}")
    if not np.all(np.isfinite(power)):
        raise ValueError("power_w must be finite (W)")
    rad = np.asarray(radius, dtype=np.float64)
    if rad.ndim == 0:
        rad = np.full(n, float(rad))
    if rad.shape != (n,):
        raise ValueError(f"radius must be a scalar or have shape ({n},) (m); got {rad.shape}")
    if not np.all(np.isfinite(rad)) or np.any(rad < 0):
        raise ValueError(f"radius must be finite and ≥ 0 (m); got {radius!r}")
    if kernel not in ("disc", "smooth"):
        raise ValueError(f"kernel must be 'disc' or 'smooth'; got {kernel!r}")
    if out is None:
        out = np.zeros(grid.shape)
    else:
        if not isinstance(out, np.ndarray) or out.shape != grid.shape or out.dtype != np.float64:
            raise ValueError(f"out must be a float64 array of shape {grid.shape}")
        out[...] = 0.0
    _deposit(np.ascontiguousarray(pos), np.ascontiguousarray(power), np.ascontiguousarray(rad),
             grid.spacing, grid.nx, grid.ny, kernel == "smooth", out)
    return out
