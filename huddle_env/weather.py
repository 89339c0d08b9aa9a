"""Weather: a piecewise-linear schedule of the far-field wind and the air temperature over a run.

A schedule is a tuple of rows ``(t, speed, direction, air_temperature)``, in s, m/s, degrees and °C:
``direction`` is where the wind blows toward, counter-clockwise from +x (0 = the west wind of the
article's field, 90 = a wind blowing toward +y). Between rows every column is interpolated linearly
(the direction too, so 0 → 180 turns counter-clockwise through 90 and 0 → -180 clockwise); after the
last row the weather holds. The rows' times rise strictly from 0.

A schedule is written as CSV with the header :data:`CSV_HEADER` (:func:`read_csv`, :func:`write_csv`).
The scene's ``weather`` field (huddle_env.scene, its one home, with the ranges of ``weather="random"``)
holds a schedule; :func:`random_schedule` draws one from a random generator.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from huddle_env.validation import read_limited

#: the columns of a schedule and of its CSV file
CSV_HEADER = ("t_s", "speed_m_s", "direction_deg", "air_temperature_c")
#: the largest weather CSV read, bytes (a row is ~40 bytes)
MAX_CSV_BYTES = 1 << 20
#: the most rows a schedule may have
MAX_ROWS = 10_000

Schedule = tuple[tuple[float, float, float, float], ...]


def check_schedule(rows: Any, speed_range: tuple[float, float], temperature_range: tuple[float, float],
                   name: str = "weather") -> Schedule:
    """The rows as a schedule of floats, or a one-line ValueError naming ``name``, the value and what is allowed:
    at least one row of four finite numbers, times rising strictly from 0, speeds in ``speed_range`` (m/s),
    temperatures in ``temperature_range`` (°C)."""
    try:
        arr = np.asarray(rows, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {_short(rows)} is not a schedule; give rows (t_s, speed_m_s, direction_deg, "
                         "air_temperature_c), a CSV path, 'random' or None") from None
    if arr.ndim != 2 or arr.shape[1] != 4 or not 1 <= arr.shape[0] <= MAX_ROWS:
        raise ValueError(f"{name}: {_short(rows)} must be 1 to {MAX_ROWS} rows of 4 numbers "
                         "(t_s, speed_m_s, direction_deg, air_temperature_c)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: every entry must be finite; got {_short(rows)}")
    t, speed, _, temp = arr.T
    if t[0] != 0.0 or np.any(np.diff(t) <= 0.0):
        raise ValueError(f"{name}: the times t_s = {_short(t.tolist())} must start at 0 and rise strictly")
    lo, hi = speed_range
    if speed.min() < lo or speed.max() > hi:
        bad = float(speed[(speed < lo) | (speed > hi)][0])
        raise ValueError(f"{name}: speed_m_s = {bad!r} is outside [{lo:g}, {hi:g}] m/s (the wind bounds)")
    lo, hi = temperature_range
    if temp.min() < lo or temp.max() > hi:
        bad = float(temp[(temp < lo) | (temp > hi)][0])
        raise ValueError(f"{name}: air_temperature_c = {bad!r} is outside [{lo:g}, {hi:g}] °C "
                         "(AIR_TEMPERATURE_RANGE)")
    return tuple(tuple(float(x) for x in row) for row in arr)  # type: ignore[misc]


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def read_csv(path: str | Path) -> list[list[float]]:
    """The rows of a weather CSV (header :data:`CSV_HEADER`, one row a line; blank lines skipped), unchecked
    (:func:`check_schedule` checks them). A one-line ValueError for a missing file, another header or a row
    that is not four numbers."""
    try:
        text = read_limited(path, MAX_CSV_BYTES, "a weather CSV").decode("utf-8", errors="replace")
    except ValueError as err:
        raise ValueError(f"weather: {err}") from None
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    header = tuple(c.strip() for c in lines[0].split(",")) if lines else ()
    if header != CSV_HEADER:
        raise ValueError(f"weather: {path}: the header must be {','.join(CSV_HEADER)}; got {','.join(header)!r}")
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        try:
            row = [float(c) for c in cells]
        except ValueError:
            row = []
        if len(row) != 4:
            raise ValueError(f"weather: {path} line {k}: {line!r} is not four numbers ({','.join(CSV_HEADER)})")
        rows.append(row)
    return rows


def write_csv(schedule: Schedule, path: str | Path) -> Path:
    """Write a schedule as a weather CSV (the format :func:`read_csv` reads); returns the path."""
    path = Path(path)
    lines = [",".join(CSV_HEADER)] + [",".join(repr(float(x)) for x in row) for row in schedule]
    path.write_text("\n".join(lines) + "\n")
    return path


def weather_at(schedule: Schedule, t: float) -> tuple[float, float, float]:
    """(speed m/s, direction degrees, air temperature °C) at time ``t`` s: linear between rows, the first row
    before it and the last after it."""
    k = len(schedule) - 1
    if t >= schedule[k][0]:
        return schedule[k][1], schedule[k][2], schedule[k][3]
    if t <= 0.0:
        return schedule[0][1], schedule[0][2], schedule[0][3]
    lo, hi = 0, k
    while hi - lo > 1:  # the row at or before t
        mid = (lo + hi) // 2
        if schedule[mid][0] <= t:
            lo = mid
        else:
            hi = mid
    a, b = schedule[lo], schedule[hi]
    w = (t - a[0]) / (b[0] - a[0])
    return (a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]), a[3] + w * (b[3] - a[3]))


def turn_end(schedule: Schedule | None) -> float | None:
    """When the schedule's wind direction last stops changing, s (the time of the row that ends its last turn);
    None without a schedule or where the direction never changes."""
    if schedule is None:
        return None
    ends = [b[0] for a, b in zip(schedule, schedule[1:]) if b[2] != a[2]]
    return float(ends[-1]) if ends else None


def wind_vector(speed: float, direction: float) -> tuple[float, float]:
    """The wind (u, v), m/s, of a speed and a direction (degrees counter-clockwise from +x); direction 0
    gives exactly (speed, 0)."""
    if direction == 0.0:
        return float(speed), 0.0
    rad = math.radians(direction)
    return speed * math.cos(rad), speed * math.sin(rad)


def unit_vector(direction: float) -> tuple[float, float]:
    """The unit vector the wind blows toward (direction in degrees counter-clockwise from +x)."""
    return wind_vector(1.0, direction)


def crosses_x(schedule: Schedule) -> bool:
    """Whether the wind ever has a component across x (a direction not a multiple of 180°)."""
    return any(abs(math.sin(math.radians(row[2]))) > 1e-12 for row in schedule) or \
        any(a[2] != b[2] for a, b in zip(schedule, schedule[1:]))  # a turn passes through directions between


def random_schedule(rng: np.random.Generator, duration: float, start: tuple[float, float], ranges: dict[str, Any],
                    turning: bool) -> Schedule:
    """A schedule drawn from ``rng``: the first row the scene's ``start = (speed, air_temperature)`` with
    direction 0, then a row every ``ranges["interval"]`` s to ``duration`` (and one at it), each speed uniform in
    ``ranges["speed"]`` m/s, each air temperature uniform in ``ranges["air_temperature"]`` °C and, with
    ``turning``, each direction the last plus a turn uniform in ``ranges["turn"]`` degrees (else 0)."""
    interval = float(ranges["interval"])
    n = max(1, int(math.ceil(duration / interval - 1e-9)))
    times = [min(k * interval, duration) for k in range(n + 1)]
    rows = [(0.0, float(start[0]), 0.0, float(start[1]))]
    direction = 0.0
    for t in times[1:]:
        speed = float(rng.uniform(*ranges["speed"]))
        temp = float(rng.uniform(*ranges["air_temperature"]))
        turn = float(rng.uniform(*ranges["turn"]))
        direction = direction + turn if turning else 0.0
        rows.append((float(t), speed, direction, temp))
    return tuple(rows)
