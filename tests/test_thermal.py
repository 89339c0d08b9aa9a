"""Tests of huddle_env.colony.thermal: wind chill, heat loss, TNZ, huddle drive."""

from __future__ import annotations

import numpy as np
import pytest

from huddle_env.colony import thermal
from huddle_env.colony.thermal import (
    huddle_drive,
    in_thermoneutral_zone,
    metabolic_heat_loss,
    wind_chill,
    wind_chill_formula,
)

KMH = 1.0 / 3.6  # m/s per km/h

# Environment Canada chart (docs/model.md, "Verification references"), rounded to 1 °C.
CHART_SPEEDS_KMH = [5.0, 10.0, 20.0, 40.0]
CHART = {
    -10.0: [-13, -15, -18, -21],
    -20.0: [-24, -27, -30, -34],
    -30.0: [-36, -39, -43, -48],
}


@pytest.mark.parametrize("temperature", sorted(CHART))
def test_environment_canada_chart(temperature):
    got = wind_chill(temperature, np.array(CHART_SPEEDS_KMH) * KMH)
    np.testing.assert_allclose(got, CHART[temperature], atol=0.5)


def test_no_chill_at_or_below_calm_threshold():
    t = np.linspace(-50.0, 30.0, 161)[:, None]
    v = np.linspace(0.0, 4.8, 97)[None, :] * KMH
    np.testing.assert_array_equal(wind_chill(t, v), np.broadcast_to(t, (161, 97)))


def test_no_chill_above_ten_degrees():
    t = np.linspace(10.0, 40.0, 31)[:, None]
    v = np.linspace(0.0, 30.0, 31)[None, :]
    np.testing.assert_array_equal(wind_chill(t, v), np.broadcast_to(t, (31, 31)))


def test_full_formula_from_five_kmh_and_below_blend_band():
    t = np.linspace(-50.0, 10.0 - thermal.TEMPERATURE_BLEND, 50)[:, None]
    v = np.linspace(5.0, 100.0, 50)[None, :] * KMH
    np.testing.assert_allclose(wind_chill(t, v), wind_chill_formula(t, v), rtol=0, atol=1e-12)


def test_raw_formula_jumps_at_threshold():
    # The reason for the blend (docs/model.md, "Exposure and heat loss"): ~5 °C at -25 °C.
    jump = -25.0 - wind_chill_formula(-25.0, 4.8 * KMH)
    assert 4.0 < jump < 6.0


def _max_adjacent_jump(values):
    return float(np.max(np.abs(np.diff(values))))


@pytest.mark.parametrize("temperature", [-40.0, -25.0, -10.0, 0.0, 9.0])
def test_continuous_across_calm_threshold(temperature):
    # Sweep V across 4.8-5.0 km/h with finer and finer steps: the largest jump
    # between neighbours must shrink with the step (bounded by slope·step).
    jumps = []
    for n in (201, 2001, 20001):
        v = np.linspace(4.5, 5.3, n) * KMH
        step = v[1] - v[0]
        jump = _max_adjacent_jump(wind_chill(temperature, v))
        jumps.append(jump)
        assert jump <= 200.0 * step  # |dT_wc/dV| < 200 °C per m/s everywhere in the ramp
    assert jumps[2] < jumps[0] / 50


@pytest.mark.parametrize("speed_kmh", [4.9, 5.0, 10.0, 40.0, 100.0])
def test_continuous_across_ten_degrees(speed_kmh):
    jumps = []
    for n in (201, 2001, 20001):
        t = np.linspace(5.0, 12.0, n)
        step = t[1] - t[0]
        jump = _max_adjacent_jump(wind_chill(t, speed_kmh * KMH))
        jumps.append(jump)
        assert jump <= 10.0 * step
    assert jumps[2] < jumps[0] / 50


def test_monotonic_in_speed_and_temperature():
    t = np.linspace(-60.0, 30.0, 181)[:, None]
    v = np.linspace(0.0, 40.0, 401)[None, :]
    twc = wind_chill(t, v)
    assert np.all(np.diff(twc, axis=1) <= 1e-12)  # colder with more wind
    assert np.all(np.diff(twc, axis=0) >= -1e-12)  # warmer with warmer air
    assert np.all(twc <= t + 1e-12)  # never warmer than the air


def test_scalar_in_scalar_out():
    out = wind_chill(-20.0, 5.0)
    assert np.ndim(out) == 0
    assert isinstance(float(out), float)
    assert np.ndim(metabolic_heat_loss(-20.0)) == 0
    assert np.ndim(huddle_drive(-20.0)) == 0
    assert np.ndim(in_thermoneutral_zone(0.0)) == 0


def test_wind_chill_rejects_bad_parameters():
    with pytest.raises(ValueError, match="wind_speed"):
        wind_chill(-10.0, -1.0)
    with pytest.raises(ValueError, match="full_chill_speed"):
        wind_chill(-10.0, 3.0, full_chill_speed=1.0)
    with pytest.raises(ValueError, match="temperature_blend"):
        wind_chill(-10.0, 3.0, temperature_blend=-1.0)


