"""Bad input at every public entry point: a ValueError/TypeError that names the parameter, and nothing
half-updated (the state after the refused call equals the state before it).

Property-based (hypothesis) over invalid values; modest example counts so the file runs in well under a minute.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from huddle_env import Scene, Simulation
from huddle_env.envs.focal import HuddleFocalEnv
from huddle_env.envs.parallel import HuddleParallelEnv
from huddle_env.flow.boundaries import Inflow, Outflow, Wall
from huddle_env.flow.grid import Grid
from huddle_env.flow.heat import HeatSolver
from huddle_env.flow.wind import WindSolver
from huddle_env.scene import SECTIONS

from .conftest import TINY_ENV, TINY_SCENE

FEW = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
SOME = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

NAN, INF = math.nan, math.inf
NOT_A_NUMBER = st.sampled_from(["x", None, [1.0, 2.0], {"a": 1}, object(), b"1", "1.0"])
TINY_FIELDS = {k: v for k, v in TINY_SCENE.items() if k != "scene"}


def tiny_scene(**kw) -> Scene:
    return Scene.training(**{**TINY_FIELDS, **kw})


# ------------------------------------------------------------------ invalid values per validation rule

def _bad_values(rule) -> st.SearchStrategy:
    """Values that break a scene field's rule."""
    if isinstance(rule, tuple):
        return st.one_of(st.text(max_size=8).filter(lambda s: s not in rule), st.sampled_from([None, 1, 1.5]))
    if rule == "bool":
        return st.sampled_from([0, 1, "yes", None, 1.0, "True"])
    if rule.startswith("int"):
        lo = int(rule[len("int>="):])
        return st.one_of(st.integers(max_value=lo - 1), st.sampled_from([1.5, NAN, INF, "3", None, True, 2.0]))
    if rule == "region":
        return st.one_of(
            st.sampled_from([(0.0, 1.0, 0.0), (1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 1.0, 1.0), (NAN, 1.0, 0.0, 1.0),
                             (0.0, INF, 0.0, 1.0), "abcd", None, 5.0]),
            st.tuples(st.floats(0, 5), st.floats(-5, 0), st.floats(0, 1), st.floats(2, 3)))
    if rule == "weather":  # not rows of (t from 0 rising, speed in the wind bounds, direction, air in range)
        row = st.tuples(st.floats(0, 10), st.floats(0, 60), st.floats(-360, 360), st.floats(-90, 40))
        return st.one_of(
            st.sampled_from(["no-such-file.csv", 5.0, True, [1.0], [(1.0, 5.0, 0.0, -25.0)], [(0.0, -1.0, 0.0, -25.0)],
                             [(0.0, 5.0, 0.0, -95.0)], [(0.0, 5.0, NAN, -25.0)], [(0.0, 61.0, 0.0, -25.0)],
                             {"a": 1}, "", ()]),
            st.lists(row, min_size=2, max_size=4).filter(lambda r: r[0][0] != 0.0 or any(
                b[0] <= a[0] for a, b in zip(r, r[1:]))))
    base = [NAN, "x", None, [1.0], True]
    neg = st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False)
    if rule == "finite":
        return st.sampled_from(base + [INF, -INF])
    if rule == "positive":
        return st.one_of(st.sampled_from(base + [INF, -INF, 0.0, 0]), neg)
    if rule == "nonneg":
        return st.one_of(st.sampled_from(base + [INF, -INF]), neg)
    if rule == "positive_or_inf":
        return st.one_of(st.sampled_from(base + [-INF, 0.0]), neg)
    if rule == "fraction":
        return st.one_of(st.sampled_from(base + [INF, 0.0, 1.0 + 1e-9, 2]), neg)
    raise AssertionError(rule)


RULES = {f.name: f.metadata["check"] for _, cls in SECTIONS for f in dataclasses.fields(cls)
         if f.metadata.get("check") is not None}


@st.composite
def bad_field(draw):
    name = draw(st.sampled_from(sorted(RULES)))
    return name, draw(_bad_values(RULES[name]))


@SOME
@given(bad=bad_field(), how=st.sampled_from(["training", "paper", "replace"]))
def test_scene_fields_refuse_invalid_values_naming_the_field(bad, how):
    name, value = bad
    with pytest.raises(ValueError, match=name):
        if how == "training":
            Scene.training(**{name: value})
        elif how == "paper":
            Scene.paper(**{name: value})
        else:
            Scene.training().replace(**{name: value})


