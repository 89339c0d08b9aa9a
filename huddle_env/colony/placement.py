"""Initial placement of penguins (``Penguins.placement``)."""

from __future__ import annotations

import math

import numpy as np

from huddle_env.scene import Scene


def hex_lattice(spacing: float, centre: tuple[float, float] = (0.0, 0.0), *, n: int | None = None,
                radius: float | None = None) -> np.ndarray:
    """Points of a hexagonal (triangular) lattice round ``centre``, nearest first, m.

    Lattice: x = spacing·(i + (j mod 2)/2), y = spacing·(√3/2)·j about the centre (a lattice point
    sits on it); each point has six neighbours at ``spacing``. Points come sorted by distance from
    the centre (rounded to 1e-9 m), ties by x, then y. Give exactly one of

    :param spacing: nearest-neighbour distance, m (> 0).
    :param centre: (x, y), m.
    :param n: the n points nearest to the centre (integer >= 0); or
    :param radius: every point within this distance of the centre, m (>= 0).
    :return: (k, 2) positions, m.
    """
    if not (isinstance(spacing, (int, float, np.integer, np.floating)) and math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a finite length > 0 in m; got {spacing!r}")
    if (n is None) == (radius is None):
        raise ValueError(f"give exactly one of n and radius; got n={n!r}, radius={radius!r}")
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n must be an integer >= 0; got {n!r}")
        side = int(math.ceil(math.sqrt(n))) + 4
    else:
        if not (isinstance(radius, (int, float, np.integer, np.floating)) and math.isfinite(radius) and radius >= 0):
            raise ValueError(f"radius must be a finite length >= 0 in m; got {radius!r}")
        side = int(radius / (spacing * math.sqrt(3) / 2)) + 2
    ii, jj = np.meshgrid(np.arange(-side, side + 1), np.arange(-side, side + 1), indexing="ij")
    x = spacing * (ii + 0.5 * (jj % 2))
    y = spacing * (math.sqrt(3) / 2) * jj
    pts = np.stack([x.ravel(), y.ravel()], axis=1)
    dist = np.round(np.hypot(pts[:, 0], pts[:, 1]), 9)
    order = np.lexsort((pts[:, 1], pts[:, 0], dist))
    if n is not None:
        order = order[:n]
    else:
        assert radius is not None  # exactly one of n and radius (checked above)
        order = order[dist[order] <= radius]
    return pts[order] + np.asarray(centre, dtype=float)


def _random_separated(n: int, region: tuple[float, float, float, float], min_distance: float,
                      rng: np.random.Generator) -> np.ndarray:
    """Uniform random points in a region, no two closer than ``min_distance`` (sequential rejection)."""
    x0, x1, y0, y1 = region
    cell = min_distance
    buckets: dict[tuple[int, int], list[int]] = {}
    pts = np.empty((n, 2))
    k = 0
    tries = 0
    max_tries = 200 * n + 1000
    while k < n:
        if tries > max_tries:
            raise ValueError(f"region {region} is too small for {n} points at least {min_distance:.3g} m apart")
        batch = rng.random((64, 2))
        for bx, by in batch:
            tries += 1
            px, py = x0 + (x1 - x0) * bx, y0 + (y1 - y0) * by
            ci, cj = int(px // cell), int(py // cell)
            ok = True
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    for m in buckets.get((ci + di, cj + dj), ()):
                        if (pts[m, 0] - px) ** 2 + (pts[m, 1] - py) ** 2 < min_distance**2:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                pts[k] = px, py
                buckets.setdefault((ci, cj), []).append(k)
                k += 1
                if k == n:
                    break
    return pts


#: fraction of a region that sequential random placement covers with discs of diameter = the minimum spacing
#: before it gives up (measured on the paper scene's region: 800 birds fit, 900 do not, against 1561 discs)
RANDOM_FILL = 0.5


def _region_too_small(n: int, region: tuple, inset: float, min_distance: float) -> ValueError:
    """The placement error a user can act on: how many fit, how large the region would have to be."""
    x0, x1, y0, y1 = region
    area = (x1 - x0) * (y1 - y0)
    inner = max(0.0, x1 - x0 - 2 * inset) * max(0.0, y1 - y0 - 2 * inset)  # where body centres may go
    disc = math.pi * min_distance**2 / 4
    fits = int(RANDOM_FILL * inner / disc)
    bigger = (f"to about {n * disc / RANDOM_FILL * area / inner:.0f} m²" if inner > 0 else
              f"(each side longer than 2 × body_radius = {2 * inset:.3g} m)")
    return ValueError(
        f"placement_region {tuple(float(v) for v in region)} ({area:.0f} m²) is too small for n_penguins = {n} "
        f"placed at random at least {min_distance:.3g} m apart (1.5 × contact_distance): it holds about {fits}; "
        f"enlarge placement_region {bigger}, lower n_penguins or use placement='clump'")


def initial_positions(scene: Scene, rng: np.random.Generator) -> np.ndarray:
    """Body centres at t = 0, (N, 2) m, for the scene's ``placement``.

    - ``random``: uniform in ``placement_region``, no two closer than 1.5 × the
      contact distance (the article's random start; birds apart, not touching);
    - ``clump``: one dense hexagonal clump at the region's centre, spacing = the
      hard-core distance (every bird in contact);
    - ``line``: a single file across the wind through the region's centre
      (wrapped into parallel files if it would not fit);
    - ``wall``: rows along the south side, the first touching the wall;
    - ``inflow``: columns at the west (inflow) side, the first touching it.
    Small random jitter (1 mm) breaks the lattice symmetry reproducibly.
    """
    p, b, d = scene.penguins, scene.behaviour, scene.domain
    n, r = p.n_penguins, p.body_radius
    x0, x1, y0, y1 = p.placement_region
    if p.placement == "random":
        d_min, w, h = 1.5 * b.contact_distance, x1 - x0 - 2 * r, y1 - y0 - 2 * r
        # Groemer's bound: no more than 2A/(√3 d²) + P/(2d) + 1 points d apart fit in a convex region
        if w > 0 and h > 0 and n > 2 * w * h / (math.sqrt(3) * d_min**2) + (w + h) / d_min + 1:
            raise _region_too_small(n, p.placement_region, r, d_min)
        try:
            pts = _random_separated(n, (x0 + r, x1 - r, y0 + r, y1 - r), d_min, rng)
        except ValueError:
            raise _region_too_small(n, p.placement_region, r, d_min) from None
    elif p.placement == "clump":
        pts = hex_lattice(b.hard_core_distance, (0.5 * (x0 + x1), 0.5 * (y0 + y1)), n=n)
    else:
        s = b.contact_distance
        if p.placement == "line":
            per_file = max(1, int((d.length_y - 2 * r) // s))
            along = np.arange(n) % per_file
            file_ = np.arange(n) // per_file
            xs = 0.5 * (x0 + x1) + s * (file_ - 0.5 * (file_.max()))
            ys = 0.5 * d.length_y + s * (along - 0.5 * (min(n, per_file) - 1))
        elif p.placement == "wall":
            per_row = max(1, int((d.length_x - 2 * r) // s))
            along, row = np.arange(n) % per_row, np.arange(n) // per_row
            xs = 0.5 * d.length_x + s * (along - 0.5 * (min(n, per_row) - 1))
            ys = r * 1.02 + s * row
        else:  # inflow
            per_col = max(1, int((d.length_y - 2 * r) // s))
            along, col = np.arange(n) % per_col, np.arange(n) // per_col
            xs = r * 1.02 + s * col
            ys = 0.5 * d.length_y + s * (along - 0.5 * (min(n, per_col) - 1))
        pts = np.stack([xs, ys], axis=1).astype(float)
    pts = pts + 1e-3 * (rng.random(pts.shape) - 0.5)
    lo = np.array([r, r])
    hi = np.array([d.length_x - r, d.length_y - r])
    if d.domain_kind == "open_ice":  # the physical field, off the fringe band and the seam
        x0b, x1b, y0b, y1b = d.body_bounds(r)
        lo, hi = np.array([x0b, y0b]), np.array([x1b, y1b])
    if np.any(pts < lo - 1e-9) or np.any(pts > hi + 1e-9):
        raise ValueError(
            f"placement {p.placement!r}: {n} penguins do not fit inside the {d.length_x} m x {d.length_y} m domain")
    return np.clip(pts, lo, hi)


def check_positions(scene: Scene, x: np.ndarray, name: str = "positions") -> np.ndarray:
    """``x``: (N, 2) float64 body centres, m, checked: the scene's N, finite, every body inside the
    domain (the walls of the body integrator). Returns ``x``."""
    d, p = scene.domain, scene.penguins
    if x.shape != (p.n_penguins, 2):
        raise ValueError(f"{name} must have shape ({p.n_penguins}, 2) (m); got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite (m)")
    x0, x1, y0, y1 = d.body_bounds(p.body_radius)
    if x[:, 0].min() < x0 or x[:, 0].max() > x1 or x[:, 1].min() < y0 or x[:, 1].max() > y1:
        where = "the physical field, off the fringe band and the seam" if d.domain_kind == "open_ice" else \
            "the domain and off its open boundaries"
        raise ValueError(f"{name} must keep every body inside {where}: centres within [{x0}, {x1}] x [{y0}, {y1}] m")
    return x
