"""The wind's limits: its stable time step, and the physical speed bound past which a step has gone unstable
(:class:`~huddle_env.errors.NumericalInstabilityError`, naming the field, the face and the time)."""

from __future__ import annotations

import math

import numpy as np

from huddle_env.errors import NumericalInstabilityError

#: A wind faster than this many times its speed scale (:func:`speed_bound`) has left its physical
#: bounds. Measured here: flow round obstacles reaches ~3x the inflow in the gaps of a scattered
#: colony at Δ = 0.5 m and a steady ~11x in the partly solid cells of a 10 000-bird colony on a 1 m
#: grid (tests/stress n10000); the blow-ups this check exists for reached 30-100x (150-500 m/s at
#: U = 5 m/s) and an unstable step grows without limit.
SPEED_BOUND_FACTOR = 20.0


def stable_time_step(advection: str, spacing: float, viscosity: float, umax: float, vmax: float,
                     body_force: tuple[float, float], cfl: float) -> float:
    """Largest stable step, s: ``cfl`` × the monotonicity bound of the advection scheme at the speeds
    ``umax``, ``vmax`` (m/s) (module docstring of :mod:`huddle_env.flow.wind`); a body force f adds
    dt <= √(2Δ/|f|)."""
    h, nu = spacing, viscosity
    if advection == "hybrid":
        d = max(nu, 0.5 * umax * h) + max(nu, 0.5 * vmax * h)
        limit = np.inf if d == 0 else h * h / (2.0 * d)
    else:
        rate = 2.0 * (umax + vmax) / h + 4.0 * nu / (h * h)
        limit = np.inf if rate == 0 else 1.0 / rate
    if body_force != (0.0, 0.0):
        f = np.hypot(*body_force)
        if f > 0:
            limit = min(limit, np.sqrt(2.0 * h / f))
    return cfl * limit


def speed_bound(blockage: tuple[float, float], initial_speed: float, wall_speed: float,
                inflow_speed: dict[str, float], far_field: tuple[float, float] | None,
                body_force: tuple[float, float], viscosity: float, lengths: tuple[float, float]) -> float:
    """``SPEED_BOUND_FACTOR`` × the speed scale of the problem, m/s (inf where the scale is 0).

    The scale is the largest of the inflow speeds per side (``inflow_speed``) and the far field times the
    blockage across the flow (mass conservation sets the mean speed through the obstacles' gaps), the
    moving-wall speed, the field's speed at its last reset, and, with a body force f, both √(|f| L) and the
    Poiseuille speed |f| L²/(8ν) of the longest side L."""
    bx, by = blockage
    scale = max(initial_speed, wall_speed, max(inflow_speed["west"], inflow_speed["east"]) * bx,
                max(inflow_speed["south"], inflow_speed["north"]) * by)
    if far_field is not None:  # the far field forced through the obstacles' gaps
        scale = max(scale, abs(far_field[0]) * bx, abs(far_field[1]) * by)
    f = float(np.hypot(*body_force))
    if f > 0:
        length = max(lengths)
        scale = max(scale, math.sqrt(f * length),
                    f * length * length / (8.0 * viscosity) if viscosity > 0 else math.inf)
    return SPEED_BOUND_FACTOR * scale if scale > 0 else math.inf


def raise_past_bound(u: np.ndarray, v: np.ndarray, bound: float, spacing: float, time: float) -> None:
    """Raise :class:`NumericalInstabilityError` at the first of the face arrays ``u`` (nx + 1, ny), ``v``
    (nx, ny + 1) whose fastest face exceeds ``bound`` (m/s), naming the face's place and the time."""
    for name, arr, stag in (("wind u", u, (0.0, 0.5)), ("wind v", v, (0.5, 0.0))):
        k = np.unravel_index(int(np.argmax(np.abs(arr))), arr.shape)
        if abs(arr[k]) > bound:
            pos = ((k[0] + stag[0]) * spacing, (k[1] + stag[1]) * spacing)
            raise NumericalInstabilityError(
                name, time, index=k, position=pos, value=float(arr[k]),
                hint=f"|{name[-1]}| exceeds the physical bound {bound:.4g} m/s "
                     f"({SPEED_BOUND_FACTOR:g} x the speed scale; see WindSolver.speed_bound); "
                     "the step is past the scheme's stability limit")
