"""The fringe region of a doubly periodic domain (open ice).

A band across the wind, ``start <= x <= start + length``, in which a volume force
λ(x) (U∞ − u) returns the wind to the far field and the same rate λ(x) relaxes the air
temperature to the ambient (Bertolotti, Herbert & Spalart 1992, J. Fluid Mech. 242;
Nordström, Nordin & Henningson 1999, SIAM J. Sci. Comput. 20; SIMSON's fring.f):

    λ(x) = λ_max [S((x − x_start)/Δ_rise) − S((x − x_end)/Δ_fall + 1)],
    S(a) = 0 (a <= 0), 1 / (1 + exp(1/(a − 1) + 1/a)) (0 < a < 1), 1 (a >= 1),

with x_end = start + length. S is smooth (every derivative continuous), so λ rises over
Δ_rise from the band's upstream edge, holds λ_max and falls over Δ_fall to its downstream
edge; Δ_rise = 3 Δ_fall puts the strong part near the downstream end (the wake is removed
gradually, then the far field is imposed). Both solvers treat λ implicitly:
u ← u* + c (U∞ − u*), c = λΔt / (1 + λΔt), so the band sets no step limit, and a field that
is already the far field is left unchanged to round-off (U∞ − u* = 0 exactly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

#: Δ_rise and Δ_fall as fractions of the band's length (rise = 3 × fall; the rest is the plateau)
RISE_FRACTION = 0.6
FALL_FRACTION = 0.2


def smooth_step(a: np.ndarray) -> np.ndarray:
    """S(a): 0 for a <= 0, 1 for a >= 1, 1/(1 + exp(1/(a − 1) + 1/a)) between (C∞)."""
    a = np.asarray(a, dtype=float)
    out = np.where(a >= 1.0, 1.0, 0.0)
    inside = (a > 0.0) & (a < 1.0)
    ai = a[inside]
    with np.errstate(over="ignore"):
        out[inside] = 1.0 / (1.0 + np.exp(1.0 / (ai - 1.0) + 1.0 / ai))
    return out


@dataclass(frozen=True)
class Fringe:
    """A fringe band across the wind on a periodic x axis.

    :param start: upstream edge x_start, m.
    :param length: band length x_end − x_start, m (> 0).
    :param strength: λ_max, 1/s (> 0).
    :param velocity: the far-field wind (U∞, V∞) the band returns the flow to, m/s.
    """

    start: float
    length: float
    strength: float
    velocity: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name, value, ok, allowed in (("start", self.start, math.isfinite, "a finite position in m"),
                                         ("length", self.length, lambda x: math.isfinite(x) and x > 0,
                                          "a finite length > 0 in m"),
                                         ("strength", self.strength, lambda x: math.isfinite(x) and x > 0,
                                          "a finite rate > 0 in 1/s")):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not ok(value):
                raise ValueError(f"Fringe.{name} must be {allowed}; got {value!r}")
        vel = np.asarray(self.velocity, dtype=float)
        if vel.shape != (2,) or not np.all(np.isfinite(vel)):
            raise ValueError(f"Fringe.velocity must be a finite pair (U, V) in m/s; got {self.velocity!r}")
        object.__setattr__(self, "velocity", (float(vel[0]), float(vel[1])))

    @property
    def end(self) -> float:
        return self.start + self.length

    def rate(self, x: np.ndarray) -> np.ndarray:
        """λ(x), 1/s, at positions x (m; 0 outside the band)."""
        x = np.asarray(x, dtype=float)
        rise = RISE_FRACTION * self.length
        fall = FALL_FRACTION * self.length
        lam = smooth_step((x - self.start) / rise) - smooth_step((x - self.end) / fall + 1.0)
        return self.strength * np.clip(lam, 0.0, 1.0)

    def with_velocity(self, velocity: tuple[float, float]) -> Fringe:
        return Fringe(self.start, self.length, self.strength, velocity)


@njit(cache=True)
def relax_faces(up, vp, rate_u, rate_v, dt, target_u, target_v):  # pragma: no cover - numba
    """Implicit fringe step on the padded faces (every face of a column, ghosts included):
    q ← q + c (q∞ − q), c = λΔt/(1 + λΔt), λ per column (u faces: ``rate_u`` (nx + 1),
    v faces: ``rate_v`` (nx))."""
    for i in range(rate_u.shape[0]):
        lam = rate_u[i]
        if lam > 0.0:
            c = lam * dt / (1.0 + lam * dt)
            row = up[i + 1]
            for J in range(row.shape[0]):
                row[J] += c * (target_u - row[J])
    for i in range(rate_v.shape[0]):
        lam = rate_v[i]
        if lam > 0.0:
            c = lam * dt / (1.0 + lam * dt)
            row = vp[i + 1]
            for J in range(row.shape[0]):
                row[J] += c * (target_v - row[J])
