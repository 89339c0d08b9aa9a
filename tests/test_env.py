"""The PettingZoo env and the Gymnasium focal env: API contracts, seeding, pickling, errors."""

from __future__ import annotations

import copy
import math
import pickle
import types
from functools import partial

import gymnasium
import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test
from pettingzoo.utils import conversions

import huddle_env  # noqa: F401  (registers the envs)
from huddle_env import Scene, Simulation, huddle_v0
from huddle_env.envs.focal import HuddleFocalEnv
from huddle_env.envs.observations import OBS_SIZE, observation_table
from huddle_env.envs.parallel import HuddleParallelEnv

from .conftest import TINY_ENV, TINY_OPEN_ICE_ENV


def tiny(**kw):
    return huddle_v0.parallel_env(**{**TINY_ENV, **kw})


def test_parallel_api():
    parallel_api_test(tiny(), num_cycles=20)


def test_aec_api_checks_observations_in_space():
    api_test(huddle_v0.env(**TINY_ENV), num_cycles=20)


def test_parallel_seed():
    parallel_seed_test(partial(huddle_v0.parallel_env, **TINY_ENV), num_cycles=10)


def test_aec_seed_whole_episode():
    # parallel_seed_test compares only the first step; the AEC seed test runs whole cycles
    seed_test(lambda: conversions.parallel_to_aec(tiny()), num_cycles=10)


def test_open_ice_passes_every_checker_the_walled_scene_passes():
    """scene="open_ice" through the parallel, AEC, focal and vector envs: PettingZoo's API and seed tests,
    Gymnasium's and SB3's checkers, and the vector env's batch."""
    from gymnasium.utils.env_checker import check_env

    parallel_api_test(huddle_v0.parallel_env(**TINY_OPEN_ICE_ENV), num_cycles=20)
    api_test(huddle_v0.env(**TINY_OPEN_ICE_ENV), num_cycles=20)
    parallel_seed_test(partial(huddle_v0.parallel_env, **TINY_OPEN_ICE_ENV), num_cycles=10)
    seed_test(lambda: conversions.parallel_to_aec(huddle_v0.parallel_env(**TINY_OPEN_ICE_ENV)), num_cycles=10)
    env = gymnasium.make("huddle_env/HuddleFocal-v0", **TINY_OPEN_ICE_ENV)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(HuddleFocalEnv(**TINY_OPEN_ICE_ENV), warn=True)
    from huddle_env.envs.vector import HuddleVectorEnv

    with HuddleVectorEnv(2, num_workers=1, **TINY_OPEN_ICE_ENV) as venv:
        obs, _ = venv.reset(seed=0)
        assert obs.shape == (2, 4, OBS_SIZE) and venv.observation_space.contains(obs)
        obs, rew, term, trunc, _ = venv.step(np.zeros((2, 4, 2), dtype=np.float32))
        assert venv.observation_space.contains(obs) and np.all(np.isfinite(rew)) and not term.any()


def test_open_ice_with_random_weather_passes_every_checker():
    """weather="random" on open ice (its band across y, a schedule drawn per episode from the reset seed):
    PettingZoo's API and seed tests, Gymnasium's and SB3's checkers; the spaces keep their shapes."""
    from gymnasium.utils.env_checker import check_env

    kw = {**TINY_OPEN_ICE_ENV, "weather": "random", "length_y": 14.0, "cross_fringe_length": 6.0}
    parallel_api_test(huddle_v0.parallel_env(**kw), num_cycles=20)
    api_test(huddle_v0.env(**kw), num_cycles=20)
    parallel_seed_test(partial(huddle_v0.parallel_env, **kw), num_cycles=10)
    seed_test(lambda: conversions.parallel_to_aec(huddle_v0.parallel_env(**kw)), num_cycles=10)
    env = gymnasium.make("huddle_env/HuddleFocal-v0", **kw)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(HuddleFocalEnv(**kw), warn=True)
    penv = huddle_v0.parallel_env(**kw)
    penv.reset(seed=3)
    first = penv.sim.weather
    penv.reset(seed=4)
    assert penv.sim.weather != first and penv.observation_space(penv.agents[0]).shape == (OBS_SIZE,)
    penv.reset(seed=3)
    assert penv.sim.weather == first
    # the preset fits the weather when no geometry is named: the band across y is added
    assert huddle_v0.parallel_env(scene="open_ice", weather="random", n_penguins=20).scene.cross_fringe_length > 0


