"""The Python reference of the compiled body sub-step (huddle_env.colony.bodies), for the tests.

``contact_acceleration`` and ``advance_bodies`` are the body law written with numpy, operation for
operation as :class:`huddle_env.colony.bodies.BodyIntegrator` compiles it: the package ships the compiled
one; these stay here to test it against (tests/test_bodies.py) and to test the law itself
(tests/test_sph.py). The contact dashpot ``damping`` is an option of this reference only (the model
has none).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from huddle_env.colony.sph import (
    CONTACT_DAMPING,
    CONTACT_DISTANCE,
    CONTACT_STIFFNESS,
    DAMPING_TIME,
    HARD_CORE_DISTANCE,
    MAX_SPEED,
    OVERLAP_ITERATIONS,
    OVERLAP_TOLERANCE,
    _as_box,
    _pairs_or_search,
    resolve_overlaps,
)
from huddle_env.validation import as_positions as _as_positions
from huddle_env.validation import non_negative as _non_negative
from huddle_env.validation import positive as _positive


def contact_acceleration(
    positions: ArrayLike,
    velocities: ArrayLike | None = None,
    hard_core_distance: float = HARD_CORE_DISTANCE,
    contact_distance: float = CONTACT_DISTANCE,
    stiffness: float = CONTACT_STIFFNESS,
    damping: float = CONTACT_DAMPING,
    pairs: tuple[ArrayLike, ArrayLike] | None = None,
) -> np.ndarray:
    """Soft body repulsion (a linear spring, capped at the hard core), plus an optional normal dashpot.

    For a pair at centre distance r < contact_distance, along e_ij = (x_i - x_j)/r::

        a_i = +k (d_c - max(r, d_hc)) e_ij - c ((v_i - v_j)·e_ij) e_ij,   a_j = -(same)

    The spring force rises from 0 at d_c to k (d_c - d_hc) at the hard core
    and stays there inside it (the hard core itself is the projection of
    :func:`huddle_env.colony.sph.resolve_overlaps`). Pairwise equal and opposite: Σ a = 0.

    :param positions: (N, 2), m.
    :param velocities: (N, 2), m/s; needed only if ``damping > 0``.
    :param hard_core_distance: d_hc, m; default the scene's ``hard_core_distance``.
    :param contact_distance: d_c > d_hc, m; default the scene's ``contact_distance``.
    :param stiffness: k, s⁻²; default :data:`CONTACT_STIFFNESS`.
    :param damping: c, s⁻¹; default 0 (this package).
    :param pairs: pairs within ``contact_distance``, searched if ``None``.
    :return: (N, 2) accelerations, m/s².
    """
    x = _as_positions("positions", positions)
    d_hc = _positive("hard_core_distance", hard_core_distance, "m")
    d_c = _positive("contact_distance", contact_distance, "m")
    if d_c <= d_hc:
        raise ValueError(f"contact_distance must be > hard_core_distance = {d_hc!r} m; got {contact_distance!r}")
    k = _non_negative("stiffness", stiffness, "s⁻²")
    c = _non_negative("damping", damping, "s⁻¹")
    n = len(x)
    i, j = _pairs_or_search(x, pairs, d_c)
    d = x[i] - x[j]
    r = np.hypot(d[:, 0], d[:, 1])
    inside = (r < d_c) & (r > 0.0)
    i, j, d, r = i[inside], j[inside], d[inside], r[inside]
    e = d / r[:, None]
    mag = k * (d_c - np.maximum(r, d_hc))
    f = mag[:, None] * e
    if c > 0:
        if velocities is None:
            raise ValueError("velocities are required when damping > 0")
        v = np.asarray(velocities, dtype=float)
        if v.shape != x.shape:
            raise ValueError(f"velocities must have shape {x.shape}; got {v.shape}")
        vn = np.einsum("ij,ij->i", v[i] - v[j], e)
        f = f - (c * vn)[:, None] * e
    acc = np.zeros((n, 2))
    for axis in range(2):
        acc[:, axis] = np.bincount(i, weights=f[:, axis], minlength=n) - np.bincount(j, weights=f[:, axis], minlength=n)
    return acc


def _cap_speed(v: np.ndarray, max_speed: float) -> None:
    speed = np.hypot(v[:, 0], v[:, 1])
    fast = speed > max_speed
    if np.any(fast):
        v[fast] *= (max_speed / speed[fast])[:, None]


def advance_bodies(
    positions: ArrayLike,
    velocities: ArrayLike,
    acceleration: ArrayLike,
    dt: float,
    max_speed: float = MAX_SPEED,
    damping_time: float = DAMPING_TIME,
    min_distance: float | None = HARD_CORE_DISTANCE,
    overlap_iterations: int = OVERLAP_ITERATIONS,
    overlap_tolerance: float = OVERLAP_TOLERANCE,
    out: tuple[np.ndarray, np.ndarray] | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    candidates: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One semi-implicit (symplectic) Euler step of the penguins' bodies.

    Law of motion ``dv/dt = a - v/τ``, ``dx/dt = v``, |v| <= max_speed::

        v* = (v + dt a) / (1 + dt/τ)      velocity relaxation, implicit: stable for any dt
        v* <- v* · min(1, max_speed/|v*|)  walking-speed cap
        x* = x + dt v*                     positions with the new velocity (symplectic)
        x' = resolve_overlaps(x*)          hard core
        v' = (x' - x)/dt, capped again     velocity consistent with the corrected move

    The relaxation makes penguins stop within a few τ when nothing drives
    them (they do not glide), and gives a terminal speed a·τ under a steady
    drive. Taking v' from the corrected positions removes the velocity a
    penguin pressed against its neighbours cannot realise, so it does not
    keep pushing at full speed. The second cap keeps |v'| <= max_speed even
    where the projection moved a bird farther than max_speed·dt (e.g. from
    an overlapping start); positions then differ from x + dt v'.

    :param positions: (N, 2), m.
    :param velocities: (N, 2), m/s.
    :param acceleration: (N, 2) total acceleration a (drive + SPH + contact), m/s².
    :param dt: time step, s (> 0); see :func:`huddle_env.colony.sph.stable_body_time_step`.
    :param max_speed: speed cap, m/s; default the scene's ``max_speed``.
    :param damping_time: τ, s (> 0, ``inf`` = no relaxation); default the scene's ``damping_time``.
    :param min_distance: hard-core distance for the projection, m; default
        the scene's ``hard_core_distance``; ``None`` skips the projection.
    :param overlap_iterations: most projection sweeps; default 200.
    :param overlap_tolerance: projection tolerance, m; default 1e-4.
    :param out: optional ``(positions_out, velocities_out)`` arrays written in place.
    :param bounds: optional (x_lo, x_hi, y_lo, y_hi) walls for the centres, m,
        enforced together with the hard core (see :func:`huddle_env.colony.sph.resolve_overlaps`).
    :param candidates: optional reusable neighbour list for the projection (see :func:`huddle_env.colony.sph.resolve_overlaps`).
    :return: ``(new_positions, new_velocities)``.
    """
    x = _as_positions("positions", positions)
    v = np.asarray(velocities, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    if v.shape != x.shape:
        raise ValueError(f"velocities must have shape {x.shape}; got {v.shape}")
    if a.shape != x.shape:
        raise ValueError(f"acceleration must have shape {x.shape}; got {a.shape}")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
        raise ValueError("velocities and acceleration must be finite")
    dt = _positive("dt", dt, "s")
    vmax = _positive("max_speed", max_speed, "m/s")
    tau = _non_negative("damping_time", damping_time, "s", allow_inf=True)
    if tau == 0:
        raise ValueError(f"damping_time must be > 0 s (inf for none); got {damping_time!r}")
    v_new = (v + dt * a) / (1.0 + dt / tau)
    _cap_speed(v_new, vmax)
    x_new = x + dt * v_new
    if min_distance is None and bounds is not None:
        box = _as_box(bounds)
        np.clip(x_new[:, 0], box[0], box[1], out=x_new[:, 0])
        np.clip(x_new[:, 1], box[2], box[3], out=x_new[:, 1])
        v_new = (x_new - x) / dt
    if min_distance is not None:
        x_new = resolve_overlaps(x_new, min_distance, overlap_iterations, overlap_tolerance, bounds=bounds,
                                 candidates=candidates)
        v_new = (x_new - x) / dt
        _cap_speed(v_new, vmax)
    if out is not None:
        xo, vo = out
        xo[...] = x_new
        vo[...] = v_new
        return xo, vo
    return x_new, v_new
