"""Policies learning together (agents.groups, ``agents.train --mode groups``): the lock-stepped colony, its
reproducibility, how it stops, and its statistics (agents.stats.group_effect)."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from agents import stats

from .conftest import TINY_ENV

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from agents import train  # noqa: E402
from agents.groups import Colony, group_slices  # noqa: E402
from huddle_env.envs.parallel import HuddleParallelEnv  # noqa: E402

ENV7 = dict(TINY_ENV, n_penguins=7)


def test_group_slices_cover_every_bird_once_in_contiguous_nearly_equal_groups():
    for n, g in ((7, 3), (100, 4), (5, 5), (4, 1)):
        sl = group_slices(n, g)
        birds = np.concatenate([np.arange(n)[s] for s in sl])
        assert (birds == np.arange(n)).all() and len(sl) == g
        assert max(s.stop - s.start for s in sl) - min(s.stop - s.start for s in sl) <= 1
    for bad in (0, 8, 2.0, True):
        with pytest.raises(ValueError, match="groups must be an integer"):
            group_slices(7, bad)


def _actions(t: int, n: int) -> np.ndarray:
    return np.stack([np.cos(0.7 * t + np.arange(n)), np.sin(1.3 * t - np.arange(n))], axis=1).astype(np.float32)


def test_the_colony_steps_the_env_once_with_every_groups_actions_and_hands_each_its_birds():
    steps = 8  # past the episode's end (6 decisions): the auto-reset and the terminal observation
    colony = Colony(3, **ENV7)
    seen: list[list] = [[] for _ in range(3)]

    def learner(g: int):
        view = colony.views[g]
        view.seed(5)
        seen[g].append(view.reset())
        for t in range(steps):
            seen[g].append(view.step(_actions(t, 7)[colony.slices[g]]))
        return g

    assert colony.run([lambda g=g: learner(g) for g in range(3)]) == [0, 1, 2]
    assert colony.steps == steps
    env = HuddleParallelEnv(**ENV7)  # the same episode by hand: every bird's actions at once
    obs = env.reset_arrays(seed=5)
    for g, sl in enumerate(colony.slices):
        assert np.array_equal(seen[g][0], obs[sl])
    for t in range(steps):
        obs, rew, trunc, energy, _ = env.step_arrays(_actions(t, 7))
        terminal = obs.copy()
        if trunc:
            obs = env.reset_arrays(seed=None)
        for g, sl in enumerate(colony.slices):
            o, r, d, infos = seen[g][t + 1]
            assert np.array_equal(o, obs[sl]) and np.array_equal(r, rew[sl].astype(np.float32))
            assert (d == trunc).all() and len(infos) == sl.stop - sl.start
            assert [i["energy_lost_j"] for i in infos] == pytest.approx(energy[sl], rel=0, abs=0)
            if trunc:
                assert all(i["TimeLimit.truncated"] for i in infos)
                assert np.array_equal(np.stack([i["terminal_observation"] for i in infos]), terminal[sl])
    colony.close()


@pytest.mark.timeout(120)
def test_an_error_in_one_learner_stops_every_learner_and_is_raised():
    colony = Colony(3, **ENV7)

    def learner(g: int):
        view = colony.views[g]
        view.reset()
        for t in range(5):
            if g == 1 and t == 2:
                raise KeyError("group 1 fails")
            view.step(_actions(t, 7)[colony.slices[g]])

    with pytest.raises(KeyError, match="group 1 fails"):
        colony.run([lambda g=g: learner(g) for g in range(3)])
    assert colony.steps == 2


@pytest.mark.timeout(120)
def test_a_learner_taking_more_steps_than_the_others_is_an_error_not_a_hang():
    colony = Colony(2, **ENV7)

    def learner(g: int):
        view = colony.views[g]
        view.reset()
        for t in range(3 + g):
            view.step(_actions(t, 7)[colony.slices[g]])

    with pytest.raises(RuntimeError, match="same number of steps"):
        colony.run([lambda g=g: learner(g) for g in range(2)])


@pytest.mark.timeout(120)
def test_one_extra_step_or_a_reset_out_of_turn_is_an_error_not_a_stale_result():
    for extra_of, kinds in ((0, None), (2, None), (None, (1, "reset"))):
        colony = Colony(3, **ENV7)

        def learner(g: int, extra_of=extra_of, kinds=kinds, colony=colony):
            view = colony.views[g]
            view.reset()
            for t in range(3 + (g == extra_of)):
                if kinds is not None and g == kinds[0] and t == 1:
                    view.reset()
                    continue
                view.step(_actions(t, 7)[colony.slices[g]])

        with pytest.raises(RuntimeError, match="same number of steps|must reset and step together"):
            colony.run([lambda g=g: learner(g) for g in range(3)])


def test_the_colony_flags_the_best_rollout_by_its_own_episodes_for_every_group_at_once():
    colony = Colony(2, **ENV7)
    colony.rollout_steps = 4  # episodes of 6 decisions: one ends in the second rollout and one in the third
    flags: list[list[bool]] = [[], []]
    totals: list[float] = []

    def learner(g: int):
        view = colony.views[g]
        view.reset()
        acc = np.zeros(view.num_envs)
        for t in range(12):
            _, r, d, _ = view.step(_actions(t, 7)[colony.slices[g]])
            acc += r
            if d.all():
                if g == 0:
                    totals.append(0.0)
                totals[-1] += float(acc.sum()) / 7
                acc[:] = 0
            if (t + 1) % 4 == 0:
                flags[g].append(colony.best_rollout)

    colony.run([lambda g=g: learner(g) for g in range(2)])
    assert flags[0] == flags[1]  # every group sees the same verdict at the end of each rollout
    assert flags[0][0] is False and flags[0][1] is True  # no episode ended in the first rollout
    assert colony.best_return == pytest.approx(max(totals), rel=1e-6)
    assert flags[0][2] == (totals[1] > totals[0])


def test_a_colony_needs_two_groups_and_a_bird_in_each():
    for bad in (1, 8):
        with pytest.raises(ValueError, match=r"groups must be an integer in \[2, N = 7\]"):
            Colony(bad, **ENV7)


def _groups_run(out, seed=3, groups=3):
    argv = ["--mode", "groups", "--groups", str(groups), "--scene", "training", "--penguins", "7",
            "--timesteps", "112", "--n-steps", "8", "--n-epochs", "1", "--decision-interval", "1.0",
            "--max-cycles", "6", "--seed", str(seed), "--out", str(out), "--no-progress",
            "--set", *[f"{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}" for k, v in TINY_ENV.items()
                       if k not in ("scene", "n_penguins", "decision_interval", "max_cycles")]]
    return train.main(argv)


def _policy_bytes(path) -> bytes:
    return zipfile.ZipFile(path).read("policy.pth")


def test_groups_training_is_reproducible_bit_for_bit_and_the_groups_learn_apart(tmp_path):
    a = _groups_run(tmp_path / "a")
    _groups_run(tmp_path / "b")
    # 112 agent-steps of a 7-bird colony with rollouts of 8 steps: 2 rollouts; groups of 2, 2 and 3 birds
    assert a["group_slices"] == [[0, 2], [2, 4], [4, 7]] and a["rollouts_per_group"] == 2
    assert a["timesteps_done"] == 2 * 8 * 7 and a["group_seeds"] == [3, 1003, 2003]
    for g in range(3):
        pa, pb = tmp_path / "a" / f"group_{g}", tmp_path / "b" / f"group_{g}"
        assert _policy_bytes(pa / "model.zip") == _policy_bytes(pb / "model.zip")
        ca, cb = (np.genfromtxt(p / "learning_curve.csv", delimiter=",", names=True) for p in (pa, pb))
        for col in ("timesteps", "mean_reward_per_step", "mean_heat_loss_w"):
            assert np.array_equal(ca[col], cb[col])
        assert (pa / "vecnormalize.npz").exists() and (pa / "model_best.zip").exists()
    assert _policy_bytes(tmp_path / "a/group_0/model.zip") != _policy_bytes(tmp_path / "a/group_1/model.zip")
    pooled = np.genfromtxt(tmp_path / "a/learning_curve.csv", delimiter=",", names=True)
    assert list(pooled["timesteps"]) == [8 * 7, 16 * 7]
    cfg = json.loads((tmp_path / "a/config.json").read_text())
    assert cfg["finished"] is True and cfg["stopped_by_wall_budget"] is False
    assert cfg["ppo"]["batch_size"] == 8 * 2 // 4 == cfg["ppo_per_group"][0]["batch_size"]
    # model_best of every group after the same rollout, the colony's best: the first (an episode of 6 decisions
    # ends in it) or the second
    assert cfg["best"]["timesteps"] in (8 * 7, 16 * 7)


def test_the_groups_cli_refuses_bad_counts_in_one_line(capsys):
    for argv, msg in ((["--groups", "1"], "--groups must be in [2, N = 30]"),
                      (["--groups", "31"], "--groups must be in [2, N = 30]"),
                      (["--n-envs", "2"], "--mode groups takes one env")):
        with pytest.raises(SystemExit) as e:
            train.parse_args(["--mode", "groups", *argv])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert msg in err[-1]


# ------------------------------------------------------------------ the group effect
def test_group_effect_of_identical_groups_is_no_spread_and_p_one():
    h = np.tile(np.array([[5.0], [5.4], [4.9]]), (1, 4))  # starts differ, groups do not
    e = stats.group_effect(h, n_perm=500)
    assert e["spread"] == 0.0 and e["null_spread"] == 0.0 and e["p"] == 1.0 and e["best_minus_rest"] == 0.0


def test_group_effect_finds_a_group_better_in_every_start():
    rng = np.random.default_rng(1)
    h = 5.0 + 0.05 * rng.standard_normal((5, 4))
    h[:, 2] -= 1.0  # group 2 loses 1 W less in every start
    e = stats.group_effect(h)
    # a permutation reaches the observed spread only when it puts the better bird of every start under one label:
    # 4 labels x (1/4)^5 = 1/256, the smallest p 5 starts of 4 groups can give (10 000 draws: sd 0.0006)
    assert e["p"] == pytest.approx(1.0 / 256, abs=0.002)
    assert e["best_minus_rest"] == pytest.approx(h[:, 2].mean() - np.delete(h, 2, axis=1).mean())
    assert e["excess"] > 0.5 and stats.group_effect(h) == e  # fixed RNG seed
    assert e["best_minus_rest"] < e["null_best_minus_rest"] < 0.0  # luck alone favours the best-picked group too


def test_group_effect_under_the_null_rejects_at_about_its_level():
    rng = np.random.default_rng(2)
    ps = [stats.group_effect(rng.standard_normal((5, 4)), n_perm=400, seed=k)["p"] for k in range(200)]
    # exchangeable groups: P(p <= 0.05) <= 0.05 (a valid permutation test); 200 draws, binomial sd 0.015
    assert np.mean(np.array(ps) <= 0.05) < 0.05 + 3 * 0.0155


def test_group_effect_refuses_what_it_cannot_test():
    for bad in (np.ones((3, 1)), np.ones(4), np.array([[1.0, np.nan]])):
        with pytest.raises(ValueError, match="heat must be"):
            stats.group_effect(bad)
