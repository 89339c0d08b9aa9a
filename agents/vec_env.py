"""One shared policy for every penguin: a Stable-Baselines3 ``VecEnv`` over parallel huddle envs.

Each penguin of each :class:`~huddle_env.envs.parallel.HuddleParallelEnv` is one
sub-environment, so ``num_envs = n_envs × N`` and a single PPO policy is
shared by all birds (parameter sharing; every bird still gets only its own
selfish reward). Sub-environment ``k`` is penguin ``k % N`` of env ``k // N``.

Why not SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``:
that stack has known pitfalls (SuperSuit is not installed here, so they were
not measured here): it breaks
``PPO(seed=...)``, it copies an env by pickling it — cloning the env's RNG, so
the copies replay the same episodes — and with ``num_cpus > 1`` its worker
processes can hang at exit unless closed explicitly. This adapter is ~150
lines, in-process, and obeys SB3's contract directly:

* ``reset()`` seeds env ``j`` with ``self._seeds[j * N]`` (the seeds that
  ``VecEnv.seed`` / ``PPO(seed=s)`` set, ``s + k``), then forgets them; later
  resets continue each env's own seeded stream, so a run is reproducible.
* ``step_wait()`` steps every env once with one batched action array; when an
  env truncates (all its agents at once: the episode has a fixed length) it
  stores ``terminal_observation`` and ``TimeLimit.truncated = True`` in every
  one of its agents' infos and resets it (auto-reset), as ``DummyVecEnv`` does.
* Observations are stacked once per step into a preallocated ``(num_envs, 10)``
  float32 buffer; the only per-agent Python work is what the PettingZoo dict
  API itself requires.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from huddle_env.envs.parallel import INFO_KEYS, HuddleParallelEnv, agent_infos

#: the keys of a step's per-sub-env info dict (before ``terminal_observation``)
_STEP_INFO_KEYS = (*INFO_KEYS, "TimeLimit.truncated")


class _PerPenguinVecEnv(VecEnv):
    """What both adapters share: one sub-env per penguin (sub-env ``k`` is penguin ``k % n_agents`` of
    episode ``k // n_agents``), the action check and the sub-env → episode index map."""

    n_agents: int

    def step_async(self, actions: np.ndarray) -> None:
        acts = np.asarray(actions, dtype=np.float32)
        if acts.shape != (self.num_envs, *self.action_space.shape):
            raise ValueError(f"actions must have shape ({self.num_envs}, {', '.join(map(str, self.action_space.shape))}); "
                             f"got {acts.shape}")
        self._actions = acts

    def _env_indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            idx = range(self.num_envs)
        elif isinstance(indices, (int, np.integer)):
            idx = [int(indices)]
        else:
            idx = list(indices)
        return [self._env_of(i) for i in idx]

    def _env_of(self, k: int) -> int:
        if not 0 <= k < self.num_envs:
            raise IndexError(f"sub-env index {k} out of range 0 … {self.num_envs - 1}")
        return k // self.n_agents

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._env_indices(indices)]


