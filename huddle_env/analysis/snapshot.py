"""Measures of one snapshot of a colony: huddles (single linkage), their hull, density and second-moment ellipse, perimeter and position classes, radial profiles, the run summary (docs/model.md, "Metrics")."""

from __future__ import annotations

import math
from typing import SupportsInt, cast

import numpy as np
from numpy.typing import ArrayLike
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from huddle_env.colony.sph import BODY_RADIUS, neighbour_pairs
from huddle_env.colony.thermal import LOWER_CRITICAL_TEMPERATURE, UPPER_CRITICAL_TEMPERATURE, in_thermoneutral_zone
from huddle_env.validation import as_positions
from huddle_env.validation import positive as _positive

CONTACT_DISTANCE_IN_RADII = 4.0
"""Centre distance that links two birds into one huddle, in body radii: 4, i.e. a gap of at most one body
diameter between bodies (this package). At the default radius, 1.0 m; birds in a huddle sit 0.55-0.65 m apart
(hard core to soft contact, docs/model.md, "Bodies"), so the link has a ~50 % margin; groups separated by a
body-wide gap are distinct huddles."""


def huddle_contact_distance(body_radius: float) -> float:
    """The huddle linking distance for birds of ``body_radius`` m: :data:`CONTACT_DISTANCE_IN_RADII` radii, m
    (a scene's: ``huddle_contact_distance(scene.body_radius)``; :meth:`Simulation.metrics` uses it)."""
    return CONTACT_DISTANCE_IN_RADII * float(body_radius)


HUDDLE_CONTACT_DISTANCE = huddle_contact_distance(BODY_RADIUS)
"""The huddle linking distance at the default body radius, m (1.0): the default of the measures called without
a scene."""


MIN_HUDDLE_MEMBERS = 3
"""Smallest group reported as a huddle (this package: the smallest group with a hull area)."""


PERIMETER_NEIGHBOUR_RADIUS = 1.0
"""Neighbourhood radius of the perimeter rule, m (this package; = the huddle contact distance)."""


PERIMETER_GAP_ANGLE = math.radians(135.0)
"""Angular gap between consecutive neighbours above which a bird is on the perimeter, rad
(this package: 135°, between the 120° next to an interior vacancy and the 180° on a straight edge;
in random dense packings of 200 birds it marks 34-38 birds, all in the outer 20 % of the radius)."""


SECTOR_HALF_ANGLE = math.radians(45.0)
"""Half-width of the windward and leeward sectors, rad (this package, after article Fig. 8)."""


CLASS_NAMES = ("interior", "windward", "leeward", "side")
"""Names of the position classes; codes are their indices (0 interior, 1 windward, 2 leeward, 3 side)."""


INTERIOR, WINDWARD, LEEWARD, SIDE = range(4)


def _as_positions(positions: ArrayLike) -> np.ndarray:
    return as_positions("positions", positions)


def unit_vector(name: str, vector: ArrayLike) -> np.ndarray:
    w = np.asarray(vector, dtype=float).reshape(-1)
    if w.shape != (2,) or not np.all(np.isfinite(w)) or np.hypot(*w) == 0:
        raise ValueError(f"{name} must be a finite non-zero 2-vector; got {vector!r}")
    return w / np.hypot(*w)


# --------------------------------------------------------------------------- shape
def hull_area(points: ArrayLike) -> float:
    """Convex-hull area of points, m²; 0 for fewer than 3 points or collinear points.

    :param points: (n, 2), m.
    """
    p = _as_positions(points)
    if len(p) < 3:
        return 0.0
    centred = p - p.mean(axis=0)
    scale = float(np.abs(centred).max())
    if scale == 0.0:
        return 0.0
    sv = np.linalg.svd(centred / scale, compute_uv=False)
    if sv[1] <= 1e-12 * sv[0]:
        return 0.0
    try:
        return float(ConvexHull(p).volume)  # in 2-D, "volume" is the area
    except QhullError:
        return 0.0


