"""Thermal exposure of a penguin: wind chill, metabolic heat loss, thermo-neutral zone, huddle drive.

Pure, vectorised functions of arrays (temperatures °C, speeds m/s, heat W).
Scalars in give NumPy scalars (0-d) out.

Sources
-------
* Wind-chill index: JAG/TI (2001) North American / UK index, as used by the
  article (Gu, Christian & Woodson 2018), checked against the Environment
  Canada chart (docs/model.md, "Verification references").
* ``MR = C (T_b - T_wc) A`` with C = 0.104, T_b = 37.7 °C, A = 1: article.
* Thermo-neutral zone LCT = -10 °C, UCT = 20 °C: article.
* Huddle drive b(T_wc): article Fig. 4 gives the shape (linear, zero in the
  TNZ); its slope is not published and is calibrated (``Behaviour.drive_slope``).

The model's parameters (T_b, C, A, LCT, UCT, the drive slope) have their home in
:mod:`huddle_env.scene`; the defaults below are read from there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from huddle_env.scene import default as _scene_default

# --- wind-chill constants (JAG/TI 2001; V in km/h, T in °C) -----------------
_WC_A = 13.12
_WC_B = 0.6215
_WC_C = -11.37
_WC_D = 0.3965
_WC_EXP = 0.16

KMH_PER_MS = 3.6
"""km/h per m/s."""

CALM_SPEED = 4.8 / KMH_PER_MS
"""Calm threshold of the index, 4.8 km/h = 1.333 m/s (JAG/TI 2001): no chill at or below."""

FULL_CHILL_SPEED = 5.0 / KMH_PER_MS
"""Speed from which the full index applies, 5 km/h = 1.389 m/s (this package, see :func:`wind_chill`)."""

MAX_CHILL_TEMPERATURE = 10.0
"""Air temperature above which the index is not defined, °C (JAG/TI 2001)."""

TEMPERATURE_BLEND = 2.0
"""Width of the temperature band below 10 °C over which the chill fades out, °C (this package)."""

BODY_TEMPERATURE = _scene_default("body_temperature")
"""Penguin core body temperature T_b, °C (``Penguins.body_temperature``)."""

CONDUCTANCE = _scene_default("conductance")
"""Thermal conductance C in MR = C (T_b - T_wc) A, W/°C per unit A (``Penguins.conductance``)."""

EXPOSED_AREA = _scene_default("exposed_area")
"""Area A in MR = C (T_b - T_wc) A, dimensionless (``Penguins.exposed_area``)."""

LOWER_CRITICAL_TEMPERATURE = _scene_default("lower_critical_temperature")
"""Lower critical temperature (LCT) of the thermo-neutral zone, °C (``Behaviour.lower_critical_temperature``)."""

UPPER_CRITICAL_TEMPERATURE = _scene_default("upper_critical_temperature")
"""Upper critical temperature (UCT) of the thermo-neutral zone, °C (``Behaviour.upper_critical_temperature``)."""

DRIVE_SLOPE = _scene_default("drive_slope")
"""Slope of the huddle drive, (m/s²)/°C (``Behaviour.drive_slope``, calibrated)."""


def _check_finite_real(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number; got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return v


def _smoothstep(s: np.ndarray) -> np.ndarray:
    """3 s² - 2 s³ on [0, 1], clamped outside: C¹, from 0 to 1."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def wind_chill_formula(temperature: ArrayLike, wind_speed: ArrayLike) -> np.ndarray:
    """The raw JAG/TI (2001) index, with no threshold: 13.12 + 0.6215 T - 11.37 V^0.16 + 0.3965 T V^0.16.

    :param temperature: air temperature T, °C.
    :param wind_speed: wind speed, m/s (converted to V in km/h inside); must be >= 0.
    :return: the formula's value, °C (array, or 0-d for scalar input).
    """
    t = np.asarray(temperature, dtype=float)
    w = np.asarray(wind_speed, dtype=float)
    if np.any(w < 0):
        raise ValueError(f"wind_speed must be >= 0 m/s; got minimum {float(np.min(w))!r}")
    s = (w * KMH_PER_MS) ** _WC_EXP
    return (_WC_A + _WC_B * t + _WC_C * s + _WC_D * t * s)[()]


