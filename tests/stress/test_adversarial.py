"""Adversarial drives (tests/stress/adversarial.py): the worst speed ratio each reaches stays below 1
(the bound) and every wind step meets its cfl. The committed learned model that broke the experiment's
field runs past its old failure (a wind refresh at t = 60 s) in the default run; the rest is slow."""

from __future__ import annotations

import pytest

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
