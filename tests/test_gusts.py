"""Time-varying wind: ``WindSolver.set_inflow`` and ``Simulation.set_wind_speed`` (the gust hook),
and the wind's physical speed bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from huddle_env import Scene, Simulation
from huddle_env.flow.boundaries import Inflow, Outflow, Wall
from huddle_env.flow.wind import WindSolver

from .stress import TINY  # a tiny training scene with the strong drive


def _channel(u0=2.0):
    b = {"west": Inflow(u0, temperature=-20.0), "east": Outflow(), "south": Wall(slip=True), "north": Wall(slip=True)}
    return WindSolver((24, 12), 0.5, 0.02, boundaries=b, advection="limited", cfl=0.5)


def test_set_inflow_sets_the_boundary_speed_and_the_field_follows():
    w = _channel(2.0)
    w.advance(5.0)
    w.set_inflow("west", 4.0)
    assert w.boundaries["west"].temperature == -20.0  # the inflow temperature is kept
    w.advance(20.0)
    # an empty channel with slip walls: the whole field is the new inflow speed, divergence-free
    np.testing.assert_allclose(w.u, 4.0, atol=1e-8)
    assert np.abs(w.divergence()).max() < 1e-10


def test_set_inflow_takes_a_profile_per_face_and_a_callable():
    w = _channel()
    y = w.grid.y_centres
    w.set_inflow("west", np.linspace(1.0, 3.0, y.size))
    np.testing.assert_allclose(w.u[0], np.linspace(1.0, 3.0, y.size))
    w.set_inflow("west", lambda s: 1.0 + 0.1 * s)
    w.step(w.stable_time_step())
    np.testing.assert_allclose(w.u[0], 1.0 + 0.1 * y)


@pytest.mark.parametrize("side, profile, match", [
    ("up", 1.0, "side"), ("east", 1.0, "not an Inflow"), ("south", 1.0, "not an Inflow"),
    ("west", math.nan, "finite"), ("west", np.ones(5), "shape"), ("west", np.full(12, np.inf), "finite")])
def test_set_inflow_refuses_bad_input_and_changes_nothing(side, profile, match):
    w = _channel()
    before = w.u.copy()
    with pytest.raises(ValueError, match=match):
        w.set_inflow(side, profile)
    np.testing.assert_array_equal(w.u, before)
    assert w.boundaries["west"].profile == 2.0


def test_speed_bound_scales_with_the_inflow():
    w = _channel(2.0)
    assert w.speed_bound() == pytest.approx(WindSolver.SPEED_BOUND_FACTOR * 2.0)
    w.set_inflow("west", 6.0)
    assert w.speed_bound() == pytest.approx(WindSolver.SPEED_BOUND_FACTOR * 6.0)


def test_simulation_gust_hook_resolves_the_wind_at_once():
    sim = Simulation(Scene.training(n_penguins=6, **TINY), seed=0)
    sim.run(until=2.0)
    n = sim.wind_refreshes
    sim.set_wind_speed(8.0)
    sim.step()  # off the 30 s schedule: the change forces a refresh now
    assert sim.wind_refreshes == n + 1 and sim.inflow_speed == 8.0
    np.testing.assert_allclose(sim.wind.u[0], 8.0)
    mean_u = float(sim.wind.u[: sim.grid.nx // 4].mean())
    assert mean_u > 6.0  # the upstream field has followed the gust
    sim.step()
    assert sim.wind_refreshes == n + 1  # back on the schedule


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, "5", True])
def test_simulation_gust_hook_refuses_bad_speeds(bad):
    sim = Simulation(Scene.training(n_penguins=4, **TINY), seed=0)
    with pytest.raises(ValueError, match="speed"):
        sim.set_wind_speed(bad)
    assert sim.inflow_speed == sim.scene.air.wind_speed


def test_gust_hook_in_a_calm_scene_says_why_not():
    sim = Simulation(Scene.training(n_penguins=4, wind_speed=0.0, **TINY), seed=0)
    with pytest.raises(ValueError, match="calm"):
        sim.set_wind_speed(3.0)


def test_gusty_run_is_reproducible():
    def run():
        sim = Simulation(Scene.training(n_penguins=6, **TINY), seed=3)
        for _ in range(20):
            sim.set_wind_speed(5.0 * (1 + 0.5 * math.sin(2 * math.pi * sim.time / 6.0)))
            sim.step()
        return sim.positions.copy(), sim.wind.u.copy()

    (p1, u1), (p2, u2) = run(), run()
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(u1, u2)


def test_a_body_leaving_the_inflow_face_does_not_kick_the_wind():
    """A body against the inflow holds ~1e4 Pa of penalty pressure (ρU² is ~6 Pa); when it walks
    away the vacated cells get the fluid's pressure, so the next steps stay physical (before the
    refill: |u| ~ 500 m/s in one step, now refused by the speed bound)."""
    from huddle_env.coupling import solid_fraction
    from huddle_env.flow.grid import Grid

    w = _channel(2.0)
    g = Grid((24, 12), 0.5)
    w.set_solid(solid_fraction(g, np.array([[0.25, 3.0]]), 0.25))
    w.advance(3.0)
    assert w.pressure.max() > 100 * 1.0 * 2.0 ** 2  # the penalty pressure in the body
    w.set_solid(solid_fraction(g, np.array([[6.0, 3.0]]), 0.25))
    for _ in range(20):
        w.step(w.stable_time_step())
        assert max(w._umax, w._vmax) < 3 * 2.0


def test_birds_pressed_against_the_inflow_keep_the_wind_physical():
    """Every bird driven upwind into the inflow face for 2 min (what an early learned policy does):
    the cells the bodies slide out of hold ~1e5 Pa of penalty pressure; refilled from the fluid,
    the wind stays within a few times the inflow (unfilled: |u| ~ 150 m/s after 90 s and a
    NumericalInstabilityError; ``PENALTY_PRESSURE_FACTOR = inf`` shows it)."""
    from huddle_env.envs.parallel import HuddleParallelEnv

    # open_boundary_margin 0: the bodies may reach the inflow face (the solver's refill is what is tested)
    env = HuddleParallelEnv(scene="training", n_penguins=30, decision_interval=5.0, open_boundary_margin=0.0)
    env.reset(seed=0)
    peak = 0.0
    for _ in range(24):
        env.step({a: np.array([-1.0, 0.0], np.float32) for a in env.agents})
        peak = max(peak, env.sim.wind._umax, env.sim.wind._vmax)
    assert env.sim.positions[:, 0].min() < 0.3  # they did reach the inflow face
    assert peak < 5 * env.sim.inflow_speed


@pytest.mark.slow
def test_random_birds_against_the_inflow_corner_keep_the_wind_physical():
    """Random drives over a whole training episode: at 1290 s birds had trapped a fluid pocket in the
    inflow corner (~3e4 Pa); once opened it kicked |u| to ~140 m/s before the pocket refill."""
    from huddle_env.envs.parallel import HuddleParallelEnv
    from huddle_env.envs.policies import RandomPolicy

    env = HuddleParallelEnv(scene="training", n_penguins=30, open_boundary_margin=0.0)
    obs, _ = env.reset(seed=0)
    pol = RandomPolicy(0)
    peak = 0.0
    while env.agents:
        obs, *_ = env.step(pol.act(obs))
        peak = max(peak, env.sim.wind._umax, env.sim.wind._vmax)
    assert peak < 6 * env.sim.inflow_speed


def test_speed_bound_counts_the_blockage_of_a_line_across_the_wind():
    """A line of bodies across the whole channel forces the inflow through its gaps (a steady ~20x U
    here); the bound scales the inflow by side length / narrowest open cross-section."""
    sim = Simulation(Scene.training(n_penguins=60, placement="line", drive_slope=0.02), seed=0)
    bx, by = sim.wind._blockage
    assert bx > 2.0 and by < 1.1  # across the wind: blocked; along it: open
    assert sim.wind.speed_bound() == pytest.approx(WindSolver.SPEED_BOUND_FACTOR * 5.0 * bx)
    sim.run(until=10.0)  # held (was stopped by a bound without the blockage)
    assert 10 * 5.0 < max(sim.wind._umax, sim.wind._vmax) < sim.wind.speed_bound()