def second_moment_ellipse(points: ArrayLike) -> tuple[float, float, float]:
    """Full axes of the second-moment ellipse of points: (major, minor, angle).

    major, minor = 4 √λ₁, 4 √λ₂ (m) from the eigenvalues λ₁ >= λ₂ of the
    population covariance of the points; angle (rad, in (-π/2, π/2]) of the
    major axis from +x. A uniform filled ellipse with semi-axes a >= b gives
    (2a, 2b).

    :param points: (n, 2), m; n >= 1.
    """
    p = _as_positions(points)
    if len(p) == 0:
        raise ValueError("points must hold at least one point")
    cov = np.cov(p.T, bias=True) if len(p) > 1 else np.zeros((2, 2))
    lam, vec = np.linalg.eigh(cov)
    lam = np.maximum(lam, 0.0)
    major, minor = 4.0 * math.sqrt(lam[1]), 4.0 * math.sqrt(lam[0])
    angle = math.atan2(vec[1, 1], vec[0, 1])
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    return major, minor, angle


# --------------------------------------------------------------------------- huddles
def find_huddles(
    positions: ArrayLike,
    contact_distance: float = HUDDLE_CONTACT_DISTANCE,
    min_members: int = MIN_HUDDLE_MEMBERS,
) -> list[dict]:
    """Huddles as single-linkage clusters of birds closer than ``contact_distance``.

    Connected components of the graph whose edges are the pairs with
    |x_i - x_j| < contact_distance (scipy ``connected_components`` over the
    pairs of :func:`huddle_env.colony.sph.neighbour_pairs`). Components with fewer
    than ``min_members`` birds are dropped.

    Each huddle is a dict:

    * ``members``: int64 array of penguin indices, ascending;
    * ``n_members``: int;
    * ``centroid_m``: (2,) mean position, m;
    * ``area_m2``: convex-hull area, m² (0 for < 3 or collinear points);
    * ``density_per_m2``: n_members / area_m2, birds/m² (NaN where the area is 0);
    * ``ellipse_axes_m``: (major, minor) full axes of the second-moment ellipse, m;
    * ``ellipse_angle_rad``: direction of the major axis from +x, rad;
    * ``ellipse_area_m2``: π/4 · major · minor, m²;
    * ``aspect_ratio``: major/minor (NaN where minor = 0).

    :param positions: (N, 2), m.
    :param contact_distance: linking distance, m; default 1.0 (= 4 body radii, this package).
    :param min_members: smallest huddle, >= 1; default 3 (this package).
    :return: the huddles, largest first (ties: lowest member index first).
    """
    x = _as_positions(positions)
    dist = _positive("contact_distance", contact_distance, "m")
    if not isinstance(min_members, (int, np.integer)) or min_members < 1:
        raise ValueError(f"min_members must be an integer >= 1; got {min_members!r}")
    n = len(x)
    if n == 0:
        return []
    i, j = neighbour_pairs(x, dist)
    graph = coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n, n))
    n_comp, labels = connected_components(graph, directed=False)
    order = np.argsort(labels, kind="stable")
    bounds = np.flatnonzero(np.diff(labels[order])) + 1
    groups = [g for g in np.split(order, bounds) if len(g) >= min_members]
    groups.sort(key=lambda g: (-len(g), int(g[0])))
    return [huddle_stats(x, g) for g in groups]


def huddle_stats(positions: ArrayLike, members: ArrayLike) -> dict:
    """The statistics of :func:`find_huddles` for one given group of birds.

    :param positions: (N, 2), m.
    :param members: indices of the group's birds.
    """
    x = _as_positions(positions)
    m = np.sort(np.asarray(members, dtype=np.int64).reshape(-1))
    if m.size == 0:
        raise ValueError("members must not be empty")
    p = x[m]
    area = hull_area(p)
    major, minor, angle = second_moment_ellipse(p)
    return {
        "members": m,
        "n_members": int(m.size),
        "centroid_m": p.mean(axis=0),
        "area_m2": area,
        "density_per_m2": m.size / area if area > 0 else float("nan"),
        "ellipse_axes_m": (major, minor),
        "ellipse_angle_rad": angle,
        "ellipse_area_m2": math.pi / 4.0 * major * minor,
        "aspect_ratio": major / minor if minor > 0 else float("nan"),
    }


def tnz_fraction(
    t_wc: ArrayLike,
    lower: float = LOWER_CRITICAL_TEMPERATURE,
    upper: float = UPPER_CRITICAL_TEMPERATURE,
) -> float:
    """Fraction of penguins whose wind chill lies in the thermo-neutral zone [lower, upper].

    :param t_wc: wind-chill temperatures, °C.
    :param lower: LCT, °C; default -10 (article).
    :param upper: UCT, °C; default 20 (article).
    :return: fraction in [0, 1]; NaN for no penguins.
    """
    inside = np.asarray(in_thermoneutral_zone(t_wc, lower, upper)).reshape(-1)
    return float(inside.mean()) if inside.size else float("nan")


