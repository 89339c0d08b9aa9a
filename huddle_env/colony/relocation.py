"""Relocation: exposed birds leave the packing and walk round the huddle to its leeward side.

The field's mechanism of a huddle's turnover (Waters et al. 2012; Gilbert et
al. 2006): birds on the windward edge, colder than those on the leeward edge,
leave their place, walk round the flank and join the leeward side, so the
huddle creeps downwind and birds of the interior surface at the windward edge
in turn. The article's rule b(T_wc) ê only pushes birds inward, which jams a
packed huddle (docs/calibration.md, "The dynamic huddle").

Per coupling step, with c the centre of mass of all birds, ŵ the direction the
wind blows toward, R = sqrt(N / (π ρ0)) the radius of a disc holding the birds
at the rest density ρ0, and the *huddle's birds* those within R + ``reach`` of c:

* nothing starts while no huddle bird is in the TNZ (there is no warm place to
  seek yet: the huddle forms on the rule alone);
* the *leeward edge's wind chill* T_lee is the mean T_wc of the huddle's birds
  below LCT on the downwind half ((x - c)·ŵ > 0);
* a huddle bird below LCT and colder than T_lee - ``margin`` decides to relocate at a rate
  1/``wait``: in each step of length dt it starts WALKING with probability 1 - exp(-dt/wait)
  (one uniform draw per bird and step from the run's random stream);
* a WALKING bird's drive direction is t̂ + k (-r̂), normalised, where t̂ is the
  tangent of the circle round c pointing round toward the leeward point
  (counter-clockwise on the wind axis) and k = ``inward`` keeps it on the edge;
  it stops (STAYING) when it warms into the TNZ (T_wc >= LCT) or strays beyond
  R + ``reach``, and on reaching the leeward sector (the angle between x - c and
  ŵ at most 45°) it stops or, with ``push``, starts PUSHING;
* a PUSHING bird's drive direction is -r̂, toward c (it seeks a warmer place
  inside, shoving the undriven birds of the TNZ aside) until it is in the TNZ,
  back on the upwind half, or no huddle bird is in the TNZ.

The state is one int8 per bird (:data:`STAYING`, :data:`WALKING`, :data:`PUSHING`),
advanced once per coupling step from the exposure of that step; the drive's
magnitude (the scene's ``relocation_drive``) and the rule for the others are
applied by :meth:`huddle_env.sim.simulation.Simulation.rule_drive`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

STAYING, WALKING, PUSHING = 0, 1, 2
"""Relocation states: following the rule, walking round the edge, pushing into the leeward side."""

LEEWARD_SECTOR_COS = math.cos(math.radians(45.0))
"""cos of the half-width of the leeward sector where a relocating bird stops (this package: 45°,
the leeward sector of the position classes, huddle_env.analysis.SECTOR_HALF_ANGLE)."""


@njit(cache=True)
def _relocation(x, t_wc, relocating, lct, margin, radius, inward, wx, wy, draws, p_start, push, direction):  # pragma: no cover - numba
    n = x.shape[0]
    cx = 0.0
    cy = 0.0
    for k in range(n):
        cx += x[k, 0]
        cy += x[k, 1]
    cx /= n
    cy /= n
    r2max = radius * radius
    lee_sum = 0.0
    lee_n = 0
    warm_n = 0
    for k in range(n):
        rx = x[k, 0] - cx
        ry = x[k, 1] - cy
        if rx * rx + ry * ry <= r2max:
            if t_wc[k] >= lct:
                warm_n += 1
            elif rx * wx + ry * wy > 0.0:
                lee_sum += t_wc[k]
                lee_n += 1
    threshold = -math.inf if lee_n == 0 or warm_n == 0 else lee_sum / lee_n - margin
    n_moving = 0
    for k in range(n):
        rx = x[k, 0] - cx
        ry = x[k, 1] - cy
        r2 = rx * rx + ry * ry
        direction[k, 0] = 0.0
        direction[k, 1] = 0.0
        near = r2 <= r2max
        r = math.sqrt(r2)
        if relocating[k] == WALKING:
            if (not near) or t_wc[k] >= lct:
                relocating[k] = STAYING
            elif rx * wx + ry * wy >= LEEWARD_SECTOR_COS * r:
                relocating[k] = PUSHING if push else STAYING
        elif relocating[k] == PUSHING:
            if t_wc[k] >= lct or rx * wx + ry * wy <= 0.0 or warm_n == 0:
                relocating[k] = STAYING
        elif near and t_wc[k] < threshold and draws[k] < p_start:
            relocating[k] = WALKING
        if relocating[k] != STAYING:
            if r == 0.0:
                continue
            ux = rx / r
            uy = ry / r
            if relocating[k] == PUSHING:
                direction[k, 0] = -ux
                direction[k, 1] = -uy
                n_moving += 1
                continue
            tx = -uy  # counter-clockwise tangent
            ty = ux
            if tx * wx + ty * wy < 0.0:
                tx = -tx
                ty = -ty
            dx = tx - inward * ux
            dy = ty - inward * uy
            norm = math.sqrt(dx * dx + dy * dy)
            direction[k, 0] = dx / norm
            direction[k, 1] = dy / norm
            n_moving += 1
    return n_moving


def relocation_directions(positions: np.ndarray, t_wc: np.ndarray, relocating: np.ndarray, draws: np.ndarray, *,
                          start_probability: float, lower: float, margin: float, radius: float, inward: float,
                          push: bool = False,
                          wind_direction: tuple[float, float] = (1.0, 0.0)) -> np.ndarray:
    """Advance the relocation state in place and return the relocating birds' unit drive directions.

    :param positions: (N, 2) body centres, m.
    :param t_wc: (N,) wind chill, °C.
    :param relocating: (N,) int8 state (STAYING, WALKING, PUSHING), updated in place.
    :param draws: (N,) uniform draws in [0, 1): a bird that may leave does if its draw is below
        ``start_probability``.
    :param start_probability: probability of leaving in this step, in [0, 1].
    :param lower: LCT, °C.
    :param margin: how much colder than the leeward edge a bird must be to leave, °C (>= 0).
    :param radius: distance from the centre of mass within which birds belong to the huddle, m (> 0).
    :param inward: weight of the inward component of the walk round the edge (>= 0).
    :param push: whether a walker that reached the leeward sector pushes in (else it stops).
    :param wind_direction: direction the wind blows toward (unit 2-vector).
    :return: (N, 2) unit directions for the walking and pushing birds, zeros for the others.
    """
    x = np.ascontiguousarray(positions, dtype=np.float64)
    w = np.ascontiguousarray(t_wc, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 2 or w.shape != (x.shape[0],) or relocating.shape != w.shape \
            or relocating.dtype != np.int8 or np.shape(draws) != w.shape:
        raise ValueError(f"positions (N, 2), t_wc (N,), an int8 relocating (N,) and draws (N,) must agree; got "
                         f"{x.shape}, {w.shape}, {relocating.shape} {relocating.dtype}, {np.shape(draws)}")
    out = np.zeros_like(x)
    if len(x):
        _relocation(x, w, relocating, float(lower), float(margin), float(radius), float(inward),
                    float(wind_direction[0]), float(wind_direction[1]),
                    np.ascontiguousarray(draws, dtype=np.float64), float(start_probability), bool(push), out)
    return out
