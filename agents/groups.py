"""Several policies learning together in one colony: the birds in G groups, each group its own PPO learner.

The colony is one :class:`~huddle_env.envs.parallel.HuddleParallelEnv`; group ``g`` is the contiguous birds
:func:`group_slices` gives it, seen by its learner as an SB3 ``VecEnv`` of one sub-env per bird
(:class:`GroupVecEnv`). Each learner is an unmodified Stable-Baselines3 ``PPO`` running its own ``learn``;
the colony steps once all G have given their actions.

How the learners are lock-stepped: each runs in its own thread, and a turn token lets exactly one of them
run at a time, in the fixed order 0, 1, …, G − 1. A learner runs until it asks its ``VecEnv`` for a step
(or a reset), leaves its actions with the colony and passes the turn on; the last one steps the colony and
passes the turn back to group 0, which takes its share of the step and runs on. So the learners interleave
as coroutines would: their updates and their draws from torch's and numpy's global generators happen in
one order, and a run is reproducible bit for bit, as a single learner's is. A learner that stops (an
error, Ctrl-C, the wall budget) stops every other at its next step, and the error is raised in the caller.

Every bird is rewarded only for its own heat loss; nothing is shared between the groups but the ice, the
wind and the air. The learners draw from torch's and numpy's global generators in turn, so their samples
come from one stream (deterministic, not one stream per learner). A checkpoint every group takes at the
same rollout (``model_best``) needs one criterion for all: the colony keeps the mean return per bird of the
episodes that end in each rollout (:attr:`Colony.rollout_steps`) and flags the best so far
(:attr:`Colony.best_rollout`) on the rollout's last step, before any learner's rollout ends.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from agents.vec_env import _PerPenguinVecEnv, step_infos
from huddle_env.envs.parallel import HuddleParallelEnv


def group_slices(n: int, groups: int) -> list[slice]:
    """Birds 0 … n − 1 in ``groups`` contiguous groups of (nearly) equal size."""
    if isinstance(groups, bool) or not isinstance(groups, (int, np.integer)) or not 1 <= groups <= n:
        raise ValueError(f"groups must be an integer in [1, N = {n}]; got {groups!r}")
    edges = [g * n // groups for g in range(groups + 1)]
    return [slice(a, b) for a, b in zip(edges, edges[1:])]


class ColonyStopped(RuntimeError):
    """Raised in a learner's thread when another learner stopped (its error is re-raised by :meth:`Colony.run`)."""