# --------------------------------------------------------------------------- classes
def perimeter_mask(
    positions: ArrayLike,
    members: ArrayLike,
    neighbour_radius: float = PERIMETER_NEIGHBOUR_RADIUS,
    gap_angle: float = PERIMETER_GAP_ANGLE,
) -> np.ndarray:
    """Which members are on the huddle's perimeter, by the largest angular gap between their neighbours.

    For each member, take the directions to the other members within
    ``neighbour_radius``; sort their angles and find the largest gap between
    consecutive ones (wrapping round). The member is on the perimeter if that
    gap exceeds ``gap_angle`` — an open sector toward the outside, like an
    alpha-shape boundary. Birds with fewer than two neighbours always are
    (their gap is >= 180°), and so is every convex-hull vertex (all others lie
    within less than a half-plane of it). An interior bird of a hexagonal
    packing has gaps of 60°, one beside a vacancy 120°; a bird on a straight
    edge has 180°.

    :param positions: (N, 2), m.
    :param members: indices of the huddle's birds.
    :param neighbour_radius: m; default 1.0 (this package).
    :param gap_angle: rad, in (0, 2π); default 135° (this package).
    :return: bool array, one per member (in the order of ``members``).
    """
    x = _as_positions(positions)
    m = np.asarray(members, dtype=np.int64).reshape(-1)
    r = _positive("neighbour_radius", neighbour_radius, "m")
    gap = _positive("gap_angle", gap_angle, "rad")
    if gap >= 2 * math.pi:
        raise ValueError(f"gap_angle must be in (0, 2π) rad; got {gap_angle!r}")
    p = x[m]
    k = len(p)
    if k == 0:
        return np.zeros(0, dtype=bool)
    i, j = neighbour_pairs(p, r)
    # directed edges, each bird's neighbours' angles grouped and sorted
    src = np.concatenate([i, j])
    dst = np.concatenate([j, i])
    d = p[dst] - p[src]
    ang = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((ang, src))
    src, ang = src[order], ang[order]
    counts = np.bincount(src, minlength=k)
    largest = np.full(k, 2 * math.pi)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    has = counts > 0
    # consecutive gaps within each bird's run, plus the wrap-round gap
    gaps = np.diff(ang)
    same = src[1:] == src[:-1]
    if gaps.size:
        inner = np.where(same, gaps, -np.inf)
        run_max = np.full(k, -np.inf)
        np.maximum.at(run_max, src[1:], inner)
    else:
        run_max = np.full(k, -np.inf)
    first = ang[start[has]]
    last = ang[start[has] + counts[has] - 1]
    wrap = first + 2 * math.pi - last
    largest[has] = np.maximum(run_max[has], wrap)
    return largest > gap


