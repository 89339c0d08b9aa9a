"""Penguins as SPH particles: kernel, neighbours, density, pressure, hard core, stable body step, direction.

Two length scales (docs/model.md, "Bodies"):

* the **crowd scale**, h = 10 m (article): the kernel a penguin uses to
  perceive the crowd (density, SPH pressure of article Eq. 20, the local
  huddle direction). Its gradient vanishes at short range, so it cannot keep
  bodies apart;
* the **body scale**: discs of radius r_p = 0.25 m (touching at 0.5 m), a soft
  contact repulsion between the hard-core distance 0.55 m and the contact
  distance 0.65 m, and a position-level hard-core projection that keeps every
  pair at least 0.55 m apart (the values: docs/calibration.md; the body sub-step that applies
  them: :mod:`huddle_env.colony.bodies`).

Arrays: positions and velocities are (N, 2) in m and m/s; accelerations
(N, 2) in m/s²; density in birds/m² (mass m = 1 bird). Pair lists are two
int64 arrays ``(i, j)`` with ``i < j``, sorted lexicographically.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from huddle_env.scene import default as _scene_default
from huddle_env.validation import as_positions as _as_positions
from huddle_env.validation import non_negative as _non_negative
from huddle_env.validation import positive as _positive

SIGMA_2D = 10.0 / (7.0 * math.pi)
"""Normalisation of the 2-D M4 cubic spline (dimensionless)."""

# The model's parameters have their home in huddle_env.scene; these defaults are read from there.
SMOOTHING_LENGTH = _scene_default("smoothing_length")
"""Crowd-scale smoothing length h, m (``Behaviour.smoothing_length``); kernel support 2h."""

BODY_RADIUS = _scene_default("body_radius")
"""Penguin body radius r_p, m (``Penguins.body_radius``); bodies touch at 2 r_p."""

HARD_CORE_DISTANCE = _scene_default("hard_core_distance")
"""Centre distance below which pairs are projected apart, m (``Behaviour.hard_core_distance``)."""

CONTACT_DISTANCE = _scene_default("contact_distance")
"""Centre distance below which the soft contact repulsion acts, m (``Behaviour.contact_distance``)."""

CONTACT_STIFFNESS = _scene_default("contact_stiffness")
"""Soft-contact stiffness k, s⁻² (acceleration per metre of compression; ``Behaviour.contact_stiffness``):
at the hard core one contact gives k·0.1 m = 2 m/s², four times the largest drive (``max_drive``)."""

CONTACT_DAMPING = 0.0
"""Normal dashpot of a contact, s⁻¹ (off in the model: the velocity relaxation already damps)."""

MAX_SPEED = _scene_default("max_speed")
"""Walking speed cap, m/s (``Behaviour.max_speed``)."""

DAMPING_TIME = _scene_default("damping_time")
"""Velocity relaxation time τ of dv/dt = a - v/τ, s (``Behaviour.damping_time``): penguins do not glide."""

REST_DENSITY = _scene_default("sph_rest_density")
"""Reference density ρ0 of the equation of state, birds/m² (``Behaviour.sph_rest_density``)."""

PRESSURE_STIFFNESS = _scene_default("sph_pressure_stiffness")
"""Stiffness K of the equation of state, birds/s² (``Behaviour.sph_pressure_stiffness``; 0 = off)."""

PRESSURE_EXPONENT = 1.0
"""Exponent γ of the equation of state (this package: 1, linear; Tait would be 7)."""

OVERLAP_TOLERANCE = 1e-4
"""Largest overlap of the hard core left by :func:`resolve_overlaps`, m (this package)."""

OVERLAP_ITERATIONS = 200
"""Most Gauss–Seidel sweeps of :func:`resolve_overlaps` (this package)."""

_GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


# --------------------------------------------------------------------------- checks
def _as_pairs(pairs, n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = (np.asarray(p, dtype=np.int64) for p in pairs)
    if i.shape != j.shape or i.ndim != 1:
        raise ValueError(f"pairs must be two 1-D int arrays of equal length; got shapes {i.shape}, {j.shape}")
    if i.size and (i.min() < 0 or j.min() < 0 or i.max() >= n or j.max() >= n):
        raise ValueError(f"pairs must index 0..{n - 1}")
    return i, j


def _as_mass(mass: ArrayLike, n: int) -> np.ndarray:
    m = np.asarray(mass, dtype=float)
    if m.ndim == 0:
        m = np.full(n, float(m))
    if m.shape != (n,) or not np.all(np.isfinite(m)) or np.any(m <= 0):
        raise ValueError(f"mass must be a positive scalar or an (N,) = ({n},) array of positive numbers (birds); got {mass!r}")
    return m


# --------------------------------------------------------------------------- kernel
def cubic_spline_kernel(r: ArrayLike, h: float = SMOOTHING_LENGTH) -> np.ndarray:
    """2-D M4 cubic spline W(r, h), 1/m², support 2h, ∫W dA = 1.

    W = σ/h²·(1 - 1.5 q² + 0.75 q³) for 0 <= q < 1, σ/h²·0.25 (2 - q)³ for
    1 <= q < 2, 0 beyond; q = r/h, σ = 10/(7π).

    :param r: distances, m (>= 0).
    :param h: smoothing length, m; default 10 (article).
    :return: W, 1/m², shape of ``r`` (0-d for scalar input).
    """
    h = _positive("h", h, "m")
    q = np.asarray(r, dtype=float) / h
    w = np.where(
        q < 1.0,
        1.0 - 1.5 * q**2 + 0.75 * q**3,
        np.where(q < 2.0, 0.25 * (2.0 - q) ** 3, 0.0),
    )
    return np.asarray(SIGMA_2D / h**2 * w)[()]


def cubic_spline_gradient(dx: ArrayLike, r: ArrayLike | None = None, h: float = SMOOTHING_LENGTH) -> np.ndarray:
    """∇_i W(|x_i - x_j|, h) for separation vectors dx = x_i - x_j, 1/m³.

    ∇_i W = (dW/dr) dx / r with dW/dr = σ/h³·(-3q + 2.25 q²) for q < 1 and
    -σ/h³·0.75 (2 - q)² for 1 <= q < 2; zero at r = 0 and beyond 2h.

    :param dx: separations x_i - x_j, (n, 2), m.
    :param r: their lengths, (n,), m; computed if ``None``.
    :param h: smoothing length, m; default 10 (article).
    :return: (n, 2) gradients, 1/m³.
    """
    h = _positive("h", h, "m")
    d = np.asarray(dx, dtype=float)
    if d.ndim != 2 or d.shape[1] != 2:
        raise ValueError(f"dx must have shape (n, 2) in m; got shape {d.shape}")
    rr = np.hypot(d[:, 0], d[:, 1]) if r is None else np.asarray(r, dtype=float)
    q = rr / h
    dwdq = np.where(q < 1.0, -3.0 * q + 2.25 * q**2, np.where(q < 2.0, -0.75 * (2.0 - q) ** 2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(rr > 0.0, SIGMA_2D / h**3 * dwdq / rr, 0.0)
    return d * factor[:, None]


# --------------------------------------------------------------------------- neighbours
def neighbour_pairs(positions: ArrayLike, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All pairs closer than ``radius``: |x_i - x_j| < radius, i < j.

    A k-d tree (scipy ``cKDTree.query_pairs``, O(N log N)) proposes
    candidates with a slightly larger radius; the strict test is then done on
    ``dx² + dy² < radius²`` so that the result does not depend on the tree's
    round-off. Pairs come sorted by (i, j), so results are reproducible.

    :param positions: (N, 2), m.
    :param radius: interaction radius, m (> 0).
    :return: ``(i, j)``, two int64 arrays of equal length.
    """
    x = _as_positions("positions", positions)
    radius = _positive("radius", radius, "m")
    n = len(x)
    if n < 2:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy()
    tree = cKDTree(x)
    cand = tree.query_pairs(radius * (1.0 + 1e-9) + 1e-300, output_type="ndarray").astype(np.int64)
    if cand.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy()
    i = np.minimum(cand[:, 0], cand[:, 1])
    j = np.maximum(cand[:, 0], cand[:, 1])
    d = x[i] - x[j]
    keep = d[:, 0] ** 2 + d[:, 1] ** 2 < radius * radius
    key = np.sort(i[keep] * n + j[keep])
    return key // n, key % n


