"""Tests of huddle_env.analysis: huddles, hull and ellipse, classes, TNZ fraction, radial profile, summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from huddle_env import analysis as metrics
from huddle_env.analysis import (
    CLASS_NAMES,
    classify_positions,
    find_huddles,
    huddle_radius,
    huddle_summary,
    hull_area,
    perimeter_mask,
    radial_profile,
    second_moment_ellipse,
    tnz_fraction,
)
from huddle_env.colony.placement import hex_lattice


def hex_patch(spacing: float, ncols: int, nrows: int) -> np.ndarray:
    r, c = np.meshgrid(np.arange(nrows), np.arange(ncols), indexing="ij")
    return np.stack([(c + 0.5 * (r % 2)) * spacing, r * spacing * math.sqrt(3) / 2], axis=-1).reshape(-1, 2)


def test_two_separated_lattices_are_two_huddles():
    a = hex_lattice(0.6, radius=3.0)
    b = hex_lattice(0.6, radius=2.0, centre=(12.0, 1.0))
    stray = np.array([[40.0, 40.0], [40.5, 40.0]])  # a pair: below min_members
    x = np.vstack([b, a, stray])
    huddles = find_huddles(x)
    assert [h["n_members"] for h in huddles] == [len(a), len(b)]
    np.testing.assert_array_equal(huddles[0]["members"], np.arange(len(b), len(b) + len(a)))
    np.testing.assert_array_equal(huddles[1]["members"], np.arange(len(b)))
    np.testing.assert_allclose(huddles[0]["centroid_m"], a.mean(axis=0))
    assert len(find_huddles(x, min_members=2)) == 3
    # a body-wide gap (1.0 m between centres) separates; 0.9 m links
    line = np.array([[0.0, 0.0], [0.6, 0.0], [1.2, 0.0], [2.2, 0.0], [2.8, 0.0], [3.4, 0.0]])
    assert [h["n_members"] for h in find_huddles(line)] == [3, 3]
    line[3:, 0] -= 0.1
    assert [h["n_members"] for h in find_huddles(line)] == [6]
    with pytest.raises(ValueError, match="contact_distance"):
        find_huddles(x, contact_distance=-1.0)
    with pytest.raises(ValueError, match="min_members"):
        find_huddles(x, min_members=0)
    assert find_huddles(np.zeros((0, 2))) == []


def test_hull_area_of_known_lattices():
    g = np.stack(np.meshgrid(np.arange(10) * 0.5, np.arange(7) * 0.5), axis=-1).reshape(-1, 2)
    np.testing.assert_allclose(hull_area(g), (9 * 0.5) * (6 * 0.5))
    # hexagonal patch with an even number of rows: hull is a parallelogram-cut rectangle
    a = 0.6
    p = hex_patch(a, 20, 10)
    width, height = 19 * a, 9 * a * math.sqrt(3) / 2
    # odd rows are shifted by a/2: the hull is the (19.5 a x height) rectangle
    # less two corner triangles of legs a/2 and one row pitch
    pitch = a * math.sqrt(3) / 2
    np.testing.assert_allclose(hull_area(p), (width + a / 2) * height - (a / 2) * pitch, rtol=1e-12)
    assert hull_area(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])) == 0.0
    assert hull_area(np.array([[0.0, 0.0], [1.0, 1.0]])) == 0.0


def test_density_of_hexagonal_patch():
    a = 0.62
    number_density = 2 / (math.sqrt(3) * a**2)
    for radius in (4.0, 8.0):
        disc = hex_lattice(a, radius=radius)
        h = find_huddles(disc)[0]
        # the hull runs through the rim centres, excluding about half a spacing
        # of rim: density exceeds the number density by ~ a/R
        rel = h["density_per_m2"] / number_density - 1
        assert 0 < rel < 1.6 * a / radius
    assert math.isnan(find_huddles(np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]))[0]["density_per_m2"])


def test_ellipse_axes_of_filled_ellipse():
    rng = np.random.default_rng(0)
    a, b, theta = 4.5, 3.625, 0.3  # the article's 9 m x 7.25 m huddle
    n = 20000
    r = np.sqrt(rng.uniform(0, 1, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    u = np.stack([a * r * np.cos(phi), b * r * np.sin(phi)], axis=1)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    x = u @ rot.T + 7.0
    major, minor, angle = second_moment_ellipse(x)
    np.testing.assert_allclose([major, minor], [2 * a, 2 * b], rtol=0.02)
    assert abs(angle - theta) < 0.05
    # and on a lattice filling the ellipse (at 0.6 m spacing the rows cut the
    # minor axis 3.6 % short; at 0.3 m 1.6 %)
    g = hex_lattice(0.3, radius=10.0)
    g = g[(g[:, 0] / a) ** 2 + (g[:, 1] / b) ** 2 <= 1]
    h = metrics.huddle_stats(g, np.arange(len(g)))
    np.testing.assert_allclose(h["ellipse_axes_m"], [2 * a, 2 * b], rtol=0.03)
    np.testing.assert_allclose(h["ellipse_area_m2"], math.pi * a * b, rtol=0.05)
    np.testing.assert_allclose(h["aspect_ratio"], a / b, rtol=0.03)


def test_classification_of_disc_in_wind():
    a = 0.6
    disc = hex_lattice(a, radius=4.0, centre=(10.0, 5.0))
    members = np.arange(len(disc))
    codes, names = classify_positions(disc, members, wind_direction=(1.0, 0.0))
    assert names == CLASS_NAMES == ("interior", "windward", "leeward", "side")
    rel = disc - disc.mean(axis=0)
    r = np.hypot(*rel.T)
    # the centre is interior; the westmost points windward, the eastmost leeward
    assert np.all(codes[r < 2.0] == metrics.INTERIOR)
    west = rel[:, 0] <= rel[:, 0].min() + 1e-9
    east = rel[:, 0] >= rel[:, 0].max() - 1e-9
    assert np.all(codes[west] == metrics.WINDWARD)
    assert np.all(codes[east] == metrics.LEEWARD)
    north = rel[:, 1] >= rel[:, 1].max() - 1e-9
    assert np.all(codes[north] == metrics.SIDE)
    # the perimeter is the rim: every perimeter bird lies in the outer ring
    perim = codes != metrics.INTERIOR
    assert r[perim].min() > 4.0 - 2 * a
    assert perim.sum() < 0.5 * len(disc)
    # wind from the south (toward +y) swaps the roles
    codes_n, _ = classify_positions(disc, members, wind_direction=(0.0, 2.0))
    assert np.all(codes_n[north] == metrics.LEEWARD)
    assert np.all(codes_n[west] == metrics.SIDE)


def test_perimeter_rule_details():
    g = hex_lattice(0.6, radius=3.0)
    centre = int(np.argmin(np.hypot(*g.T)))
    holey = np.delete(g, centre + 1, axis=0)  # a vacancy next to the centre
    mask = perimeter_mask(holey, np.arange(len(holey)))
    assert not mask[centre]  # a 120° gap beside a vacancy is not the perimeter
    assert perimeter_mask(np.array([[0.0, 0.0]]), [0]).all()
    assert perimeter_mask(np.array([[0.0, 0.0], [0.6, 0.0]]), [0, 1]).all()
    # random dense packing: hull vertices are always perimeter
    from scipy.spatial import ConvexHull

    from huddle_env.colony import sph

    rng = np.random.default_rng(1)
    x = sph.resolve_overlaps(rng.uniform(0, 6, (100, 2)) * 0.7)
    mask = perimeter_mask(x, np.arange(len(x)))
    assert mask[ConvexHull(x).vertices].all()


def test_tnz_fraction():
    assert tnz_fraction(np.array([-20.0, -10.0, 0.0, 20.0, 25.0])) == pytest.approx(0.6)
    assert tnz_fraction([-5.0, -15.0], lower=-20.0) == 1.0
    assert math.isnan(tnz_fraction(np.zeros(0)))


def test_radial_profile_of_linear_function():
    g = hex_lattice(0.3, radius=5.0, centre=(2.0, -1.0))
    rr = np.hypot(*(g - (2.0, -1.0)).T)
    values = 3.0 + 2.0 * rr  # linear in r
    R = 5.0
    centres, means, counts = radial_profile(g, values, (2.0, -1.0), R, bins=5)
    np.testing.assert_allclose(centres, [0.1, 0.3, 0.5, 0.7, 0.9])
    assert counts.sum() == len(g)
    # the mean of a linear function over a ring is its value at the area-weighted mean radius
    edges = np.linspace(0, 1, 6) * R
    ring_mean_r = 2 / 3 * (edges[1:] ** 3 - edges[:-1] ** 3) / (edges[1:] ** 2 - edges[:-1] ** 2)
    np.testing.assert_allclose(means, 3.0 + 2.0 * ring_mean_r, rtol=0.02)
    c2, m2, n2 = radial_profile(g, values, (2.0, -1.0), 2.5, bins=[0.0, 1.0])
    assert n2[0] == np.sum(rr <= 2.5)
    _, m3, n3 = radial_profile(np.array([[2.0, -1.0]]), [7.0], (2.0, -1.0), R, bins=4)
    assert np.isnan(m3[1:]).all() and n3[0] == 1
    with pytest.raises(ValueError, match="radius"):
        radial_profile(g, values, (0.0, 0.0), 0.0)


def test_huddle_radius():
    disc = hex_lattice(0.6, radius=4.0)
    assert huddle_radius(disc, np.arange(len(disc)), "max") == pytest.approx(np.hypot(*disc.T).max())
    assert 3.4 < huddle_radius(disc, np.arange(len(disc))) < 4.0
    with pytest.raises(ValueError, match="method"):
        huddle_radius(disc, np.arange(len(disc)), "median")


def test_huddle_summary_values():
    disc = hex_lattice(0.6, radius=4.0)
    loner = np.array([[30.0, 0.0]])
    x = np.vstack([disc, loner])
    n = len(x)
    t_wc = np.where(np.arange(n) < len(disc), -5.0, -30.0)
    t_exp = np.where(np.hypot(*x.T) < 2.0, 5.0, -20.0)
    heat = 0.104 * (37.7 - t_wc)
    s = huddle_summary(x, t_wc, t_exp, heat, wind_direction=(1.0, 0.0))
    assert all(isinstance(v, float) for v in s.values())
    assert s["n_huddles"] == 1.0
    assert s["tnz_fraction"] == pytest.approx(len(disc) / n)
    assert s["fraction_in_largest"] == pytest.approx(len(disc) / n)
    assert s["largest_n_members"] == len(disc)
    assert s["interior_t_exp"] > -20.0
    assert s["n_windward"] > 0 and s["n_leeward"] > 0
    assert s["n_interior"] + s["n_windward"] + s["n_leeward"] + s["n_side"] == len(disc)
    assert s["windward_t_wc"] == -5.0
    empty = huddle_summary(loner, [-30.0], [-30.0], [7.0])
    assert empty["n_huddles"] == 0.0 and math.isnan(empty["largest_area_m2"])
    with pytest.raises(ValueError, match="t_exp"):
        huddle_summary(x, t_wc, t_exp[:-1], heat)


def test_a_scenes_huddles_link_at_four_of_its_body_radii():
    """Two rows of birds 0.9 m apart along a row and 1.6 m between the rows are one huddle for birds of radius
    0.5 m (link 2 m) and two for the default 0.25 m (link 1 m): Simulation.metrics links at the scene's body
    radius, not the default's."""
    from huddle_env import Scene, Simulation

    assert metrics.huddle_contact_distance(0.5) == 2.0 == 4 * 0.5
    assert metrics.HUDDLE_CONTACT_DISTANCE == metrics.huddle_contact_distance(Scene().penguins.body_radius)
    row = np.arange(6) * 0.9
    x = np.concatenate([np.column_stack([5.0 + row, np.full(6, 8.0)]), np.column_stack([5.0 + row, np.full(6, 9.6)])])
    for radius, n_huddles in ((0.25, 2), (0.5, 1)):
        scene = Scene.training(n_penguins=12, body_radius=radius, wind_speed=0.0)
        sim = Simulation(scene, seed=0, positions=x)
        assert sim.metrics()["n_huddles"] == n_huddles, radius
        assert len(metrics.find_huddles(x, metrics.huddle_contact_distance(radius))) == n_huddles
