"""Open ice: the fringe band (huddle_env.flow.fringe), its wind and air, and Scene.open_ice.

- the fringe's rate: smooth, zero outside the band, λ_max on its plateau, the strong part downstream;
- the empty open field: the uniform wind and the ambient air kept to round-off (both wind schemes);
- a fixed disc in the open field against the same disc in a long inflow/outflow channel of the same width
  (small, steady version of benchmarks/open_ice.py): drag within 3 %, wake deficit 5 D downstream within 5 %;
- the heat budget closes with the fringe's sink, both temperature schemes; the air leaving the band is ambient;
- Scene.open_ice: the birds' bounds, placement errors, a short run with no bird in the fringe, the far field
  changed by set_wind_speed, and a checkpoint that resumes bit for bit (and a box checkpoint written before
  the heat state had the fringe's sink still loads).
"""

from __future__ import annotations

import numpy as np
import pytest

from huddle_env import Scene, Simulation
from huddle_env.flow.boundaries import Inflow, Outflow, Periodic
from huddle_env.flow.fringe import Fringe, smooth_step
from huddle_env.flow.heat.solver import HeatSolver
from huddle_env.flow.wind import WindSolver
from huddle_env.sim import checkpoint

from .conftest import framed_checkpoint

PERIODIC = {s: Periodic() for s in ("west", "east", "south", "north")}


def test_fringe_rate_is_smooth_and_peaks_downstream():
    f = Fringe(start=40.0, length=20.0, strength=3.0, velocity=(5.0, 0.0))
    x = np.linspace(0.0, 70.0, 7001)
    lam = f.rate(x)
    assert np.all(lam[(x <= 40.0) | (x >= 60.0)] == 0.0)
    assert lam.max() == pytest.approx(3.0)
    assert np.all(lam >= 0.0) and np.all(lam <= 3.0)
    # plateau at λ_max from start + 0.6 L to end − 0.2 L: the strong part in the downstream half
    assert np.all(lam[(x >= 52.0) & (x <= 56.0)] == pytest.approx(3.0))
    assert x[np.argmax(lam > 1.5)] > 45.0
    # continuous, with continuous slope (no kink): the second difference stays small everywhere
    assert np.abs(np.diff(lam)).max() < 0.01 * 3.0
    assert np.abs(np.diff(lam, 2)).max() < 1e-4 * 3.0
    assert smooth_step(np.array([-1.0, 0.0, 0.5, 1.0, 2.0])).tolist() == [0.0, 0.0, 0.5, 1.0, 1.0]


def test_fringe_rejects_bad_parameters():
    with pytest.raises(ValueError, match="Fringe.length must be a finite length > 0 in m; got -1"):
        Fringe(start=0.0, length=-1.0, strength=1.0)
    with pytest.raises(ValueError, match="Fringe.strength must be a finite rate > 0 in 1/s"):
        Fringe(start=0.0, length=1.0, strength=float("nan"))
    with pytest.raises(ValueError, match="fringe: a fringe band needs every side Periodic"):
        WindSolver((20, 10), 0.5, 0.02, boundaries={"west": Inflow(5.0), "east": Outflow()},
                   fringe=Fringe(5.0, 3.0, 1.0, (5.0, 0.0)))


@pytest.mark.parametrize("advection", ["hybrid", "limited"])
def test_empty_open_field_keeps_the_far_field_to_round_off(advection):
    fringe = Fringe(start=30.0, length=10.0, strength=4.0, velocity=(5.0, 0.0))
    w = WindSolver((80, 20), 0.5, 0.02, 1.4, boundaries=PERIODIC, fringe=fringe, advection=advection)
    w.advance(30.0)
    assert np.abs(w.u - 5.0).max() <= 1e-12
    assert np.abs(w.v).max() <= 1e-12
    heat = HeatSolver(w.grid, PERIODIC, ambient=-25.0, fringe=fringe)
    heat.advance(600.0, w.u, w.v)
    assert np.abs(heat.temperature + 25.0).max() <= 1e-12
    assert heat.budget["fringe_sink"] == 0.0


def _disc_run(domain: str) -> tuple[float, float]:
    h, width, d, nu, u_inf = 0.5, 20.0, 2.0, 0.1, 5.0
    if domain == "channel":  # inflow 20 D upstream (at 6 D the drag is 2 % higher), outflow 55 D downstream
        length, x0, fringe = 150.0, 40.0, None
        bnd = {"west": Inflow(u_inf), "east": Outflow(), "south": Periodic(), "north": Periodic()}
    else:  # a 50 m field, the disc 6 D downstream of the seam; the scene's peak rate (at 2/s the drag is 3 % low)
        length, x0 = 70.0, 12.0
        bnd = PERIODIC
        fringe = Fringe(start=50.0, length=20.0, strength=Scene.open_ice().fringe_strength, velocity=(u_inf, 0.0))
    nx, ny = round(length / h), round(width / h)
    xc = (np.arange(nx) + 0.5) * h
    yc = (np.arange(ny) + 0.5) * h
    r = np.hypot(xc[:, None] - x0, yc[None, :] - 0.5 * width)
    chi = np.clip((0.5 * d - r) / h + 0.5, 0.0, 1.0)
    w = WindSolver((nx, ny), h, nu, 1.4, boundaries=bnd, solid=chi, fringe=fringe)
    w.advance(25.0)
    drag = 0.0
    wake = 0.0
    t = 0.0
    i, j = round((x0 + 5 * d) / h), round(0.5 * width / h)
    while t < 5.0 - 1e-9:
        dt = min(w.stable_time_step(), 5.0 - t)
        w.step(dt)
        t += dt
        drag += w.solid_force()[0] * dt
        wake += (1.0 - 0.5 * (w.u[i, j - 1] + w.u[i, j]) / u_inf) * dt
    return drag / t, wake / t