@FEW
@given(name=st.text(min_size=1, max_size=12).filter(lambda s: s not in RULES and s != "name"))
def test_unknown_scene_parameter_is_named(name):
    with pytest.raises(ValueError, match="unknown scene parameter"):
        Scene.training(**{name: 1.0})


def test_scene_cross_field_rules_name_both_fields():
    with pytest.raises(ValueError, match="upper_critical_temperature"):
        Scene.training(upper_critical_temperature=-20.0)
    with pytest.raises(ValueError, match="contact_distance"):
        Scene.training(contact_distance=0.5, hard_core_distance=0.6)
    with pytest.raises(ValueError, match="body_dt"):
        Scene.training(body_dt=1.0, coupling_dt=0.5)
    with pytest.raises(ValueError, match="grid_spacing"):
        Scene.training(grid_spacing=0.3)
    with pytest.raises(ValueError, match="placement_region"):
        Scene.training(placement_region=(0.0, 100.0, 0.0, 10.0))
    with pytest.raises(ValueError, match="placement_region"):  # too many birds for the region
        Simulation(Scene.training(n_penguins=5000), seed=0)


# ------------------------------------------------------------------ Simulation


@pytest.fixture(scope="module")
def sim_template():
    sim = Simulation(tiny_scene(), seed=3)
    sim.run(until=2.0)
    return sim


def sim_state(sim: Simulation) -> dict:
    out = {"positions": sim.positions.copy(), "velocities": sim.velocities.copy(), "time": sim.time,
           "n_steps": sim.n_steps, "T": sim.heat.temperature.copy(), "budget": dict(sim.heat.budget),
           "energy": sim.energy_lost.copy(), "t_wc": sim.t_wc.copy(), "rng": sim.rng.bit_generator.state}
    if sim.wind is not None:
        out.update(u=sim.wind.u.copy(), v=sim.wind.v.copy(), p=sim.wind.pressure.copy(), wt=sim.wind.time)
    return out


def assert_same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            assert a[k] == b[k], k


@SOME
@given(seed=st.one_of(st.integers(max_value=-1), st.sampled_from([1.5, NAN, INF, "1", True, False, [1],
                                                                  np.float64(2.0)])))
def test_simulation_seed_refused(seed):
    with pytest.raises((ValueError, TypeError), match="seed"):
        Simulation(tiny_scene(), seed=seed)


@pytest.mark.parametrize("scene", ["training", None, 3, {"n_penguins": 4}, Scene])
def test_simulation_scene_refused(scene):
    with pytest.raises(TypeError, match="scene"):
        Simulation(scene)


def _bad_drives(n: int) -> st.SearchStrategy:
    wrong_shape = st.sampled_from([(n,), (n, 3), (n + 1, 2), (2, n), (1, 2), (0, 2), (n, 2, 1), ()])
    return st.one_of(
        wrong_shape.map(lambda s: np.zeros(s)),
        st.tuples(st.integers(0, n - 1), st.integers(0, 1), st.sampled_from([NAN, INF, -INF])).map(
            lambda t: _with(np.zeros((n, 2)), t)),
        st.sampled_from(["ab", {"x": 1}, object(), [[None, None]] * n, [["a", "b"]] * n]),
    )


def _with(arr, t):
    arr[t[0], t[1]] = t[2]
    return arr


@SOME
@given(data=st.data())
def test_simulation_step_refuses_bad_drive_and_changes_nothing(sim_template, data):
    sim = copy.deepcopy(sim_template)
    drive = data.draw(_bad_drives(sim.n_penguins))
    before = sim_state(sim)
    with pytest.raises((ValueError, TypeError), match="drive"):
        sim.step(drive=drive)
    assert_same_state(before, sim_state(sim))


@FEW
@given(until=st.one_of(st.floats(max_value=-1e-9), st.sampled_from([NAN, INF, -INF, "5", [1.0], object()])))
def test_simulation_run_refuses_bad_until_and_changes_nothing(sim_template, until):
    sim = copy.deepcopy(sim_template)
    before = sim_state(sim)
    with pytest.raises((ValueError, TypeError), match="until"):
        sim.run(until=until)
    assert_same_state(before, sim_state(sim))


@pytest.mark.parametrize("every", [0, -1.0, NAN, INF, "1"])
def test_simulation_record_refuses_bad_interval(sim_template, every):
    sim = copy.deepcopy(sim_template)
    with pytest.raises(ValueError, match="every"):
        sim.record(every=every)
    assert sim._recording is None


# ------------------------------------------------------------------ WindSolver