def wind_chill(
    temperature: ArrayLike,
    wind_speed: ArrayLike,
    *,
    calm_speed: float = CALM_SPEED,
    full_chill_speed: float = FULL_CHILL_SPEED,
    max_temperature: float = MAX_CHILL_TEMPERATURE,
    temperature_blend: float = TEMPERATURE_BLEND,
) -> np.ndarray:
    """Wind-chill temperature T_wc (JAG/TI 2001 North American / UK index), made continuous.

    The published index is piecewise: the formula above the calm threshold
    (4.8 km/h) and at T <= 10 °C, T_wc = T otherwise. The formula does not meet
    T at either edge (at -25 °C it is ~5 °C colder than T at 4.8 km/h), so the
    raw switch jumps. Here the chill ``Δ = formula - T`` is multiplied by two
    weights::

        T_wc = T + w_V(V) · w_T(T) · Δ(T, V)
        w_V = smoothstep((V - 4.8 km/h) / (5.0 - 4.8 km/h))
        w_T = smoothstep((max_temperature - T) / temperature_blend)

    Why this blend: the Environment Canada chart (docs/model.md) starts at 5 km/h
    with the full formula, and the index has no chill at or below 4.8 km/h, so
    the ramp must lie in (4.8, 5.0] km/h; smoothstep makes T_wc C¹ there
    (a linear ramp would leave kinks) at the price of a 1.5× steeper maximum
    slope than a linear ramp. In T the chill fades to zero over the band
    [10 - temperature_blend, 10] °C, so no chill is applied above 10 °C, as
    the index prescribes, and the chart (T <= -10 °C) is untouched.
    Because Δ <= 0 wherever it is applied and grows in magnitude with V and
    with falling T, the result is non-increasing in V and non-decreasing in T.

    :param temperature: air (or exposure) temperature T, °C.
    :param wind_speed: wind speed, m/s (>= 0).
    :param calm_speed: calm threshold, m/s; default 4.8 km/h = 1.333 m/s (JAG/TI 2001).
    :param full_chill_speed: speed from which the full formula applies, m/s;
        default 5.0 km/h = 1.389 m/s (this package: first column of the chart).
    :param max_temperature: temperature above which no chill applies, °C;
        default 10 °C (JAG/TI 2001).
    :param temperature_blend: width of the fade-out band below
        ``max_temperature``, °C; default 2 °C (this package). 0 gives the raw
        (discontinuous) switch in T.
    :return: T_wc, °C, same shape as the broadcast inputs (0-d for scalars).
    """
    calm = _check_finite_real("calm_speed", calm_speed)
    full = _check_finite_real("full_chill_speed", full_chill_speed)
    if calm < 0:
        raise ValueError(f"calm_speed must be >= 0 m/s; got {calm_speed!r}")
    if full <= calm:
        raise ValueError(f"full_chill_speed must be > calm_speed = {calm!r} m/s; got {full_chill_speed!r}")
    tmax = _check_finite_real("max_temperature", max_temperature)
    band = _check_finite_real("temperature_blend", temperature_blend)
    if band < 0:
        raise ValueError(f"temperature_blend must be >= 0 °C; got {temperature_blend!r}")
    t = np.asarray(temperature, dtype=float)
    w = np.asarray(wind_speed, dtype=float)
    chill = wind_chill_formula(t, w) - t
    weight_v = _smoothstep((w - calm) / (full - calm))
    if band > 0:
        weight_t = _smoothstep((tmax - t) / band)
    else:
        weight_t = (t <= tmax).astype(float)
    return np.asarray(t + weight_v * weight_t * chill)[()]


def metabolic_heat_loss(
    t_wc: ArrayLike,
    body_temperature: float = BODY_TEMPERATURE,
    conductance: float = CONDUCTANCE,
    area: ArrayLike = EXPOSED_AREA,
) -> np.ndarray:
    """Metabolic heat loss MR = C (T_b - T_wc) A, W (article).

    :param t_wc: wind-chill temperature, °C.
    :param body_temperature: T_b, °C; default 37.7 (article).
    :param conductance: C, W/°C per unit A; default 0.104 (article). Must be >= 0.
    :param area: exposed area A (dimensionless), scalar or per penguin (broadcast); default
        1 (article). Must be >= 0.
    :return: heat loss, W (negative where T_wc > T_b).
    """
    tb = _check_finite_real("body_temperature", body_temperature)
    c = _check_finite_real("conductance", conductance)
    if c < 0:
        raise ValueError(f"conductance must be >= 0 W/°C; got {conductance!r}")
    a = np.asarray(area, dtype=float)
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"area must be finite and >= 0; got {area!r}")
    return np.asarray(c * (tb - np.asarray(t_wc, dtype=float)) * a)[()]


@njit(cache=True)
def _chill_and_loss(t, w, calm, full, tmax, band, tb, c, a, t_wc, loss):  # pragma: no cover - numba
    """T_wc and MR per penguin in one pass: the arithmetic of :func:`wind_chill` (with ``band`` > 0)
    and :func:`metabolic_heat_loss`, term by term."""
    for k in range(t.shape[0]):
        tk = t[k]
        s = (w[k] * KMH_PER_MS) ** _WC_EXP
        chill = (_WC_A + _WC_B * tk + _WC_C * s + _WC_D * tk * s) - tk
        x = min(max((w[k] - calm) / (full - calm), 0.0), 1.0)
        wv = x * x * (3.0 - 2.0 * x)
        y = min(max((tmax - tk) / band, 0.0), 1.0)
        wt = y * y * (3.0 - 2.0 * y)
        t_wc[k] = tk + wv * wt * chill
        loss[k] = c * (tb - t_wc[k]) * a