def _pairs_or_search(x: np.ndarray, pairs, radius: float) -> tuple[np.ndarray, np.ndarray]:
    if pairs is None:
        return neighbour_pairs(x, radius)
    return _as_pairs(pairs, len(x))


# --------------------------------------------------------------------------- crowd scale
#: up to this many penguins :func:`density` sums over all pairs directly (compiled, O(N²): 200 birds at
#: h = 10 m, where nearly every pair is within 2h, in ~0.1 ms instead of ~6 ms through a k-d tree)
DIRECT_DENSITY_MAX_N = 2000


@njit(cache=True)
def density_direct(x, m, h, out):  # pragma: no cover - numba
    """ρ_i = m_i W(0) + Σ_{j<i} + Σ_{j>i} m_j W_ij over pairs closer than 2h, in the sorted (i, j)
    order of :func:`density`'s pair sums."""
    n = x.shape[0]
    c = SIGMA_2D / h ** 2
    r2 = (2.0 * h) * (2.0 * h)
    a = np.zeros(n)
    b = np.zeros(n)
    for i in range(n):
        for j in range(i + 1, n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            if dx * dx + dy * dy < r2:
                q = math.hypot(dx, dy) / h
                if q < 1.0:
                    w = 1.0 - 1.5 * q * q + 0.75 * q ** 3
                elif q < 2.0:
                    w = 0.25 * (2.0 - q) ** 3
                else:
                    w = 0.0
                w = c * w
                a[i] += m[j] * w
                b[j] += m[i] * w
    for k in range(n):
        out[k] = m[k] * c + a[k] + b[k]


def density(
    positions: ArrayLike,
    h: float = SMOOTHING_LENGTH,
    mass: ArrayLike = 1.0,
    pairs: tuple[ArrayLike, ArrayLike] | None = None,
) -> np.ndarray:
    """SPH number density ρ_i = Σ_j m_j W(|x_i - x_j|, h), self term included, birds/m².

    :param positions: (N, 2), m.
    :param h: smoothing length, m; default 10 (article).
    :param mass: birds per particle, scalar or (N,); default 1 (article).
    :param pairs: pairs from :func:`neighbour_pairs` with radius >= 2h (pairs
        farther than 2h contribute nothing); searched if ``None``.
    :return: (N,) densities, birds/m².
    """
    x = _as_positions("positions", positions)
    h = _positive("h", h, "m")
    n = len(x)
    m = _as_mass(mass, n)
    if pairs is None and n <= DIRECT_DENSITY_MAX_N:  # every pair once, compiled: no tree, no pair arrays
        out = np.empty(n)
        density_direct(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(m), h, out)
        return out
    i, j = _pairs_or_search(x, pairs, 2.0 * h)
    d = x[i] - x[j]
    w = cubic_spline_kernel(np.hypot(d[:, 0], d[:, 1]), h)
    rho = m * (SIGMA_2D / h**2)
    rho = rho + np.bincount(i, weights=m[j] * w, minlength=n) + np.bincount(j, weights=m[i] * w, minlength=n)
    return rho


def density_at(
    points: ArrayLike,
    positions: ArrayLike,
    h: float = SMOOTHING_LENGTH,
    mass: ArrayLike = 1.0,
) -> np.ndarray:
    """SPH number density of the penguins at arbitrary points, Σ_j m_j W(|y - x_j|, h), birds/m².

    At a penguin's own position this equals :func:`density` (self term included).

    :param points: (M, 2) evaluation points, m.
    :param positions: (N, 2) penguin positions, m.
    :param h: smoothing length, m; default 10 (article).
    :param mass: birds per particle, scalar or (N,); default 1.
    :return: (M,) densities, birds/m².
    """
    y = _as_positions("points", points)
    x = _as_positions("positions", positions)
    h = _positive("h", h, "m")
    m = _as_mass(mass, len(x))
    out = np.zeros(len(y))
    if len(x) == 0 or len(y) == 0:
        return out
    lists = cKDTree(x).query_ball_point(y, 2.0 * h)
    counts = np.fromiter((len(l) for l in lists), dtype=np.int64, count=len(y))
    if counts.sum() == 0:
        return out
    idx = np.concatenate([np.asarray(l, dtype=np.int64) for l in lists])
    owner = np.repeat(np.arange(len(y)), counts)
    d = y[owner] - x[idx]
    w = cubic_spline_kernel(np.hypot(d[:, 0], d[:, 1]), h)
    return np.bincount(owner, weights=m[idx] * w, minlength=len(y))


def equation_of_state(
    rho: ArrayLike,
    rest_density: float = REST_DENSITY,
    stiffness: float = PRESSURE_STIFFNESS,
    exponent: float = PRESSURE_EXPONENT,
) -> np.ndarray:
    """Crowd pressure p = K ((ρ/ρ0)^γ - 1), clipped at 0 (repulsive only).

    The clip keeps the SPH term from pulling penguins together: gathering is
    the huddle drive's job.

    :param rho: densities, birds/m².
    :param rest_density: ρ0, birds/m²; default :data:`REST_DENSITY` (the scene's ``sph_rest_density``).
    :param stiffness: K, birds/s²; default :data:`PRESSURE_STIFFNESS` (the scene's ``sph_pressure_stiffness``).
    :param exponent: γ (dimensionless, >= 1); default 1 (this package).
    :return: pressure, birds/s², shape of ``rho``.
    """
    rho0 = _positive("rest_density", rest_density, "birds/m²")
    k = _non_negative("stiffness", stiffness, "birds/s²")
    g = _positive("exponent", exponent, "(dimensionless)")
    if g < 1:
        raise ValueError(f"exponent must be >= 1; got {exponent!r}")
    r = np.asarray(rho, dtype=float)
    return np.asarray(np.maximum(k * ((r / rho0) ** g - 1.0), 0.0))[()]


def pressure_acceleration(
    positions: ArrayLike,
    rho: ArrayLike | None = None,
    pressure: ArrayLike | None = None,
    h: float = SMOOTHING_LENGTH,
    mass: ArrayLike = 1.0,
    pairs: tuple[ArrayLike, ArrayLike] | None = None,
    rest_density: float = REST_DENSITY,
    stiffness: float = PRESSURE_STIFFNESS,
    exponent: float = PRESSURE_EXPONENT,
) -> np.ndarray:
    """SPH pressure acceleration, article Eq. 20: dv_i/dt = -Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²) ∇_i W_ij.

    Each pair adds equal and opposite m-weighted forces, so Σ_i m_i a_i = 0
    (momentum conservation) to round-off.

    :param positions: (N, 2), m.
    :param rho: (N,) densities from :func:`density`, birds/m² (> 0);
        computed with ``h``, ``mass`` and ``pairs`` if ``None``.
    :param pressure: (N,) pressures, birds/s²; from :func:`equation_of_state`
        with ``rest_density``, ``stiffness``, ``exponent`` if ``None``.
    :param h: smoothing length, m; default 10 (article).
    :param mass: birds per particle, scalar or (N,); default 1.
    :param pairs: pairs within 2h, searched if ``None``.
    :param rest_density: ρ0 of the equation of state (used only if ``pressure`` is None), birds/m²;
        default :data:`REST_DENSITY`.
    :param stiffness: K (used only if ``pressure`` is None), birds/s²; default :data:`PRESSURE_STIFFNESS`.
    :param exponent: γ (used only if ``pressure`` is None); default 1.
    :return: (N, 2) accelerations, m/s².
    """
    x = _as_positions("positions", positions)
    h = _positive("h", h, "m")
    n = len(x)
    m = _as_mass(mass, n)
    i, j = _pairs_or_search(x, pairs, 2.0 * h)
    if rho is None:
        rho = density(x, h, m, (i, j))
    rho = np.asarray(rho, dtype=float)
    if pressure is None:
        pressure = equation_of_state(rho, rest_density, stiffness, exponent)
    p = np.asarray(pressure, dtype=float)
    if rho.shape != (n,) or np.any(~(rho > 0)):
        raise ValueError(f"rho must be an ({n},) array of positive densities (birds/m²)")
    if p.shape != (n,) or not np.all(np.isfinite(p)):
        raise ValueError(f"pressure must be an ({n},) array of finite pressures (birds/s²)")
    grad = cubic_spline_gradient(x[i] - x[j], None, h)
    coef = (p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2)[:, None] * grad
    acc = np.zeros((n, 2))
    for axis in range(2):
        acc[:, axis] = -np.bincount(i, weights=m[j] * coef[:, axis], minlength=n) + np.bincount(
            j, weights=m[i] * coef[:, axis], minlength=n
        )
    return acc


# --------------------------------------------------------------------------- body scale
@njit(cache=True)
def project_pairs(x, x_ref, pi, pj, dmin, max_sweeps, tol, max_shift, box):  # pragma: no cover - numba
    """Gauss–Seidel sweeps over candidate pairs; each pair closer than dmin is pushed apart symmetrically.

    ``box`` = (x_lo, x_hi, y_lo, y_hi): after every sweep points are clamped into it
    (the domain walls as one more constraint of the projection; ±inf = none).

    Returns (sweeps done, status, residual): status 0 = converged (a check
    pass found no overlap above tol), 1 = out of sweeps, 2 = some point moved
    more than max_shift from x_ref (the candidate list must be rebuilt).
    """
    n_pairs = pi.shape[0]
    n = x.shape[0]
    dmin2 = dmin * dmin
    residual = 0.0
    for sweep in range(max_sweeps):
        worst = 0.0
        for k in range(n_pairs):
            i = pi[k]
            j = pj[k]
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            d2 = dx * dx + dy * dy
            if d2 >= dmin2:
                continue
            d = math.sqrt(d2)
            if d <= 1e-12 * dmin:
                ang = _GOLDEN_ANGLE * (k + 1)  # deterministic, varied directions
                ex = math.cos(ang)
                ey = math.sin(ang)
                d = 0.0
            else:
                ex = dx / d
                ey = dy / d
            overlap = dmin - d
            if overlap > worst:
                worst = overlap
            s = 0.5 * overlap
            x[i, 0] += s * ex
            x[i, 1] += s * ey
            x[j, 0] -= s * ex
            x[j, 1] -= s * ey
        for p in range(n):
            if x[p, 0] < box[0]:
                x[p, 0] = box[0]
            elif x[p, 0] > box[1]:
                x[p, 0] = box[1]
            if x[p, 1] < box[2]:
                x[p, 1] = box[2]
            elif x[p, 1] > box[3]:
                x[p, 1] = box[3]
        shift2 = 0.0
        for p in range(n):
            sx = x[p, 0] - x_ref[p, 0]
            sy = x[p, 1] - x_ref[p, 1]
            if sx * sx + sy * sy > shift2:
                shift2 = sx * sx + sy * sy
        if shift2 > max_shift * max_shift:
            return sweep + 1, 2, worst
        if worst <= tol:
            # check pass: the corrections of this sweep may have disturbed earlier pairs
            residual = 0.0
            for k in range(n_pairs):
                dx = x[pi[k], 0] - x[pj[k], 0]
                dy = x[pi[k], 1] - x[pj[k], 1]
                d2 = dx * dx + dy * dy
                if d2 < dmin2:
                    ov = dmin - math.sqrt(d2)
                    if ov > residual:
                        residual = ov
            if residual <= tol:
                return sweep + 1, 0, residual
        residual = worst
    return max_sweeps, 1, residual


def resolve_overlaps(
    positions: ArrayLike,
    min_distance: float = HARD_CORE_DISTANCE,
    iterations: int = OVERLAP_ITERATIONS,
    tolerance: float = OVERLAP_TOLERANCE,
    return_info: bool = False,
    bounds: tuple[float, float, float, float] | None = None,
    candidates: tuple | None = None,
):
    """Hard-core projection: move pairs closer than ``min_distance`` apart until none overlaps by more than ``tolerance``.

    Deterministic Gauss–Seidel (position-based dynamics): pairs are visited
    in sorted (i, j) order and each pair at distance d < min_distance is
    pushed apart symmetrically along its axis, each member by
    (min_distance - d)/2 (coincident points along a fixed, index-dependent
    direction). Candidates are pairs within 1.5 min_distance; the list is
    rebuilt whenever a point has moved more than a quarter of min_distance.
    Sweeps stop when a check pass finds no overlap above ``tolerance``.
    The centre of mass is unchanged (symmetric moves).

    With the default 0.55 m and 1e-4 m, bodies (discs touching at 0.5 m)
    never overlap once converged.

    :param positions: (N, 2), m; not modified.
    :param min_distance: hard-core distance, m; default the scene's ``hard_core_distance``.
    :param iterations: most Gauss–Seidel sweeps in all; default 200 (this package).
    :param tolerance: largest overlap left, m; default 1e-4 (this package).
    :param return_info: also return ``(sweeps, residual)``, residual = largest
        overlap left among candidate pairs, m (> tolerance only if the sweeps ran out).
    :param bounds: optional (x_lo, x_hi, y_lo, y_hi), m: walls the centres must stay
        within, enforced inside the same Gauss–Seidel sweeps (so a bird pushed
        against a wall by its neighbours moves along it instead of into them).
    :param candidates: optional reusable neighbour list ``(i, j, origin, radius)``: every pair closer
        than ``radius`` (> min_distance) at the positions ``origin``. Used while no point is farther
        than (radius − min_distance)/2 from its origin (then it holds every pair that can overlap);
        beyond that the search is done afresh. Same result as without it.
    :return: corrected (N, 2) positions, m (and the info tuple if asked).
    """
    x = np.array(_as_positions("positions", positions), dtype=float, order="C")
    box = _as_box(bounds)
    np.clip(x[:, 0], box[0], box[1], out=x[:, 0])
    np.clip(x[:, 1], box[2], box[3], out=x[:, 1])
    dmin = _positive("min_distance", min_distance, "m")
    tol = _non_negative("tolerance", tolerance, "m")
    if not isinstance(iterations, (int, np.integer)) or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1; got {iterations!r}")
    skin = 0.5 * dmin
    done = 0
    residual = 0.0
    reuse = None
    if candidates is not None:
        ci, cj, origin, radius = candidates
        if radius > dmin and origin.shape == x.shape:
            reuse = (np.asarray(ci, dtype=np.int64), np.asarray(cj, dtype=np.int64),
                     np.ascontiguousarray(origin, dtype=float), 0.5 * (radius - dmin))
    while done < iterations:
        if reuse is not None:
            pi, pj, x_ref, shift = reuse
            reuse = None
            if float(np.max(np.abs(x - x_ref), initial=0.0)) > shift:
                continue  # moved too far since the list was built: search afresh
        else:
            pi, pj = neighbour_pairs(x, dmin + skin)
            if pi.size == 0:
                residual = 0.0
                break
            x_ref = x.copy()
            shift = 0.5 * skin
        sweeps, status, residual = project_pairs(x, x_ref, pi, pj, dmin, int(iterations - done), tol, shift, box)
        done += int(sweeps)
        if status != 2:
            break
    if return_info:
        return x, (done, float(residual))
    return x


def _as_box(bounds) -> np.ndarray:
    if bounds is None:
        return np.array([-np.inf, np.inf, -np.inf, np.inf])
    box = np.asarray(bounds, dtype=float)
    if box.shape != (4,) or np.any(np.isnan(box)) or box[1] < box[0] or box[3] < box[2]:
        raise ValueError(f"bounds must be (x_lo, x_hi, y_lo, y_hi) with lo <= hi, m; got {bounds!r}")
    return box


def max_overlap(positions: ArrayLike, min_distance: float = HARD_CORE_DISTANCE) -> float:
    """Largest ``min_distance - |x_i - x_j|`` over all pairs, m (0 if no pair is closer than min_distance).

    :param positions: (N, 2), m.
    :param min_distance: m; default the scene's ``hard_core_distance``. Use 2 r_p for body overlap.
    """
    x = _as_positions("positions", positions)
    dmin = _positive("min_distance", min_distance, "m")
    i, j = neighbour_pairs(x, dmin)
    if i.size == 0:
        return 0.0
    d = x[i] - x[j]
    return float(dmin - np.min(np.hypot(d[:, 0], d[:, 1])))


def stable_body_time_step(
    contact_stiffness: float = CONTACT_STIFFNESS,
    contact_damping: float = CONTACT_DAMPING,
    hard_core_distance: float = HARD_CORE_DISTANCE,
    contact_distance: float = CONTACT_DISTANCE,
    max_speed: float = MAX_SPEED,
    max_contacts: int = 6,
    safety: float = 1.0,
    damping_time: float = DAMPING_TIME,
) -> float:
    """Largest stable time step of the body sub-step (:class:`huddle_env.colony.bodies.BodyIntegrator`), s.

    The smaller of two limits:

    * the contact oscillator under symplectic Euler with an explicit dashpot,
      ``safety`` · (-c + sqrt(c² + 4ω²))/ω² (= 2/ω without damping), with the
      Gershgorin bounds ω² <= 2 z k and c <= 2 z c_d for z contacts per bird.
      For a hexagonal packing (z = 6) the bound is 12 k while the largest
      eigenvalue of its stiffness is 6 k (zone-edge mode), so ``safety`` = 1
      still leaves a factor √2 in dt there; a straight line of birds attains
      the bound (4 k for z = 2). The velocity relaxation is implicit and sets
      no limit;
    * a walking bird must not cross more than half the soft shell in one
      step: dt <= (d_c - d_hc) / (2 max_speed), so that a contact is felt
      before the hard core is reached.

    With the defaults: min(2/sqrt(240 s⁻²) = 0.129 s, 0.1 s) = 0.1 s (the
    article uses 0.02 s), returned with a 1e-12 relative slack so that a
    step equal to the limit up to round-off passes. A compressed lattice released at the returned step
    keeps its kinetic energy below its initial spring energy (tested).

    :param contact_stiffness: k, s⁻²; default 20.
    :param contact_damping: c_d, s⁻¹; default 0.
    :param hard_core_distance: m; default 0.55.
    :param contact_distance: m; default 0.65.
    :param max_speed: m/s; default 0.5.
    :param max_contacts: z, contacts per bird; default 6 (hexagonal packing).
    :param safety: factor in (0, 1] on the contact limit; default 1 (the bound is already conservative).
    :param damping_time: τ of the velocity relaxation, s (> 0 or inf); checked
        but sets no limit (the relaxation is implicit in the body step); default the scene's ``damping_time``.
    :return: dt, s.
    """
    k = _non_negative("contact_stiffness", contact_stiffness, "s⁻²")
    cd = _non_negative("contact_damping", contact_damping, "s⁻¹")
    d_hc = _positive("hard_core_distance", hard_core_distance, "m")
    d_c = _positive("contact_distance", contact_distance, "m")
    if d_c <= d_hc:
        raise ValueError(f"contact_distance must be > hard_core_distance = {d_hc!r} m; got {contact_distance!r}")
    vmax = _positive("max_speed", max_speed, "m/s")
    if not isinstance(max_contacts, (int, np.integer)) or max_contacts < 1:
        raise ValueError(f"max_contacts must be an integer >= 1; got {max_contacts!r}")
    s = _positive("safety", safety, "(dimensionless)")
    if s > 1:
        raise ValueError(f"safety must be in (0, 1]; got {safety!r}")
    tau = _non_negative("damping_time", damping_time, "s", allow_inf=True)
    if tau == 0:
        raise ValueError(f"damping_time must be > 0 s (inf for none); got {damping_time!r}")
    omega2 = 2.0 * max_contacts * k
    c = 2.0 * max_contacts * cd
    if omega2 > 0:
        dt_contact = (-c + math.sqrt(c * c + 4.0 * omega2)) / omega2
    elif c > 0:
        dt_contact = 2.0 / c
    else:
        dt_contact = math.inf
    dt_travel = 0.5 * (d_c - d_hc) / vmax
    # 1e-12 relative slack: a step equal to the limit up to round-off passes
    # (0.65 - 0.55 is 0.09999999999999998 in binary floating point)
    return min(s * dt_contact, dt_travel) * (1.0 + 1e-12)


# --------------------------------------------------------------------------- direction
def local_crowd_centre(
    positions: ArrayLike,
    h: float = SMOOTHING_LENGTH,
    pairs: tuple[ArrayLike, ArrayLike] | None = None,
) -> np.ndarray:
    """Kernel-weighted local crowd centre of each penguin, c_i = Σ_j W_ij x_j / Σ_j W_ij (self included), m.

    Computed as x_i + Σ_j W_ij (x_j - x_i) / Σ_j W_ij, so a symmetric
    neighbourhood gives c_i = x_i to round-off. A penguin with nobody within
    2h has c_i = x_i.

    :param positions: (N, 2), m.
    :param h: smoothing length, m; default 10 (article).
    :param pairs: pairs within 2h, searched if ``None``.
    :return: (N, 2) centres, m.
    """
    x = _as_positions("positions", positions)
    h = _positive("h", h, "m")
    n = len(x)
    i, j = _pairs_or_search(x, pairs, 2.0 * h)
    d = x[j] - x[i]
    w = cubic_spline_kernel(np.hypot(d[:, 0], d[:, 1]), h)
    wsum = SIGMA_2D / h**2 + np.bincount(i, weights=w, minlength=n) + np.bincount(j, weights=w, minlength=n)
    offset = np.zeros((n, 2))
    for axis in range(2):
        offset[:, axis] = np.bincount(i, weights=w * d[:, axis], minlength=n) - np.bincount(
            j, weights=w * d[:, axis], minlength=n
        )
    return x + offset / wsum[:, None]


#: distance to the huddle target below which a penguin's direction is the zero vector, m
DIRECTION_TOLERANCE = 1e-9


def unit_toward(offset: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """(unit vectors along ``offset`` ((N, 2), zero where its length is at most ``tolerance``), lengths)."""
    dist = np.hypot(offset[:, 0], offset[:, 1])
    e = np.zeros((len(offset), 2))
    far = dist > tolerance
    e[far] = offset[far] / dist[far, None]
    return e, dist


def huddle_direction(
    positions: ArrayLike,
    mode: str = _scene_default("direction"),
    h: float = SMOOTHING_LENGTH,
    pairs: tuple[ArrayLike, ArrayLike] | None = None,
    tolerance: float = DIRECTION_TOLERANCE,
) -> np.ndarray:
    """Unit vectors ê_i from each penguin toward its huddle target.

    * ``"global"`` (article): toward the centre of mass of all penguins;
    * ``"local"``: toward the kernel-weighted local crowd centre
      c_i = Σ_j W_ij x_j / Σ_j W_ij (self included, kernel of smoothing
      length h), so that several huddles can form. A penguin with nobody
      within 2h has c_i = x_i.

    A penguin within ``tolerance`` of its target gets the zero vector (no NaN).

    :param positions: (N, 2), m.
    :param mode: ``"global"`` or ``"local"``; default ``"global"`` (article).
    :param h: smoothing length of the local mode, m; default 10 (article).
    :param pairs: pairs within 2h for the local mode, searched if ``None``.
    :param tolerance: distance to the target below which ê = 0, m; default 1e-9.
    :return: (N, 2) unit (or zero) vectors.
    """
    x = _as_positions("positions", positions)
    tol = _non_negative("tolerance", tolerance, "m")
    n = len(x)
    if mode == "global":
        offset = x.mean(axis=0)[None, :] - x if n else np.zeros((0, 2))
    elif mode == "local":
        offset = local_crowd_centre(x, h, pairs) - x
    else:
        raise ValueError(f"mode must be 'global' or 'local'; got {mode!r}")
    return unit_toward(offset, tol)[0]
