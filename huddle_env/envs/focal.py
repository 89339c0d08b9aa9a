"""``HuddleFocal-v0``: one learning penguin among rule followers (Gymnasium).

Penguin 0 is the agent; every other penguin follows the scene's built-in rule
(the article's b(T_wc) ê and, with ``relocation_drive`` > 0, relocation round
the huddle), re-evaluated every coupling step as in a rollout.
The question it serves: does a selfish deviant do better than the rule?
Observation, action and reward are penguin 0's, as in
:class:`~huddle_env.envs.parallel.HuddleParallelEnv` (whose documentation holds
the tables); keywords are the same.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from huddle_env.envs.parallel import HuddleParallelEnv, agent_infos


class HuddleFocalEnv(gym.Env):
    """Single-agent view of the huddle: ``penguin_0`` learns, the others follow the rule."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self._penv = HuddleParallelEnv(render_mode=render_mode, **kwargs)
        self.render_mode = render_mode
        self.focal = self._penv.possible_agents[0]
        self.observation_space = self._penv.observation_space(self.focal)
        self.action_space = self._penv.action_space(self.focal)
        self._last_obs: dict | None = None

    @property
    def scene(self):
        return self._penv.scene

    @property
    def parallel_env(self) -> HuddleParallelEnv:
        """The underlying PettingZoo env (all penguins)."""
        return self._penv

    @property
    def decision_interval(self) -> float:
        return self._penv.decision_interval

    @property
    def max_cycles(self) -> int:
        return self._penv.max_cycles

    @property
    def walking_cost(self) -> float:
        return self._penv.walking_cost

    @property
    def sim(self):
        return self._penv.sim

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer or None; got {seed!r}")
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None; got {options!r}")
        super().reset(seed=seed)
        if seed is None and self._penv.sim is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        obs, infos = self._penv.reset(seed=seed, options=options)
        self._last_obs = obs
        return obs[self.focal], infos[self.focal]

    def step(self, action):
        if self._last_obs is None or not self._penv.agents:
            raise ValueError("step() called on a finished or un-reset episode; call reset() first")
        penv = self._penv
        assert penv.sim is not None  # a running episode (checked above)
        n = penv.sim.n_penguins
        i = penv.agent_name_mapping[self.focal]
        drive = np.zeros((n, 2))
        drive[i] = penv.check_action(self.focal, action)  # the focal action validated as the dict API does
        obs_arr, rew, trunc, energy, dist = penv.step_arrays(drive, follow_rule=self._followers(n))
        info = agent_infos(penv.info_arrays(energy, dist))[i]
        if penv.render_mode == "human":
            penv.render()
        obs = obs_arr[i]
        self._last_obs = {self.focal: obs}
        return obs, float(rew[i]), False, bool(trunc), info

    def _followers(self, n: int) -> np.ndarray:
        mask = np.ones(n, dtype=bool)
        mask[self._penv.agent_name_mapping[self.focal]] = False
        return mask

    def render(self):
        return self._penv.render()

    def close(self):
        self._penv.close()