def classify_positions(
    positions: ArrayLike,
    members: ArrayLike,
    wind_direction: ArrayLike = (1.0, 0.0),
    neighbour_radius: float = PERIMETER_NEIGHBOUR_RADIUS,
    gap_angle: float = PERIMETER_GAP_ANGLE,
    sector_half_angle: float = SECTOR_HALF_ANGLE,
) -> tuple[np.ndarray, tuple[str, ...]]:
    """Position class of each huddle member (article Fig. 8): interior, windward, leeward or side.

    Perimeter birds come from :func:`perimeter_mask`; the rest are interior.
    A perimeter bird at x, with huddle centroid c and wind blowing toward
    ``wind_direction`` ŵ, is windward if the angle between x - c and -ŵ is
    at most ``sector_half_angle`` (it faces upwind), leeward if the angle
    between x - c and +ŵ is, and side otherwise.

    :param positions: (N, 2), m.
    :param members: indices of the huddle's birds.
    :param wind_direction: direction the wind blows toward (2-vector, any
        length); default (1, 0): from the west, along +x.
    :param neighbour_radius: m; default 1.0 (this package).
    :param gap_angle: rad; default 135° (this package).
    :param sector_half_angle: rad, in (0, π/2]; default 45° (this package).
    :return: ``(codes, CLASS_NAMES)``: int8 codes per member (order of
        ``members``), 0 interior, 1 windward, 2 leeward, 3 side.
    """
    x = _as_positions(positions)
    m = np.asarray(members, dtype=np.int64).reshape(-1)
    w = unit_vector("wind_direction", wind_direction)
    half = _positive("sector_half_angle", sector_half_angle, "rad")
    if half > math.pi / 2:
        raise ValueError(f"sector_half_angle must be in (0, π/2] rad; got {sector_half_angle!r}")
    codes = np.zeros(len(m), dtype=np.int8)
    if len(m) == 0:
        return codes, CLASS_NAMES
    perim = perimeter_mask(x, m, neighbour_radius, gap_angle)
    rel = x[m] - x[m].mean(axis=0)
    dist = np.hypot(rel[:, 0], rel[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = np.where(dist > 0, rel @ w / dist, 0.0)
    limit = math.cos(half)
    codes[perim] = SIDE
    codes[perim & (cosine <= -limit)] = WINDWARD
    codes[perim & (cosine >= limit)] = LEEWARD
    return codes, CLASS_NAMES


# --------------------------------------------------------------------------- profiles
def huddle_radius(positions: ArrayLike, members: ArrayLike, method: str = "area") -> float:
    """A huddle's radius R, m.

    * ``"area"``: sqrt(hull area / π), the radius of the disc of the same
      area (default: robust to one straggler);
    * ``"max"``: the largest member distance from the centroid.

    :param positions: (N, 2), m.
    :param members: indices of the huddle's birds.
    :param method: ``"area"`` or ``"max"``.
    """
    x = _as_positions(positions)
    p = x[np.asarray(members, dtype=np.int64).reshape(-1)]
    if method == "area":
        return math.sqrt(hull_area(p) / math.pi)
    if method == "max":
        return float(np.hypot(*(p - p.mean(axis=0)).T).max()) if len(p) else 0.0
    raise ValueError(f"method must be 'area' or 'max'; got {method!r}")


def radial_profile(
    positions: ArrayLike,
    values: ArrayLike,
    centre: ArrayLike,
    radius: float,
    bins: int | ArrayLike = 10,
    extent: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean of ``values`` in bins of normalised distance r/R from ``centre`` (article Figs. 9–11).

    Bins are half-open [e_k, e_{k+1}) except the last, which is closed;
    points beyond the last edge are left out. Pass the positions and values
    of one huddle's members and its radius (:func:`huddle_radius`).

    :param positions: (n, 2), m.
    :param values: (n,) values (any unit, e.g. °C or W).
    :param centre: (2,) centre, m (e.g. the huddle centroid).
    :param radius: R, m (> 0).
    :param bins: number of equal bins on [0, extent], or increasing edges in units of r/R; default 10.
    :param extent: outer edge in r/R when ``bins`` is a number; default 1.0
        (use > 1 with ``radius`` from the area to include stragglers).
    :return: ``(bin_centres, means, counts)``: centres in r/R, means (NaN in
        empty bins), int64 counts.
    """
    x = _as_positions(positions)
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.shape != (len(x),):
        raise ValueError(f"values must have shape ({len(x)},); got {np.shape(values)}")
    c = np.asarray(centre, dtype=float).reshape(-1)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"centre must be a finite 2-vector in m; got {centre!r}")
    rr = _positive("radius", radius, "m")
    if np.ndim(bins) == 0:
        nb = int(cast(SupportsInt, bins))  # a scalar (ndim 0): a bin count
        if nb != bins or nb < 1:
            raise ValueError(f"bins must be an integer >= 1 or an array of edges; got {bins!r}")
        edges = np.linspace(0.0, _positive("extent", extent, "(r/R)"), nb + 1)
    else:
        edges = np.asarray(bins, dtype=float)
        if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
            raise ValueError(f"bins edges must be a 1-D increasing array of >= 2 values; got {bins!r}")
    q = np.hypot(*(x - c).T) / rr
    k = np.searchsorted(edges, q, side="right") - 1
    k[q == edges[-1]] = len(edges) - 2
    ok = (k >= 0) & (k < len(edges) - 1)
    counts = np.bincount(k[ok], minlength=len(edges) - 1).astype(np.int64)
    sums = np.bincount(k[ok], weights=v[ok], minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return 0.5 * (edges[1:] + edges[:-1]), means, counts


# --------------------------------------------------------------------------- summary
def _mean(a: np.ndarray) -> float:
    return float(np.mean(a)) if a.size else float("nan")


def huddle_summary(
    positions: ArrayLike,
    t_wc: ArrayLike,
    t_exp: ArrayLike,
    heat_loss: ArrayLike,
    wind_direction: ArrayLike = (1.0, 0.0),
    contact_distance: float = HUDDLE_CONTACT_DISTANCE,
    min_members: int = MIN_HUDDLE_MEMBERS,
    lower: float = LOWER_CRITICAL_TEMPERATURE,
    upper: float = UPPER_CRITICAL_TEMPERATURE,
    neighbour_radius: float = PERIMETER_NEIGHBOUR_RADIUS,
    gap_angle: float = PERIMETER_GAP_ANGLE,
) -> dict[str, float]:
    """Scalar outcome measures of one instant, ready for a CSV row.

    Keys (floats; NaN where undefined, e.g. no huddle or an empty class):

    * ``n_penguins``, ``n_huddles``, ``tnz_fraction`` (all penguins);
    * ``mean_t_wc`` (°C), ``mean_t_exp`` (°C), ``mean_heat_loss_w`` (W), all penguins;
    * ``fraction_in_largest``: members of the largest huddle / all penguins;
    * ``largest_n_members``, ``largest_area_m2``, ``largest_density_per_m2``,
      ``largest_ellipse_major_m``, ``largest_ellipse_minor_m``,
      ``largest_ellipse_area_m2``, ``largest_aspect_ratio``,
      ``largest_centroid_x_m``, ``largest_centroid_y_m``;
    * for the largest huddle's classes c in interior, windward, leeward, side:
      ``n_<c>``, ``<c>_t_wc`` (°C), ``<c>_t_exp`` (°C), ``<c>_heat_loss_w`` (W)
      (so ``interior_t_exp`` is the mean T_exp of its interior members).

    :param positions: (N, 2), m.
    :param t_wc: (N,) wind-chill temperatures, °C.
    :param t_exp: (N,) exposure temperatures, °C.
    :param heat_loss: (N,) metabolic heat loss, W.
    :param wind_direction: direction the wind blows toward; default (1, 0).
    :param contact_distance: huddle linking distance, m; default 1.0.
    :param min_members: smallest huddle; default 3.
    :param lower: LCT, °C; default -10 (article).
    :param upper: UCT, °C; default 20 (article).
    :param neighbour_radius: perimeter rule radius, m; default 1.0.
    :param gap_angle: perimeter rule gap, rad; default 135°.
    """
    x = _as_positions(positions)
    n = len(x)
    arrays = {}
    for name, arr in (("t_wc", t_wc), ("t_exp", t_exp), ("heat_loss", heat_loss)):
        a = np.asarray(arr, dtype=float).reshape(-1)
        if a.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},); got {np.shape(arr)}")
        arrays[name] = a
    twc, texp, mr = arrays["t_wc"], arrays["t_exp"], arrays["heat_loss"]
    huddles = find_huddles(x, contact_distance, min_members)
    nan = float("nan")
    out: dict[str, float] = {
        "n_penguins": float(n),
        "n_huddles": float(len(huddles)),
        "tnz_fraction": tnz_fraction(twc, lower, upper),
        "mean_t_wc": _mean(twc),
        "mean_t_exp": _mean(texp),
        "mean_heat_loss_w": _mean(mr),
    }
    keys = ["n_members", "area_m2", "density_per_m2", "ellipse_major_m", "ellipse_minor_m",
            "ellipse_area_m2", "aspect_ratio", "centroid_x_m", "centroid_y_m"]
    if huddles:
        big = huddles[0]
        out["fraction_in_largest"] = big["n_members"] / n
        vals = [big["n_members"], big["area_m2"], big["density_per_m2"], big["ellipse_axes_m"][0],
                big["ellipse_axes_m"][1], big["ellipse_area_m2"], big["aspect_ratio"],
                big["centroid_m"][0], big["centroid_m"][1]]
        out.update({f"largest_{k}": float(v) for k, v in zip(keys, vals)})
        codes, names = classify_positions(x, big["members"], wind_direction, neighbour_radius, gap_angle)
        m = big["members"]
        for code, cname in enumerate(names):
            sel = m[codes == code]
            out[f"n_{cname}"] = float(sel.size)
            out[f"{cname}_t_wc"] = _mean(twc[sel])
            out[f"{cname}_t_exp"] = _mean(texp[sel])
            out[f"{cname}_heat_loss_w"] = _mean(mr[sel])
    else:
        out["fraction_in_largest"] = 0.0 if n else nan
        out.update({f"largest_{k}": nan for k in keys})
        for cname in CLASS_NAMES:
            out[f"n_{cname}"] = 0.0
            out[f"{cname}_t_wc"] = nan
            out[f"{cname}_t_exp"] = nan
            out[f"{cname}_heat_loss_w"] = nan
    return out
