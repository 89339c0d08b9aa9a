"""A simulation's state as data: what evolves, by component (:func:`state_dict`), put back into a simulation
rebuilt from its scene (:func:`load`) with the loaded values checked against what a fresh run keeps
(:func:`check_loaded_values`). :mod:`huddle_env.sim.checkpoint` writes and reads it."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from huddle_env.colony.placement import check_positions
from huddle_env.coupling import solid_fraction
from huddle_env.flow.fringe import Fringe
from huddle_env.weather import check_schedule, wind_vector

if TYPE_CHECKING:
    from huddle_env.sim.simulation import Simulation

#: per-penguin arrays that are state: attribute -> trailing shape
STATE_ARRAYS = {"positions": (2,), "velocities": (2,), "energy_lost": (), "distance_walked": (),
                "last_step_energy": (), "last_step_distance": (), "_heat_pending": (),
                "air_at_penguins": (), "wind_at_penguins": (2,), "exposure_wind_speed": (), "t_exp": (),
                "t_wc": (), "heat_loss": (), "_relocation_dir": (2,)}

#: the exposure arrays, which follow from the positions, the air and the wind (``Simulation._update_exposure``)
EXPOSURE = ("air_at_penguins", "wind_at_penguins", "exposure_wind_speed", "t_exp", "t_wc", "heat_loss")


def state_dict(sim: Simulation) -> dict[str, tuple[dict | None, dict[str, np.ndarray]]]:
    """The whole state that evolves, by component: ``{"simulation", "heat", "wind", "bodies"}`` -> (JSON scalars,
    arrays); the wind's is ``(None, {})`` in a calm scene. The scene, the seed and the random stream are the
    caller's to store (:mod:`huddle_env.sim.checkpoint` does). What follows from the scene is not included."""
    wind = sim.wind
    scalars = {"time": float(sim.time), "n_steps": int(sim.n_steps), "wind_refreshes": int(sim.wind_refreshes),
               "wind_refreshes_skipped": int(sim.wind_refreshes_skipped),
               "inflow_speed": float(sim.inflow_speed), "inflow_changed": bool(sim._inflow_changed),
               "heat_count": int(sim._heat_count), "wind_direction": float(sim.wind_direction),
               "weather_changed": bool(sim._weather_changed),
               "weather": None if sim.weather is None else [list(row) for row in sim.weather],
               "next_refresh": None if wind is None else float(sim._next_refresh),
               "frame_offset_x": float(sim.frame_offset[0]), "frame_offset_y": float(sim.frame_offset[1]),
               "frame_shifts": int(sim.frame_shifts)}
    arrays = {name.lstrip("_"): getattr(sim, name) for name in STATE_ARRAYS}
    arrays["relocating"] = sim.relocating.astype(np.float64)  # STAYING / WALKING / PUSHING (colony.relocation)
    if wind is not None:
        arrays["refreshed_at"] = sim._refreshed_at
    return {"simulation": (scalars, arrays), "heat": sim.heat.state_dict(),
            "wind": (None, {}) if wind is None else wind.state_dict(), "bodies": sim._bodies.state_dict()}