WIND_OK = dict(shape=(8, 6), spacing=0.5, viscosity=0.02)
WIND_BAD = {
    "shape": [(0, 6), (1, 6), (-8, 6), (8.5, 6), (8, 6, 2), (8,)],
    "spacing": [0.0, -0.5, NAN, INF, "x", None, True],
    "viscosity": [-1e-3, NAN, INF, "x", None],
    "density": [0.0, -1.0, NAN, INF, "x"],
    "penalty_time": [0.0, -1e-5, NAN, INF, "x"],
    "projection_iterations": [0, -1, 1.5, True, "2", None],
    "cfl": [0.0, -0.5, 1.0 + 1e-9, 2.0, NAN, INF, "x"],
    "body_force": [(NAN, 0.0), (INF, 0.0), (1.0,), (1.0, 2.0, 3.0)],
    "boundaries": [{"up": Wall()}, {"west": 5.0}, {"west": Outflow(), "east": Wall(), "south": Wall(),
                                                   "north": Wall()} | {"south": __import__("huddle_env.flow.boundaries", fromlist=["Periodic"]).Periodic()}],
    "solid": [np.zeros((8, 5)), np.full((8, 6), NAN), np.full((8, 6), 1.5), np.full((8, 6), -0.1)],
    "velocity": [(np.zeros((8, 6)), np.zeros((8, 7))), (np.full((9, 6), NAN), np.zeros((8, 7)))],
    "incremental_pressure": [1, "yes", None],
}


@SOME
@given(data=st.data())
def test_wind_solver_refuses_bad_parameters_naming_them(data):
    name = data.draw(st.sampled_from(sorted(WIND_BAD)))
    value = data.draw(st.sampled_from(WIND_BAD[name]))
    kw = dict(WIND_OK, **{name: value})
    shape = kw.pop("shape")
    # "boundaries" messages name the side or the offending spec; the rest name the parameter
    word = {"boundaries": "boundaries", "velocity": "velocity"}.get(name, name)
    with pytest.raises((ValueError, TypeError), match=word):
        WindSolver(shape, **kw)


def test_wind_solver_net_inflow_without_outflow_refused():
    with pytest.raises(ValueError, match="inflow"):
        WindSolver((8, 6), 0.5, 0.02, boundaries={"west": Inflow(5.0), "east": Wall()})


@pytest.fixture(scope="module")
def wind_template():
    w = WindSolver((12, 8), 0.5, 0.02, boundaries={"west": Inflow(5.0), "east": Outflow()}, advection="limited", cfl=0.5)
    w.advance(1.0)
    return w


def wind_state(w):
    return w.u.copy(), w.v.copy(), w.pressure.copy(), w.time, w.solid.copy()


def assert_same_wind(a, b):
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@SOME
@given(dt=st.one_of(st.floats(max_value=0.0), st.sampled_from([NAN, INF, -INF, 1e3])))
def test_wind_step_refuses_bad_dt_and_changes_nothing(wind_template, dt):
    w = copy.deepcopy(wind_template)
    before = wind_state(w)
    with pytest.raises(ValueError, match="dt"):
        w.step(dt)
    assert_same_wind(before, wind_state(w))


@pytest.mark.parametrize("dt", ["x", None])
def test_wind_step_non_number_dt_names_dt(wind_template, dt):
    w = copy.deepcopy(wind_template)
    with pytest.raises((ValueError, TypeError), match="dt"):
        w.step(dt)


@pytest.mark.parametrize("shape", [None, 5])
def test_wind_shape_not_a_pair_names_it(shape):
    with pytest.raises((ValueError, TypeError), match="shape"):
        WindSolver(shape, 0.5, 0.02)


def test_wind_body_force_non_number_names_it():
    with pytest.raises((ValueError, TypeError), match="body_force"):
        WindSolver((8, 6), 0.5, 0.02, body_force="xy")


def test_boundaries_not_a_mapping_names_it():
    with pytest.raises((ValueError, TypeError), match="boundaries"):
        WindSolver((8, 6), 0.5, 0.02, boundaries=[1])


@FEW
@given(duration=st.one_of(st.floats(max_value=-1e-9), st.sampled_from([NAN, INF, "x", None])))
def test_wind_advance_refuses_bad_duration_and_changes_nothing(wind_template, duration):
    w = copy.deepcopy(wind_template)
    before = wind_state(w)
    with pytest.raises(ValueError, match="duration"):
        w.advance(duration)
    assert_same_wind(before, wind_state(w))


@FEW
@given(solid=st.sampled_from([np.zeros((12, 7)), np.full((12, 8), NAN), np.full((12, 8), 2.0),
                              np.full((12, 8), -1.0), "x"]))
