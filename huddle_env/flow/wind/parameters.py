"""The wind solver's numerical parameters: their defaults (with where each comes from) and the checks of
the values a :class:`~huddle_env.flow.wind.WindSolver` is built with."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from huddle_env.scene import default as _scene_default

#: Brinkman relaxation time η, s. Implicit, so any η is stable. With the
#: incremental projection the flow left inside a solid is the Darcy leak
#: η ∇p/(ρ χ): measured in a dense huddle of 50 touching discs at Δ = 0.25 m,
#: 5 m/s (mean / max speed inside, m/s): η = 1e-3: 1.1e-2 / 7.2e-2;
#: 1e-4: 1.0e-3 / 7.8e-3; 1e-5: 1.1e-4 / 7.9e-4; 1e-6: 4.4e-5 / 1.5e-4, with the
#: drag unchanged (114.2 N/m) from 1e-4 down. 1e-5 s: a leak of ~1e-4 m/s
#: at one pressure solve per step; below it the
#: leak stops falling ∝ η (the transient dominates).
DEFAULT_PENALTY_TIME = 1e-5


#: Safety factor on the monotonicity bound (<= 1 is stable for the linearised
#: scheme): the scene's ``wind_cfl`` (benchmarks/results/wind_step.md).
DEFAULT_CFL = _scene_default("wind_cfl")


#: Penalise/project passes per step: the scene's ``projection_iterations``. 1 (one pressure solve
#: per step) is enough with the incremental projection (leak table in
#: benchmarks/results/wind_convergence.md); more passes cut the transient
#: leak after the obstacles move, at one pressure solve each.
DEFAULT_PROJECTION_ITERATIONS = _scene_default("projection_iterations")


#: Momentum advection schemes: "limited" (TVD-limited MUSCL face values + Heun / SSP-RK2) and
#: "hybrid" (central blended with donor cell at cell Péclet number > 2, forward Euler).
ADVECTION_SCHEMES = ("limited", "hybrid")


#: Default advection scheme: the scene's ``wind_advection`` (benchmarks/results/wind_advection.md).
DEFAULT_ADVECTION = _scene_default("wind_advection")


#: Face-value limiters of the limited scheme.
LIMITERS = ("koren", "mc")


#: Default limiter (benchmarks/results/wind_advection.md).
DEFAULT_LIMITER = "koren"


_LIMITER_COEFFICIENTS = {"koren": (1.0 / 6.0, 1.0 / 3.0), "mc": (0.25, 0.25)}


def _number(name, value, allowed, ok):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {allowed}; got {value!r}") from None
    if not np.isfinite(x) or not ok(x):
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    return x


def checked(spacing: Any, viscosity: Any, density: Any, penalty_time: Any, cfl: Any, projection_iterations: Any,
            incremental_pressure: Any, advection: Any, limiter: Any, body_force: Sequence[float]) -> dict[str, Any]:
    """The solver's scalar parameters, checked (ValueError naming the parameter, the value and what is
    allowed) and normalised: ``{name: value}``."""
    if isinstance(spacing, bool):
        raise ValueError(f"spacing must be a finite positive length in m; got {spacing!r}")
    out: dict[str, Any] = {
        "spacing": _number("spacing", spacing, "a finite positive length in m", lambda x: x > 0),
        "viscosity": _number("viscosity", viscosity, "a finite kinematic viscosity >= 0 in m²/s", lambda x: x >= 0),
        "density": _number("density", density, "a finite density > 0 in kg/m³", lambda x: x > 0),
        "penalty_time": _number("penalty_time", penalty_time, "a finite relaxation time > 0 in s", lambda x: x > 0),
        "cfl": _number("cfl", cfl, "a safety factor in (0, 1]", lambda x: 0 < x <= 1)}
    if (isinstance(projection_iterations, bool) or not isinstance(projection_iterations, (int, np.integer))
            or projection_iterations < 1):
        raise ValueError(f"projection_iterations must be an integer >= 1; got {projection_iterations!r}")
    out["projection_iterations"] = int(projection_iterations)
    if not isinstance(incremental_pressure, (bool, np.bool_)):
        raise ValueError(f"incremental_pressure must be a bool; got {incremental_pressure!r}")
    out["incremental_pressure"] = bool(incremental_pressure)
    if not isinstance(advection, str) or advection not in ADVECTION_SCHEMES:
        raise ValueError(f"advection must be one of {ADVECTION_SCHEMES}; got {advection!r}")
    if not isinstance(limiter, str) or limiter not in LIMITERS:
        raise ValueError(f"limiter must be one of {LIMITERS}; got {limiter!r}")
    out["advection"], out["limiter"] = advection, limiter
    try:
        bf = np.asarray(body_force, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"body_force must be a finite pair (fx, fy) in m/s²; got {body_force!r}") from None
    if bf.shape != (2,) or not np.all(np.isfinite(bf)):
        raise ValueError(f"body_force must be a finite pair (fx, fy) in m/s²; got {body_force!r}")
    out["body_force"] = (float(bf[0]), float(bf[1]))
    return out
