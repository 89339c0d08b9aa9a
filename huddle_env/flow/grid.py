"""The staggered (MAC) grid shared by the wind and the air-temperature fields.

Arrays are indexed ``[i, j]`` = (x, y); x runs west -> east, y south -> north.
Cell (i, j) covers ``[i*dx, (i+1)*dx] x [j*dx, (j+1)*dx]`` (origin at the
south-west corner, metres)::

        v[i, j+1]
      +-----^-----+
      |           |
 u[i,j]>   p,T    >u[i+1, j]      p, T, solid fraction: cell centres, (nx, ny)
      |  [i, j]   |               u: west/east faces,   (nx + 1, ny)
      +-----^-----+               v: south/north faces, (nx, ny + 1)
        v[i, j]

The face arrays always have these shapes, periodic sides included (there the
first and last face are the same face and hold the same value).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Grid:
    """A uniform Cartesian grid of ``shape = (nx, ny)`` square cells of side ``spacing`` (m)."""

    shape: tuple[int, int]
    spacing: float

    def __post_init__(self) -> None:
        shape = tuple(self.shape)
        if len(shape) != 2 or not all(isinstance(n, (int, np.integer)) for n in shape):
            raise ValueError(f"shape must be a pair of integers (nx, ny); got {self.shape!r}")
        if min(shape) < 2:
            raise ValueError(f"shape must have at least 2 cells per axis; got {self.shape!r}")
        object.__setattr__(self, "shape", (int(shape[0]), int(shape[1])))
        dx = self.spacing
        if not isinstance(dx, (int, float, np.floating)) or not np.isfinite(dx) or dx <= 0:
            raise ValueError(f"spacing must be a finite positive length in m; got {self.spacing!r}")
        object.__setattr__(self, "spacing", float(dx))

    @property
    def nx(self) -> int:
        return self.shape[0]

    @property
    def ny(self) -> int:
        return self.shape[1]

    @property
    def lengths(self) -> tuple[float, float]:
        """Domain size (Lx, Ly) in m."""
        return self.nx * self.spacing, self.ny * self.spacing

    @property
    def cell_area(self) -> float:
        """Area of one cell, m²."""
        return self.spacing**2

    @cached_property
    def x_centres(self) -> np.ndarray:
        """x of cell centres, (nx,), m."""
        return (np.arange(self.nx) + 0.5) * self.spacing

    @cached_property
    def y_centres(self) -> np.ndarray:
        """y of cell centres, (ny,), m."""
        return (np.arange(self.ny) + 0.5) * self.spacing

    @cached_property
    def x_faces(self) -> np.ndarray:
        """x of west/east faces, (nx + 1,), m."""
        return np.arange(self.nx + 1) * self.spacing

    @cached_property
    def y_faces(self) -> np.ndarray:
        """y of south/north faces, (ny + 1,), m."""
        return np.arange(self.ny + 1) * self.spacing

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Meshgrids (X, Y) of cell centres, each (nx, ny), m."""
        return np.meshgrid(self.x_centres, self.y_centres, indexing="ij")

    def face_values(self, velocity) -> tuple[np.ndarray, np.ndarray]:
        """The face arrays ``(u (nx + 1, ny), v (nx, ny + 1))``, m/s, of a velocity given as a pair of face
        arrays or as a callable ``f(x, y) -> (u, v)`` evaluated at the u-face and v-face positions (m);
        ValueError unless their shapes are the faces' and every value is finite."""
        nx, ny = self.shape
        if callable(velocity):
            xu, yu = np.meshgrid(self.x_faces, self.y_centres, indexing="ij")
            xv, yv = np.meshgrid(self.x_centres, self.y_faces, indexing="ij")
            u = np.broadcast_to(np.asarray(velocity(xu, yu)[0], dtype=float), (nx + 1, ny))
            v = np.broadcast_to(np.asarray(velocity(xv, yv)[1], dtype=float), (nx, ny + 1))
        else:
            u, v = (np.asarray(a, dtype=float) for a in velocity)
            if u.shape != (nx + 1, ny) or v.shape != (nx, ny + 1):
                raise ValueError(f"velocity must be face arrays of shapes {(nx + 1, ny)} and {(nx, ny + 1)}; "
                                 f"got {u.shape} and {v.shape}")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v))):
            raise ValueError("velocity must be finite")
        return u, v