def test_wind_set_solid_refuses_bad_mask_and_changes_nothing(wind_template, solid):
    w = copy.deepcopy(wind_template)
    before = wind_state(w)
    with pytest.raises(ValueError, match="solid|could not convert"):
        w.set_solid(solid)
    assert_same_wind(before, wind_state(w))


# ------------------------------------------------------------------ HeatSolver

GRID = Grid((8, 6), 0.5)
HEAT_BAD = {
    "diffusivity": [-1e-4, NAN, INF, "x", None],
    "ambient": [NAN, INF, -INF, "x", None],
    "layer_height": [0.0, -1.0, NAN, INF, "x"],
    "air_density": [0.0, -1.0, NAN, INF],
    "air_heat_capacity": [0.0, -1.0, NAN, INF],
    "vertical_exchange_time": [0.0, -1.0, NAN, -INF, "x"],
    "advection": ["central", "", None, 1],
    "limiter": ["minmod", "", None],
    "cfl": [0.0, -0.1, 1.0 + 1e-9, NAN, INF, "x"],
    "boundaries": [{"up": Wall()}, {"west": 1.0}],
}


@SOME
@given(data=st.data())
def test_heat_solver_refuses_bad_parameters_naming_them(data):
    name = data.draw(st.sampled_from(sorted(HEAT_BAD)))
    value = data.draw(st.sampled_from(HEAT_BAD[name]))
    args = (GRID, value) if name == "boundaries" else (GRID,)
    kw = {} if name == "boundaries" else {name: value}
    with pytest.raises((ValueError, TypeError), match=name if name != "boundaries" else "boundaries"):
        HeatSolver(*args, **kw)


@pytest.mark.parametrize("grid", [(8, 6), None, "grid", 0.5])
def test_heat_solver_refuses_non_grid(grid):
    with pytest.raises(ValueError, match="grid"):
        HeatSolver(grid)


@pytest.fixture(scope="module")
def heat_template():
    h = HeatSolver(GRID, {"west": Inflow(2.0), "east": Outflow()}, advection="limited", implicit_tolerance=1e-8)
    u = np.full((9, 6), 2.0)
    v = np.zeros((8, 7))
    q = np.zeros((8, 6))
    q[3, 3] = 50.0
    h.advance(2.0, u, v, q)
    return h, u, v, q


def heat_state(h):
    return h.temperature.copy(), h.time, dict(h.budget)


def assert_same_heat(a, b):
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and a[2] == b[2]


def _bad_heat_call(draw, u, v, q):
    which = draw(st.sampled_from(["dt", "u", "v", "source_shape", "u_nan", "v_inf"]))
    dt, uu, vv, qq = 0.01, u, v, q
    if which == "dt":
        dt = draw(st.one_of(st.floats(max_value=0.0), st.sampled_from([NAN, INF, "x", None, 1e3])))
        word = "dt"
    elif which == "u":
        uu = np.zeros(draw(st.sampled_from([(8, 6), (9, 7), (9,), (6, 9)])))
        word = "u"
    elif which == "v":
        vv = np.zeros(draw(st.sampled_from([(8, 6), (9, 7), (7, 8)])))
        word = "v"
    elif which == "source_shape":
        qq = np.zeros(draw(st.sampled_from([(8, 5), (9, 6), (48,)])))
        word = "source"
    elif which == "u_nan":
        uu = u.copy()
        uu[draw(st.integers(0, 8)), draw(st.integers(0, 5))] = NAN
        word = "u, v"
    else:
        vv = v.copy()
        vv[draw(st.integers(0, 7)), draw(st.integers(0, 6))] = INF
        word = "u, v"
    return dt, uu, vv, qq, word


@SOME
@given(data=st.data(), method=st.sampled_from(["step", "advance"]))
def test_heat_step_refuses_bad_input_and_changes_nothing(heat_template, data, method):
    h0, u, v, q = heat_template
    h = copy.deepcopy(h0)
    dt, uu, vv, qq, word = _bad_heat_call(data.draw, u, v, q)
    if method == "advance" and word == "dt" and (dt == 1e3 or dt == 0.0):
        return  # advance splits a long duration into stable steps, and 0 s is a no-op: not errors
    before = heat_state(h)
    with pytest.raises(ValueError, match="dt|duration" if word == "dt" else word):
        getattr(h, method)(dt, uu, vv, qq)
    assert_same_heat(before, heat_state(h))


@pytest.mark.parametrize("bad", [NAN, INF])
def test_heat_step_refuses_non_finite_source_and_changes_nothing(heat_template, bad):
    h0, u, v, q = heat_template
    h = copy.deepcopy(h0)
    qq = q.copy()
    qq[2, 2] = bad
    before = heat_state(h)
    try:
        with pytest.raises(ValueError, match="source"):
            h.step(0.01, u, v, qq)
    finally:
        assert_same_heat(before, heat_state(h))


