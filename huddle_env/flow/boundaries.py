"""Boundary specifications, one per side of the rectangular domain.

``boundaries = {"west": Inflow(5.0), "east": Outflow(), "south": Wall(),
"north": Wall(slip=True)}``. The same specs drive the wind (velocity) and the
air temperature (an inflow brings ambient air in; an outflow lets it leave;
walls are insulated; periodic sides wrap).

Sign conventions: ``Inflow`` speeds are positive *into* the domain, whatever
the side. A ``Wall``'s tangential ``velocity`` is along +x on the south and
north sides and along +y on the west and east sides.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import cast

import numpy as np

SIDES = ("west", "east", "south", "north")
OPPOSITE = {"west": "east", "east": "west", "south": "north", "north": "south"}

Profile = float | Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Inflow:
    """Prescribed normal velocity into the domain.

    :param profile: speed in m/s (positive = into the domain), a constant or a
        function of the coordinate along the side (y for west/east, x for
        south/north, m) returning an array of the same shape.
    :param temperature: temperature of the incoming air, °C; ``None`` means the
        ambient temperature of the field that uses this spec.
    """

    profile: Profile = 0.0
    temperature: float | None = None

    def __post_init__(self) -> None:
        if not callable(self.profile):
            p = self.profile
            if not isinstance(p, (int, float, np.floating, np.integer)) or not np.isfinite(p):
                raise ValueError(f"Inflow.profile must be a finite speed in m/s or a callable; got {p!r}")
        if self.temperature is not None and not np.isfinite(self.temperature):
            raise ValueError(f"Inflow.temperature must be finite (°C) or None; got {self.temperature!r}")

    def speed(self, s: np.ndarray) -> np.ndarray:
        """Normal inflow speed (m/s) at positions ``s`` (m) along the side."""
        s = np.asarray(s, dtype=float)
        if callable(self.profile):
            out = np.asarray(self.profile(s), dtype=float)
            if out.shape != s.shape:
                out = np.broadcast_to(out, s.shape).astype(float)
            if not np.all(np.isfinite(out)):
                raise ValueError("Inflow.profile returned non-finite speeds")
            return out
        return np.full(s.shape, float(self.profile))


@dataclass(frozen=True)
class Outflow:
    """Open boundary: zero normal gradient of velocity and temperature, fluid leaves freely."""


@dataclass(frozen=True)
class Wall:
    """Impermeable wall.

    :param slip: ``True`` for free slip (zero shear), ``False`` for no slip.
    :param velocity: tangential wall speed in m/s (a moving lid); only with no slip.
    """

    slip: bool = False
    velocity: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.slip, (bool, np.bool_)):
            raise ValueError(f"Wall.slip must be a bool; got {self.slip!r}")
        if not np.isfinite(self.velocity):
            raise ValueError(f"Wall.velocity must be a finite speed in m/s; got {self.velocity!r}")
        if self.slip and self.velocity != 0.0:
            raise ValueError("Wall.velocity needs a no-slip wall (slip=False)")


@dataclass(frozen=True)
class Periodic:
    """Periodic side; the opposite side must be periodic too."""


Boundary = Inflow | Outflow | Wall | Periodic


def validate_boundaries(boundaries: Mapping[str, Boundary] | None) -> dict[str, Boundary]:
    """Check a boundary mapping and return it as a plain dict with all four sides.

    Missing sides default to a no-slip ``Wall``. Raises ``ValueError`` for an
    unknown side name, a value that is not a boundary spec, or a periodic side
    whose opposite is not periodic.
    """
    if boundaries is not None and not isinstance(boundaries, Mapping):
        raise TypeError(f"boundaries must be a mapping {{side: spec}} or None; got {type(boundaries).__name__}")
    boundaries = dict(boundaries or {})
    for side, spec in boundaries.items():
        if side not in SIDES:
            raise ValueError(f"boundaries: unknown side {side!r}; allowed: {SIDES}")
        if not isinstance(spec, (Inflow, Outflow, Wall, Periodic)):
            raise ValueError(
                f"boundaries[{side!r}] must be Inflow, Outflow, Wall or Periodic; got {spec!r}"
            )
    out = {side: boundaries.get(side, Wall()) for side in SIDES}
    for side in SIDES:
        if isinstance(out[side], Periodic) != isinstance(out[OPPOSITE[side]], Periodic):
            raise ValueError(
                f"boundaries: {side!r} is {type(out[side]).__name__} but {OPPOSITE[side]!r} is "
                f"{type(out[OPPOSITE[side]]).__name__}; periodic sides come in opposite pairs"
            )
    return out


def check_net_inflow(profiles: Mapping[str, np.ndarray], spacing: float, what: str) -> None:
    """Raise ValueError unless the inflow speeds of every side (``{side: speed per boundary face}``, m/s into
    the domain) sum to no net volume flux (to 1e-12 of their total): an incompressible flow with no
    ``Outflow`` side can take in only what it gives out. ``what`` names the call in the message."""
    net = spacing * sum(float(p.sum()) for p in profiles.values())
    scale = spacing * sum(float(np.abs(p).sum()) for p in profiles.values()) + 1e-300
    if abs(net) > 1e-12 * scale:
        raise ValueError(f"{what}: net inflow {net!r} m²/s with no Outflow side; an incompressible "
                         "flow needs the inflow balanced or an Outflow side")


def with_profile(side: str, old: Inflow, profile: Profile | np.ndarray,
                 along: np.ndarray) -> tuple[Inflow, np.ndarray]:
    """``old`` (the ``Inflow`` of ``side``) with a new speed ``profile``, m/s into the domain: a finite number,
    a callable of the coordinate along the side, or an array of one value per boundary face (positions
    ``along``, m); returns the new spec and its speed per face. The inflow temperature is kept."""
    if isinstance(profile, np.ndarray) and profile.ndim > 0:
        speed = np.asarray(profile, dtype=float)
        if speed.shape != along.shape:
            raise ValueError(f"profile for {side!r} must have shape {along.shape} (one speed per face); "
                             f"got {speed.shape}")
        if not np.all(np.isfinite(speed)):
            raise ValueError(f"profile for {side!r} must be finite (m/s)")
        fixed = speed.copy()
        return Inflow(lambda s: fixed, temperature=old.temperature), fixed.copy()
    new = Inflow(cast(Profile, profile), temperature=old.temperature)  # validates a number or a callable
    return new, np.array(new.speed(along), dtype=float)
