"""Measures of recorded trajectories: formation time, class history, turnover, residence times, TNZ time by period, perimeter flow, huddle drift and how soon it follows the wind, the along-wind speed field and its wave speed, huddle counts (docs/model.md, "The huddle's dynamics")."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from huddle_env.analysis.snapshot import (
    HUDDLE_CONTACT_DISTANCE,
    INTERIOR,
    MIN_HUDDLE_MEMBERS,
    PERIMETER_NEIGHBOUR_RADIUS,
    SIDE,
    classify_positions,
    find_huddles,
    unit_vector,
)
from huddle_env.colony.thermal import LOWER_CRITICAL_TEMPERATURE, UPPER_CRITICAL_TEMPERATURE, in_thermoneutral_zone
from huddle_env.validation import non_negative as _non_negative
from huddle_env.validation import positive as _positive

# --------------------------------------------------------------------------- dynamics
# Measures of a recorded run: frames at times t_k (s) of the positions (T, N, 2) m and the wind
# chill (T, N) °C. Position classes over time are the codes of :func:`classify_positions` for the
# members of the largest huddle of each frame and OUTSIDE for every other bird.

OUTSIDE = -1
"""Class code of a bird outside the largest huddle of a frame."""


MIN_TNZ_TIME = 600.0
"""Time in the TNZ that counts as "warm" within a period, s (this package: 10 min)."""


TURNOVER_MIN_DWELL = 60.0
"""Shortest stay that counts as a change of place in :func:`turnover`, s (this package: shorter
stays are the classification flickering at the edge of a packing, merged into the stay before)."""


FORMED_FRACTION = 0.9
"""Share of the birds in the largest huddle at which the huddle counts as formed (this package)."""


def formation_time(times: ArrayLike, fraction_in_largest: ArrayLike, formed_fraction: float = FORMED_FRACTION) -> float:
    """The first of ``times`` (s) at which ``fraction_in_largest`` (the share of the birds in the largest
    huddle, as :func:`~huddle_env.analysis.snapshot.huddle_summary` gives it) reaches ``formed_fraction``;
    NaN if it never does. A NaN fraction (no huddle) never counts."""
    t = np.asarray(times, dtype=float).reshape(-1)
    f = np.asarray(fraction_in_largest, dtype=float).reshape(-1)
    if t.shape != f.shape:
        raise ValueError(f"times and fraction_in_largest must have one value each per frame; got {t.size} and {f.size}")
    hit = np.flatnonzero(f >= formed_fraction)
    return float(t[hit[0]]) if hit.size else math.nan


def _as_times(times: ArrayLike, n_frames: int | None = None) -> np.ndarray:
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError(f"times must be >= 2 finite, strictly increasing values in s; got {np.shape(times)}")
    if n_frames is not None and t.size != n_frames:
        raise ValueError(f"times must have one value per frame ({n_frames}); got {t.size}")
    return t


def _as_trajectory(positions: ArrayLike) -> np.ndarray:
    x = np.asarray(positions, dtype=float)
    if x.ndim != 3 or x.shape[2] != 2 or x.shape[0] < 2:
        raise ValueError(f"positions must have shape (T >= 2, N, 2) in m; got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("positions must be finite")
    return x


def _as_classes(classes: ArrayLike, shape: tuple[int, ...] | None = None) -> np.ndarray:
    c = np.asarray(classes)
    if c.ndim != 2 or c.dtype.kind not in "iu":
        raise ValueError(f"classes must be a (T, N) integer array of class codes; got shape {c.shape}, dtype {c.dtype}")
    if c.size and (c.min() < OUTSIDE or c.max() > SIDE):
        raise ValueError(f"classes must hold codes in [{OUTSIDE}, {SIDE}]; got [{c.min()}, {c.max()}]")
    if shape is not None and c.shape != shape:
        raise ValueError(f"classes must have shape {shape}; got {c.shape}")
    return c.astype(np.int8)


def _as_centroids(centroids: ArrayLike, n_frames: int) -> np.ndarray:
    cen = np.asarray(centroids, dtype=float)
    if cen.shape != (n_frames, 2):
        raise ValueError(f"centroids must have shape ({n_frames}, 2) in m; got {cen.shape}")
    return cen


def wind_directions(wind_direction: ArrayLike, n_frames: int) -> np.ndarray:
    """(T, 2) unit vectors the wind blows toward, one per frame: a 2-vector (the same every frame) or one per
    frame, (T, 2) (a recording's ``wind_direction_deg`` column through :func:`directions_from_degrees`)."""
    w = np.asarray(wind_direction, dtype=float)
    if w.ndim == 2:
        if w.shape != (n_frames, 2):
            raise ValueError(f"wind_direction must be a 2-vector or one per frame, ({n_frames}, 2); got {w.shape}")
        norm = np.hypot(w[:, 0], w[:, 1])
        if not np.all(np.isfinite(w)) or np.any(norm == 0):
            raise ValueError("wind_direction must hold finite non-zero 2-vectors")
        return w / norm[:, None]
    return np.broadcast_to(unit_vector("wind_direction", wind_direction), (n_frames, 2))


def directions_from_degrees(degrees: ArrayLike) -> np.ndarray:
    """(T, 2) unit vectors of directions in degrees counter-clockwise from +x (where the wind blows toward)."""
    rad = np.radians(np.asarray(degrees, dtype=float))
    return np.column_stack([np.cos(rad), np.sin(rad)])


def class_history(
    positions: ArrayLike,
    wind_direction: ArrayLike = (1.0, 0.0),
    contact_distance: float = HUDDLE_CONTACT_DISTANCE,
    min_members: int = MIN_HUDDLE_MEMBERS,
    neighbour_radius: float = PERIMETER_NEIGHBOUR_RADIUS,
) -> tuple[np.ndarray, np.ndarray]:
    """Position class of every bird in every frame, and the largest huddle's centroid.

    :param positions: (T, N, 2), m.
    :param wind_direction: direction the wind blows toward: a 2-vector, or one per frame (T, 2); default (1, 0).
    :param contact_distance: huddle linking distance, m; default 1.0.
    :param min_members: smallest huddle; default 3.
    :param neighbour_radius: the perimeter rule's neighbourhood, m; default 1.0 (a scene's: its contact distance).
    :return: ``(classes, centroids)``: (T, N) int8 codes (0 interior, 1 windward, 2 leeward,
        3 side, :data:`OUTSIDE` = -1 not in the largest huddle) and (T, 2) centroids of the
        largest huddle, m (NaN in a frame without a huddle).
    """
    x = np.asarray(positions, dtype=float)
    if x.ndim != 3 or x.shape[2] != 2:
        raise ValueError(f"positions must have shape (T, N, 2) in m; got shape {x.shape}")
    w = wind_directions(wind_direction, x.shape[0])
    classes = np.full(x.shape[:2], OUTSIDE, dtype=np.int8)
    centroids = np.full((x.shape[0], 2), np.nan)
    for k in range(x.shape[0]):
        huddles = find_huddles(x[k], contact_distance, min_members)
        if huddles:
            m = huddles[0]["members"]
            classes[k, m] = classify_positions(x[k], m, w[k], neighbour_radius=neighbour_radius)[0]
            centroids[k] = huddles[0]["centroid_m"]
    return classes, centroids


def _window(t: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    lo = t[0] if start is None else float(start)
    hi = t[-1] if end is None else float(end)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        raise ValueError(f"the window [start, end] must be finite with end > start; got [{start!r}, {end!r}] s")
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    if sel.sum() < 2:
        raise ValueError(f"the window [{lo}, {hi}] s holds fewer than 2 frames")
    return sel


def _debounce(seq: np.ndarray, t: np.ndarray, min_dwell: float) -> np.ndarray:
    """A state sequence with the runs shorter than ``min_dwell`` merged into the run before (the
    first run is kept whatever its length)."""
    out = seq.copy()
    if min_dwell <= 0:
        return out
    starts = np.flatnonzero(np.r_[True, seq[1:] != seq[:-1]])
    ends = np.r_[starts[1:], len(seq)]
    for a, b in zip(starts[1:], ends[1:]):
        dwell = (t[b] if b < len(t) else t[-1]) - t[a]
        if dwell < min_dwell and b < len(seq):  # a flicker, not a stay (the last run is kept)
            out[a:b] = out[a - 1]
    return out


def turnover(
    classes: ArrayLike,
    times: ArrayLike,
    start: float | None = None,
    end: float | None = None,
    min_dwell: float = TURNOVER_MIN_DWELL,
) -> dict[str, float]:
    """How the huddle turns over between ``start`` and ``end`` (default: the whole record).

    A bird is *perimeter* in a frame if its class is windward, leeward or side, *interior* if it
    is interior (birds outside the largest huddle are neither). Per bird, the perimeter/interior
    sequence (frames outside left out) is debounced: stays shorter than ``min_dwell`` are merged
    into the stay before.

    * ``transitions_per_bird_hour``: perimeter ↔ interior changes of the debounced sequences,
      summed over the birds, per bird and hour of the window;
    * ``perimeter_renewed``: share of the birds on the perimeter at ``end`` that were not on it
      at ``start`` (debounced states at the window's first and last frames);
    * ``perimeter_renewed_per_hour``: the same, divided by the window's length in hours;
    * ``n_perimeter_start``, ``n_perimeter_end``: perimeter birds at the two ends.

    :param classes: (T, N) codes of :func:`class_history`.
    :param times: (T,) frame times, s, increasing.
    :param start: window start, s; default the first frame.
    :param end: window end, s; default the last frame.
    :param min_dwell: s, >= 0; default 60 (this package).
    """
    c = _as_classes(classes)
    t = _as_times(times, c.shape[0])
    dwell = _non_negative("min_dwell", min_dwell, "s")
    sel = _window(t, start, end)
    c, t = c[sel], t[sel]
    hours = float(t[-1] - t[0]) / 3600.0
    n_trans = 0
    first = np.zeros(c.shape[1], dtype=bool)
    last = np.zeros(c.shape[1], dtype=bool)
    for i in range(c.shape[1]):
        inside = c[:, i] != OUTSIDE
        if inside.sum() == 0:
            continue
        seq = _debounce((c[inside, i] != INTERIOR).astype(np.int8), t[inside], dwell)
        n_trans += int(np.count_nonzero(seq[1:] != seq[:-1]))
        first[i] = inside[0] and bool(seq[0])
        last[i] = inside[-1] and bool(seq[-1])
    n_end = int(last.sum())
    renewed = float(np.count_nonzero(last & ~first)) / n_end if n_end else float("nan")
    return {"transitions_per_bird_hour": n_trans / (c.shape[1] * hours) if c.shape[1] else float("nan"),
            "perimeter_renewed": renewed, "perimeter_renewed_per_hour": float(renewed / hours),
            "n_perimeter_start": float(first.sum()), "n_perimeter_end": float(n_end)}


def residence_times(
    classes: ArrayLike,
    times: ArrayLike,
    codes: ArrayLike,
    start: float | None = None,
    end: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Lengths of the uninterrupted stays of each bird in a set of classes (e.g. interior).

    A stay is a maximal run of consecutive frames whose class is in ``codes``; it lasts from its
    first frame to the frame after its last (the last frame of the window ends a run there).
    Stays that touch the window's first or last frame are *censored* (their true length is
    longer): use them for a survival estimate, not a mean.

    :param classes: (T, N) codes of :func:`class_history`.
    :param times: (T,) frame times, s.
    :param codes: class codes that count (e.g. ``[INTERIOR]`` or ``[WINDWARD]``).
    :param start: window start, s; default the first frame.
    :param end: window end, s; default the last frame.
    :return: ``(durations, censored)``: float s and bool, one per stay, bird by bird.
    """
    c = _as_classes(classes)
    t = _as_times(times, c.shape[0])
    want = np.asarray(codes).reshape(-1)
    if want.size == 0 or want.dtype.kind not in "iu" or np.any((want < OUTSIDE) | (want > SIDE)):
        raise ValueError(f"codes must be class codes in [{OUTSIDE}, {SIDE}]; got {codes!r}")
    sel = _window(t, start, end)
    c, t = c[sel], t[sel]
    durations, censored = [], []
    member = np.isin(c, want)
    for i in range(c.shape[1]):
        s = member[:, i].astype(np.int8)
        edges = np.diff(np.r_[0, s, 0])
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            durations.append(t[min(b, len(t) - 1)] - t[a])
            censored.append(a == 0 or b == len(t))
    return np.asarray(durations, dtype=float), np.asarray(censored, dtype=bool)


def tnz_time_by_period(
    t_wc: ArrayLike,
    times: ArrayLike,
    period: float = 3600.0,
    min_time: float = MIN_TNZ_TIME,
    lower: float = LOWER_CRITICAL_TEMPERATURE,
    upper: float = UPPER_CRITICAL_TEMPERATURE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Share of birds with at least ``min_time`` in the TNZ in each period of the record.

    Each frame k stands for the interval [t_k, t_{k+1}) (the last frame for none); periods are
    [t_0 + j·period, t_0 + (j+1)·period), the last one possibly shorter.

    :param t_wc: (T, N) wind chill, °C.
    :param times: (T,) frame times, s.
    :param period: s; default 3600.
    :param min_time: s; default 600 (this package: 10 min).
    :param lower: LCT, °C; default -10 (article).
    :param upper: UCT, °C; default 20 (article).
    :return: ``(period_starts, shares, tnz_seconds)``: (P,) s, (P,) shares in [0, 1] and
        (P, N) seconds each bird spent in the TNZ in each period.
    """
    w = np.asarray(t_wc, dtype=float)
    if w.ndim != 2:
        raise ValueError(f"t_wc must have shape (T, N) in °C; got shape {w.shape}")
    t = _as_times(times, w.shape[0])
    per = _positive("period", period, "s")
    need = _non_negative("min_time", min_time, "s")
    inside = np.asarray(in_thermoneutral_zone(w, lower, upper))[:-1]
    dt = np.diff(t)
    idx = np.floor((t[:-1] - t[0]) / per + 1e-9).astype(int)
    n_per = int(idx.max()) + 1
    secs = np.zeros((n_per, w.shape[1]))
    np.add.at(secs, idx, inside * dt[:, None])
    return t[0] + per * np.arange(n_per), (secs >= need - 1e-9).mean(axis=1), secs


def _lee_tangent(rel: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Unit tangents of a circle round the centre, at offsets ``rel``, pointing round toward the
    leeward point (where ŵ leaves the circle); zero on the wind axis."""
    r = np.hypot(rel[..., 0], rel[..., 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        ccw = np.stack([-rel[..., 1], rel[..., 0]], axis=-1) / r[..., None]
    ccw = np.where(r[..., None] > 0, ccw, 0.0)
    s = np.sign(ccw @ w) if w.ndim == 1 else np.sign(np.sum(ccw * w, axis=-1))
    return ccw * s[..., None]


def perimeter_flow(
    positions: ArrayLike,
    times: ArrayLike,
    classes: ArrayLike,
    centroids: ArrayLike,
    wind_direction: ArrayLike = (1.0, 0.0),
    start: float | None = None,
    end: float | None = None,
) -> dict[str, float]:
    """Tangential motion of the perimeter birds round the huddle, relative to its centroid.

    Between consecutive frames k, k+1, each bird on the perimeter at k (windward, leeward or
    side) and in the huddle at k+1 has the velocity v = (Δ(x - c))/Δt relative to the moving
    centroid c. With r the offset from the centroid at k:

    * ``rotation_m_s``: mean of v · τ̂, τ̂ the counter-clockwise unit tangent (a rigid rotation
      at ω gives ω·r);
    * ``leeward_flow_m_s``: mean of v · t̂, t̂ = ±τ̂ pointing round the huddle toward its leeward
      point (> 0: the perimeter flows from windward to leeward along both flanks);
    * ``radial_m_s``: mean of v · r̂ (> 0 outward);
    * ``n_samples``: bird-intervals averaged.

    :param positions: (T, N, 2), m.
    :param times: (T,) s.
    :param classes: (T, N) codes of :func:`class_history`.
    :param centroids: (T, 2) centroids of the largest huddle, m.
    :param wind_direction: direction the wind blows toward: a 2-vector, or one per frame (T, 2) (each interval
        takes its first frame's); default (1, 0).
    :param start: window start, s; default the first frame.
    :param end: window end, s; default the last frame.
    """
    x = _as_trajectory(positions)
    t = _as_times(times, x.shape[0])
    c = _as_classes(classes, x.shape[:2])
    cen = _as_centroids(centroids, x.shape[0])
    w_all = wind_directions(wind_direction, x.shape[0])
    sel = _window(t, start, end)
    x, t, c, cen, w_all = x[sel], t[sel], c[sel], cen[sel], w_all[sel]
    rel = x - cen[:, None, :]
    v = np.diff(rel, axis=0) / np.diff(t)[:, None, None]
    r0 = rel[:-1]
    ok = (c[:-1] > INTERIOR) & (c[1:] != OUTSIDE) & np.all(np.isfinite(v), axis=-1)
    rn = np.hypot(r0[..., 0], r0[..., 1])
    ok &= rn > 0
    if not ok.any():
        nan = float("nan")
        return {"rotation_m_s": nan, "leeward_flow_m_s": nan, "radial_m_s": nan, "n_samples": 0.0}
    w = np.broadcast_to(w_all[:-1, None, :], r0.shape)[ok]  # each interval's wind, per bird-interval
    r0, v, rn = r0[ok], v[ok], rn[ok]
    ccw = np.stack([-r0[:, 1], r0[:, 0]], axis=-1) / rn[:, None]
    lee = _lee_tangent(r0, w)
    return {"rotation_m_s": float(np.mean(np.sum(v * ccw, axis=1))),
            "leeward_flow_m_s": float(np.mean(np.sum(v * lee, axis=1))),
            "radial_m_s": float(np.mean(np.sum(v * r0, axis=1) / rn)),
            "n_samples": float(ok.sum())}


def huddle_drift(
    centroids: ArrayLike,
    times: ArrayLike,
    wind_direction: ArrayLike = (1.0, 0.0),
    start: float | None = None,
    end: float | None = None,
) -> dict[str, float]:
    """The huddle's drift: the least-squares velocity of its centroid over the window.

    * ``speed_m_s``: |v|, m/s; ``downwind_m_s``: v · ŵ (> 0 downwind), ``crosswind_m_s``:
      v · (ŵ rotated +90°);
    * ``angle_to_wind_rad``: angle of v from ŵ, in (-π, π] (0: straight downwind; NaN if v = 0).

    Frames without a huddle (NaN centroid) are left out. With a wind per frame, ŵ is their mean direction over
    the window (the normalised mean of its frames' unit vectors).

    :param centroids: (T, 2) centroids, m (of :func:`class_history`).
    :param times: (T,) s.
    :param wind_direction: direction the wind blows toward: a 2-vector, or one per frame (T, 2); default (1, 0).
    :param start: window start, s; default the first frame.
    :param end: window end, s; default the last frame.
    """
    cen = np.asarray(centroids, dtype=float)
    if cen.ndim != 2 or cen.shape[1] != 2:
        raise ValueError(f"centroids must have shape (T, 2) in m; got {cen.shape}")
    t = _as_times(times, cen.shape[0])
    w_all = wind_directions(wind_direction, cen.shape[0])
    sel = _window(t, start, end) & np.all(np.isfinite(cen), axis=1)
    if sel.sum() < 2:
        raise ValueError("centroids must hold at least 2 finite frames in the window")
    w = w_all[0] if np.ndim(wind_direction) == 1 else \
        unit_vector("wind_direction (their mean over the window)", w_all[sel].mean(axis=0))
    tt, cc = t[sel], cen[sel]
    tc = tt - tt.mean()
    vel = (tc[:, None] * (cc - cc.mean(axis=0))).sum(axis=0) / (tc * tc).sum()
    down = float(vel @ w)
    cross = float(vel @ np.array([-w[1], w[0]]))
    speed = math.hypot(*vel)
    return {"speed_m_s": speed, "downwind_m_s": down, "crosswind_m_s": cross,
            "angle_to_wind_rad": math.atan2(cross, down) if speed > 0 else float("nan")}


DRIFT_WINDOW = 600.0
"""Window over which :func:`drift_follow_time` fits the huddle's drift, s (this package: 10 min, in which a
huddle drifting at ~0.5 mm/s moves ~0.3 m, a bird's width)."""


DRIFT_TOLERANCE_DEG = 30.0
"""Angle from the wind within which the drift counts as following it in :func:`drift_follow_time`, degrees."""


def drift_follow_time(
    centroids: ArrayLike,
    times: ArrayLike,
    wind_direction: ArrayLike,
    after: float,
    window: float = DRIFT_WINDOW,
    tolerance_deg: float = DRIFT_TOLERANCE_DEG,
) -> float:
    """How long after ``after`` the huddle's drift takes to follow the wind: the first frame time t ≥ ``after``
    (s) at which the drift fitted over [t − ``window``, t] (:func:`huddle_drift`, in the wind of frame t; a window
    the record holds whole) is within ``tolerance_deg`` of straight downwind, minus ``after``; NaN if it never is
    in the record.

    A huddle progresses downwind (its windward birds walk round to leeward); after a turn of the wind its
    progression turns with it (the article: a change of direction "will simply shift the progression of the
    huddle"). Under a wind that never turns the time is that of the drift's own scatter about downwind.

    :param centroids: (T, 2) centroids in the ground frame, m (of :func:`class_history`, with a following
        frame's offset added back).
    :param times: (T,) s.
    :param wind_direction: direction the wind blows toward, per frame (T, 2) or one 2-vector.
    """
    cen = np.asarray(centroids, dtype=float)
    if cen.ndim != 2 or cen.shape[1] != 2:
        raise ValueError(f"centroids must have shape (T, 2) in m; got {cen.shape}")
    t = _as_times(times, cen.shape[0])
    w_all = wind_directions(wind_direction, len(t))
    win = _positive("window", window, "s")
    tol = math.radians(_positive("tolerance_deg", tolerance_deg, "degrees"))
    for k in np.flatnonzero((t >= after - 1e-9) & (t - win >= t[0] - 1e-9)):  # whole windows only
        sel = (t >= t[k] - win - 1e-9) & (t <= t[k] + 1e-9) & np.all(np.isfinite(cen), axis=1)
        if sel.sum() < 3:
            continue
        angle = huddle_drift(cen[sel], t[sel], w_all[k])["angle_to_wind_rad"]
        if abs(angle) <= tol:
            return float(t[k] - after)
    return float("nan")


def along_wind_speed_field(
    positions: ArrayLike,
    times: ArrayLike,
    classes: ArrayLike,
    centroids: ArrayLike,
    wind_direction: ArrayLike = (1.0, 0.0),
    bin_width: float = 0.5,
    extent: float = 6.0,
    band: float = 2.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Space–time array of the birds' speed along the wind inside the huddle.

    Between frames k and k+1, every bird of the huddle (any class, at both frames) within
    ``band`` of the wind axis through the centroid (|crosswind offset| <= band) has the
    along-wind velocity u = Δx·ŵ/Δt (in the ground frame); it is binned by its along-wind
    offset ξ = (x_k - c_k)·ŵ from the centroid into bins of ``bin_width`` over [-extent, extent].

    :param positions: (T, N, 2), m.
    :param times: (T,) s.
    :param classes: (T, N) codes of :func:`class_history`.
    :param centroids: (T, 2), m.
    :param wind_direction: direction the wind blows toward; default (1, 0).
    :param bin_width: m; default 0.5 (about one bird).
    :param extent: half-length of the axis covered, m; default 6.
    :param band: half-width of the strip along the axis, m; default 2.
    :return: ``(mid_times, xi, field)``: (T-1,) interval mid-times s, (B,) bin centres m,
        (T-1, B) mean along-wind speed m/s (NaN in empty bins).
    """
    x = _as_trajectory(positions)
    t = _as_times(times, x.shape[0])
    c = _as_classes(classes, x.shape[:2])
    cen = _as_centroids(centroids, x.shape[0])
    w = unit_vector("wind_direction", wind_direction)
    dx = _positive("bin_width", bin_width, "m")
    ext = _positive("extent", extent, "m")
    half = _positive("band", band, "m")
    edges = np.arange(-ext, ext + 0.5 * dx, dx)
    nb = len(edges) - 1
    rel = x[:-1] - cen[:-1, None, :]
    xi = rel @ w
    eta = rel @ np.array([-w[1], w[0]])
    u = (np.diff(x, axis=0) @ w) / np.diff(t)[:, None]
    ok = (c[:-1] != OUTSIDE) & (c[1:] != OUTSIDE) & (np.abs(eta) <= half) & np.isfinite(xi)
    k = np.floor((xi + ext) / dx).astype(np.int64)
    ok &= (k >= 0) & (k < nb)
    frame = np.broadcast_to(np.arange(len(t) - 1)[:, None], ok.shape)
    flat = frame[ok] * nb + k[ok]
    sums = np.bincount(flat, weights=u[ok], minlength=(len(t) - 1) * nb).reshape(len(t) - 1, nb)
    counts = np.bincount(flat, minlength=(len(t) - 1) * nb).reshape(len(t) - 1, nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        field_ = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return 0.5 * (t[1:] + t[:-1]), 0.5 * (edges[1:] + edges[:-1]), field_


def wave_speed(field: ArrayLike, dt: float, dx: float, max_lag: int = 3, max_shift: int | None = None) -> dict[str, float]:
    """Propagation speed of the pattern in a space–time array, by cross-correlation.

    The array's time mean of each bin is removed (the steady pattern) and empty (NaN) entries
    count as 0. For each lag ℓ = 1 … ``max_lag`` frames, the correlation of frame k with frame
    k + ℓ shifted by s bins, summed over k and normalised by the overlap, is maximised over a
    window of ±``max_shift`` bins (parabolic refinement round the peak): round 0 at lag 1, then
    round the shift the earlier lags predict, so the peak is followed, not aliased; the speed is
    the least-squares slope through the origin of the peak shifts s·dx against ℓ·dt. A periodic
    pattern is resolved if it moves less than half its wavelength in one frame and
    ``max_shift``·dx is below half the wavelength.

    :param field: (T, B) values on a uniform grid in time (``dt``) and space (``dx``).
    :param dt: s between frames.
    :param dx: m between bins.
    :param max_lag: frames, >= 1; default 3.
    :param max_shift: half-width of the search window, bins, >= 1; default B // 8 (at least 1).
    :return: ``{"speed_m_s", "peak_correlation"}``: the speed (> 0 toward +ξ) and the mean
        normalised correlation at the peaks (1 for a rigidly travelling pattern, ~0 for noise).
    """
    f = np.asarray(field, dtype=float)
    if f.ndim != 2 or f.shape[0] < 2 or f.shape[1] < 3:
        raise ValueError(f"field must have shape (T >= 2, B >= 3); got {f.shape}")
    step_t = _positive("dt", dt, "s")
    step_x = _positive("dx", dx, "m")
    if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or not 1 <= max_lag < f.shape[0]:
        raise ValueError(f"max_lag must be an integer in [1, {f.shape[0] - 1}] frames; got {max_lag!r}")
    ms = max(1, f.shape[1] // 8) if max_shift is None else max_shift
    if isinstance(ms, bool) or not isinstance(ms, (int, np.integer)) or not 1 <= ms < f.shape[1] - 1:
        raise ValueError(f"max_shift must be an integer in [1, {f.shape[1] - 2}] bins; got {max_shift!r}")
    good = np.isfinite(f)
    mean = np.where(good, f, 0.0).sum(axis=0) / np.maximum(good.sum(axis=0), 1)
    g = np.where(good, f - mean, 0.0)
    nb = f.shape[1]
    lags: list[int] = []  # frames
    shifts: list[float] = []  # bins
    peaks: list[float] = []
    for lag in range(1, int(max_lag) + 1):
        a, b = g[:-lag], g[lag:]
        # the window follows the pattern: centred on the shift the lags so far predict
        centre = 0 if not lags else int(round(lag * sum(shifts) / sum(lags)))
        window = [s for s in range(centre - ms, centre + ms + 1) if abs(s) <= nb - 2]
        corr = np.empty(len(window))
        for m, s in enumerate(window):
            aa = a[:, max(0, -s):nb - max(0, s)]
            bb = b[:, max(0, s):nb - max(0, -s)]
            den = math.sqrt(float((aa * aa).sum()) * float((bb * bb).sum()))
            corr[m] = float((aa * bb).sum()) / den if den > 0 else 0.0
        j = int(np.argmax(corr))
        frac = 0.0
        if 0 < j < len(corr) - 1:
            y0, y1, y2 = corr[j - 1], corr[j], corr[j + 1]
            den = y0 - 2 * y1 + y2
            frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        lags.append(lag)
        shifts.append(window[j] + frac)
        peaks.append(corr[j])
    lag_times = [lag * step_t for lag in lags]
    shift_lengths = [s * step_x for s in shifts]
    lg, sh = np.asarray(lag_times), np.asarray(shift_lengths)
    return {"speed_m_s": float((lg * sh).sum() / (lg * lg).sum()), "peak_correlation": float(np.mean(peaks))}


def huddle_count_history(
    positions: ArrayLike,
    contact_distance: float = HUDDLE_CONTACT_DISTANCE,
    min_members: int = MIN_HUDDLE_MEMBERS,
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Number of huddles and their sizes in every frame (many-huddle scenes).

    :param positions: (T, N, 2), m.
    :param contact_distance: huddle linking distance, m; default 1.0.
    :param min_members: smallest huddle; default 3.
    :return: ``(counts, sizes)``: (T,) int64 huddle counts and, per frame, the members of each
        huddle, largest first.
    """
    x = np.asarray(positions, dtype=float)
    if x.ndim != 3 or x.shape[2] != 2:
        raise ValueError(f"positions must have shape (T, N, 2) in m; got shape {x.shape}")
    sizes = [np.array([h["n_members"] for h in find_huddles(x[k], contact_distance, min_members)], dtype=np.int64)
             for k in range(x.shape[0])]
    return np.array([len(s) for s in sizes], dtype=np.int64), sizes