# ------------------------------------------------------------------ environments

ENV_BAD = {
    "n_penguins": [0, -3, 1.5, NAN, "4", True],
    "decision_interval": [0.0, -1.0, NAN, INF, 0.3, "1", True],
    "max_cycles": [0, -1, 1.5, NAN, "6", True],
    "walking_cost": [-1.0, NAN, INF, "x", True],
    "render_mode": ["ansi", "", 1],
    "scene": ["foo", 3, None, {"n_penguins": 4}],
    "air_temperature": [NAN, INF, "x"],
    "bogus_parameter": [1.0],
}


@SOME
@given(data=st.data(), focal=st.booleans())
def test_env_constructors_refuse_bad_arguments_naming_them(data, focal):
    name = data.draw(st.sampled_from(sorted(ENV_BAD)))
    value = data.draw(st.sampled_from(ENV_BAD[name]))
    kw = dict(TINY_ENV, **{name: value})
    word = {"bogus_parameter": "bogus_parameter", "scene": "scene"}.get(name, name)
    with pytest.raises((ValueError, TypeError), match=word):
        (HuddleFocalEnv if focal else HuddleParallelEnv)(**kw)


@pytest.fixture(scope="module")
def env_template():
    env = HuddleParallelEnv(**TINY_ENV)
    env.reset(seed=7)
    env.step({a: np.array([0.3, -0.2], np.float32) for a in env.agents})
    return env


def env_state(env) -> dict:
    s = sim_state(env.sim)
    s.update(agents=list(env.agents), cycles=env._cycles, env_rng=env._np_random.bit_generator.state)
    return s


BAD_SEEDS = st.one_of(st.integers(max_value=-1), st.sampled_from([1.5, NAN, "3", True, [1], np.float64(1.0)]))


@FEW
@given(seed=BAD_SEEDS)
def test_env_reset_refuses_bad_seed_and_changes_nothing(env_template, seed):
    env = copy.deepcopy(env_template)
    before = env_state(env)
    with pytest.raises((ValueError, TypeError), match="seed"):
        env.reset(seed=seed)
    assert_same_state(before, env_state(env))


@FEW
@given(options=st.sampled_from([[1], "x", 3, (1, 2)]))
def test_env_reset_refuses_bad_options_and_changes_nothing(env_template, options):
    env = copy.deepcopy(env_template)
    before = env_state(env)
    with pytest.raises((ValueError, TypeError), match="options"):
        env.reset(options=options)
    assert_same_state(before, env_state(env))


def test_env_reset_with_seed_and_bad_options_changes_nothing(env_template):
    env = copy.deepcopy(env_template)
    before = env_state(env)
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=5, options=[1])
    assert_same_state(before, env_state(env))


def _bad_actions(agents: list[str]):
    good = {a: np.zeros(2, np.float32) for a in agents}

    def drop(k):
        d = dict(good)
        d.pop(agents[k % len(agents)])
        return d, "missing"

    def extra(name):
        return dict(good, **{name: np.zeros(2, np.float32)}), "unknown agent"

    def bad_value(t):
        k, val = t
        return dict(good, **{agents[k % len(agents)]: val}), agents[k % len(agents)]

    values = st.sampled_from([np.zeros(3), np.zeros((2, 2)), np.array([NAN, 0.0]), np.array([0.0, INF]),
                              "ab", None, [None, 1.0], np.zeros(0), object()])
    return st.one_of(
        st.integers(0, 10).map(drop),
        st.sampled_from(["penguin_99", "penguin_-1", "Penguin_0", "", "penguin_0 "]).map(extra),
        st.tuples(st.integers(0, 10), values).map(bad_value),
        st.sampled_from([([0.0, 0.0], "dict"), (np.zeros((4, 2)), "dict"), (None, "dict")]),
    )


@SOME
@given(data=st.data())
def test_env_step_refuses_bad_actions_and_changes_nothing(env_template, data):
    env = copy.deepcopy(env_template)
    actions, word = data.draw(_bad_actions(env.agents))
    before = env_state(env)
    with pytest.raises((ValueError, TypeError), match=word):
        env.step(actions)
    assert_same_state(before, env_state(env))