def test_render_rgb_array():
    render_test(partial(huddle_v0.env, **TINY_ENV))
    env = tiny(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] > 10 and frame.shape[1] > 10
    env.render("ignored")  # RLlib passes an argument
    env.close()


def test_max_cycles():
    mod = types.SimpleNamespace(parallel_env=partial(huddle_v0.parallel_env, **{k: v for k, v in TINY_ENV.items() if k != "max_cycles"}),
                                env=partial(huddle_v0.env, **{k: v for k, v in TINY_ENV.items() if k != "max_cycles"}))
    max_cycles_test(mod)


def test_registered_make():
    env = pettingzoo.make("parallel", "huddle-v0", **TINY_ENV)
    assert isinstance(env, HuddleParallelEnv)
    assert len(env.possible_agents) == TINY_ENV["n_penguins"]
    aec = pettingzoo.make("aec", "huddle-v0", **TINY_ENV)
    aec.reset(seed=1)
    assert aec.agent_selection == "penguin_0"


def test_spaces_are_the_same_objects_and_bounded():
    env = tiny()
    a = env.possible_agents[0]
    assert env.observation_space(a) is env.observation_space(a)
    assert env.action_space(a) is env.action_space(env.possible_agents[-1])
    box = env.observation_space(a)
    assert box.dtype == np.float32 and box.shape == (OBS_SIZE,)
    assert np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))
    assert env.action_space(a).shape == (2,)
    assert len(observation_table(env.scene)) == OBS_SIZE


def test_docstring_observation_table_matches_code():
    doc = HuddleParallelEnv.__doc__
    for i, entry in enumerate(observation_table(Scene.training())):
        assert f"| {i} | {entry.name}" in doc, entry.name


def test_rewards_infos_and_truncation():
    env = tiny()
    obs, infos = env.reset(seed=3)
    assert set(obs) == set(env.possible_agents)
    steps = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        steps += 1
        for a in rew:
            assert rew[a] < 0.0  # every bird loses heat
            info = infos[a]
            assert info["energy_lost_j"] > 0 and info["heat_loss_w"] > 0
            assert {"t_wc", "in_tnz", "distance_m"} <= set(info)
            assert not term[a]
    assert steps == TINY_ENV["max_cycles"]
    with pytest.raises(ValueError, match="finished"):
        env.step({})


def test_reward_scale_is_heat_over_reference():
    env = tiny(walking_cost=0.0)
    env.reset(seed=0)
    _, rew, _, _, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    for a in rew:
        assert rew[a] == pytest.approx(-infos[a]["energy_lost_j"] / env.energy_scale, rel=1e-12)


def test_state_vector():
    env = tiny()
    env.reset(seed=0)
    s = env.state()
    assert s.dtype == np.float32 and s.shape == env.state_space.shape
    assert env.state_space.contains(s)


def test_pickle_and_deepcopy_continue_bit_for_bit():
    env = tiny()
    env.reset(seed=5)
    act = {a: np.array([0.3, -0.2], np.float32) for a in env.agents}
    env.step(act)
    clone = pickle.loads(pickle.dumps(env))
    deep = copy.deepcopy(env)
    assert clone.sim is not env.sim and clone._np_random is not env._np_random
    for e in (env, clone, deep):
        e.step(act)
    np.testing.assert_array_equal(env.sim.positions, clone.sim.positions)
    np.testing.assert_array_equal(env.sim.positions, deep.sim.positions)
    np.testing.assert_array_equal(env.sim.air_temperature, clone.sim.air_temperature)


def test_reset_seed_reproduces_and_different_seeds_differ():
    def run(seed):
        env = tiny()
        env.reset(seed=seed)
        for _ in range(3):
            env.step({a: np.array([0.5, 0.1], np.float32) for a in env.agents})
        return env.sim.positions.copy(), env.sim.t_wc.copy()

    p0, t0 = run(11)
    p1, t1 = run(11)
    p2, _ = run(12)
    np.testing.assert_array_equal(p0, p1)
    np.testing.assert_array_equal(t0, t1)
    assert not np.array_equal(p0, p2)


def test_unknown_keyword_raises():
    with pytest.raises(ValueError, match="unknown scene parameter 'colour'"):
        huddle_v0.parallel_env(colour="blue")
    with pytest.raises(ValueError, match="decision_interval"):
        huddle_v0.parallel_env(decision_interval=0.3)
    with pytest.raises(ValueError, match="max_cycles"):
        huddle_v0.parallel_env(max_cycles=0)
    with pytest.raises(ValueError, match="render_mode"):
        huddle_v0.parallel_env(render_mode="ascii")