def load(sim: Simulation, rng_state: dict, state: dict[str, tuple[dict | None, dict[str, Any]]],
         start_fringe: Fringe | None) -> None:
    """Give ``sim`` (built from its scene: ``Simulation._assemble``) a :func:`state_dict` and the random
    generator's ``bit_generator.state`` (PCG64); ``start_fringe``: the scene's fringe band at t = 0 (None on the
    box). Values are checked where a component needs them to be (positions inside the domain, relocation
    states, the wind's forces against its mask, :func:`check_loaded_values`): ValueError otherwise; the types
    and shapes are the caller's to check."""
    from huddle_env.colony.relocation import PUSHING, STAYING, WALKING

    scalars, arrays = state["simulation"]
    assert scalars is not None  # only a calm scene's wind has no scalars
    for name in ("positions", "refreshed_at"):
        if name in arrays:
            check_positions(sim.scene, arrays[name], name)
    origin = state["bodies"][1]["verlet_origin"]
    if len(origin):
        check_positions(sim.scene, origin, "verlet_origin")
    sim.rng = np.random.default_rng()
    sim.rng.bit_generator.state = rng_state
    for name in STATE_ARRAYS:
        setattr(sim, name, arrays[name.lstrip("_")])
    states = arrays["relocating"]
    if not np.all(np.isin(states, (STAYING, WALKING, PUSHING))):
        raise ValueError(f"relocating: every entry must be {STAYING}, {WALKING} or {PUSHING} "
                         "(staying, walking, pushing)")
    sim.relocating = states.astype(np.int8)
    sim.time, sim.n_steps = scalars["time"], scalars["n_steps"]
    sim.wind_refreshes, sim.wind_refreshes_skipped = scalars["wind_refreshes"], scalars["wind_refreshes_skipped"]
    sim.inflow_speed, sim._inflow_changed = scalars["inflow_speed"], scalars["inflow_changed"]
    sim._heat_count = scalars["heat_count"]
    sim.frame_offset = np.array([scalars["frame_offset_x"], scalars["frame_offset_y"]])
    sim.frame_shifts = scalars["frame_shifts"]
    sim.wind_direction, sim._weather_changed = scalars["wind_direction"], scalars["weather_changed"]
    sim.weather = None
    if scalars["weather"] is not None:
        from huddle_env.scene import AIR_TEMPERATURE_RANGE, MAX_WIND_SPEED
        sim.weather = check_schedule(scalars["weather"], (0.0, MAX_WIND_SPEED), AIR_TEMPERATURE_RANGE)
    if (sim.weather is None) != (sim.scene.air.weather is None) or \
            (isinstance(sim.scene.air.weather, tuple) and sim.weather != sim.scene.air.weather):
        raise ValueError("weather: the stored schedule is not the scene's (None exactly when the scene has no "
                         "weather; the scene's own schedule when it names one)")
    sim._recording = None
    sim._density = None
    solid_fraction(sim.grid, sim.positions, sim.scene.penguins.body_radius, out=sim._chi, ramp_width=sim._ramp_width)
    sim.wind = None
    wind_scalars, wind_arrays = state["wind"]
    if wind_scalars is not None:
        try:
            wind = sim._make_wind(wind_arrays["chi"])  # the mask the wind last saw (validated in [0, 1] there)
            if sim.inflow_speed != sim.scene.air.wind_speed or (start_fringe is not None and wind_vector(
                    sim.inflow_speed, sim.wind_direction) != start_fringe.velocity):
                # set_wind_speed or the weather since the start
                sim._set_wind(wind, sim.inflow_speed)
        except ValueError as err:
            raise ValueError(f"wind: {err}") from None
        wind.load_state_dict(wind_scalars, wind_arrays)
        sim.wind = wind
        sim._next_refresh = scalars["next_refresh"]
        sim._refreshed_at = arrays["refreshed_at"]
    heat_scalars, heat_arrays = state["heat"]
    body_scalars, body_arrays = state["bodies"]
    assert heat_scalars is not None and body_scalars is not None
    sim.heat.load_state_dict(heat_scalars, heat_arrays)
    sim._bodies.load_state_dict(body_scalars, body_arrays)
    check_loaded_values(sim)


def check_loaded_values(sim: Simulation) -> None:
    """The loaded arrays in the ranges a fresh run keeps (ValueError naming the first that is not): speeds
    within the walking cap and the wind solver's bound, the air within the temperatures the model holds,
    distances >= 0, no pending heat right after a temperature step, and the exposure (T_wc, heat loss, ...)
    what the loaded fields give."""
    from huddle_env.scene import THRESHOLD_RANGE

    b, nm = sim.scene.behaviour, sim.scene.numerics
    speed = np.hypot(sim.velocities[:, 0], sim.velocities[:, 1])
    if speed.size and speed.max() > b.max_speed * (1 + 1e-9):
        raise ValueError(f"velocities: a bird walks at {speed.max():.4g} m/s; max_speed is {b.max_speed} m/s")
    lo, hi = THRESHOLD_RANGE
    temp = sim.heat.temperature
    if temp.min() < lo or temp.max() > hi:
        raise ValueError(f"heat_temperature: the air spans {temp.min():.4g} to {temp.max():.4g} °C; "
                         f"the model holds [{lo:g}, {hi:g}] °C")
    for name in ("distance_walked", "last_step_distance"):
        if np.any(getattr(sim, name) < 0):
            raise ValueError(f"{name}: distances are >= 0 m")
    if np.any(sim.last_step_distance > b.max_speed * nm.coupling_dt * (1 + 1e-9) + 1e-9):
        raise ValueError(f"last_step_distance: more than max_speed x coupling_dt = "
                         f"{b.max_speed * nm.coupling_dt:g} m in one coupling step")
    if sim._heat_count == 0 and np.any(sim._heat_pending != 0.0):
        raise ValueError("heat_pending: heat is pending with heat_count = 0 (right after a temperature step)")
    if sim.wind is not None:
        bound = sim.wind.speed_bound()
        for name, faces in (("wind_up", sim.wind._up), ("wind_vp", sim.wind._vp)):
            if np.abs(faces).max() > bound:
                raise ValueError(f"{name}: a face speed {np.abs(faces).max():.4g} m/s is past the wind "
                                 f"solver's bound {bound:.4g} m/s")
    stored = {name: getattr(sim, name) for name in EXPOSURE}
    sim._update_exposure()
    for name, value in stored.items():
        now = getattr(sim, name)
        if not np.allclose(value, now, rtol=1e-9, atol=1e-9):
            raise ValueError(f"{name}: does not follow from the stored fields (off by up to "
                             f"{float(np.max(np.abs(value - now))):.3g}); the exposure is recomputed on load")
        setattr(sim, name, value)  # the stored values themselves: the continuation is bit for bit
