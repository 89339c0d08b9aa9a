"""Argument checks shared by the particle modules (sph, metrics): each error names the parameter."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def positive(name: str, value: float, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number in {unit}; got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite positive number in {unit}; got {value!r}")
    return v


def non_negative(name: str, value: float, unit: str, allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number >= 0 in {unit}; got {value!r}") from None
    if math.isnan(v) or v < 0 or (math.isinf(v) and not allow_inf):
        allowed = "finite or inf" if allow_inf else "finite"
        raise ValueError(f"{name} must be >= 0 ({allowed}) in {unit}; got {value!r}")
    return v


def as_positions(name: str, positions: ArrayLike) -> np.ndarray:
    x = np.asarray(positions, dtype=float)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2) in m; got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite")
    return x