@pytest.mark.parametrize("bad", [np.array([np.nan, 0.0]), np.array([0.0, np.inf])])
def test_bad_action_names_agent(bad):
    env = tiny()
    env.reset(seed=0)
    acts = {a: np.zeros(2, np.float32) for a in env.agents}
    acts["penguin_2"] = bad
    before = env.sim.positions.copy()
    with pytest.raises(ValueError, match="penguin_2"):
        env.step(acts)
    np.testing.assert_array_equal(env.sim.positions, before)  # nothing half-updated


def test_out_of_range_actions_are_clipped():
    e1, e2 = tiny(), tiny()
    e1.reset(seed=2)
    e2.reset(seed=2)
    e1.step({a: np.array([5.0, -7.0]) for a in e1.agents})
    e2.step({a: np.array([1.0, -1.0]) for a in e2.agents})
    np.testing.assert_array_equal(e1.sim.positions, e2.sim.positions)


def test_wrong_agent_and_missing_agent_raise():
    env = tiny()
    env.reset(seed=0)
    acts = {a: np.zeros(2) for a in env.agents}
    with pytest.raises(ValueError, match="unknown agent 'penguin_99'"):
        env.step({**acts, "penguin_99": np.zeros(2)})
    acts.pop("penguin_1")
    with pytest.raises(ValueError, match="missing"):
        env.step(acts)
    with pytest.raises(ValueError, match="shape"):
        env.step({a: np.zeros(3) for a in env.agents})


def test_focal_env_checkers():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("huddle_env/HuddleFocal-v0", **TINY_ENV)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(HuddleFocalEnv(**TINY_ENV), warn=True)


def test_focal_env_rollout_and_truncation():
    env = HuddleFocalEnv(**TINY_ENV)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    n = 0
    trunc = False
    while not trunc:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert np.isfinite(r) and not term
        n += 1
    assert n == TINY_ENV["max_cycles"]


def test_rule_beats_random_and_standing_still_in_a_cold_wind():
    """At T_a = −11 °C in a 4 m/s wind a lone bird is below the TNZ (T_wc ≈ −16 °C); the
    article's rule gathers the birds, their shared heat lifts some of them into the TNZ, and they
    lose less heat than birds that wander at random or stand where they started. Forty birds: the felt
    wind is read on a ring exposure_offset (1.5 m) outside each body, so a smaller clump shelters no one."""
    from huddle_env.envs.policies import ArticleRulePolicy, RandomPolicy, StandStillPolicy

    kw = dict(scene="training", n_penguins=40, length_x=24.0, length_y=14.0,
              placement_region=(4.0, 16.0, 2.0, 12.0), wind_spinup_time=8.0, air_temperature=-11.0,
              wind_speed=4.0, decision_interval=10.0, max_cycles=40, coupling_dt=1.0, drive_slope=0.02)
    results = {}
    for name in ("rule", "random", "still"):
        env = huddle_v0.parallel_env(**kw)
        obs, _ = env.reset(seed=0)
        pol = {"rule": ArticleRulePolicy(env.scene), "random": RandomPolicy(0), "still": StandStillPolicy()}[name]
        rewards, tnz = [], []
        while env.agents:
            obs, rew, _, _, infos = env.step(pol.act(obs))
            rewards.append(np.mean(list(rew.values())))
            tnz.append(np.mean([i["in_tnz"] for i in infos.values()]))
        results[name] = (float(np.mean(rewards)), float(np.mean(tnz)))
    for other in ("random", "still"):
        assert results["rule"][0] > results[other][0], results
        assert results["rule"][1] > results[other][1], results


def test_rule_policy_through_the_env_reproduces_the_simulations_builtin_rule():
    """Observation → rule action → env.step equals Simulation.step() with its own rule (same
    seed), to the float32 round-off of the observation, when a decision is one coupling step."""
    from huddle_env.envs.policies import ArticleRulePolicy
    from huddle_env.scene import Numerics

    dt = Numerics().coupling_dt
    kw = dict(TINY_ENV, n_penguins=6, decision_interval=dt, max_cycles=int(round(15.0 / dt)), air_temperature=-30.0)
    env = huddle_v0.parallel_env(**kw)
    obs, _ = env.reset(seed=4)
    sim = Simulation(env.scene, seed=env.sim.seed)
    np.testing.assert_array_equal(sim.positions, env.sim.positions)
    policy = ArticleRulePolicy(env.scene)
    while env.agents:
        obs, *_ = env.step(policy.act(obs))
        sim.step()
    assert np.max(np.abs(sim.positions - env.sim.positions)) < 1e-4
    assert np.max(np.abs(sim.t_wc - env.sim.t_wc)) < 1e-3
    assert np.max(np.abs(sim.positions - sim.positions[0])) > 0  # they moved


