"""Tests of the dynamics measures of huddle_env.analysis on constructed trajectories with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from huddle_env import analysis as metrics
from huddle_env.analysis import (
    INTERIOR,
    LEEWARD,
    OUTSIDE,
    SIDE,
    WINDWARD,
    along_wind_speed_field,
    class_history,
    huddle_count_history,
    huddle_drift,
    perimeter_flow,
    residence_times,
    tnz_time_by_period,
    turnover,
    wave_speed,
)


def hex_disc(spacing: float, radius: float) -> np.ndarray:
    n = int(radius / spacing) + 2
    r, c = np.meshgrid(np.arange(-2 * n, 2 * n + 1), np.arange(-n - 1, n + 2), indexing="ij")
    pts = np.stack([(c + 0.5 * (r % 2)) * spacing, r * spacing * math.sqrt(3) / 2], axis=-1).reshape(-1, 2)
    return pts[np.hypot(pts[:, 0], pts[:, 1]) <= radius]


def rotate(p: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return p @ np.array([[c, s], [-s, c]])


# ----------------------------------------------------------------- class history
def test_class_history_matches_the_instant_classification_and_marks_outsiders():
    disc = hex_disc(0.6, 3.0)
    lone = np.array([[20.0, 0.0]])
    frame = np.vstack([disc, lone])
    traj = np.stack([frame, frame + [1.0, 0.0]])
    classes, cen = class_history(traj)
    assert classes.shape == (2, len(frame))
    codes, _ = metrics.classify_positions(frame, np.arange(len(disc)))
    np.testing.assert_array_equal(classes[0, :-1], codes)
    assert classes[0, -1] == OUTSIDE
    np.testing.assert_allclose(cen[1] - cen[0], [1.0, 0.0])


# ----------------------------------------------------------------- turnover
def test_a_swap_of_two_birds_counts_two_transitions_and_renews_the_perimeter_by_one():
    t = np.arange(0.0, 3601.0, 60.0)
    c = np.zeros((len(t), 4), dtype=np.int8)
    c[:, 1] = WINDWARD
    c[:, 3] = LEEWARD
    half = len(t) // 2
    c[half:, 0] = WINDWARD  # bird 0 surfaces at the windward edge ...
    c[half:, 1] = INTERIOR  # ... while bird 1 goes in
    out = turnover(c, t)
    assert out["transitions_per_bird_hour"] == pytest.approx(2 / 4)
    assert out["n_perimeter_start"] == 2 and out["n_perimeter_end"] == 2
    assert out["perimeter_renewed"] == pytest.approx(0.5)
    assert out["perimeter_renewed_per_hour"] == pytest.approx(0.5)


def test_turnover_ignores_flicker_shorter_than_the_dwell_and_perimeter_moves_round_the_edge():
    t = np.arange(0.0, 1801.0, 10.0)
    c = np.zeros((len(t), 2), dtype=np.int8)
    c[50:52, 0] = SIDE  # a 20-s flicker
    c[:, 1] = WINDWARD
    c[100:, 1] = LEEWARD  # still perimeter
    out = turnover(c, t, min_dwell=60.0)
    assert out["transitions_per_bird_hour"] == 0.0
    assert out["perimeter_renewed"] == 0.0
    raw = turnover(c, t, min_dwell=0.0)
    assert raw["transitions_per_bird_hour"] == pytest.approx(2 / (2 * 0.5))


def test_turnover_window_and_bad_input():
    t = np.arange(0.0, 7201.0, 60.0)
    c = np.zeros((len(t), 3), dtype=np.int8)
    c[:, 0] = SIDE
    c[t >= 1800, 0] = INTERIOR  # before the window: not counted
    out = turnover(c, t, start=3600, end=7200)
    assert out["transitions_per_bird_hour"] == 0.0
    assert math.isnan(out["perimeter_renewed"])  # no perimeter at the end
    with pytest.raises(ValueError, match="classes"):
        turnover(np.zeros((3, 2)), t[:3])
    with pytest.raises(ValueError, match="codes in"):
        turnover(np.full((3, 2), 7), t[:3])
    with pytest.raises(ValueError, match="times"):
        turnover(c, t[::-1])
    with pytest.raises(ValueError, match="min_dwell"):
        turnover(c, t, min_dwell=-1.0)
    with pytest.raises(ValueError, match="window"):
        turnover(c, t, start=100.0, end=50.0)


# ----------------------------------------------------------------- residence
def test_residence_times_of_constructed_stays_with_censoring():
    t = np.arange(0.0, 101.0, 10.0)  # 11 frames
    c = np.full((len(t), 2), SIDE, dtype=np.int8)
    c[2:5, 0] = INTERIOR   # frames 2-4: from t = 20 to t = 50 -> 30 s, complete
    c[8:, 0] = INTERIOR    # frames 8-10: 80 to 100 -> 20 s, censored at the end
    c[:, 1] = INTERIOR     # the whole window, censored
    d, cen = residence_times(c, t, [INTERIOR])
    np.testing.assert_allclose(d, [30.0, 20.0, 100.0])
    np.testing.assert_array_equal(cen, [False, True, True])
    d, _ = residence_times(c, t, [WINDWARD])
    assert d.size == 0
    with pytest.raises(ValueError, match="codes"):
        residence_times(c, t, [9])


# ----------------------------------------------------------------- TNZ time
def test_tnz_time_by_period_counts_seconds_per_hour():
    t = np.arange(0.0, 7201.0, 60.0)
    w = np.full((len(t), 3), -20.0)
    w[(t >= 600) & (t < 1200), 0] = 0.0        # exactly 10 min in the first hour
    w[(t >= 3600) & (t < 3900), 1] = 0.0       # 5 min in the second
    w[:, 2] = 5.0                              # always warm
    starts, share, secs = tnz_time_by_period(w, t)
    np.testing.assert_allclose(starts, [0.0, 3600.0])
    np.testing.assert_allclose(secs[0], [600.0, 0.0, 3600.0])
    np.testing.assert_allclose(secs[1], [0.0, 300.0, 3600.0])
    np.testing.assert_allclose(share, [2 / 3, 1 / 3])
    with pytest.raises(ValueError, match="t_wc"):
        tnz_time_by_period(w[:, 0], t)
    with pytest.raises(ValueError, match="period"):
        tnz_time_by_period(w, t, period=0.0)


# ----------------------------------------------------------------- flow round the edge
def test_a_rigid_rotation_has_its_tangential_speed_and_no_leeward_flow():
    disc = hex_disc(0.6, 3.0)
    omega = 0.01  # rad/s
    t = np.arange(0.0, 61.0, 1.0)
    traj = np.stack([rotate(disc, omega * tk) + [10.0, 5.0] for tk in t])
    classes, cen = class_history(traj)
    out = perimeter_flow(traj, t, classes, cen)
    perim = classes[:-1] > INTERIOR
    r = np.hypot(*(traj[:-1] - cen[:-1, None]).transpose(2, 0, 1))[perim]
    # the chord of a rotation by ωΔt (Δt = 1 s): tangential r sin(ωΔt), radial -r (1 - cos(ωΔt)), per Δt
    assert out["rotation_m_s"] == pytest.approx(r.mean() * math.sin(omega), rel=1e-9)
    assert out["radial_m_s"] == pytest.approx(-r.mean() * (1 - math.cos(omega)), rel=1e-9)
    assert abs(out["leeward_flow_m_s"]) < 0.05 * omega * r.mean()  # the two flanks cancel


def test_birds_sliding_round_both_flanks_flow_leeward():
    # a ring of birds, each moving at speed s along the circle away from the windward point
    n, radius, s = 72, 4.0, 0.05
    theta = np.linspace(0, 2 * math.pi, n, endpoint=False) + 0.01  # none exactly on the axis
    t = np.array([0.0, 1.0])
    sgn = np.sign(np.sin(theta))
    th1 = theta - sgn * s / radius  # angle measured from +x: leeward is θ = 0, windward θ = π
    ring0 = radius * np.column_stack([np.cos(theta), np.sin(theta)])
    ring1 = radius * np.column_stack([np.cos(th1), np.sin(th1)])
    traj = np.stack([ring0, ring1])
    classes = np.full((2, n), SIDE, dtype=np.int8)
    cen = np.zeros((2, 2))
    out = perimeter_flow(traj, t, classes, cen)
    assert out["leeward_flow_m_s"] == pytest.approx(s, rel=1e-3)
    assert abs(out["rotation_m_s"]) < 1e-12
    # the same motion against a wind from the east is a flow toward windward
    assert perimeter_flow(traj, t, classes, cen, wind_direction=(-1.0, 0.0))["leeward_flow_m_s"] == \
        pytest.approx(-s, rel=1e-3)
    with pytest.raises(ValueError, match="centroids"):
        perimeter_flow(traj, t, classes, cen[:1])


# ----------------------------------------------------------------- drift
def test_a_uniform_drift_has_its_speed_and_direction():
    disc = hex_disc(0.6, 3.0)
    v = np.array([0.003, 0.001])  # m/s
    t = np.arange(0.0, 3601.0, 60.0)
    traj = np.stack([disc + v * tk for tk in t])
    _, cen = class_history(traj)
    out = huddle_drift(cen, t)
    assert out["speed_m_s"] == pytest.approx(math.hypot(*v), rel=1e-9)
    assert out["downwind_m_s"] == pytest.approx(0.003, rel=1e-9)
    assert out["crosswind_m_s"] == pytest.approx(0.001, rel=1e-9)
    assert out["angle_to_wind_rad"] == pytest.approx(math.atan2(1, 3), rel=1e-9)
    tilted = huddle_drift(cen, t, wind_direction=(0.0, 1.0))  # wind toward +y
    assert tilted["downwind_m_s"] == pytest.approx(0.001, rel=1e-9)
    assert tilted["crosswind_m_s"] == pytest.approx(-0.003, rel=1e-9)
    with pytest.raises(ValueError, match="wind_direction"):
        huddle_drift(cen, t, wind_direction=(0.0, 0.0))


def _corner_path(turn_at: float, t: np.ndarray, speed: float = 5e-4) -> np.ndarray:
    """Centroids drifting at ``speed`` toward +x until ``turn_at``, then toward +y."""
    before = np.minimum(t, turn_at)
    return np.column_stack([speed * before, speed * (t - before)])


def test_the_drift_follows_a_turned_wind_within_its_window_and_later_by_as_much_as_it_turns_later():
    """drift_follow_time: 0 for a drift that was always downwind; for a path turning with the wind, more than
    one frame and at most the fitting window (the window then holds the new course alone); a path turning
    300 s later follows exactly 300 s later; one that never turns never follows (NaN)."""
    t = np.arange(0.0, 7201.0, 60.0)
    after = 3600.0
    toward_y = np.where((t >= after)[:, None], [0.0, 1.0], [1.0, 0.0])
    steady = np.column_stack([5e-4 * t, np.zeros_like(t)])
    assert metrics.drift_follow_time(steady, t, (1.0, 0.0), after) == 0.0
    lag = metrics.drift_follow_time(_corner_path(after, t), t, toward_y, after)
    assert 60.0 <= lag <= metrics.DRIFT_WINDOW
    later = metrics.drift_follow_time(_corner_path(after + 300.0, t), t, toward_y, after)
    assert later == pytest.approx(lag + 300.0, abs=1e-9)
    assert math.isnan(metrics.drift_follow_time(steady, t, toward_y, after))
    # only whole windows: from t = 120 s on, the first 10-min window ends at t = 600 s
    assert metrics.drift_follow_time(steady, t, (1.0, 0.0), 120.0) == pytest.approx(480.0)
    with pytest.raises(ValueError, match="centroids"):
        metrics.drift_follow_time(steady[:, :1], t, toward_y, after)
    with pytest.raises(ValueError, match="window"):
        metrics.drift_follow_time(steady, t, toward_y, after, window=0.0)


# ----------------------------------------------------------------- waves
def test_a_travelling_sine_of_speed_has_its_wave_speed():
    c, wavelength, dt, dx = 0.12, 4.0, 5.0, 0.25
    xi = np.arange(-6.0, 6.0, dx) + dx / 2
    tt = np.arange(0.0, 600.0, dt)
    k = 2 * math.pi / wavelength
    field_ = 0.01 * np.sin(k * (xi[None, :] - c * tt[:, None])) + 0.002  # plus a steady offset
    out = wave_speed(field_, dt, dx, max_lag=4, max_shift=6)  # 1.5 m < half the wavelength
    assert out["speed_m_s"] == pytest.approx(c, rel=0.02)
    assert out["peak_correlation"] > 0.9
    back = wave_speed(field_[:, ::-1], dt, dx, max_lag=4, max_shift=6)
    assert back["speed_m_s"] == pytest.approx(-c, rel=0.02)
    with pytest.raises(ValueError, match="max_lag"):
        wave_speed(field_, dt, dx, max_lag=0)
    with pytest.raises(ValueError, match="dt"):
        wave_speed(field_, 0.0, dx)


def test_along_wind_speed_field_of_a_uniform_drift_is_the_drift_speed():
    disc = hex_disc(0.6, 3.0)
    t = np.arange(0.0, 101.0, 10.0)
    traj = np.stack([disc + [0.002 * tk, 0.0] for tk in t])
    classes, cen = class_history(traj)
    mid, xi, f = along_wind_speed_field(traj, t, classes, cen, bin_width=0.5, extent=4.0)
    assert f.shape == (len(t) - 1, len(xi))
    np.testing.assert_allclose(mid, t[:-1] + 5.0)
    filled = np.isfinite(f)
    assert filled[:, np.abs(xi) < 2.5].all()
    np.testing.assert_allclose(f[filled], 0.002, rtol=1e-9)
    with pytest.raises(ValueError, match="bin_width"):
        along_wind_speed_field(traj, t, classes, cen, bin_width=-1.0)


# ----------------------------------------------------------------- many huddles
def test_huddle_count_history_sees_two_groups_merge():
    a = hex_disc(0.6, 2.0)
    t_frames = 5
    traj = []
    for k in range(t_frames):  # the second group walks toward the first and touches it at the end
        gap = 8.0 * (1 - k / (t_frames - 1)) + 4.0  # edges 1.8 m from each centre
        traj.append(np.vstack([a, a + [gap, 0.0]]))
    counts, sizes = huddle_count_history(np.stack(traj))
    np.testing.assert_array_equal(counts, [2, 2, 2, 2, 1])
    np.testing.assert_array_equal(sizes[0], [len(a), len(a)])
    np.testing.assert_array_equal(sizes[-1], [2 * len(a)])
