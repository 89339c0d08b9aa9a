"""The compiled exposure pass (huddle_env.coupling.ring_wind) against its composition of public functions."""

import numpy as np


def test_ring_wind_equals_sampling_the_ring_and_averaging():
    """The compiled exposure pass = exposure_ring + WindSolver.sample + sample_cells + ring_average."""
    from huddle_env import Scene, Simulation
    from huddle_env.coupling import exposure_ring, ring_average, ring_offsets, ring_wind, sample_cells

    sim = Simulation(Scene.training(n_penguins=30, placement="clump"), seed=4)
    sim.run(until=20.0)
    p = sim.scene.penguins
    x = np.vstack([sim.positions, [[0.1, 0.1], [39.9, 19.9]]])  # and two points by the corners (clamped)
    ring = exposure_ring(x, p.body_radius, sim.grid.spacing, offset_cells=p.exposure_offset_cells)
    vel = sim.wind.sample(ring)
    chi = sample_cells(sim.grid, sim.solid, ring)
    want_v = np.stack([ring_average(vel[:, 0], chi), ring_average(vel[:, 1], chi)], axis=1)
    want_s = ring_average(np.hypot(vel[:, 0], vel[:, 1]), chi)
    up, vp = sim.wind.padded_faces()
    got_v, got_s = ring_wind(sim.grid, x, ring_offsets(p.body_radius, sim.grid.spacing,
                                                       offset_cells=p.exposure_offset_cells), up, vp, sim.solid)
    assert want_s.max() > 1.0 and (want_s < 0.5).any()  # open and sheltered birds both present
    np.testing.assert_allclose(got_v, want_v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got_s, want_s, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sim.exposure_wind_speed, got_s[:-2], rtol=0, atol=0)
