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

A second band across y (``cross_start <= y <= cross_start + cross_length``, the same ramp and λ_max)
makes the domain a frame round the physical field, for a wind with a component across x
(a turning wind on open ice): its wake crosses the y seam as the west wind's crosses the x seam.
Where the two bands cross their rates add: λ(x, y) = λ_x(x) + λ_y(y).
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
    cross_start: float = 0.0
    cross_length: float = 0.0

    def __post_init__(self) -> None:
        for name, value, ok, allowed in (("start", self.start, math.isfinite, "a finite position in m"),
                                         ("length", self.length, lambda x: math.isfinite(x) and x > 0,
                                          "a finite length > 0 in m"),
                                         ("strength", self.strength, lambda x: math.isfinite(x) and x > 0,
                                          "a finite rate > 0 in 1/s")):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not ok(value):
                raise ValueError(f"Fringe.{name} must be {allowed}; got {value!r}")
        for name, value, allowed in (("cross_start", self.cross_start, "a finite position in m"),
                                     ("cross_length", self.cross_length, "a finite length >= 0 in m (0: no band)")):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value) or (name == "cross_length" and value < 0):
                raise ValueError(f"Fringe.{name} must be {allowed}; got {value!r}")
        vel = np.asarray(self.velocity, dtype=float)
        if vel.shape != (2,) or not np.all(np.isfinite(vel)):
            raise ValueError(f"Fringe.velocity must be a finite pair (U, V) in m/s; got {self.velocity!r}")
        object.__setattr__(self, "velocity", (float(vel[0]), float(vel[1])))

    @property
    def end(self) -> float:
        return self.start + self.length

    def rate(self, x: np.ndarray) -> np.ndarray:
        """λ_x(x), 1/s, at positions x (m; 0 outside the band)."""
        return self._ramp(x, self.start, self.length)

    def rate_y(self, y: np.ndarray) -> np.ndarray:
        """λ_y(y), 1/s, of the band across y at positions y (m; 0 outside it, and everywhere without it)."""
        y = np.asarray(y, dtype=float)
        if self.cross_length == 0.0:
            return np.zeros_like(y)
        return self._ramp(y, self.cross_start, self.cross_length)

    def _ramp(self, x: np.ndarray, start: float, length: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        rise = RISE_FRACTION * length
        fall = FALL_FRACTION * length
        lam = smooth_step((x - start) / rise) - smooth_step((x - start - length) / fall + 1.0)
        return self.strength * np.clip(lam, 0.0, 1.0)

    @property
    def crossed(self) -> bool:
        """Whether there is a band across y too."""
        return self.cross_length > 0.0

    def with_velocity(self, velocity: tuple[float, float]) -> Fringe:
        return Fringe(self.start, self.length, self.strength, velocity, self.cross_start, self.cross_length)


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


@njit(cache=True)
def relax_rows(up, vp, rate_u, rate_v, dt, target_u, target_v):  # pragma: no cover - numba
    """The band across y (:func:`relax_faces` along rows): every face of a row, ghosts included, relaxed with
    λ per row (u faces: ``rate_u`` (ny), at the cell centres' y; v faces: ``rate_v`` (ny + 1)); empty rates
    (no band across y) leave the faces alone."""
    for j in range(rate_u.shape[0]):
        lam = rate_u[j]
        if lam > 0.0:
            c = lam * dt / (1.0 + lam * dt)
            for i in range(up.shape[0]):
                up[i, j + 1] += c * (target_u - up[i, j + 1])
    for j in range(rate_v.shape[0]):
        lam = rate_v[j]
        if lam > 0.0:
            c = lam * dt / (1.0 + lam * dt)
            for i in range(vp.shape[0]):
                vp[i, j + 1] += c * (target_v - vp[i, j + 1])