def test_readme_observation_table_is_the_code_table():
    from pathlib import Path

    from huddle_env.envs.observations import OBS_README_BEGIN, OBS_README_END, observation_markdown

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    table = text.split(OBS_README_BEGIN, 1)[1].split(OBS_README_END, 1)[0].strip()
    assert table == observation_markdown().strip(), "run `python -m huddle_env.envs.observations`"


def test_rollout_cli_writes_its_outputs(tmp_path, capsys):
    import json

    from baselines.rollout import main

    out = tmp_path / "ro"
    summary = main(["--scene", "training", "--penguins", "6", "--minutes", "1", "--record-every", "20",
                    "--no-progress", "--out", str(out), "--set", "length_x=16.0", "length_y=10.0",
                    "placement_region=(3, 12, 2, 8)", "wind_spinup_time=4.0"])
    for name in ("metrics.csv", "metrics.json", "summary.json", "snapshots.png", "snapshots_zoom.png"):
        assert (out / name).stat().st_size > 0, name

    def strict(text):  # RFC 8259: no NaN / Infinity
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))

    rows = strict((out / "metrics.json").read_text())
    assert [r["time_s"] for r in rows] == [0.0, 20.0, 40.0, 60.0]
    written = strict((out / "summary.json").read_text())
    assert written["scene_parameters"]["placement_region"] == [3, 12, 2, 8]  # the tuple syntax of --set
    for key, value in summary["scene_parameters"].items():  # inf (e.g. no vertical exchange) is null in JSON
        null = value is None or (isinstance(value, float) and math.isinf(value))  # None: constant weather
        assert (written["scene_parameters"][key] is None) == null, key
    for r in rows + [written]:
        for key in ("n_penguins", "n_huddles", "n_interior", "n_windward", "n_leeward", "n_side"):
            assert type(r[key]) is int, (key, r[key])
        assert r["largest_n_members"] is None or type(r["largest_n_members"]) is int
        assert (r["largest_n_members"] is None) == (r["n_huddles"] == 0) == (r["largest_area_m2"] is None)
    assert written["n_penguins"] == 6 and 0.0 <= written["tnz_fraction"] <= 1.0
    assert summary["n_penguins"] == 6
    assert "| fraction in TNZ |" in capsys.readouterr().out


def test_density_observation_bound_is_independent_of_colony_size_and_holds():
    """The local-density bound is one number for every N (a policy's normalisation does not change with the
    colony size); it bounds the densest packing at the hard-core distance (a hexagonal lattice, far larger than
    the kernel's support) and that packing comes within 20 % of it; random hard-core configurations stay below."""
    from huddle_env.colony import sph
    from huddle_env.colony.placement import _random_separated
    from huddle_env.envs.observations import OBS_DENSITY, density_bound, observation_bounds

    highs = {n: HuddleParallelEnv(**{**TINY_ENV, "n_penguins": n}).observation_space("penguin_0").high[OBS_DENSITY]
             for n in (2, 12, 24)}  # 24: near the 28 the tiny region holds
    highs[800] = observation_bounds(Scene.paper(n_penguins=800))[1][OBS_DENSITY]
    assert len(set(map(float, highs.values()))) == 1, highs
    for scene in (Scene.training(), Scene.training(hard_core_distance=0.4, contact_distance=0.65),
                  Scene.training(smoothing_length=3.0)):
        b = scene.behaviour
        bound = density_bound(b)
        assert observation_table(scene)[OBS_DENSITY].high == bound
        d, h = b.hard_core_distance, b.smoothing_length
        k = int(2 * h / d) + 3
        ii, jj = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
        lattice = np.column_stack([(d * (ii + 0.5 * (jj % 2))).ravel(), (d * np.sqrt(3) / 2 * jj).ravel()])
        centre = float(sph.density_at(np.zeros((1, 2)), lattice, h)[0])
        assert 0.8 * bound < centre <= bound, (centre, bound)  # the bound's edge term grows as d/h: 7 % at h = 10 m
        rng = np.random.default_rng(0)
        n_random = int(0.4 * (2 * h) ** 2 / (np.pi * d * d / 4))  # a crowded square of the kernel's size
        pts = _random_separated(n_random, (0.0, 2 * h, 0.0, 2 * h), d, rng)
        assert sph.density(pts, h).max() <= bound