def test_env_step_after_the_episode_ended_or_before_reset_is_refused(env_template):
    env = HuddleParallelEnv(**TINY_ENV)
    with pytest.raises(ValueError, match="reset"):
        env.step({})
    env = copy.deepcopy(env_template)
    while env.agents:
        acts = {a: np.zeros(2, np.float32) for a in env.agents}
        env.step(acts)
    before = env_state(env)
    with pytest.raises(ValueError, match="finished"):
        env.step(acts)
    assert_same_state(before, env_state(env))


@pytest.fixture(scope="module")
def focal_template():
    env = HuddleFocalEnv(**TINY_ENV)
    env.reset(seed=3)
    env.step(np.zeros(2, np.float32))
    return env


@FEW
@given(action=st.sampled_from([np.zeros(3), np.array([NAN, 0.0]), np.array([INF, INF]), "ab", None,
                               np.zeros((2, 2)), [None, 1.0]]))
def test_focal_step_refuses_bad_action_and_changes_nothing(focal_template, action):
    env = copy.deepcopy(focal_template)
    before = env_state(env._penv)
    with pytest.raises((ValueError, TypeError), match="penguin_0"):
        env.step(action)
    assert_same_state(before, env_state(env._penv))


@pytest.mark.parametrize("seed", [-1, 1.5])
def test_focal_reset_refuses_bad_seed_with_value_error(focal_template, seed):
    env = copy.deepcopy(focal_template)
    with pytest.raises((ValueError, TypeError), match="seed"):
        env.reset(seed=seed)


def test_focal_step_after_the_episode_ended_is_refused():
    env = HuddleFocalEnv(**dict(TINY_ENV, max_cycles=1))
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    before = env_state(env._penv)
    with pytest.raises(ValueError, match="finished"):
        env.step(np.zeros(2, np.float32))
    assert_same_state(before, env_state(env._penv))


def test_env_space_lookup_names_the_agent(env_template):
    for bad in ("penguin_4", "penguin_x", 0, None):
        with pytest.raises(ValueError, match="agent"):
            env_template.observation_space(bad)
        with pytest.raises(ValueError, match="agent"):
            env_template.action_space(bad)


# ------------------------------------------------------------------ CLIs