def test_a_disc_in_the_open_field_matches_a_long_channel():
    drag_c, wake_c = _disc_run("channel")
    drag_o, wake_o = _disc_run("open")
    assert wake_c > 0.05  # a real wake
    assert abs(drag_o / drag_c - 1.0) < 0.03
    assert abs(wake_o / wake_c - 1.0) < 0.05


@pytest.mark.parametrize("advection", ["implicit", "upwind"])
def test_heat_budget_closes_with_the_fringe_sink(advection):
    fringe = Fringe(start=30.0, length=10.0, strength=2.0, velocity=(5.0, 0.0))
    w = WindSolver((80, 20), 0.5, 0.02, 1.4, boundaries=PERIODIC, fringe=fringe)
    heat = HeatSolver(w.grid, PERIODIC, ambient=-25.0, fringe=fringe, advection=advection)
    src = np.zeros(w.grid.shape)
    src[20:24, 8:12] = 50.0
    dt = 20.0 if advection == "implicit" else heat.stable_time_step(w.u, w.v)
    for _ in range(40 if advection == "implicit" else 400):
        heat.step(dt, w.u, w.v, src)
    b = heat.budget
    assert b["fringe_sink"] > 0.5 * b["released"]
    assert abs(b["residual"]) < 1e-9 * b["released"]
    # the air the band returns to the field (its first column) is ambient to well within 0.05 K
    assert np.abs(heat.temperature[0] + 25.0).max() < 0.05


def test_open_ice_scene_and_its_bounds():
    s = Scene.open_ice()
    assert s.name == "open_ice" and s.domain_kind == "open_ice"
    assert s.length_x == pytest.approx(100.0 + s.fringe_length) and s.length_y == 50.0
    assert s.domain.physical_length == pytest.approx(100.0)
    m = s.open_boundary_margin
    assert s.domain.body_bounds(s.body_radius) == (m, 100.0 - m, m, 50.0 - m)
    assert Scene.preset("open_ice", n_penguins=20).n_penguins == 20
    # the box keeps its bounds
    p = Scene.paper()
    assert p.domain.body_bounds(p.body_radius) == (2.0, 98.0, 0.25, 49.75)
    with pytest.raises(ValueError, match="placement_region .* must lie within .* on open ice"):
        Scene.open_ice(placement_region=(20.0, 110.0, 10.0, 40.0))
    with pytest.raises(ValueError, match="placement: 'wall' needs a wall or an inflow; open ice has neither"):
        Scene.open_ice(placement="wall")
    with pytest.raises(ValueError, match="fringe_length = 130.0 m leaves no physical field on open ice"):
        Scene.open_ice(fringe_length=130.0, length_x=128.0)
    with pytest.raises(ValueError, match="side_walls: 'noslip' has no meaning on open ice"):
        Scene.open_ice(side_walls="noslip")
    with pytest.raises(ValueError, match="domain_kind: 'sea' is not allowed"):
        Scene.open_ice(domain_kind="sea")


def _small_open_ice(**kw):
    return Scene.open_ice(n_penguins=30, numerics="quick", length_y=30.0, fringe_length=20.0, length_x=60.0,
                          placement_region=(10.0, 30.0, 8.0, 22.0), **kw)


def test_a_short_open_ice_run_keeps_birds_out_of_the_fringe_and_the_inflow_ambient():
    scene = _small_open_ice()
    sim = Simulation(scene, seed=0)
    x0, x1, y0, y1 = scene.domain.body_bounds(scene.body_radius)
    for _ in range(5):
        sim.run(until=sim.time + 60.0)
        p = sim.positions
        assert p[:, 0].min() > x0 and p[:, 0].max() < x1 and p[:, 1].min() > y0 and p[:, 1].max() < y1
        assert np.abs(sim.heat.temperature[0] - scene.air_temperature).max() < 0.05
    b = sim.heat.budget
    assert b["fringe_sink"] > 0.0
    assert abs(b["residual"]) < 1e-9 * b["released"]
    sim.set_wind_speed(3.0)
    assert sim.wind.far_field == (3.0, 0.0)
    with pytest.raises(ValueError, match="positions must keep every body inside the physical field"):
        Simulation(scene, positions=np.column_stack([np.full(30, 50.0), np.linspace(5, 25, 30)]))


def test_open_ice_checkpoint_resumes_bit_for_bit(tmp_path):
    sim = Simulation(_small_open_ice(), seed=1)
    sim.run(until=60.0)
    sim.set_wind_speed(4.0)
    path = sim.save(tmp_path / "open.ck")
    back = Simulation.load(path)
    assert back.wind.far_field == (4.0, 0.0)
    assert back.heat.budget == sim.heat.budget
    sim.run(until=120.0)
    back.run(until=120.0)
    assert np.array_equal(sim.positions, back.positions)
    assert np.array_equal(sim.heat.temperature, back.heat.temperature)
    assert np.array_equal(sim.wind.u, back.wind.u)
    assert sim.heat.budget == back.heat.budget


def test_a_box_checkpoint_without_the_fringe_sink_still_loads(tmp_path):
    """A box checkpoint whose heat state has no fringe sink (as written before open ice) loads, with 0."""
    sim = Simulation(Scene.training(n_penguins=4, numerics="fast"), seed=0)
    sim.run(until=10.0)
    meta, arrays = checkpoint._state(sim)
    del meta["heat"]["fringe"]  # the heat state as it was before open ice
    data = framed_checkpoint(meta, arrays)
    (tmp_path / "old.ck").write_bytes(data)
    back = Simulation.load(tmp_path / "old.ck")
    assert back.heat.budget["fringe_sink"] == 0.0
    assert np.array_equal(back.positions, sim.positions)
