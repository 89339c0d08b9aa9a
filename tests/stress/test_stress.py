"""Stability stress suite: every case of :mod:`tests.stress` (FAST ones in the default run, the rest ``slow``),
plus the step-limit and instability-report contracts."""

from __future__ import annotations

import numpy as np
import pytest

from huddle_env import Scene, Simulation
from huddle_env.errors import NumericalInstabilityError
from huddle_env.flow.grid import Grid
from huddle_env.flow.heat import HeatSolver

from . import TINY, _edge_solvers, assert_healthy, cases, run_case

CASES = cases()


@pytest.mark.parametrize("case", [c for c in CASES if c.fast], ids=lambda c: c.name)
def test_fast_case_holds(case):
    row = run_case(case)
    assert_healthy(row)


@pytest.mark.slow
@pytest.mark.parametrize("case", [
    pytest.param(c, marks=pytest.mark.xfail(strict=True, reason=c.known)) if c.known else c
    for c in CASES if not c.fast and "bypass" not in c.name], ids=lambda c: getattr(c, "name", str(c)))
def test_slow_case_holds(case):
    row = run_case(case)
    assert_healthy(row)


# ----------------------------------------------------------------- step limits and error reports


def test_scene_refuses_safety_factors_above_one():
    for name in ("wind_cfl", "heat_cfl"):
        with pytest.raises(ValueError, match=name):
            Scene.training(**{name: 1.0 + 1e-9})


def test_body_step_above_its_stable_limit_is_refused():
    scene = Scene.training(contact_stiffness=400.0, body_dt=0.5, coupling_dt=0.5)
    with pytest.raises(ValueError, match="body_dt"):
        Simulation(scene, seed=0)


def test_wind_step_just_above_the_limit_is_refused_and_changes_nothing():
    _, _, wind, _, _ = _edge_solvers()
    dt = wind.stable_time_step()
    before = wind.u.copy(), wind.v.copy(), wind.pressure.copy(), wind.time
    with pytest.raises(ValueError, match="dt"):
        wind.step(dt * (1 + 1e-9))
    np.testing.assert_array_equal(wind.u, before[0])
    np.testing.assert_array_equal(wind.v, before[1])
    np.testing.assert_array_equal(wind.pressure, before[2])
    assert wind.time == before[3]
    wind.step(dt)  # the limit itself is accepted
    assert np.all(np.isfinite(wind.u))


def test_heat_step_just_above_the_limit_is_refused_and_changes_nothing():
    _, _, wind, heat, q = _edge_solvers()
    dt = heat.stable_time_step(wind.u, wind.v)
    before = heat.temperature.copy(), heat.time, heat.budget
    with pytest.raises(ValueError, match="dt"):
        heat.step(dt * (1 + 1e-9), wind.u, wind.v, q)
    np.testing.assert_array_equal(heat.temperature, before[0])
    assert heat.time == before[1] and heat.budget == before[2]
    heat.step(dt, wind.u, wind.v, q)


def test_wind_instability_names_field_place_and_time():
    _, _, wind, _, _ = _edge_solvers()
    t = wind.time
    wind.u[17, 9] = np.nan  # what a blown-up face looks like
    with pytest.raises(NumericalInstabilityError) as info:
        wind.step(wind.stable_time_step() if np.isfinite(wind.stable_time_step()) else 1e-3)
    err = info.value
    assert err.field in ("wind u", "wind v", "pressure")
    assert err.index is not None and err.position is not None
    assert err.time > t
    for part in (err.field, "(x, y)", "t = "):
        assert part in str(err)


def test_heat_instability_names_field_place_and_time():
    grid = Grid((10, 6), 0.5)
    heat = HeatSolver(grid, {}, advection="limited", implicit_tolerance=1e-8)
    heat.temperature[4, 2] = np.inf
    with pytest.raises(NumericalInstabilityError) as info:
        heat.step(0.1, np.zeros((11, 6)), np.zeros((10, 7)))
    err = info.value
    assert err.field == "air temperature" and err.position is not None and err.time == pytest.approx(0.1)
    assert "air temperature" in str(err) and "(x, y)" in str(err)


def test_simulation_instability_names_field_place_and_time():
    sim = Simulation(Scene.training(n_penguins=4, **TINY), seed=0)
    sim.run(until=2.0)
    sim.heat.temperature[5, 5] = np.nan
    with pytest.raises(NumericalInstabilityError) as info:  # at the next temperature step at the latest
        for _ in range(sim.scene.numerics.heat_every):
            sim.step()
    assert info.value.field in ("air temperature", "penguin wind chill") and info.value.time >= 2.0
    assert "t = " in str(info.value)


def test_wind_past_its_stable_step_is_reported():
    _, _, wind, _, _ = _edge_solvers()
    # past the limit: set on the attribute, after the constructor's validation. (At cfl = 3 the limited
    # scheme still holds, |u| <= 23 m/s over 3000 steps; at 5 it blows up within ~25 steps.)
    wind.cfl = 5.0
    with pytest.raises(NumericalInstabilityError) as info:
        for _ in range(3000):
            wind.step(wind.stable_time_step())
            if wind._umax > 1e3:  # 100 x the inflow: blown up without a word
                break
    err = info.value
    assert err.field in ("wind u", "wind v") and err.time > 0 and err.position is not None
    assert abs(err.value) > wind.speed_bound() and "physical bound" in str(err)


def test_heat_past_its_stable_step_is_reported():
    _, _, wind, heat, q = _edge_solvers()
    heat.cfl = 3.0
    u, v = wind.u.copy(), wind.v.copy()
    with pytest.raises(NumericalInstabilityError):
        for _ in range(2000):
            heat.step(heat.stable_time_step(u, v), u, v, q)
            if heat.temperature.min() < heat.ambient - 1.0:
                break
