"""Adversarial drives (tests/stress/adversarial.py): the worst speed ratio each reaches stays below 1
(the bound) and every wind step meets its cfl. The committed learned model that broke the experiment's
field runs past its old failure (a wind refresh at t = 60 s) in the default run; the rest is slow."""

from __future__ import annotations

import pytest

from huddle_env.envs.episode import EpisodeError

from . import adversarial as adv


def _held(res, env):
    assert res["outcome"] == "held", res["outcome"]
    assert res["ratio"] < 1.0
    assert res["cfl"] <= env.sim.wind.cfl * (1 + 1e-12)


def test_learned_model_that_broke_the_field_runs_past_its_old_failure():
    env = adv.make_env("default", "periodic")
    res = adv.drive(env, adv.learned("learned_s1"), 2000, 30)  # failed in the refresh at t = 60 s before
    _held(res, env)
    assert res["simulated_s"] == 150.0 and res["peak_m_s"] > 20 * 5.0  # through the gaps of its wall


@pytest.mark.slow
@pytest.mark.parametrize("walls", ["periodic", "slip"])
@pytest.mark.parametrize("name", sorted(adv.SCRIPTED))
def test_scripted_extremes_stay_below_the_bound(name, walls):
    env = adv.make_env("default", walls)
    _held(adv.drive(env, adv.SCRIPTED[name], 2000, 60), env)


@pytest.mark.slow
def test_learned_model_on_the_fine_grid_stays_below_the_bound():
    env = adv.make_env("default", "periodic", grid_spacing=0.125)
    _held(adv.drive(env, adv.learned("learned_s1"), 2000, 30), env)


@pytest.mark.slow
def test_a_short_search_for_the_worst_drive_stays_below_the_bound():
    res = adv.cem("default", "periodic", 0.5, decisions=30, population=4, iterations=2)
    assert res["outcome"] == "held" and res["ratio"] < 1.0


#: the storm test field of agents/experiment_open_ice_fields_config.json (the weather benchmark's storm)
STORM = [[0.0, 5.0, 0.0, -25.0], [2400.0, 5.0, 0.0, -25.0], [3000.0, 20.0, 0.0, -25.0], [5700.0, 20.0, 0.0, -25.0],
         [6300.0, 5.0, 0.0, -25.0]]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=EpisodeError, reason="known defect: under the 20 m/s storm on open ice this learned colony drives "
                                       "the air below the coldest ambient (-26.05 degC at x = 45.125 m, y = 29.875 m, "
                                       "t = 5320 s): the heat step is not bounded there")
def test_a_learned_colony_in_a_storm_on_open_ice_keeps_the_air_within_its_bounds():
    from pathlib import Path

    from agents.experiment.episodes import run_episode

    model = Path(__file__).resolve().parents[2] / "benchmarks/results/selfish_open_ice_frame_models/learned_s2/model.zip"
    env_kw = {"scene": "open_ice", "decision_interval": 5.0, "n_penguins": 100, "length_x": 88.0, "length_y": 30.0,
              "placement_region": (15.0, 45.0, 7.0, 23.0), "weather": STORM, "max_cycles": 1080}  # to t = 5400 s
    res = run_episode(env_kw, 2003, "learned", None, str(model))
    assert res["row"]["simulated_s"] == 5400.0
