"""The array API: HuddleParallelEnv.step_arrays, Simulation.steps, and HuddleVectorEnv (in-process and workers)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from huddle_env.envs.parallel import HuddleParallelEnv
from huddle_env.envs.vector import INFO_KEYS, HuddleVectorEnv, WorkerError
from huddle_env.scene import Scene
from huddle_env.sim.simulation import Simulation

from .conftest import TINY_ENV, TINY_SCENE

N = TINY_ENV["n_penguins"]
CYCLES = TINY_ENV["max_cycles"]
B = 3


def _actions(steps: int, seed: int = 1) -> np.ndarray:
    # beyond [-1, 1] on purpose: clipping is part of the contract
    return np.random.default_rng(seed).uniform(-1.3, 1.3, (steps, B, N, 2)).astype(np.float32)


def _parallel_reference(actions: np.ndarray, seed: int) -> list[np.ndarray]:
    """What B HuddleParallelEnv (env j reset with seed + j, reset again when it truncates) return."""
    envs = [HuddleParallelEnv(**TINY_ENV) for _ in range(B)]
    first = [e.reset(seed=seed + j)[0] for j, e in enumerate(envs)]
    out = [np.stack([np.stack([o[a] for a in e.possible_agents]) for o, e in zip(first, envs)])]
    for act in actions:
        obs, rew, trunc, final, heat = [], [], [], [], []
        for j, e in enumerate(envs):
            o, r, _, t, inf = e.step({a: act[j, i] for i, a in enumerate(e.possible_agents)})
            ob = np.stack([o[a] for a in e.possible_agents])
            tr = np.array([t[a] for a in e.possible_agents])
            heat.append([inf[a]["heat_loss_w"] for a in e.possible_agents])
            fin = np.zeros_like(ob)
            if tr.all():
                fin = ob
                o, _ = e.reset()
                ob = np.stack([o[a] for a in e.possible_agents])
            obs.append(ob)
            rew.append([r[a] for a in e.possible_agents])
            trunc.append(tr)
            final.append(fin)
        out += [np.stack(obs), np.array(rew), np.stack(trunc), np.stack(final), np.array(heat)]
    return out


def _vector_run(actions: np.ndarray, seed: int, workers: int) -> list[np.ndarray]:
    with HuddleVectorEnv(B, num_workers=workers, **TINY_ENV) as venv:
        obs, infos = venv.reset(seed=seed)
        assert obs.shape == (B, N, 10) and obs.dtype == np.float32
        assert set(INFO_KEYS) <= set(infos) and infos["heat_loss_w"].shape == (B, N)
        out = [obs]
        for k, act in enumerate(actions):
            obs, rew, term, trunc, infos = venv.step(act)
            assert rew.shape == (B, N) and term.shape == trunc.shape == (B, N) and not term.any()
            assert venv.observation_space.contains(obs)  # (num_envs, N, 10): every agent's box
            assert all(venv.agent_observation_space.contains(o) for o in obs.reshape(-1, 10))
            ended = (k + 1) % CYCLES == 0
            assert trunc.all() == ended and infos["_final_observation"].all() == ended
            out += [obs, rew, trunc, infos["final_observation"], infos["heat_loss_w"]]
    return out


def test_vector_env_is_the_parallel_env_bit_for_bit_across_an_auto_reset():
    acts = _actions(CYCLES + 3)
    ref = _parallel_reference(acts, seed=5)
    got = _vector_run(acts, seed=5, workers=1)
    assert len(ref) == len(got)
    for a, b in zip(ref, got):
        np.testing.assert_array_equal(a, b)


def test_workers_give_the_same_numbers_as_one_process():
    acts = _actions(CYCLES + 2, seed=2)
    one = _vector_run(acts, seed=9, workers=1)
    two = _vector_run(acts, seed=9, workers=2)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)


def test_seed_sequence_none_continues_and_per_env_seeds():
    with HuddleVectorEnv(B, **TINY_ENV) as venv:
        o1, _ = venv.reset(seed=[4, 4, 7])
        np.testing.assert_array_equal(o1[0], o1[1])
        assert not np.array_equal(o1[0], o1[2])
        o2, _ = venv.reset(seed=4)  # env j gets 4 + j
        np.testing.assert_array_equal(o2[0], o1[0])
        assert not np.array_equal(o2[1], o1[1])
        o3, _ = venv.reset()  # each env's own stream continues: new starts
        assert not np.array_equal(o3[0], o2[0])


def test_worker_errors_and_attribute_calls():
    with HuddleVectorEnv(2, num_workers=2, **TINY_ENV) as venv:
        venv.reset(seed=0)
        assert venv.call(1, "max_cycles") == CYCLES
        venv.set_attr(1, "walking_cost", 0.0)
        assert venv.call(1, "walking_cost") == 0.0 and venv.call(0, "walking_cost") != 0.0
        assert venv.call(0, "state").shape == (5 * N + 1,)
        with pytest.raises(AttributeError, match="no_such_attribute") as info:
            venv.call(0, "no_such_attribute")
        assert isinstance(info.value.__cause__, WorkerError) and "worker traceback" in str(info.value.__cause__)
        with pytest.raises(AttributeError, match="worker processes"):
            venv.envs  # noqa: B018
        venv.close()
        venv.close()  # idempotent
        with pytest.raises(ValueError, match="closed"):
            venv.step(np.zeros((2, N, 2)))


def test_an_instability_in_a_worker_reaches_the_parent_as_itself():
    from huddle_env.errors import NumericalInstabilityError

    err = NumericalInstabilityError("wind u", 12.5, index=(3, 4), position=(1.5, 2.0), value=float("nan"), hint="h")
    copy = pickle.loads(pickle.dumps(err))
    assert type(copy) is NumericalInstabilityError and str(copy) == str(err)
    assert (copy.field, copy.time, copy.index, copy.position, copy.hint) == ("wind u", 12.5, (3, 4), (1.5, 2.0), "h")
    kw = dict(TINY_ENV, heat_every=5)  # a temperature step within the 6 one-second decisions of the episode
    broken = HuddleParallelEnv(**kw)
    broken.reset(seed=0)
    broken.sim.heat._T[2, 2] = np.nan  # a non-finite air temperature: the next step must stop, naming it
    with HuddleVectorEnv(2, num_workers=2, **kw) as venv:
        venv.reset(seed=0)
        venv.set_attr(1, "sim", broken.sim)  # pickled into worker 1
        with pytest.raises(NumericalInstabilityError, match="became unstable") as info:
            for _ in range(6):
                venv.step(np.zeros((2, N, 2)))
        assert isinstance(info.value.__cause__, WorkerError) and "worker traceback" in str(info.value.__cause__)


@pytest.mark.parametrize("kwargs, match", [
    (dict(num_envs=0), "num_envs"),
    (dict(num_envs=2.0), "num_envs"),
    (dict(num_envs=2, num_workers=3), "num_workers"),
    (dict(num_envs=2, num_workers=-1), "num_workers"),
    (dict(num_envs=2, start_method="threads", num_workers=2), "start_method"),
    (dict(num_envs=1, render_mode="rgb_array"), "render_mode"),
    (dict(num_envs=1, no_such_field=1), "no_such_field"),
])
def test_bad_construction_names_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HuddleVectorEnv(**{**TINY_ENV, **kwargs})


def test_bad_actions_and_seeds_name_what_is_wrong():
    with HuddleVectorEnv(2, **TINY_ENV) as venv:
        with pytest.raises(ValueError, match="before reset"):
            venv.step(np.zeros((2, N, 2)))
        with pytest.raises(ValueError, match="one seed per env"):
            venv.reset(seed=[1, 2, 3])
        with pytest.raises(ValueError, match="seed"):
            venv.reset(seed=-1)
        venv.reset(seed=0)
        before = venv.envs[1].sim.positions.copy()
        bad = np.zeros((2, N, 2))
        bad[1, 2, 0] = np.nan
        with pytest.raises(ValueError, match=r"env 1, penguin_2"):
            venv.step(bad)
        np.testing.assert_array_equal(venv.envs[1].sim.positions, before)  # nothing moved
        with pytest.raises(ValueError, match="shape"):
            venv.step(np.zeros((2, N)))
        with pytest.raises(TypeError, match="real"):
            venv.step(np.full((2, N, 2), "a"))


def test_step_arrays_is_step_without_dicts():
    a, b = HuddleParallelEnv(**TINY_ENV), HuddleParallelEnv(**TINY_ENV)
    oa, _ = a.reset(seed=3)
    ob = b.reset_arrays(seed=3)
    np.testing.assert_array_equal(np.stack([oa[k] for k in a.possible_agents]), ob)
    rng = np.random.default_rng(0)
    for _ in range(CYCLES):
        act = rng.uniform(-1.5, 1.5, (N, 2)).astype(np.float32)
        o, r, _, t, inf = a.step({k: act[i] for i, k in enumerate(a.possible_agents)})
        o2, r2, t2, energy, dist = b.step_arrays(act)
        np.testing.assert_array_equal(np.stack([o[k] for k in a.possible_agents]), o2)
        np.testing.assert_array_equal([r[k] for k in a.possible_agents], r2)
        np.testing.assert_array_equal([inf[k]["energy_lost_j"] for k in a.possible_agents], energy)
        np.testing.assert_array_equal([inf[k]["distance_m"] for k in a.possible_agents], dist)
        assert t2 == all(t.values())
    assert t2 and b.agents == []
    with pytest.raises(ValueError, match="reset"):
        b.step_arrays(np.zeros((N, 2)))
    b.reset_arrays(seed=0)
    bad = np.zeros((N, 2))
    bad[3, 1] = np.inf
    with pytest.raises(ValueError, match="penguin_3"):
        b.step_arrays(bad)
    with pytest.raises(ValueError, match=r"shape \(4, 2\)"):
        b.step_arrays(np.zeros((N + 1, 2)))


def test_simulation_steps_sums_what_step_by_step_gives():
    scene = Scene.training(**{k: v for k, v in TINY_SCENE.items() if k != "scene"})
    s1, s2 = Simulation(scene, seed=1), Simulation(scene, seed=1)
    drive = np.array([[0.3, -2.0]] * N)
    e1, d1 = np.zeros(N), np.zeros(N)
    for _ in range(4):
        s1.step(drive)
        e1 += s1.last_step_energy
        d1 += s1.last_step_distance
    e2, d2 = s2.steps(4, drive)
    np.testing.assert_array_equal(e1, e2)
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_array_equal(s1.positions, s2.positions)
    # None: the rule, re-evaluated every step
    r1, r2 = Simulation(scene, seed=2), Simulation(scene, seed=2)
    for _ in range(3):
        r1.step()
    r2.steps(3)
    np.testing.assert_array_equal(r1.positions, r2.positions)
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="n must be"):
            s2.steps(bad, drive)


def test_vector_env_is_a_gymnasium_vector_env_with_same_step_autoreset():
    import gymnasium
    from gymnasium.vector import AutoresetMode

    with HuddleVectorEnv(B, num_workers=0, **TINY_ENV) as venv:
        assert isinstance(venv, gymnasium.vector.VectorEnv) and venv.unwrapped is venv
        assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
        assert venv.num_envs == B
        assert venv.single_observation_space.shape == (N, 10) and venv.observation_space.shape == (B, N, 10)
        assert venv.single_action_space.shape == (N, 2) and venv.action_space.shape == (B, N, 2)
        assert venv.agent_observation_space.shape == (10,) and venv.agent_action_space.shape == (2,)
        obs, _ = venv.reset(seed=0)
        assert venv.observation_space.contains(obs)
        venv.action_space.seed(0)
        for _k in range(CYCLES):
            obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
        # the last step ended every episode: Gymnasium 1.x's same-step keys hold the old episodes' ends
        assert trunc.all() and infos["_final_obs"].all() and infos["_final_info"].all()
        assert infos["final_obs"].dtype == object and infos["final_obs"][1].shape == (N, 10)
        np.testing.assert_array_equal(infos["final_obs"][1], infos["final_observation"][1])
        np.testing.assert_array_equal(infos["final_info"]["heat_loss_w"], infos["heat_loss_w"])
        assert not np.array_equal(infos["final_obs"][1], obs[1])  # obs: the new episode's first
        obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
        assert not trunc.any() and not infos["_final_obs"].any() and set(infos["final_obs"]) == {None}
        with pytest.raises(ValueError, match="options"):
            venv.reset(options={"reset_mask": np.ones(B, bool)})
    assert venv.closed


def test_num_workers_zero_is_in_process_and_the_same_numbers():
    acts = _actions(CYCLES + 1, seed=4)
    with HuddleVectorEnv(B, num_workers=0, **TINY_ENV) as venv:
        assert len(venv.envs) == B  # in this process
    zero = _vector_run(acts, seed=3, workers=0)
    one = _vector_run(acts, seed=3, workers=1)
    for a, b in zip(zero, one):
        np.testing.assert_array_equal(a, b)


def test_gymnasium_vector_wrappers_run_on_it():
    """RecordEpisodeStatistics (over ColonyMean: one reward and one flag per sub-environment) counts every
    episode's length and return as the env gives them, same-step auto-reset included; ClipAction clips
    into the action space and changes nothing (the env clips the same way); DictInfoToList lists the infos."""
    from gymnasium.wrappers.vector import ClipAction, DictInfoToList, RecordEpisodeStatistics

    from huddle_env.envs.vector import ColonyMean

    acts = _actions(2 * CYCLES, seed=6)
    with HuddleVectorEnv(B, **TINY_ENV) as raw:
        raw.reset(seed=1)
        raw_rewards = np.array([raw.step(a)[1] for a in acts])
    with HuddleVectorEnv(B, **TINY_ENV) as venv:
        env = RecordEpisodeStatistics(ColonyMean(ClipAction(venv)))
        env.reset(seed=1)
        ends = []
        for k, a in enumerate(acts):
            _, rew, term, trunc, infos = env.step(a)
            np.testing.assert_array_equal(rew, raw_rewards[k].mean(axis=1))
            assert term.shape == trunc.shape == (B,) and trunc.all() == ((k + 1) % CYCLES == 0)
            if "episode" in infos:
                ends.append((k, infos["episode"]["l"].copy(), infos["episode"]["r"].copy()))
        assert [k for k, _, _ in ends] == [CYCLES - 1, 2 * CYCLES - 1]
        for k, lengths, returns in ends:
            assert (lengths == CYCLES).all()
            np.testing.assert_allclose(returns, raw_rewards[k + 1 - CYCLES:k + 1].mean(axis=2).sum(axis=0), rtol=1e-12)
        assert env.episode_count == 2 * B
        listed = DictInfoToList(venv)
        listed.reset(seed=1)
        _, _, _, _, info_list = listed.step(acts[0])
        assert len(info_list) == B and info_list[0]["heat_loss_w"].shape == (N,)


def _everything(venv, actions, seed):
    """Every array a run returns (observations, rewards, flags, each info key, the same-step final keys),
    each kept from its own step."""
    obs, infos = venv.reset(seed=seed)
    out = [obs] + [infos[k] for k in INFO_KEYS]
    for act in actions:
        obs, rew, term, trunc, infos = venv.step(act)
        out += [obs, rew, term, trunc, infos["final_observation"], infos["_final_observation"], infos["_final_obs"]]
        out += [infos[k] for k in INFO_KEYS] + [infos["final_info"][k] for k in INFO_KEYS]
        out += [np.zeros((N, 10), np.float32) if o is None else o for o in infos["final_obs"]]
    return out


@pytest.mark.parametrize("start_method", [None, "spawn"])
def test_shared_memory_workers_return_what_one_process_returns(start_method):
    """The workers write their rows of shared step buffers: every array (infos and same-step final keys
    included) equals the in-process run bit for bit across an auto-reset, and each step's arrays are
    its own (a later step does not change what an earlier one returned)."""
    acts = _actions(CYCLES + 2, seed=8)
    with HuddleVectorEnv(B, num_workers=1, **TINY_ENV) as venv:
        one = _everything(venv, acts, seed=2)
    with HuddleVectorEnv(B, num_workers=2, start_method=start_method, **TINY_ENV) as venv:
        two = _everything(venv, acts, seed=2)
    assert len(one) == len(two)
    for a, b in zip(one, two):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    assert len({id(a) for a in two}) == len(two)
    assert not any(np.shares_memory(a, b) for a, b in zip(two[:-1], two[1:]))


def test_action_dtypes_give_what_the_parallel_env_gives():
    """Integer and float64 actions reach the envs as the env itself converts them (act.astype(float64))."""
    rng = np.random.default_rng(5)
    ints = rng.integers(-1, 2, (3, B, N, 2))
    for workers in (1, 2):
        with HuddleVectorEnv(B, num_workers=workers, **TINY_ENV) as venv:
            a = _everything(venv, ints, seed=1)
            b = _everything(venv, ints.astype(np.float64), seed=1)
            c = _everything(venv, ints.astype(np.float32), seed=1)
        for x, y, z in zip(a, b, c):
            np.testing.assert_array_equal(x, y)
            np.testing.assert_array_equal(x, z)