def test_metabolic_heat_loss_formula():
    t = np.array([-40.0, -10.0, 0.0, 37.7, 40.0])
    np.testing.assert_allclose(metabolic_heat_loss(t), 0.104 * (37.7 - t) * 1.0)
    np.testing.assert_allclose(
        metabolic_heat_loss(t, body_temperature=38.0, conductance=0.2, area=np.full(5, 0.5)),
        0.2 * (38.0 - t) * 0.5,
    )
    with pytest.raises(ValueError, match="conductance"):
        metabolic_heat_loss(t, conductance=-1.0)
    with pytest.raises(ValueError, match="area"):
        metabolic_heat_loss(t, area=-1.0)


def test_thermoneutral_zone_edges():
    t = np.array([-10.0 - 1e-9, -10.0, 0.0, 20.0, 20.0 + 1e-9])
    np.testing.assert_array_equal(in_thermoneutral_zone(t), [False, True, True, True, False])
    np.testing.assert_array_equal(in_thermoneutral_zone(t, lower=0.0, upper=1.0), [False, False, True, False, False])
    with pytest.raises(ValueError, match="lower"):
        in_thermoneutral_zone(t, lower=5.0, upper=5.0)


def test_huddle_drive_zones():
    assert huddle_drive(-30.0) > huddle_drive(-20.0) > 0.0  # toward, growing as T_wc falls
    np.testing.assert_array_equal(huddle_drive(np.linspace(-10.0, 20.0, 31)), 0.0)
    assert huddle_drive(30.0) < huddle_drive(25.0) < 0.0  # away
    np.testing.assert_allclose(huddle_drive(-30.0, slope=0.02), 0.02 * 20.0)
    np.testing.assert_allclose(huddle_drive(-30.0, slope=0.1, max_drive=1.5), 1.5)
    np.testing.assert_allclose(huddle_drive(40.0, slope=0.1, max_drive=1.5), -1.5)


def test_huddle_drive_continuous_and_linear():
    t = np.linspace(-40.0, 40.0, 80001)
    b = huddle_drive(t, slope=0.05)
    assert _max_adjacent_jump(b) <= 0.05 * (t[1] - t[0]) * (1 + 1e-9)
    assert np.all(np.diff(b) <= 0)  # non-increasing in T_wc


def test_huddle_drive_rejects_bad_parameters():
    with pytest.raises(ValueError, match="slope"):
        huddle_drive(0.0, slope=-1.0)
    with pytest.raises(ValueError, match="max_drive"):
        huddle_drive(0.0, max_drive=0.0)


def test_compiled_chill_and_loss_equals_the_reference_functions():
    """The simulation's one-pass T_wc/MR kernel = wind_chill + metabolic_heat_loss, over the whole
    range: calm, the 4.8-5 km/h ramp, the 8-10 °C fade-out, warm air, storms."""
    from huddle_env.colony.thermal import metabolic_heat_loss, wind_chill, wind_chill_and_heat_loss

    rng = np.random.default_rng(0)
    t = np.concatenate([rng.uniform(-60, 40, 5000), np.linspace(7.0, 11.0, 400), [-25.0, 10.0, 8.0]])
    v = np.concatenate([rng.uniform(0, 30, 5000), np.linspace(1.2, 1.5, 400), [0.0, 1.3333333, 1.3888889]])
    got_wc, got_mr = wind_chill_and_heat_loss(t, v, 37.7, 0.104, 1.0)
    want_wc = wind_chill(t, v)
    np.testing.assert_allclose(got_wc, want_wc, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(got_mr, metabolic_heat_loss(want_wc, 37.7, 0.104, 1.0), rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="wind_speed"):
        wind_chill_and_heat_loss(t[:2], np.array([1.0, -0.1]), 37.7, 0.104, 1.0)
    with pytest.raises(ValueError, match="shape"):
        wind_chill_and_heat_loss(t[:2], v[:3], 37.7, 0.104, 1.0)


def test_wind_chill_and_heat_loss_into_is_the_checked_function():
    rng = np.random.default_rng(0)
    t = rng.uniform(-60.0, 40.0, 200)
    w = np.concatenate([[0.0, thermal.CALM_SPEED, thermal.FULL_CHILL_SPEED], rng.uniform(0.0, 25.0, 197)])
    want = thermal.wind_chill_and_heat_loss(t, w, 37.7, 0.104, 1.3)
    t_wc, loss = np.full(200, np.nan), np.full(200, np.nan)
    thermal.wind_chill_and_heat_loss_into(t, w, 37.7, 0.104, 1.3, t_wc, loss)
    np.testing.assert_array_equal(t_wc, want[0])
    np.testing.assert_array_equal(loss, want[1])