def wind_chill_and_heat_loss(temperature: np.ndarray, wind_speed: np.ndarray, body_temperature: float,
                             conductance: float, area: float) -> tuple[np.ndarray, np.ndarray]:
    """(T_wc, MR) = (:func:`wind_chill` (defaults), :func:`metabolic_heat_loss`) for (N,) arrays in one
    compiled pass, °C and W: the simulation's per-step exposure. Checks as those functions do."""
    t = np.ascontiguousarray(temperature, dtype=np.float64)
    w = np.ascontiguousarray(wind_speed, dtype=np.float64)
    if t.ndim != 1 or w.shape != t.shape:
        raise ValueError(f"temperature and wind_speed must be (N,) arrays of one shape; got {t.shape}, {w.shape}")
    if w.size and float(w.min()) < 0:
        raise ValueError(f"wind_speed must be >= 0 m/s; got minimum {float(np.min(w))!r}")
    tb = _check_finite_real("body_temperature", body_temperature)
    c = _check_finite_real("conductance", conductance)
    a = _check_finite_real("area", area)
    if c < 0 or a < 0:
        raise ValueError(f"conductance and area must be >= 0; got {conductance!r}, {area!r}")
    t_wc = np.empty_like(t)
    loss = np.empty_like(t)
    _chill_and_loss(t, w, CALM_SPEED, FULL_CHILL_SPEED, MAX_CHILL_TEMPERATURE, TEMPERATURE_BLEND, tb, c, a,
                    t_wc, loss)
    return t_wc, loss


def wind_chill_and_heat_loss_into(temperature: np.ndarray, wind_speed: np.ndarray, body_temperature: float,
                                  conductance: float, area: float, t_wc: np.ndarray, loss: np.ndarray) -> None:
    """:func:`wind_chill_and_heat_loss` into ``t_wc`` and ``loss``, for arguments the caller has checked:
    (N,) C-contiguous float64 arrays, speeds >= 0, finite parameters (a simulation's exposure, every
    coupling step). The same numbers."""
    _chill_and_loss(temperature, wind_speed, CALM_SPEED, FULL_CHILL_SPEED, MAX_CHILL_TEMPERATURE, TEMPERATURE_BLEND,
                    body_temperature, conductance, area, t_wc, loss)


def _check_zone(lower: float, upper: float) -> tuple[float, float]:
    lo = _check_finite_real("lower", lower)
    hi = _check_finite_real("upper", upper)
    if not lo < hi:
        raise ValueError(f"lower must be < upper; got lower={lower!r} °C, upper={upper!r} °C")
    return lo, hi


def in_thermoneutral_zone(
    t_wc: ArrayLike,
    lower: float = LOWER_CRITICAL_TEMPERATURE,
    upper: float = UPPER_CRITICAL_TEMPERATURE,
) -> np.ndarray:
    """Whether T_wc lies in the thermo-neutral zone, LCT <= T_wc <= UCT (edges included).

    :param t_wc: wind-chill temperature, °C.
    :param lower: LCT, °C; default -10 (article).
    :param upper: UCT, °C; default 20 (article).
    :return: bool array (0-d for scalar input).
    """
    lo, hi = _check_zone(lower, upper)
    t = np.asarray(t_wc, dtype=float)
    return ((t >= lo) & (t <= hi))[()]


def huddle_drive(
    t_wc: ArrayLike,
    lower: float = LOWER_CRITICAL_TEMPERATURE,
    upper: float = UPPER_CRITICAL_TEMPERATURE,
    slope: float = DRIVE_SLOPE,
    max_drive: float | None = None,
) -> np.ndarray:
    """Huddle drive b(T_wc), an acceleration magnitude along the huddle direction, m/s² (article Fig. 4).

    Piecewise linear and continuous::

        b = slope · (lower - T_wc)   for T_wc < lower   (> 0: toward the huddle)
        b = 0                        inside the TNZ
        b = -slope · (T_wc - upper)  for T_wc > upper   (< 0: away from it)

    then clipped to [-max_drive, max_drive] if ``max_drive`` is given.

    :param t_wc: wind-chill temperature, °C.
    :param lower: LCT, °C; default -10 (article).
    :param upper: UCT, °C; default 20 (article).
    :param slope: (m/s²)/°C, >= 0; default :data:`DRIVE_SLOPE` (the scene's ``drive_slope``).
    :param max_drive: cap on |b|, m/s², > 0, or ``None`` for no cap (default).
    :return: b, m/s² (0-d for scalar input).
    """
    lo, hi = _check_zone(lower, upper)
    k = _check_finite_real("slope", slope)
    if k < 0:
        raise ValueError(f"slope must be >= 0 (m/s²)/°C; got {slope!r}")
    t = np.asarray(t_wc, dtype=float)
    b = k * (np.maximum(lo - t, 0.0) - np.maximum(t - hi, 0.0))
    if max_drive is not None:
        cap = _check_finite_real("max_drive", max_drive)
        if cap <= 0:
            raise ValueError(f"max_drive must be > 0 m/s² or None; got {max_drive!r}")
        b = np.clip(b, -cap, cap)
    return np.asarray(b)[()]
