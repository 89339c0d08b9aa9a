"""Argument checks shared by the particle modules (sph, metrics): each error names the parameter."""

from __future__ import annotations

import math
import os
import stat
from typing import Any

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


def read_limited(path, max_bytes: int, limit: str = "") -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes``: ValueError for anything else (a FIFO, a
    device such as /dev/zero behind a symlink, a directory, a larger file), without blocking or reading past
    the limit. ``limit``: what sets ``max_bytes``, for the message."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as err:
        raise ValueError(f"{path}: cannot be opened ({err.strerror})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"{path}: not a regular file")
        if st.st_size > max_bytes:
            allowed = f"{limit} holds at most {max_bytes}" if limit else f"at most {max_bytes} are read"
            raise ValueError(f"{path}: {st.st_size} bytes; {allowed}")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(max_bytes + 1)
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise ValueError(f"{path}: more than {max_bytes} bytes; at most {max_bytes} are read")
    return data


def no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``json.loads(object_pairs_hook=...)``: an object that repeats a key is refused (ValueError), in linear time."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"the key {key!r} appears twice")
        out[key] = value
    return out