def _cli_refuses(main, argv, word, capsys) -> str:
    """The CLI exits with status 2 before doing any work, with one line on stderr naming ``word``."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2, (argv, info.value.code, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (argv, err)
    assert word in err, (argv, err)
    return err


ROLLOUT_BAD = [
    (["--penguins", "0"], "--penguins"), (["--penguins", "-5"], "--penguins"), (["--penguins", "x"], "--penguins"),
    (["--minutes", "0"], "--minutes"), (["--minutes", "-1"], "--minutes"), (["--minutes", "nan"], "--minutes"),
    (["--minutes", "inf"], "--minutes"), (["--decision-interval", "0"], "--decision-interval"),
    (["--decision-interval", "nan"], "--decision-interval"), (["--record-every", "-1"], "--record-every"),
    (["--scene", "moon"], "--scene"), (["--grid", "0"], "grid_spacing"), (["--grid", "nan"], "grid_spacing"),
    (["--grid", "0.3"], "grid_spacing"), (["--set", "bogus=1"], "bogus"), (["--set", "air_temperature"], "FIELD=VALUE"),
    (["--set", "wind_speed=-3"], "wind_speed"), (["--decision-interval", "0.3"], "decision_interval"),
    (["--bogus"], "--bogus"),
]


@FEW
@given(case=st.sampled_from(ROLLOUT_BAD))
def test_rollout_cli_refuses_bad_arguments(case, capsys, tmp_path_factory):
    from baselines.rollout import main

    argv, word = case
    out = tmp_path_factory.mktemp("rollout")
    _cli_refuses(main, argv + ["--scene", "training", "--no-progress", "--out", str(out)]
                 if "--scene" not in argv else argv + ["--out", str(out)], word, capsys)
    assert not any(out.iterdir()), "nothing is written before the arguments are checked"


def test_rollout_cli_set_n_penguins_is_handled(capsys, tmp_path):
    from baselines.rollout import main

    _cli_refuses(main, ["--set", "n_penguins=-1", "--scene", "training", "--no-progress", "--out",
                        str(tmp_path / "r")], "n_penguins", capsys)


@pytest.mark.parametrize("seed", ["-1", "1.5", "x"])
def test_rollout_cli_refuses_bad_seed(seed, capsys, tmp_path):
    from baselines.rollout import main

    _cli_refuses(main, ["--seed", seed, "--scene", "training", "--penguins", "2", "--minutes", "0.1", "--no-progress",
                        "--out", str(tmp_path / "r")], "--seed", capsys)
    assert not (tmp_path / "r").exists()


def test_rollout_cli_too_many_birds_for_the_region_says_what_to_change(capsys, tmp_path):
    """The paper scene holds about 780 randomly placed birds: 1200 is refused in one line that rounds the
    spacing and names the remedies (the message comes from huddle_env.colony.placement, so the API gets it too)."""
    from baselines.rollout import main

    err = _cli_refuses(main, ["--penguins", "1200", "--minutes", "1", "--no-progress", "--out", str(tmp_path / "r")],
                       "n_penguins = 1200", capsys)
    assert "0.975 m apart" in err and "0.9750000" not in err
    assert "enlarge placement_region to about" in err and "lower n_penguins" in err and "placement='clump'" in err
    assert not (tmp_path / "r").exists()


def test_random_placement_error_is_actionable_and_its_estimate_holds():
    """What the message says is true: the paper region takes the number of birds it quotes, a region of the
    area it asks for takes the refused number, and a count beyond any packing is refused at once."""
    import re

    from huddle_env.colony.placement import initial_positions

    with pytest.raises(ValueError, match=r"placement_region \(20\.0, 60\.0, 10\.0, 40\.0\)") as info:
        Simulation(Scene.paper(n_penguins=1200), seed=0)
    msg = str(info.value)
    fits = int(re.search(r"holds about (\d+)", msg).group(1))
    need = float(re.search(r"to about (\d+) m²", msg).group(1))
    assert 700 <= fits < 1200
    initial_positions(Scene.paper(n_penguins=fits), np.random.default_rng(0))  # fits: placed
    side = math.sqrt(need)  # a square region of the asked-for area, inside a domain large enough for it
    big = Scene.paper(n_penguins=1200, length_x=float(math.ceil(2 * side + 20)), length_y=float(math.ceil(side + 20)),
                      placement_region=(10.0, 10.0 + side, 10.0, 10.0 + side))
    assert initial_positions(big, np.random.default_rng(0)).shape == (1200, 2)
    with pytest.raises(ValueError, match="n_penguins = 100000"):
        initial_positions(Scene.paper(n_penguins=100_000), np.random.default_rng(0))


@pytest.mark.parametrize("job", ["rollout", "evaluate"])
def test_cli_unwritable_out_is_one_line(job, capsys, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    if job == "rollout":
        from baselines.rollout import main
        argv = ["--scene", "training", "--penguins", "2", "--minutes", "0.05", "--no-progress"]
    else:
        pytest.importorskip("agents.evaluate")
        from agents.evaluate import main
        argv = ["--policies", "rule", "--penguins", "2", "--max-cycles", "1"]
    _cli_refuses(main, argv + ["--out", str(blocker / "run")], "--out", capsys)


@pytest.mark.parametrize("text, value", [("(10,90,5,45)", (10, 90, 5, 45)), ("[10, 90, 5, 45]", (10, 90, 5, 45)),
                                         ("(10.5, 90, 5, 45)", (10.5, 90, 5, 45)), ("-40", -40), ("1e-3", 1e-3),
                                         ("true", True), ("True", True), ("clump", "clump"), ("'clump'", "clump"),
                                         ("(1,", "(1,")])
def test_set_values_accept_json_python_tuples_and_words(text, value):
    from huddle_env.tools.cli import parse_set

    got = parse_set([f"field={text}"], "prog")["field"]
    assert got == value and type(got) is type(value)


@pytest.mark.parametrize("item", ["air_temperature", "=3", " =3"])
def test_set_items_without_a_field_are_refused_stating_the_format(item, capsys):
    from huddle_env.tools.cli import SET_FORMAT, parse_set

    with pytest.raises(SystemExit) as info:
        parse_set([item], "prog")
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert SET_FORMAT in err and repr(item) in err and len(err.strip().splitlines()) == 1


try:
    import agents.evaluate as _evaluate  # noqa: F401
    import agents.train as _train  # noqa: F401
    HAVE_AGENTS = True
except Exception:  # pragma: no cover - the agents stack is optional / being written
    HAVE_AGENTS = False

TRAIN_BAD = [
    (["--penguins", "0"], "--penguins"), (["--timesteps", "0"], "--timesteps"), (["--n-envs", "0"], "--n-envs"),
    (["--seed", "-1"], "--seed"), (["--max-wall-minutes", "-1"], "--max-wall-minutes"),
    (["--mode", "team"], "--mode"), (["--scene", "moon"], "--scene"), (["--set", "n_penguins=0"], "n_penguins"),
    (["--set", "bogus=1"], "bogus"), (["--decision-interval", "0.3"], "decision_interval"),
    (["--penguins", "300"], "n_penguins = 300"), (["--checkpoint-every", "-1"], "--checkpoint-every"),
    (["--batch-size", "0"], "--batch-size"), (["--n-steps", "0"], "--n-steps"), (["--n-epochs", "0"], "--n-epochs"),
    (["--gamma", "1.5"], "--gamma"), (["--gae-lambda", "-0.1"], "--gae-lambda"),
    (["--learning-rate", "0"], "--learning-rate"), (["--clip-range", "nan"], "--clip-range"),
    (["--ent-coef", "-1"], "--ent-coef"), (["--max-cycles", "0"], "max_cycles"),
    (["--walking-cost", "-1"], "walking_cost"), (["--set", "air_temperature"], "FIELD=VALUE"),
]
EVAL_BAD = [
    (["--policies", "learned"], "--model"), (["--workers", "0"], "--workers"), (["--scene", "moon"], "--scene"),
    (["--model", "no_such_run/model.zip"], "no_such_run/model.zip"), (["--model", "."], "model.zip"),
    (["--seeds", "0", "-1"], "--seeds"), (["--record-every", "0", "--policies", "rule"], "--record-every"),
    (["--penguins", "300", "--policies", "rule"], "n_penguins = 300"), (["--set", "=1"], "FIELD=VALUE"),
    (["--policies", "telepathy"], "--policies"), (["--set", "n_penguins=0", "--policies", "rule"], "n_penguins"),
    (["--set", "bogus=1", "--policies", "rule"], "bogus"),
]


@pytest.mark.skipif(not HAVE_AGENTS, reason="agents.train / agents.evaluate not importable")
@FEW
@given(case=st.sampled_from(TRAIN_BAD))
def test_train_cli_refuses_bad_arguments(case, capsys, tmp_path_factory):
    from agents.train import main

    out = tmp_path_factory.mktemp("train")
    _cli_refuses(main, case[0] + ["--no-progress", "--out", str(out / "run")], case[1], capsys)
    assert not (out / "run").exists() or not any((out / "run").iterdir())


@pytest.mark.skipif(not HAVE_AGENTS, reason="agents.train / agents.evaluate not importable")
@FEW
@given(case=st.sampled_from(EVAL_BAD))
def test_evaluate_cli_refuses_bad_arguments(case, capsys, tmp_path_factory):
    from agents.evaluate import main

    out = tmp_path_factory.mktemp("eval")
    _cli_refuses(main, case[0] + ["--out", str(out / "run")], case[1], capsys)
    assert not (out / "run").exists() or not any((out / "run").iterdir())


@pytest.mark.parametrize("value", [np.array(["1", "0"]), np.array([1 + 1j, 0j])], ids=["str", "complex"])
def test_env_step_refuses_non_real_dtypes(env_template, value):
    import warnings

    env = copy.deepcopy(env_template)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises((ValueError, TypeError), match="penguin_0"):
            env.step({a: (value if a == "penguin_0" else np.zeros(2, np.float32)) for a in env.agents})


@pytest.mark.parametrize("make", ["parallel_env", "env", "raw_env"])
@pytest.mark.parametrize("bad", [dict(n_penguins=0), dict(bogus_parameter=1), dict(decision_interval=NAN),
                                 dict(max_cycles=0)], ids=lambda d: next(iter(d)))
def test_huddle_v0_constructors_refuse_bad_arguments(make, bad):
    from huddle_env import huddle_v0

    with pytest.raises(ValueError, match=next(iter(bad))):
        getattr(huddle_v0, make)(**{**TINY_ENV, **bad})


def test_aec_env_refuses_a_bad_action_at_its_own_turn():
    from huddle_env import huddle_v0

    env = huddle_v0.env(**TINY_ENV)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="penguin_0"):
        env.step(np.array([NAN, 0.0], np.float32))
    # nothing was buffered: the episode goes on, and the cycle completes with good actions
    assert env.agent_selection == "penguin_0"
    for _ in env.agents:
        env.step(np.zeros(2, np.float32))
    assert env.agent_selection == "penguin_0" and np.isfinite(env.unwrapped.sim.positions).all()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))


def test_a_grid_too_fine_for_memory_is_refused_before_any_allocation():
    from huddle_env.scene import MAX_GRID_CELLS

    with pytest.raises(ValueError, match=r"grid_spacing = 0\.001 m gives 5e\+09 cells"):
        Scene.paper(grid_spacing=1e-3)
    fine = Scene.paper(grid_spacing=0.125)  # the finest grid of the convergence study fits
    nx, ny = fine.domain.shape
    assert nx * ny <= MAX_GRID_CELLS
