"""Weather: the schedule (huddle_env.weather), the scene's ``weather`` field, and its physics.

- the schedule: linear interpolation exact at and between rows, held after the last; CSV round trip; one-line
  errors naming the parameter, the value and what is allowed;
- the scene: the box takes direction 0 only, open ice any (with the band across y), the first row sets the
  wind and the air, 'random' draws from the run's seed within WEATHER_RANDOM and leaves the placement alone;
- the physics: an empty open field keeps the uniform wind and the ambient air to round-off at any direction
  (both wind schemes); the heat budget closes to round-off while the ambient changes (box inflow and open ice,
  both temperature schemes); a huddle under a 90° wind: the air entering the physical field stays within
  0.05 K of ambient; the far field and the ambient follow the schedule;
- the analysis follows the recorded wind direction; a checkpoint mid-turn (and of random weather) resumes bit
  for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from huddle_env import Scene, Simulation
from huddle_env.analysis import classify_positions, find_huddles
from huddle_env.analysis.trajectory import class_history, huddle_drift
from huddle_env.flow.boundaries import Inflow, Outflow, Periodic, Wall
from huddle_env.flow.fringe import Fringe
from huddle_env.flow.heat.solver import HeatSolver
from huddle_env.flow.wind import WindSolver
from huddle_env.scene import WEATHER_RANDOM
from huddle_env.weather import check_schedule, read_csv, weather_at, wind_vector, write_csv

from .conftest import framed_checkpoint

PERIODIC = {s: Periodic() for s in ("west", "east", "south", "north")}
TURN = ((0.0, 5.0, 0.0, -25.0), (60.0, 5.0, 0.0, -25.0), (120.0, 6.0, 90.0, -20.0))


def test_schedule_interpolates_linearly_and_holds_after_the_last_row():
    rows = check_schedule([(0, 5, 0, -25), (100, 15, 90, -5)], (0.0, 60.0), (-90.0, 40.0))
    assert weather_at(rows, 0.0) == (5.0, 0.0, -25.0)
    assert weather_at(rows, 25.0) == (7.5, 22.5, -20.0)
    assert weather_at(rows, 100.0) == weather_at(rows, 1e6) == (15.0, 90.0, -5.0)
    assert wind_vector(5.0, 0.0) == (5.0, 0.0)
    u, v = wind_vector(5.0, 90.0)
    assert abs(u) < 1e-15 and v == 5.0


@pytest.mark.parametrize("rows,match", [
    ([(1, 5, 0, -25)], r"weather: the times t_s = \[1.0\] must start at 0 and rise strictly"),
    ([(0, 5, 0, -25), (0, 5, 0, -25)], "must start at 0 and rise strictly"),
    ([(0, 5, 0, -25), (10, 61, 0, -25)], r"weather: speed_m_s = 61.0 is outside \[0, 60\] m/s"),
    ([(0, 5, 0, -25), (10, 5, 0, -95)], r"weather: air_temperature_c = -95.0 is outside \[-90, 40\] °C"),
    ([(0, 5, 0)], "weather: .* must be 1 to 10000 rows of 4 numbers"),
    ([(0, 5, math.nan, -25)], "weather: every entry must be finite"),
    ("nowhere.csv", "weather: nowhere.csv: cannot be opened"),
    (3, "weather: 3 must be 1 to 10000 rows"),
])
def test_bad_weather_is_one_line_naming_the_parameter(rows, match):
    with pytest.raises(ValueError, match=match) as err:
        Scene.open_ice(weather=rows)
    assert "\n" not in str(err.value)


def test_weather_csv_round_trip_and_errors(tmp_path):
    rows = check_schedule(TURN, (0.0, 60.0), (-90.0, 40.0))
    path = write_csv(rows, tmp_path / "w.csv")
    assert path.read_text().splitlines()[0] == "t_s,speed_m_s,direction_deg,air_temperature_c"
    assert check_schedule(read_csv(path), (0.0, 60.0), (-90.0, 40.0)) == rows
    assert Scene.open_ice(weather=str(path)).weather == Scene.open_ice(weather=path).weather == rows
    (tmp_path / "bad.csv").write_text("t,speed\n0,5\n")
    with pytest.raises(ValueError, match="weather: .*bad.csv: the header must be t_s,speed_m_s,direction_deg"):
        Scene.open_ice(weather=tmp_path / "bad.csv")
    (tmp_path / "row.csv").write_text("t_s,speed_m_s,direction_deg,air_temperature_c\n0,5,x,-25\n")
    with pytest.raises(ValueError, match="row.csv line 2: '0,5,x,-25' is not four numbers"):
        Scene.open_ice(weather=tmp_path / "row.csv")


def test_scene_weather_rules():
    assert Scene.paper().weather is None and Scene.open_ice().cross_fringe_length == 0.0
    s = Scene.paper(weather=[(0, 8, 0, -30), (600, 12, 0, -10)])
    assert (s.wind_speed, s.air_temperature) == (8.0, -30.0)  # the first row sets them
    with pytest.raises(ValueError, match="weather: direction 90° at t = 600 s is not allowed on the walled box"):
        Scene.paper(weather=[(0, 8, 0, -30), (600, 12, 90, -10)])
    with pytest.raises(ValueError, match=r"weather: its first row \(8 m/s, -30 °C\) must be the scene's wind_speed"):
        Scene.paper(weather=[(0, 8, 0, -30)], wind_speed=5.0)
    with pytest.raises(ValueError, match="weather: a weather needs wind_speed > 0 at t = 0"):
        Scene.paper(weather=[(0, 0, 0, -30), (60, 5, 0, -30)])
    o = Scene.open_ice(weather=TURN)
    assert o.cross_fringe_length == o.fringe_length and o.length_y == 50.0 + o.fringe_length
    assert o.domain.body_bounds(o.body_radius)[3] == 50.0 - o.open_boundary_margin
    assert Scene.open_ice(weather=[(0, 5, 0, -25), (60, 5, 180, -25)]).cross_fringe_length > 0  # turns through 90
    assert Scene.open_ice(weather=[(0, 5, 180, -25)]).cross_fringe_length == 0.0  # an east wind stays along x
    with pytest.raises(ValueError, match="weather: a direction not 0 or 180° on open ice needs cross_fringe_length"):
        Scene.open_ice().replace(weather=TURN)
    with pytest.raises(ValueError, match="cross_fringe_length = 5.0 m has no meaning on the walled box"):
        Scene.paper(cross_fringe_length=5.0)
    assert Scene.from_dict(o.as_dict()) == o
    r = Scene.open_ice(weather="random")
    assert r.weather == "random" and r.cross_fringe_length > 0 and r.air.fastest_wind == WEATHER_RANDOM["speed"][1]


def test_random_weather_is_drawn_from_the_seed_within_its_ranges():
    scene = Scene.open_ice(n_penguins=20, weather="random", numerics="quick")
    a, b, c = Simulation(scene, seed=4), Simulation(scene, seed=4), Simulation(scene, seed=5)
    assert a.weather == b.weather and a.weather != c.weather
    assert a.weather[0] == (0.0, scene.wind_speed, 0.0, scene.air_temperature)
    rows = np.array(a.weather)
    assert rows[-1, 0] == scene.duration and np.all(np.diff(rows[:, 0]) <= WEATHER_RANDOM["interval"])
    lo, hi = WEATHER_RANDOM["speed"]
    assert np.all((rows[1:, 1] >= lo) & (rows[1:, 1] <= hi))
    lo, hi = WEATHER_RANDOM["air_temperature"]
    assert np.all((rows[1:, 3] >= lo) & (rows[1:, 3] <= hi))
    lo, hi = WEATHER_RANDOM["turn"]
    assert np.all((np.diff(rows[:, 2]) >= lo) & (np.diff(rows[:, 2]) <= hi))
    # the weather's stream is its own: the placement is the constant-weather run's
    plain = Simulation(Scene.open_ice(n_penguins=20, numerics="quick", length_y=scene.length_y,
                                      cross_fringe_length=scene.cross_fringe_length), seed=4)
    assert np.array_equal(plain.positions, a.positions)
    box = Simulation(Scene.training(n_penguins=5, weather="random"), seed=4)
    assert all(row[2] == 0.0 for row in box.weather)


def _crossed(u, v, strength=4.0):
    return Fringe(start=30.0, length=10.0, strength=strength, velocity=(u, v), cross_start=20.0, cross_length=10.0)


@pytest.mark.parametrize("advection", ["hybrid", "limited"])
@pytest.mark.parametrize("direction", [0.0, 37.0, 90.0, 180.0, 251.0])
def test_empty_open_field_keeps_the_far_field_at_any_direction(advection, direction):
    u_inf, v_inf = wind_vector(5.0, direction)
    fringe = _crossed(u_inf, v_inf)
    w = WindSolver((80, 60), 0.5, 0.02, 1.4, boundaries=PERIODIC, fringe=fringe, advection=advection)
    w.advance(10.0)
    assert np.abs(w.u - u_inf).max() <= 1e-12
    assert np.abs(w.v - v_inf).max() <= 1e-12
    heat = HeatSolver(w.grid, PERIODIC, ambient=-25.0, fringe=fringe)
    heat.advance(600.0, w.u, w.v)
    assert np.abs(heat.temperature + 25.0).max() <= 1e-12
    assert heat.budget["fringe_sink"] == 0.0


def test_a_far_field_shift_turns_the_open_field_at_once():
    w = WindSolver((80, 60), 0.5, 0.02, 1.4, boundaries=PERIODIC, fringe=_crossed(5.0, 0.0))
    w.set_far_field(wind_vector(5.0, 90.0), shift=True)
    assert np.abs(w.u).max() <= 1e-12 and np.abs(w.v - 5.0).max() <= 1e-12
    w.advance(2.0)
    assert np.abs(w.u).max() <= 1e-12 and np.abs(w.v - 5.0).max() <= 1e-12


@pytest.mark.parametrize("domain", ["box", "open"])
@pytest.mark.parametrize("advection", ["implicit", "upwind"])
def test_heat_budget_closes_while_the_ambient_changes(domain, advection):
    if domain == "open":
        fringe = _crossed(*wind_vector(5.0, 60.0), strength=2.0)
        w = WindSolver((80, 60), 0.5, 0.02, 1.4, boundaries=PERIODIC, fringe=fringe)
        heat = HeatSolver(w.grid, PERIODIC, ambient=-25.0, fringe=fringe, advection=advection)
    else:
        bnd = {"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True), "north": Wall(slip=True)}
        w = WindSolver((80, 60), 0.5, 0.02, 1.4, boundaries=bnd)
        heat = HeatSolver(w.grid, bnd, ambient=-25.0, advection=advection)
    src = np.zeros(w.grid.shape)
    src[20:24, 8:12] = 50.0
    dt = 20.0 if advection == "implicit" else heat.stable_time_step(w.u, w.v)
    n = 60 if advection == "implicit" else 600
    for k in range(n):
        heat.set_ambient(-25.0 + 20.0 * k / n)  # a thaw
        heat.step(dt, w.u, w.v, src)
    b = heat.budget
    assert b["ambient_change"] == pytest.approx(heat.energy_per_kelvin * src.size * 20.0 * (n - 1) / n)
    scale = max(b["released"], abs(b["ambient_change"]))
    assert abs(b["residual"]) < 1e-9 * scale
    # the air the band (or the inflow) brings is the ambient now, not the old one
    first = heat.temperature[:, 0] if domain == "open" else heat.temperature[0]
    assert np.abs(first - heat.ambient).max() < 1.0


def _turning_scene(weather=TURN, **kw):
    return Scene.open_ice(n_penguins=30, numerics="quick", length_x=60.0, fringe_length=20.0, length_y=40.0,
                          placement_region=(10.0, 30.0, 4.0, 16.0), weather=weather, **kw)


def test_a_huddle_under_a_cross_wind_breathes_ambient_air():
    """Under a 90° wind the wake goes north, through the band across y, and comes round the y seam: the air
    entering the physical field (its south edge) is within 0.05 K of ambient."""
    scene = _turning_scene(weather=[(0.0, 5.0, 90.0, -25.0)])
    sim = Simulation(scene, seed=0)
    assert sim.wind.far_field == pytest.approx((0.0, 5.0), abs=1e-12)
    sim.run(until=600.0)
    nx_phys = round(scene.domain.physical_length / scene.grid_spacing)
    inflow = sim.heat.temperature[:nx_phys, 0]
    assert sim.heat.temperature.max() > scene.air_temperature + 0.5  # the huddle warms its wake
    assert np.abs(inflow - scene.air_temperature).max() < 0.05
    b = sim.heat.budget
    assert abs(b["residual"]) < 1e-9 * b["released"]


def test_the_run_follows_the_schedule_and_the_analysis_follows_the_wind():
    scene = _turning_scene()
    sim = Simulation(scene, seed=2)
    rec = sim.record(every=30.0)
    sim.run(until=150.0)
    assert sim.wind_direction == 90.0 and sim.inflow_speed == 6.0 and sim.heat.ambient == -20.0
    assert sim.wind.far_field == pytest.approx((0.0, 6.0), abs=1e-12)
    directions = [row["wind_direction_deg"] for row in rec.rows]
    assert directions == [weather_at(sim.weather, t)[1] for t in rec.times]
    b = sim.heat.budget
    assert abs(b["residual"]) < 1e-9 * max(b["released"], abs(b["ambient_change"]))
    x0, x1, y0, y1 = scene.domain.body_bounds(scene.body_radius)
    assert sim.positions[:, 0].min() > x0 and sim.positions[:, 1].max() < y1
    # the classes of the last frame are those of the wind now (a block of birds: windward is south under 90°)
    x = sim.positions
    m = find_huddles(x, 1.0, 3)[0]["members"]
    codes = classify_positions(x, m, sim.wind_unit_vector)[0]
    per_frame = rec.wind_directions()
    assert np.allclose(per_frame[-1], (0.0, 1.0), atol=1e-15) and np.array_equal(per_frame[0], (1.0, 0.0))
    classes, centroids = class_history(np.array(rec.positions), per_frame)
    assert np.array_equal(classes[-1, m], codes)
    rotated = class_history(np.array(rec.positions), (1.0, 0.0))[0]
    assert not np.array_equal(rotated[-1, m], codes)
    drift = huddle_drift(centroids, rec.times, per_frame)
    assert math.isfinite(drift["speed_m_s"])


def _layout():
    pts = np.array([(i * 0.6, j * 0.6) for i in range(5) for j in range(5)], dtype=float)
    return pts, np.arange(len(pts))


def test_classes_rotate_with_the_wind():
    pts, m = _layout()
    east = classify_positions(pts, m, (1.0, 0.0))[0]
    north = classify_positions(pts, m, (0.0, 1.0))[0]
    # rotating the layout by 90° counter-clockwise with the wind keeps every bird's class
    rot = np.column_stack([-pts[:, 1], pts[:, 0]])
    assert np.array_equal(classify_positions(rot, m, (0.0, 1.0))[0], east)
    assert not np.array_equal(east, north)


@pytest.mark.parametrize("weather", [TURN, "random"])
def test_checkpoint_mid_turn_resumes_bit_for_bit(tmp_path, weather):
    sim = Simulation(_turning_scene(weather=weather), seed=3)
    sim.run(until=90.0)  # in the middle of the turn
    path = sim.save(tmp_path / "turn.ck")
    back = Simulation.load(path)
    assert back.weather == sim.weather and back.wind_direction == sim.wind_direction
    assert back.heat.budget == sim.heat.budget and back.wind.far_field == sim.wind.far_field
    sim.run(until=200.0)
    back.run(until=200.0)
    assert np.array_equal(sim.positions, back.positions)
    assert np.array_equal(sim.heat.temperature, back.heat.temperature)
    assert np.array_equal(sim.wind.u, back.wind.u) and np.array_equal(sim.wind.v, back.wind.v)
    assert sim.heat.budget == back.heat.budget


def test_box_weather_changes_the_inflow_and_its_air():
    scene = Scene.training(n_penguins=10, weather=[(0, 5, 0, -25), (60, 10, 0, -10)])
    sim = Simulation(scene, seed=1)
    sim.run(until=90.0)
    assert sim.inflow_speed == 10.0 and sim.heat.ambient == -10.0
    assert np.abs(sim.heat.temperature[0] + 10.0).max() < 1.0  # the inflow brings the warmer air
    b = sim.heat.budget
    assert abs(b["residual"]) < 1e-9 * max(b["released"], abs(b["ambient_change"]))


def _write(meta, arrays, path):


    path.write_bytes(framed_checkpoint(meta, arrays))
    return path


def test_a_checkpoint_before_the_weather_loads_and_a_bad_schedule_is_refused(tmp_path):
    from huddle_env.errors import CheckpointError
    from huddle_env.sim import checkpoint

    sim = Simulation(Scene.training(n_penguins=4, numerics="fast"), seed=0)
    sim.run(until=10.0)
    meta, arrays = checkpoint._state(sim)
    for key in ("wind_direction", "weather_changed", "weather"):  # the state as it was before the weather
        del meta["simulation"][key]
    for key in ("ambient", "ambient0"):
        del meta["heat"][key]
    for key in ("weather", "cross_fringe_length"):
        del meta["scene"][key]
    back = Simulation.load(_write(meta, arrays, tmp_path / "old.ck"))
    assert back.weather is None and back.heat.ambient == sim.heat.ambient and back.wind_direction == 0.0
    back.run(until=20.0)
    sim.run(until=20.0)
    assert np.array_equal(back.positions, sim.positions)

    rnd = Simulation(_turning_scene(weather="random"), seed=1)
    meta, arrays = checkpoint._state(rnd)
    meta["simulation"]["weather"][1][1] = 99.0  # a stored speed past the wind bounds
    with pytest.raises(CheckpointError, match=r"weather: speed_m_s = 99.0 is outside \[0, 60\] m/s"):
        Simulation.load(_write(meta, arrays, tmp_path / "bad.ck"))
    meta, arrays = checkpoint._state(rnd)
    meta["simulation"]["weather"] = None
    with pytest.raises(CheckpointError, match="weather: the stored schedule is not the scene's"):
        Simulation.load(_write(meta, arrays, tmp_path / "none.ck"))


def test_turn_end_is_the_end_of_the_last_change_of_direction():
    """weather.turn_end: the time of the row that ends the schedule's last turn; None without a schedule or a
    turn (a storm or a thaw turns nothing)."""
    from huddle_env.weather import turn_end

    turn = ((0.0, 5.0, 0.0, -25.0), (3600.0, 5.0, 0.0, -25.0), (4200.0, 5.0, 90.0, -25.0))
    assert turn_end(turn) == 4200.0
    assert turn_end(turn + ((5000.0, 5.0, 90.0, -20.0), (6000.0, 5.0, 45.0, -20.0))) == 6000.0
    assert turn_end(((0.0, 5.0, 0.0, -25.0), (1800.0, 20.0, 0.0, -25.0))) is None
    assert turn_end(None) is None

