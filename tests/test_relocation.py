"""Tests of huddle_env.colony.relocation: who leaves, which way they walk, when they stop; the scene options."""

from __future__ import annotations

import math

import numpy as np
import pytest

from huddle_env import Scene, Simulation
from huddle_env.colony.relocation import PUSHING, STAYING, WALKING, relocation_directions


def hex_disc(spacing: float, radius: float) -> np.ndarray:
    n = int(radius / spacing) + 2
    r, c = np.meshgrid(np.arange(-2 * n, 2 * n + 1), np.arange(-n - 1, n + 2), indexing="ij")
    pts = np.stack([(c + 0.5 * (r % 2)) * spacing, r * spacing * math.sqrt(3) / 2], axis=-1).reshape(-1, 2)
    return pts[np.hypot(pts[:, 0], pts[:, 1]) <= radius]


LCT = -10.0


def huddle(windward=-20.0, leeward=-15.0):
    """A disc huddle at the origin: warm core (0 °C), cold rim colder on the upwind half."""
    x = hex_disc(0.6, 4.0) + [30.0, 20.0]
    rel = x - x.mean(axis=0)
    rim = np.hypot(rel[:, 0], rel[:, 1]) > 3.2
    t_wc = np.where(rim, np.where(rel[:, 0] < 0, windward, leeward), 0.0)
    return x, rel, rim, t_wc


def call(x, t_wc, state, p=1.0, push=False, margin=1.0, inward=0.5):
    return relocation_directions(x, t_wc, state, np.full(len(x), 0.5), start_probability=p, lower=LCT,
                                 margin=margin, radius=6.0, inward=inward, push=push)


def test_windward_rim_birds_colder_than_the_leeward_edge_leave_and_walk_round_toward_leeward():
    x, rel, rim, t_wc = huddle()
    state = np.zeros(len(x), dtype=np.int8)
    d = call(x, t_wc, state)
    upwind = rim & (rel[:, 0] < 0)
    np.testing.assert_array_equal(state == WALKING, upwind)  # the leeward rim is at T_lee, the core is warm
    r = np.hypot(rel[:, 0], rel[:, 1])[upwind]
    rhat = rel[upwind] / r[:, None]
    ccw = np.column_stack([-rhat[:, 1], rhat[:, 0]])
    toward_lee = ccw * np.sign(ccw[:, 0])[:, None]  # the tangent with a downwind (+x) component
    dd = d[upwind]
    np.testing.assert_allclose(np.hypot(dd[:, 0], dd[:, 1]), 1.0)
    off_axis = np.abs(rhat[:, 1]) > 1e-9
    assert np.all(np.sum(dd * toward_lee, axis=1)[off_axis] > 0.5)   # round the flank toward leeward
    np.testing.assert_allclose(np.sum(dd * rhat, axis=1), -0.5 / math.sqrt(1.25))  # inward weight 0.5
    assert np.all(d[~upwind] == 0.0)


def test_nobody_leaves_without_a_warm_place_a_chance_or_a_colder_spot():
    x, rel, rim, t_wc = huddle()
    for kwargs, tw in (({}, np.minimum(t_wc, -12.0)),       # no warm bird: nothing to seek
                       ({"p": 0.0}, t_wc),                   # no decision this step
                       ({"margin": 6.0}, t_wc)):             # windward only 5 °C colder than the leeward edge
        state = np.zeros(len(x), dtype=np.int8)
        d = call(x, tw, state, **kwargs)
        assert not state.any() and not d.any()


def test_a_walker_stops_in_the_leeward_sector_or_pushes_in_until_warm():
    x, rel, rim, t_wc = huddle()
    lee = int(np.argmax(rel[:, 0]))  # the leeward point
    for push, expect in ((False, STAYING), (True, PUSHING)):
        state = np.zeros(len(x), dtype=np.int8)
        state[lee] = WALKING
        d = call(x, t_wc, state, push=push)
        assert state[lee] == expect
        if push:
            rhat = rel[lee] / np.hypot(*rel[lee])
            np.testing.assert_allclose(d[lee], -rhat)  # straight toward the centre of mass
    state = np.zeros(len(x), dtype=np.int8)
    state[lee] = PUSHING
    warm = t_wc.copy()
    warm[lee] = LCT  # reached the TNZ
    call(x, warm, state, push=True)
    assert state[lee] == STAYING


def test_bad_state_arrays_are_refused():
    x, rel, rim, t_wc = huddle()
    with pytest.raises(ValueError, match="relocating"):
        relocation_directions(x, t_wc, np.zeros(len(x), dtype=bool), np.zeros(len(x)), start_probability=1.0,
                              lower=LCT, margin=1.0, radius=6.0, inward=0.5)


def test_scene_options_are_validated():
    with pytest.raises(ValueError, match="relocation_drive"):
        Scene.training(relocation_drive=0.6)  # above max_drive 0.5
    with pytest.raises(ValueError, match="relocation_wait"):
        Scene.training(relocation_wait=0.0)
    with pytest.raises(ValueError, match="relocation_push"):
        Scene.training(relocation_push=1)


def test_relocation_runs_are_reproducible_and_off_leaves_the_rule_alone():
    scene = Scene.training(n_penguins=20, duration=30.0, placement="clump", relocation_drive=0.05,
                           relocation_wait=5.0, relocation_push=True)
    a, b = Simulation(scene, seed=3), Simulation(scene, seed=3)
    a.run()
    b.run()
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.relocating, b.relocating)
    off = Simulation(scene.replace(relocation_drive=0.0), seed=3)
    np.testing.assert_array_equal(off.rule_drive(), Simulation(Scene.training(
        n_penguins=20, duration=30.0, placement="clump", relocation_drive=0.0, relocation_cohesion=0.0),
        seed=3).rule_drive())
    assert not off.relocating.any()


def test_cohesion_is_the_least_inward_drive_of_huddle_birds_and_only_with_relocation_on():
    scene = Scene.training(n_penguins=30, placement="clump", wind_speed=0.0, relocation_drive=0.05,
                           relocation_cohesion=0.01)
    sim = Simulation(scene, seed=1)
    sim.t_wc = np.zeros(sim.n_penguins)  # everyone in the TNZ: the rule's b is 0, nobody relocates
    d = sim.rule_drive()
    rel = sim.positions.mean(axis=0) - sim.positions
    unit = rel / np.hypot(rel[:, 0], rel[:, 1])[:, None]
    np.testing.assert_allclose(d, 0.01 / scene.behaviour.max_drive * unit)  # all within the huddle radius
    off = Simulation(scene.replace(relocation_drive=0.0), seed=1)
    off.t_wc = np.zeros(off.n_penguins)
    assert not off.rule_drive().any()


def test_relocation_leaves_birds_that_act_alone():
    """Relocation is part of the built-in rule: an episode in which every bird acts (the caller's drive)
    is bit for bit the same with it on or off."""
    from huddle_env.envs.parallel import HuddleParallelEnv

    rng = np.random.default_rng(5)
    acts = rng.uniform(-1.0, 1.0, (8, 16, 2))
    out = []
    for drive in (0.0, 0.05):
        env = HuddleParallelEnv(scene="training", n_penguins=16, relocation_drive=drive, placement="clump")
        env.reset_arrays(seed=2)
        for a in acts:
            env.step_arrays(a)
        out.append((env.sim.positions.copy(), env.sim.heat.temperature.copy()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