def test_follow_rule_birds_move_as_in_a_rollout():
    """Agents handed to the built-in rule (``follow_rule``) move bit for bit as the simulation's own rollout
    moves them (relocation on, the rule re-evaluated every coupling step); the others keep their action."""
    kw = dict(scene="training", n_penguins=12, relocation_drive=0.05)
    env = HuddleParallelEnv(**kw)
    env.reset_arrays(seed=3)
    n = env.sim.n_penguins
    ref = HuddleParallelEnv(**kw)
    ref.reset_arrays(seed=3)
    for _ in range(4):
        env.step_arrays(np.full((n, 2), 0.7), follow_rule=np.ones(n, dtype=bool))
        ref.sim.steps(ref.steps_per_decision)
    assert np.array_equal(env.sim.positions, ref.sim.positions)
    assert np.array_equal(env.sim.heat.temperature, ref.sim.heat.temperature)
    # one bird keeps its action: it walks where it is driven, the rest as the rule moves them
    mask = np.ones(n, dtype=bool)
    mask[0] = False
    a = HuddleParallelEnv(**kw)
    a.reset_arrays(seed=3)
    b = HuddleParallelEnv(**kw)
    b.reset_arrays(seed=3)
    act = np.zeros((n, 2))
    act[0] = (1.0, 0.0)
    a.step_arrays(act, follow_rule=mask)
    act[0] = (-1.0, 0.0)
    b.step_arrays(act, follow_rule=mask)
    assert a.sim.positions[0, 0] > b.sim.positions[0, 0]
    with pytest.raises(ValueError, match="follow_rule"):
        a.step_arrays(act, follow_rule=np.ones(n + 1, dtype=bool))
    with pytest.raises(ValueError, match="follow_rule"):
        a.step_arrays(act, follow_rule=np.ones(n))


@pytest.mark.parametrize("direction", ["global", "local"])
def test_observations_are_the_checked_functions_values_bit_for_bit(direction):
    """build_observations reads the heading, the distance and the density from the Simulation's own state
    without the public functions' checks: the same numbers as huddle_target and sph.density give."""
    from huddle_env.colony import sph
    from huddle_env.envs.observations import build_observations, huddle_target, observation_bounds

    env = HuddleParallelEnv(**TINY_ENV, direction=direction)
    env.reset(seed=3)
    for _ in range(3):
        env.step_arrays(np.full((env.sim.n_penguins, 2), 0.5))
    sim = env.sim
    low, high = observation_bounds(sim.scene)
    e, dist = huddle_target(sim.positions, sim.scene.behaviour)
    rho = sph.density(sim.positions, sim.scene.behaviour.smoothing_length)
    obs = build_observations(sim)
    np.testing.assert_array_equal(obs[:, 6:8], np.clip(e, low[6:8], high[6:8]).astype(np.float32))
    np.testing.assert_array_equal(obs[:, 8], np.clip(dist, low[8], high[8]).astype(np.float32))
    np.testing.assert_array_equal(sim.local_density, rho)
    np.testing.assert_array_equal(obs[:, 9], np.clip(rho, low[9], high[9]).astype(np.float32))


def test_wind_instability_names_the_simulation_time_the_decision_and_the_actions():
    """The wind solver raises on its own clock (spin-up and settles only); the env's error names the
    simulation's time, the solver's clock beside it, the decision and its actions' extremes, in one line."""
    from huddle_env.errors import NumericalInstabilityError

    env = HuddleParallelEnv(scene="training", n_penguins=6, wind_refresh_tolerance=0.0,
                            wind_refresh_solid_tolerance=0.0)
    env.reset_arrays(seed=0)
    env.sim.wind.pressure[20, 10] = np.nan  # read by the wind's next step only: at the refresh at t = 30 s
    actions = np.tile([0.5, -0.25], (6, 1))
    with pytest.raises(NumericalInstabilityError) as info:
        for _ in range(10):
            env.step_arrays(actions)
    err, text = info.value, str(info.value)
    assert err.time == pytest.approx(30.0) and err.time == pytest.approx(env.sim.time)
    assert err.solver_time == pytest.approx(env.scene.numerics.wind_spinup_time, abs=0.1)
    assert err.field.startswith("wind") and "at t = 30.0000 s (solver clock" in text
    assert "decision 5 (t = 25–30 s; actions x in [0.5, 0.5], y in [-0.25, -0.25], largest norm 0.559)" in text
    assert "\n" not in text
    assert pickle.loads(pickle.dumps(err)).args == err.args  # a worker process sends it whole