class Colony:
    """One huddle episode stream shared by ``groups`` learners (see the module's docstring).

    :param groups: learners, 2 … N; group g is the birds ``group_slices(N, groups)[g]``.
    :param env_kwargs: keywords of :class:`HuddleParallelEnv`.
    """

    def __init__(self, groups: int, **env_kwargs: Any) -> None:
        self.env = HuddleParallelEnv(**env_kwargs)
        n = len(self.env.possible_agents)
        if isinstance(groups, bool) or not isinstance(groups, (int, np.integer)) or not 2 <= groups <= n:
            raise ValueError(f"groups must be an integer in [2, N = {n}] (each group at least one bird); got {groups!r}")
        self.n_birds = n
        self.slices = group_slices(n, int(groups))
        self.views = [GroupVecEnv(self, g) for g in range(len(self.slices))]
        self._actions = np.zeros((n, 2), dtype=np.float32)
        self._cond = threading.Condition()
        self._turn = 0
        self._error: BaseException | None = None
        self._result: tuple[np.ndarray, np.ndarray, bool, list[dict[str, Any]]] | None = None
        self._obs: np.ndarray | None = None
        self.steps = 0
        self._done = [False] * len(self.slices)
        self.stop_at: float | None = None  # perf_counter time after which every learner stops at its next step
        self.stopped = False  # the wall budget ran out (read by the learners' callbacks)
        # the colony's own record of its episodes, for a checkpoint every group takes at the same rollout: the
        # mean return per bird (raw rewards) of each episode that ended in the rollout of ``rollout_steps``
        # colony steps now ending, and whether that rollout's mean is the best so far (set on its last step)
        self.rollout_steps: int | None = None
        self.best_return = -float("inf")
        self.best_step: int | None = None
        self.best_rollout = False
        self._return = np.zeros(n)
        self._ended: list[float] = []
        self._kind = "reset"
        self._served = 0  # resets and steps the colony has taken

    @property
    def groups(self) -> int:
        return len(self.slices)

    # ------------------------------------------------------------ the turn
    def _wait_turn(self, g: int) -> None:
        with self._cond:
            while self._turn != g and self._error is None:
                self._cond.wait()
            if self._error is not None:
                raise ColonyStopped(f"group {g} stopped: another learner ended ({type(self._error).__name__})")

    def _pass_turn(self, to: int) -> None:
        with self._cond:
            self._turn = to
            self._cond.notify_all()

    def fail(self, err: BaseException) -> None:
        """Stop every learner at its next turn (the first error is the one kept)."""
        with self._cond:
            if self._error is None:
                self._error = err
            self._cond.notify_all()

    # ------------------------------------------------------------ the step, once every group has acted
    def exchange(self, g: int, actions: np.ndarray | None, seed: int | None = None) -> Any:
        """Group ``g`` leaves its ``actions`` (None: a reset; ``seed``: group 0's reset seed) and waits for the
        colony's step; returns what the step gave all groups (obs (N, 10) on a reset, else the step's tuple)."""
        self._check_in_step(g)
        served = self._served
        kind = "reset" if actions is None else "step"
        if g == 0:
            self._kind = kind
        elif kind != self._kind:
            raise RuntimeError(f"group {g} asks for a {kind} where group 0 asked for a {self._kind}: the learners "
                               "must reset and step together")
        if actions is not None:
            self._actions[self.slices[g]] = actions
        elif g == 0:
            self._reset_seed = seed
        last = g == self.groups - 1
        if last:
            if actions is None:
                self._obs = self.env.reset_arrays(seed=self._reset_seed)
                self._result = None
            else:
                self._step()
            self._served += 1
        self._pass_turn((g + 1) % self.groups)
        self._wait_turn(g)
        if self._served != served + 1:  # the others finished while this one waited: its step never came
            raise RuntimeError(f"group {g} asked for a step the others never took: the learners must take the same "
                               "number of steps")
        return self._obs if actions is None else self._result

    def _check_in_step(self, g: int) -> None:
        if any(self._done):
            raise RuntimeError(f"group {g} asks for a step after group {self._done.index(True)} has finished: "
                               "the learners must take the same number of steps")

    def _step(self) -> None:
        obs, rew, trunc, energy, dist = self.env.step_arrays(self._actions)
        infos = step_infos(self.env, obs, trunc, energy, dist, self.n_birds)
        self.steps += 1
        self._return += rew
        if trunc:
            self._ended.append(float(self._return.mean()))
            self._return[:] = 0.0
        if self.rollout_steps is not None and self.steps % self.rollout_steps == 0:
            mean = float(np.mean(self._ended)) if self._ended else -float("inf")
            self.best_rollout = mean > self.best_return
            if self.best_rollout:
                self.best_return, self.best_step = mean, self.steps
            self._ended = []
        if self.stop_at is not None and time.perf_counter() > self.stop_at:
            self.stopped = True
        self._obs = self.env.reset_arrays(seed=None) if trunc else obs
        self._result = (self._obs.copy(), np.asarray(rew, dtype=np.float32), bool(trunc), infos)

    # ------------------------------------------------------------ running the learners
    def run(self, learners: Sequence[Callable[[], Any]], poll_s: float = 0.2) -> list[Any]:
        """Run ``learners[g]()`` (each calling its PPO's ``learn`` on ``views[g]``) in lock-step; returns their
        results. The first error of any learner (or Ctrl-C here) stops them all and is raised."""
        if len(learners) != self.groups:
            raise ValueError(f"learners must hold one callable per group ({self.groups}); got {len(learners)}")
        results: list[Any] = [None] * self.groups
        done = self._done

        def body(g: int) -> None:
            try:
                self._wait_turn(g)
                results[g] = learners[g]()
                done[g] = True
                # a learner that has finished takes no more steps: its last turn passes on, and the colony
                # is stepped no more (every learner runs the same number of steps, so the others end too)
                self._pass_turn((g + 1) % self.groups)
            except ColonyStopped:
                pass
            except BaseException as err:  # noqa: BLE001 - handed to the caller's thread
                self.fail(err)

        threads = [threading.Thread(target=body, args=(g,), name=f"colony-group-{g}", daemon=True)
                   for g in range(self.groups)]
        for t in threads:
            t.start()
        try:
            while any(t.is_alive() for t in threads):
                for t in threads:
                    t.join(poll_s)
                    if self._error is not None:
                        break
                if self._error is not None:
                    break
        except BaseException as err:  # Ctrl-C, SystemExit: each learner stops at its next step
            self.fail(err)
        for t in threads:
            t.join()
        if self._error is not None:
            raise self._error
        if not all(done):
            raise RuntimeError("a learner of the colony ended without a result")
        return results

    def close(self) -> None:
        self.env.close()


class GroupVecEnv(_PerPenguinVecEnv):
    """Group ``g`` of a :class:`Colony` as an SB3 ``VecEnv``: one sub-env per bird of the group (sub-env ``k`` is
    bird ``colony.slices[g].start + k``). ``reset`` and ``step`` wait for the other groups (the colony steps
    once all have acted). Seeding: the colony's first reset uses group 0's ``VecEnv.seed``; later episodes
    continue the env's own stream; an episode's end sets ``TimeLimit.truncated`` and ``terminal_observation``
    in every bird's info, as :class:`agents.vec_env.SB3DeviantVecEnv` does."""

    def __init__(self, colony: Colony, g: int) -> None:
        self.colony = colony
        self.g = g
        self.sl = colony.slices[g]
        env = colony.env
        first = env.possible_agents[0]
        self.n_agents = self.sl.stop - self.sl.start  # one episode: every sub-env maps to it
        super().__init__(self.n_agents, env.observation_space(first), env.action_space(first))
        self._actions: np.ndarray | None = None
        self.metadata = dict(env.metadata)

    def reset(self) -> np.ndarray:
        obs = self.colony.exchange(self.g, None, seed=self._seeds[0])
        for k in range(self.num_envs):
            self.reset_infos[k] = {}
        self._reset_seeds()
        self._reset_options()
        return obs[self.sl].copy()

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise ValueError("step_wait() called without step_async(); call step(actions)")
        obs, rew, trunc, infos = self.colony.exchange(self.g, self._actions)
        self._actions = None
        sl = self.sl
        return obs[sl].copy(), rew[sl].copy(), np.full(self.num_envs, trunc), infos[sl]  # each bird its own dict

    def close(self) -> None:
        pass  # the colony owns the env (Colony.close)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.colony.env, attr_name) for _ in self._env_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.colony.env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        result = getattr(self.colony.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._env_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self.colony.env.render()]
