"""The compiled exposure pass (huddle_env.coupling.ring_wind) against its composition of public functions."""

import numpy as np
import pytest


def test_ring_wind_equals_sampling_the_ring_and_averaging():
    """The compiled exposure pass = exposure_ring + WindSolver.sample + sample_cells + ring_average."""
    from huddle_env import Scene, Simulation
    from huddle_env.coupling import (
        exposure_ring,
        ring_average,
        ring_offset_cells,
        ring_offsets,
        ring_wind,
        sample_cells,
    )

    # a ring 1 m out: the clump's inner birds read it inside the clump (sheltered), the outer ones outside
    sim = Simulation(Scene.training(n_penguins=30, placement="clump", exposure_offset=1.0), seed=4)
    sim.run(until=20.0)
    p = sim.scene.penguins
    x = np.vstack([sim.positions, [[0.1, 0.1], [39.9, 19.9]]])  # and two points by the corners (clamped)
    cells = ring_offset_cells(p.exposure_offset, sim.grid.spacing)
    ring = exposure_ring(x, p.body_radius, sim.grid.spacing, offset_cells=cells)
    vel = sim.wind.sample(ring)
    chi = sample_cells(sim.grid, sim.solid, ring)
    want_v = np.stack([ring_average(vel[:, 0], chi), ring_average(vel[:, 1], chi)], axis=1)
    want_s = ring_average(np.hypot(vel[:, 0], vel[:, 1]), chi)
    up, vp = sim.wind.padded_faces()
    got_v, got_s = ring_wind(sim.grid, x, ring_offsets(p.body_radius, sim.grid.spacing, offset_cells=cells),
                             up, vp, sim.solid)
    assert want_s.max() > 1.0 and (want_s < 0.5).any()  # open and sheltered birds both present
    np.testing.assert_allclose(got_v, want_v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got_s, want_s, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sim.exposure_wind_speed, got_s[:-2], rtol=0, atol=0)


def test_solid_fraction_ramp_integral_and_grid_independence():
    """A disc's χ integrates to π r² + π w²/12 (the linear ramp of width w, exact), and with the ramp
    in metres χ at a point is the same on every grid finer than it; narrower than a cell, one cell."""
    import math

    from huddle_env.coupling import solid_fraction
    from huddle_env.flow.grid import Grid

    r, w = 0.25, 0.5
    fine = Grid((200, 200), 0.01)
    chi = solid_fraction(fine, np.array([[1.003, 0.997]]), r, ramp_width=w)
    np.testing.assert_allclose(chi.sum() * 0.01 ** 2, math.pi * (r * r + w * w / 12.0), rtol=2e-4)
    # the same metric profile on Δ = 0.125 and 0.0625 m: the coarse grid's centres are fine-grid centres
    x = np.array([[3.1, 2.9], [3.6, 3.3]])
    coarse = solid_fraction(Grid((48, 48), 0.125), x, r, ramp_width=w)
    finer = solid_fraction(Grid((96, 96), 0.0625), x, r, ramp_width=w)
    # coarse centre (i + 1/2) 0.125 = fine centre (2i + 1/2) 0.0625 + 0.03125: compare at the distance of each
    d_c = np.hypot(*np.meshgrid((np.arange(48) + 0.5) * 0.125 - 3.1, (np.arange(48) + 0.5) * 0.125 - 2.9, indexing="ij"))
    one = solid_fraction(Grid((48, 48), 0.125), x[:1], r, ramp_width=w)
    np.testing.assert_allclose(one, np.clip(0.5 + (r - d_c) / w, 0.0, 1.0), rtol=0, atol=1e-12)
    assert abs(coarse.sum() * 0.125 ** 2 - finer.sum() * 0.0625 ** 2) < 1e-3 * coarse.sum() * 0.125 ** 2
    # wider than the ramp: one cell, as with ramp_width = 0
    g = Grid((20, 20), 1.0)
    np.testing.assert_array_equal(solid_fraction(g, x, r, ramp_width=w), solid_fraction(g, x, r))
    with pytest.raises(ValueError, match="ramp_width"):
        solid_fraction(g, x, r, ramp_width=-0.1)


def test_ring_offset_in_metres_with_a_two_cell_floor():
    from huddle_env.coupling import ring_offset_cells

    assert ring_offset_cells(1.0, 0.5) == 2.0
    assert ring_offset_cells(1.0, 0.25) == 4.0
    assert ring_offset_cells(1.0, 0.125) == 8.0
    assert ring_offset_cells(1.0, 1.0) == 2.0  # never inside the one-cell halo
    assert ring_offset_cells(0.0, 0.25) == 2.0
    with pytest.raises(ValueError, match="offset"):
        ring_offset_cells(-1.0, 0.5)


@pytest.mark.parametrize("spacing", [0.5, 0.25, 0.125, 0.0625])
def test_penalised_faces_reach_the_same_distance_on_every_grid(spacing):
    """With the ramp of ramp_width_for_reach, the faces the wind penalises (χ_face = mean of its two cells)
    end within one cell inside r + reach, r + reach itself never crossed, on every grid with 2·reach ≥ 2Δ."""
    from huddle_env.coupling import ramp_width_for_reach, solid_fraction
    from huddle_env.flow.grid import Grid

    r, reach = 0.25, 0.5
    n = int(round(4.0 / spacing))
    g = Grid((n, n), spacing)
    centre = np.array([[2.0 + 0.3 * spacing, 2.0 - 0.2 * spacing]])
    chi = solid_fraction(g, centre, r, ramp_width=ramp_width_for_reach(reach, spacing))
    cu = 0.5 * (chi[:-1, :] + chi[1:, :])  # interior x faces at (i Δ, (j + 1/2) Δ), i = 1 .. n-1
    fx, fy = np.meshgrid(np.arange(1, n) * spacing, (np.arange(n) + 0.5) * spacing, indexing="ij")
    d = np.hypot(fx - centre[0, 0], fy - centre[0, 1])[cu > 0]
    assert d.max() < r + reach
    assert d.max() > r + reach - spacing
    assert ramp_width_for_reach(0.0, spacing) == spacing  # 0: the one-cell ramp
    with pytest.raises(ValueError, match="reach"):
        ramp_width_for_reach(-0.5, spacing)
