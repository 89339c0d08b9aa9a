"""The wind's part of a coupling step (:meth:`huddle_env.sim.simulation.Simulation._step`): the weather read at
the clock, the obstacle mask rebuilt from the bodies, and the wind re-solved round it every step or refreshed
when due (skipped while nothing the wind sees has changed, to the scene's tolerances)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from huddle_env.coupling import solid_fraction
from huddle_env.errors import NumericalInstabilityError
from huddle_env.weather import weather_at, wind_vector

if TYPE_CHECKING:
    from huddle_env.flow.wind import WindSolver
    from huddle_env.sim.simulation import Simulation


def weather_phase(sim: Simulation) -> None:
    """The weather at the clock now (huddle_env.weather): the ambient air of the heat solver (the fringe's and
    the inflow's air) at once; a changed far-field wind is marked for the next scheduled refresh, which applies
    it (:func:`apply_weather_wind`) and re-solves the wind, whatever the refresh tolerances."""
    speed, direction, temperature = weather_at(sim.weather, sim.time)  # type: ignore[arg-type]
    if temperature != sim.heat.ambient:
        sim.heat.set_ambient(temperature)
    if sim.wind is not None and (speed != sim.inflow_speed or direction != sim.wind_direction):
        sim._weather_changed = True


def apply_weather_wind(sim: Simulation) -> None:
    """The weather's wind now given to the solver, just before it is re-solved (between refreshes the wind is
    frozen, the weather's too: the field moved by the change between refreshes would blow through the
    huddle until the next one): open ice: the fringe's far field, the field shifted by the change; box: the
    west inflow's speed."""
    assert sim.wind is not None and sim.weather is not None
    speed, direction, _ = weather_at(sim.weather, sim.time)
    sim.wind_direction = direction
    set_wind(sim, sim.wind, speed, shift=True)
    sim.inflow_speed = speed
    sim._weather_changed = False


def wind_phase(sim: Simulation, dt: float) -> None:
    """The obstacle mask rebuilt from the bodies, and the wind re-solved or refreshed round it when due; an
    instability is reported on the simulation's clock."""
    solid_fraction(sim.grid, sim.positions, sim.scene.penguins.body_radius, out=sim._chi,
                   ramp_width=sim._ramp_width)
    if sim.wind is not None:
        try:
            wind_after_step(sim, dt)
        except NumericalInstabilityError as err:  # on the wind solver's clock: name the simulation's
            raise err.at(sim.time) from err


def wind_after_step(sim: Simulation, dt: float) -> None:
    """The wind's part of a coupling step (``Simulation._step``): re-solved with the new mask every step
    (``wind_refresh_interval`` = 0), or refreshed when due."""
    nm = sim.scene.numerics
    assert sim.wind is not None  # called only in a scene with wind
    if nm.wind_refresh_interval == 0.0:
        if sim._weather_changed:
            apply_weather_wind(sim)
        sim.wind.set_solid(sim._chi)
        sim.wind.advance(dt)
        sim.wind_refreshes += 1
        sim._inflow_changed = False  # re-solved every step anyway
    elif sim.time >= sim._next_refresh - 1e-9 or sim._inflow_changed:
        if sim._inflow_changed or sim._weather_changed or sees_a_change(sim):
            refresh(sim)
        else:  # nothing the wind sees has changed (to the tolerances): keep the field
            sim.wind_refreshes_skipped += 1
        while sim._next_refresh <= sim.time + 1e-9:
            sim._next_refresh += nm.wind_refresh_interval


def sees_a_change(sim: Simulation) -> bool:
    """Whether a scheduled refresh is needed: some bird moved more than ``wind_refresh_tolerance`` since
    the last one and (with ``wind_refresh_solid_tolerance`` > 0) the solid fraction changed by more than
    that fraction (``Simulation.solid_change``); a tolerance of 0 does not skip."""
    nm = sim.scene.numerics
    moved = float(np.max(np.abs(sim.positions - sim._refreshed_at))) if sim.n_penguins else 0.0
    if not (moved > nm.wind_refresh_tolerance or nm.wind_refresh_tolerance == 0.0):
        return False
    return nm.wind_refresh_solid_tolerance == 0.0 or sim.solid_change() > nm.wind_refresh_solid_tolerance


def refresh(sim: Simulation) -> None:
    """Re-solve the wind round the bodies now: the new obstacle mask, ``wind_settle_time`` of marching and
    ``wind_settle_passes`` leak-damping passes (a scheduled refresh, or a forced one)."""
    nm = sim.scene.numerics
    if sim._weather_changed:
        apply_weather_wind(sim)
    sim._inflow_changed = False
    assert sim.wind is not None  # refreshed only where there is a wind
    sim.wind.set_solid(sim._chi)
    if nm.wind_settle_time > 0:
        sim.wind.advance(nm.wind_settle_time)
    if nm.wind_settle_passes > 0:  # damp the leak through the new obstacles
        sim.wind.settle(nm.wind_settle_passes)
    sim.wind_refreshes += 1
    sim._refreshed_at[...] = sim.positions


def set_wind(sim: Simulation, wind: WindSolver, speed: float, shift: bool = False) -> None:
    """The wind's speed from now on, toward ``Simulation.wind_direction``: the west inflow (box) or the far field of
    the fringe (open ice; ``shift``: the field shifted by the change, WindSolver.set_far_field)."""
    if sim._fringe is not None:
        wind.set_far_field(wind_vector(speed, sim.wind_direction), shift=shift)
    else:
        wind.set_inflow("west", speed)