class SB3ParallelVecEnv(_PerPenguinVecEnv):
    """SB3 ``VecEnv`` with one sub-env per penguin of ``n_envs`` :class:`HuddleParallelEnv` instances.

    :param env_fns: callables, each returning a new :class:`HuddleParallelEnv`
        (all with the same number of penguins and the same spaces).
    """

    def __init__(self, env_fns: Sequence[Callable[[], HuddleParallelEnv]]) -> None:
        if not env_fns:
            raise ValueError("env_fns must hold at least one env constructor; got an empty list")
        self.envs: list[HuddleParallelEnv] = [fn() for fn in env_fns]
        if len({id(e) for e in self.envs}) != len(self.envs):
            raise ValueError("env_fns returned the same env instance twice; each call must build a new env")
        first = self.envs[0]
        self.n_agents = len(first.possible_agents)
        for j, e in enumerate(self.envs):
            if len(e.possible_agents) != self.n_agents:
                raise ValueError(f"env {j} has {len(e.possible_agents)} penguins; env 0 has {self.n_agents}: "
                                 "all envs of one SB3ParallelVecEnv need the same number")
        self.agents = list(first.possible_agents)
        obs_space = first.observation_space(self.agents[0])
        act_space = first.action_space(self.agents[0])
        super().__init__(len(self.envs) * self.n_agents, obs_space, act_space)
        n = self.num_envs
        self._buf_obs = np.zeros((n, *obs_space.shape), dtype=obs_space.dtype)
        self._buf_rews = np.zeros(n, dtype=np.float32)
        self._buf_dones = np.zeros(n, dtype=bool)
        self._actions: np.ndarray | None = None
        self.metadata = dict(first.metadata)

    # ------------------------------------------------------------ helpers
    def _slice(self, j: int) -> slice:
        return slice(j * self.n_agents, (j + 1) * self.n_agents)

    def _stack(self, obs: dict, out: np.ndarray) -> None:
        for i, a in enumerate(self.agents):
            out[i] = obs[a]

    # ------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        for j, env in enumerate(self.envs):
            sl = self._slice(j)
            seed = self._seeds[sl.start]
            maybe_opts = {"options": self._options[sl.start]} if self._options[sl.start] else {}
            obs, infos = env.reset(seed=seed, **maybe_opts)
            self._stack(obs, self._buf_obs[sl])
            for i, a in enumerate(self.agents):
                self.reset_infos[sl.start + i] = infos.get(a, {})
        self._reset_seeds()
        self._reset_options()
        return self._buf_obs.copy()

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise ValueError("step_wait() called without step_async(); call step(actions)")
        infos_out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for j, env in enumerate(self.envs):
            sl = self._slice(j)
            acts = self._actions[sl]
            obs, rew, term, trunc, infos = env.step({a: acts[i] for i, a in enumerate(self.agents)})
            done = False
            for i, a in enumerate(self.agents):
                k = sl.start + i
                self._buf_obs[k] = obs[a]
                self._buf_rews[k] = rew[a]
                t, tr = bool(term[a]), bool(trunc[a])
                self._buf_dones[k] = t or tr
                done = done or t or tr
                info = infos.get(a, {})
                info["TimeLimit.truncated"] = tr and not t
                infos_out[k] = info
            if done:
                if env.agents:  # a partial end would break the one-policy-per-slot bookkeeping
                    raise RuntimeError("SB3ParallelVecEnv: some agents of one env ended while others live; "
                                       "the huddle env ends all agents together")
                for i in range(self.n_agents):
                    k = sl.start + i
                    infos_out[k]["terminal_observation"] = self._buf_obs[k].copy()
                obs, rinfos = env.reset()
                self._stack(obs, self._buf_obs[sl])
                for i, a in enumerate(self.agents):
                    self.reset_infos[sl.start + i] = rinfos.get(a, {})
        self._actions = None
        return self._buf_obs.copy(), self._buf_rews.copy(), self._buf_dones.copy(), infos_out

    def close(self) -> None:
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------ attributes
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the parallel env that each indexed sub-env (penguin) belongs to."""
        return [getattr(self.envs[j], attr_name) for j in self._env_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for j in sorted(set(self._env_indices(indices))):
            setattr(self.envs[j], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """Calls the method once per distinct parallel env; returns one result per indexed sub-env."""
        js = self._env_indices(indices)
        results = {j: getattr(self.envs[j], method_name)(*method_args, **method_kwargs) for j in dict.fromkeys(js)}
        return [results[j] for j in js]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [env.render() for env in self.envs]


class SB3HuddleVecEnv(_PerPenguinVecEnv):
    """The same SB3 ``VecEnv`` as :class:`SB3ParallelVecEnv` (sub-env ``k`` is penguin ``k % N`` of env
    ``k // N``; the same seeding, auto-reset and infos, bit for bit), stepped through
    :class:`~huddle_env.envs.vector.HuddleVectorEnv`: array actions and observations, no per-agent dicts
    inside the step, and with ``num_workers > 1`` the envs split over worker processes.

    :param n_envs: huddle episodes (>= 1); ``num_envs = n_envs × N``.
    :param num_workers: processes stepping them (1: this process).
    :param env_kwargs: keywords of :class:`HuddleParallelEnv`.
    """

    def __init__(self, n_envs: int, num_workers: int = 1, start_method: str | None = None, **env_kwargs: Any) -> None:
        from huddle_env.envs.vector import HuddleVectorEnv

        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1; got {n_envs!r}")
        self.vector = HuddleVectorEnv(int(n_envs), num_workers=num_workers, start_method=start_method, **env_kwargs)
        self.n_envs = int(n_envs)
        self.n_agents = self.vector.n_agents
        super().__init__(self.n_envs * self.n_agents, self.vector.agent_observation_space,
                         self.vector.agent_action_space)
        self._actions: np.ndarray | None = None
        self.metadata = dict(HuddleParallelEnv.metadata)

    @property
    def envs(self) -> list[HuddleParallelEnv]:
        """The parallel envs (in-process only: ``num_workers`` = 1)."""
        return self.vector.envs

    def _infos(self, infos: dict, b: int) -> list[dict[str, Any]]:
        """Per-agent dicts of env ``b`` as :meth:`HuddleParallelEnv.step` gives them."""
        return agent_infos({k: infos[k][b] for k in INFO_KEYS})

    def reset(self) -> np.ndarray:
        seeds = [self._seeds[j * self.n_agents] for j in range(self.n_envs)]
        if any(self._options[j * self.n_agents] for j in range(self.n_envs)):
            raise ValueError("SB3HuddleVecEnv: reset options are not supported (the huddle env takes none)")
        obs, infos = self.vector.reset(seed=seeds)
        for b in range(self.n_envs):
            for i, info in enumerate(self._infos(infos, b)):
                self.reset_infos[b * self.n_agents + i] = info
        self._reset_seeds()
        self._reset_options()
        return obs.reshape(self.num_envs, -1)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise ValueError("step_wait() called without step_async(); call step(actions)")
        obs, rew, term, trunc, infos = self.vector.step(self._actions.reshape(self.n_envs, self.n_agents, -1))
        self._actions = None
        final = infos["final_observation"]
        ended = infos["_final_observation"]
        # every sub-env's dict at once, in the order agent_infos gives its keys; no termination in the huddle env
        cols = [infos[k].reshape(-1).tolist() for k in INFO_KEYS]
        cols.append(np.repeat(ended, self.n_agents).tolist())
        out: list[dict[str, Any]] = [dict(zip(_STEP_INFO_KEYS, row)) for row in zip(*cols)]
        for b in np.flatnonzero(ended):
            for i in range(self.n_agents):
                out[b * self.n_agents + i]["terminal_observation"] = final[b, i].copy()
        dones = (term | trunc).reshape(-1)
        return obs.reshape(self.num_envs, -1), rew.reshape(-1).astype(np.float32), dones, out

    def close(self) -> None:
        self.vector.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the parallel env that each indexed sub-env (penguin) belongs to."""
        js = self._env_indices(indices)
        values = {j: self.vector.call(j, attr_name) for j in dict.fromkeys(js)}
        return [values[j] for j in js]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for j in sorted(set(self._env_indices(indices))):
            self.vector.set_attr(j, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """Calls the method once per distinct parallel env; returns one result per indexed sub-env."""
        js = self._env_indices(indices)
        results = {j: self.vector.call(j, method_name, *method_args, **method_kwargs) for j in dict.fromkeys(js)}
        return [results[j] for j in js]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No frames: the episodes run without a render mode (``HuddleVectorEnv`` takes none), so each
        gives None, as ``HuddleParallelEnv.render()`` does without one; for frames use
        ``HuddleParallelEnv(render_mode="rgb_array")``."""
        return [None] * self.n_envs


def step_infos(env: HuddleParallelEnv, obs: np.ndarray, trunc: bool, energy: np.ndarray, dist: np.ndarray,
               k: int) -> list[dict[str, Any]]:
    """SB3's info dicts of birds 0 … k − 1 after ``env.step_arrays`` gave ``obs``, ``trunc``, ``energy`` and
    ``dist``: the env's per-agent infos, ``TimeLimit.truncated``, and at an episode's end the
    ``terminal_observation`` (the episode ends for every bird at once)."""
    infos: list[dict[str, Any]] = agent_infos(env.info_arrays(energy, dist))[:k]
    for i, info in enumerate(infos):
        info["TimeLimit.truncated"] = bool(trunc)
        if trunc:
            info["terminal_observation"] = obs[i].copy()
    return infos


class SB3DeviantVecEnv(_PerPenguinVecEnv):
    """SB3 ``VecEnv`` over the first ``n_deviants`` birds of one :class:`HuddleParallelEnv` (sub-env ``k`` is
    bird ``k``); every other bird is a resident that does not learn: it follows the scene's built-in rule
    (``residents="rule"``: the article's b(T_wc) ê with relocation, re-evaluated every coupling step) or a frozen
    policy (a callable ``obs (N, 10) -> actions (N, 2)``, e.g. :class:`agents.evaluate.LearnedPolicy`, that
    sees every bird's observation; its rows for the deviants are ignored). One policy learns for the deviants
    (parameter sharing, each rewarded only for its own heat loss): a best response to the residents.

    Seeding and auto-reset as :class:`SB3ParallelVecEnv`: the first reset uses ``VecEnv.seed``'s seed of
    sub-env 0, later episodes continue the env's own stream; an episode's end sets ``TimeLimit.truncated`` and
    ``terminal_observation`` in every deviant's info.

    :param n_deviants: learning birds, 1 … N − 1 (birds 0 … n_deviants − 1).
    :param residents: ``"rule"`` or a policy callable.
    :param env_kwargs: keywords of :class:`HuddleParallelEnv`.
    """

    def __init__(self, n_deviants: int, residents: Any = "rule", **env_kwargs: Any) -> None:
        env = HuddleParallelEnv(**env_kwargs)
        n = len(env.possible_agents)
        if isinstance(n_deviants, bool) or not isinstance(n_deviants, (int, np.integer)) or not 1 <= n_deviants < n:
            raise ValueError(f"n_deviants must be an integer in [1, N - 1 = {n - 1}] (the others are residents); "
                             f"got {n_deviants!r}")
        if not (residents == "rule" or callable(residents)):
            raise ValueError(f"residents must be 'rule' or a policy obs (N, 10) -> actions (N, 2); got {residents!r}")
        self.env = env
        self.n_birds = n
        self.n_agents = int(n_deviants)  # one episode: every sub-env maps to it
        self.residents = residents
        first = env.possible_agents[0]
        super().__init__(self.n_agents, env.observation_space(first), env.action_space(first))
        self._follow = None
        if residents == "rule":
            self._follow = np.ones(n, dtype=bool)
            self._follow[:self.n_agents] = False
        self._obs: np.ndarray | None = None
        self._actions: np.ndarray | None = None
        self.metadata = dict(env.metadata)

    @property
    def envs(self) -> list[HuddleParallelEnv]:
        return [self.env]

    def _reset_env(self, seed: int | None) -> np.ndarray:
        self._obs = self.env.reset_arrays(seed=seed)
        return self._obs[:self.n_agents].copy()

    def reset(self) -> np.ndarray:
        obs = self._reset_env(self._seeds[0])
        for k in range(self.n_agents):
            self.reset_infos[k] = {}
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None or self._obs is None:
            raise ValueError("step_wait() called without reset() and step_async(); call reset(), then step(actions)")
        k = self.n_agents
        act = np.zeros((self.n_birds, 2), dtype=np.float32)
        if self._follow is None:
            act[:] = self.residents(self._obs)
        act[:k] = self._actions
        self._actions = None
        obs, rew, trunc, energy, dist = self.env.step_arrays(act, follow_rule=self._follow)
        infos = step_infos(self.env, obs, trunc, energy, dist, k)
        self._obs = obs
        out = self._reset_env(None) if trunc else obs[:k].copy()
        return out, rew[:k].astype(np.float32), np.full(k, bool(trunc)), infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._env_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._env_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self.env.render()]


def make_huddle_vec_env(n_envs: int = 1, num_workers: int = 1, **env_kwargs: Any) -> SB3HuddleVecEnv:
    """``n_envs`` independent huddle episodes (keywords of :class:`HuddleParallelEnv`) as one SB3
    ``VecEnv`` with one sub-env per penguin: :class:`SB3HuddleVecEnv` (the array path; the same
    numbers as :class:`SB3ParallelVecEnv` over the same envs), over ``num_workers`` processes."""
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1; got {n_envs!r}")
    return SB3HuddleVecEnv(int(n_envs), num_workers=num_workers, **env_kwargs)
