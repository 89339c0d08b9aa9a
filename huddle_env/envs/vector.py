"""Many huddle episodes stepped together, with arrays instead of per-agent dicts.

:class:`HuddleVectorEnv` holds ``num_envs`` copies of
:class:`~huddle_env.envs.parallel.HuddleParallelEnv` (same scene and keywords)
and steps them with one ``(num_envs, N, 2)`` action array, returning
``(num_envs, N, …)`` arrays. It is the fast path for learning: the PettingZoo
dict API costs ~1.5–2 ms a decision on the training scene (30 agents: dicts of
observations, rewards, flags and infos), which alone would cap one env at
15–20 k agent-steps/s; here the per-agent Python work is gone, and with
``num_workers > 1`` the envs are split over worker processes so that every
core steps its own share.

Semantics, each checked by a test:

* env ``j`` is exactly ``HuddleParallelEnv(**kwargs)`` reset with
  ``seed + j`` (Gymnasium's vector convention) — the same observations and
  rewards, bit for bit, whatever ``num_workers`` is;
* ``reset(seed=None)`` and the automatic resets continue each env's own
  seeded stream (as ``HuddleParallelEnv.reset()`` without a seed);
* an env whose episode ends (all its agents truncate together, after
  ``max_cycles`` decisions) is reset at once inside :meth:`step`: Gymnasium's
  same-step auto-reset, ``metadata["autoreset_mode"] = AutoresetMode.SAME_STEP``.
  The returned observation is the new episode's first; the last one of the old
  episode is in ``infos["final_obs"][j]`` (an object array, None for the envs
  that go on, as Gymnasium 1.x's ``SyncVectorEnv`` gives it; mask
  ``infos["_final_obs"]``) and, as one dense array, in
  ``infos["final_observation"][j]`` (mask ``infos["_final_observation"]``). The
  per-agent infos of that step describe the step that ended the episode (they
  are also under ``infos["final_info"]``, mask ``infos["_final_info"]``); the
  new episode's reset infos are all zeros.

It is a :class:`gymnasium.vector.VectorEnv` whose sub-environment is one
episode of N agents, so that every array carries the agent axis:

=========================  ===========================================
observation_space          Box (num_envs, N, 10) float32
single_observation_space   Box (N, 10): one episode, every agent
agent_observation_space    Box (10,): one agent (what a shared policy sees)
action_space               Box (num_envs, N, 2) in [-1, 1]
single_action_space        Box (N, 2)
agent_action_space         Box (2,)
rewards                    (num_envs, N) float64, each agent its own
terminations, truncations  (num_envs, N) bool (never terminates; all
                           agents of an episode truncate together)
infos                      {key: (num_envs, N) array} per-agent keys
=========================  ===========================================

Gymnasium's vector wrappers that work elementwise apply as they are
(``TransformObservation``, ``ClipAction``, ``RescaleAction``, ``ClipReward``,
``TransformReward``, ``DictInfoToList``); those that keep one number per
sub-environment (``RecordEpisodeStatistics``, ``NormalizeReward``) apply over
:class:`ColonyMean`, which gives each episode the mean reward of its agents and
one termination / truncation flag. ``NormalizeObservation`` accepts next-step
auto-reset only, so it refuses this env.
For a vector env with one sub-environment per *agent* (``num_envs = n_envs × N``)
use :class:`agents.vec_env.SB3HuddleVecEnv` (Stable-Baselines3), which keeps
truncation apart from termination (``TimeLimit.truncated``, ``terminal_observation``).

Worker processes are started with ``forkserver`` by default (safe next to
torch's threads; like SB3's ``SubprocVecEnv`` it needs the script's entry point
under ``if __name__ == "__main__":``), daemonic (they cannot outlive the parent) and stopped by
:meth:`close` or the context manager; an exception inside a worker (a
``NumericalInstabilityError`` naming the field, place and time, a bad keyword)
is raised again in the parent as itself, chained from a :class:`WorkerError`
holding the worker's traceback. A step's arrays (actions, observations, rewards,
flags, infos, final observations) live in shared memory that the parent and
the workers both map: the parent writes the actions, each worker its rows of
the results, and the pipes carry only the commands; what :meth:`step` returns
is copied out of it (each step's arrays are its own).
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import traceback
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from huddle_env import threads
from huddle_env.envs.parallel import (  # INFO_KEYS: the per-agent info keys, here (num_envs, N) arrays
    INFO_KEYS,
    HuddleParallelEnv,
)

#: the arrays a step reads and writes, per env: (name, shape after (num_envs,) with None for N, dtype);
#: ``act`` is written by the parent, the rest by the process that steps the env (the parent's or a worker's)
_BUFFERS = (("act", (None, 2), np.float64), ("obs", (None, 10), np.float32), ("rew", (None,), np.float64),
            ("trunc", (), np.bool_), ("final", (None, 10), np.float32)) + tuple(
    (k, (None,), np.bool_ if k == "in_tnz" else np.float64) for k in INFO_KEYS)


def _buffer_shape(num_envs: int, n: int, shape: tuple) -> tuple[int, ...]:
    return (num_envs, *(n if d is None else d for d in shape))


def _buffer_nbytes(num_envs: int, n: int) -> dict[str, int]:
    return {name: int(np.prod(_buffer_shape(num_envs, n, shape))) * np.dtype(dtype).itemsize
            for name, shape, dtype in _BUFFERS}


def _buffer_views(raw: dict[str, Any], num_envs: int, n: int) -> dict[str, np.ndarray]:
    """numpy views of the step buffers (``raw``: one writable buffer per name, e.g. shared memory)."""
    return {name: np.frombuffer(raw[name], dtype=dtype).reshape(_buffer_shape(num_envs, n, shape))
            for name, shape, dtype in _BUFFERS}


class _Block:
    """A contiguous block of envs stepped in one process (the parent's or a worker's).

    It reads its actions from and writes its results into ``buffers`` (this block's rows of the vector
    env's arrays: shared memory when the block lives in a worker), so that a step sends no arrays
    through a pipe."""

    def __init__(self, count: int, env_kwargs: dict, buffers: dict[str, np.ndarray] | None = None) -> None:
        self.envs = [HuddleParallelEnv(**env_kwargs) for _ in range(count)]
        self.n = len(self.envs[0].possible_agents)
        if buffers is None:
            buffers = {name: np.zeros(_buffer_shape(count, self.n, shape), dtype=dtype)
                       for name, shape, dtype in _BUFFERS}
        self.buf = buffers

    def reset(self, seeds: list[int | None]) -> None:
        """Reset every env (env j with seeds[j]): observations into ``obs``, zero infos."""
        for j, (env, s) in enumerate(zip(self.envs, seeds)):
            self.buf["obs"][j] = env.reset_arrays(seed=s)
            self._info(j, 0.0, 0.0)

    def step(self) -> None:
        """One decision of every env with the actions in ``act``: fills ``obs``, ``rew``, ``trunc``, the
        infos (of the state the step ended in, before any auto-reset) and, for the envs that ended and
        were reset, ``final`` (their last observation)."""
        buf = self.buf
        obs, rew, trunc, act, final = buf["obs"], buf["rew"], buf["trunc"], buf["act"], buf["final"]
        for j, env in enumerate(self.envs):
            obs[j], rew[j], trunc[j], energy, dist = env.step_arrays(act[j])
            self._info(j, energy, dist)
            if trunc[j]:
                final[j] = obs[j]
                obs[j] = env.reset_arrays()

    def _info(self, j: int, energy: Any, dist: Any) -> None:
        for k, v in self.envs[j].info_arrays(energy, dist).items():
            self.buf[k][j] = v

    def call(self, j: int, name: str, args: tuple, kwargs: dict) -> Any:
        attr = getattr(self.envs[j], name)
        return attr(*args, **kwargs) if callable(attr) else attr

    def set(self, j: int, name: str, value: Any) -> None:
        setattr(self.envs[j], name, value)


def _error_payload(err: BaseException) -> tuple:
    """(the exception itself if it survives pickling, else None; its repr; the traceback text)."""
    try:
        pickle.loads(pickle.dumps(err))
        obj = err
    except Exception:  # noqa: BLE001 - an unpicklable exception travels as text only
        obj = None
    return obj, repr(err), traceback.format_exc()


def _worker(conn, count: int, env_kwargs: dict, raw: dict, num_envs: int, n: int,
            start: int, n_threads: int = 1) -> None:  # pragma: no cover - runs in a child process
    try:
        threads.set_threads(n_threads)  # this worker's share of the cores (huddle_env.threads)
        views = _buffer_views(raw, num_envs, n)
        block = _Block(count, env_kwargs, {k: v[start:start + count] for k, v in views.items()})
        conn.send(("ok", None))
    except BaseException as err:  # noqa: BLE001 - reported to the parent
        conn.send(("error", _error_payload(err)))
        conn.close()
        return
    while True:
        try:
            cmd, payload = conn.recv()
        except EOFError:
            break
        if cmd == "close":
            conn.send(("ok", None))
            break
        try:
            conn.send(("ok", getattr(block, cmd)(*payload)))
        except BaseException as err:  # noqa: BLE001 - reported to the parent
            conn.send(("error", _error_payload(err)))
    conn.close()


class WorkerError(RuntimeError):
    """An exception inside a worker process that could not be sent as itself (its message and
    traceback); exceptions that pickle (ValueError, NumericalInstabilityError, …) are raised again
    as themselves, chained from a WorkerError that holds the worker's traceback."""


class HuddleVectorEnv(VectorEnv):
    """``num_envs`` huddle episodes stepped with arrays, optionally over worker processes; a Gymnasium
    ``VectorEnv`` with same-step auto-reset (shapes: the module's table).

    :param num_envs: episodes stepped together (>= 1).
    :param num_workers: processes that step them (0 or 1: in this process; k > 1: k worker processes,
        each with a contiguous block of about ``num_envs / k`` envs; at most ``num_envs``).
    :param start_method: multiprocessing start method of the workers (``"forkserver"``, ``"spawn"``
        or ``"fork"``; None: ``"forkserver"``).
    :param env_kwargs: every keyword of :class:`~huddle_env.envs.parallel.HuddleParallelEnv`
        (``scene``, ``n_penguins``, ``decision_interval``, ``max_cycles``, ``walking_cost``, scene fields).

    Observations are ``(num_envs, N, 10)`` float32, actions ``(num_envs, N, 2)``.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int, num_workers: int = 1, start_method: str | None = None,
                 **env_kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1; got {num_envs!r}")
        if (isinstance(num_workers, bool) or not isinstance(num_workers, (int, np.integer))
                or not 0 <= num_workers <= num_envs):
            raise ValueError(f"num_workers must be an integer in [0, num_envs = {num_envs}] (0 or 1: this process); "
                             f"got {num_workers!r}")
        if "render_mode" in env_kwargs and env_kwargs["render_mode"] is not None:
            raise ValueError("render_mode: the vector env does not render; use HuddleParallelEnv for frames")
        self.num_envs = int(num_envs)
        self.num_workers = max(1, int(num_workers))
        self.env_kwargs = dict(env_kwargs)
        probe = HuddleParallelEnv(**env_kwargs)  # validates every keyword here, in the parent
        self.n_agents = len(probe.possible_agents)
        self.possible_agents = list(probe.possible_agents)
        self.agent_observation_space = probe.observation_space(probe.possible_agents[0])
        self.agent_action_space = probe.action_space(probe.possible_agents[0])
        self.single_observation_space = batch_space(self.agent_observation_space, self.n_agents)
        self.single_action_space = batch_space(self.agent_action_space, self.n_agents)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(type(self).metadata)
        self.render_mode = None
        self.max_cycles = probe.max_cycles
        self.decision_interval = probe.decision_interval
        self.scene = probe.scene
        sizes = [len(a) for a in np.array_split(np.arange(self.num_envs), self.num_workers)]
        self._starts = np.cumsum([0] + sizes)
        self._closed = False
        self._block: _Block | None = None
        self._conns: list = []
        self._procs: list = []
        if self.num_workers == 1:
            self._block = _Block(self.num_envs, self.env_kwargs)
            self._buf = self._block.buf
        else:
            method = "forkserver" if start_method is None else start_method
            if method not in mp.get_all_start_methods():
                raise ValueError(f"start_method must be one of {mp.get_all_start_methods()} or None; got {method!r}")
            ctx = mp.get_context(method)
            # each worker its share of the cores; a forked child gets one (numba's OpenMP pool is not fork-safe)
            per_worker = 1 if method == "fork" else threads.share(self.num_workers)
            # the step's arrays in shared memory: the parent writes the actions, each worker its rows of the
            # results; the pipes carry only the commands
            raw = {k: ctx.RawArray("b", nb) for k, nb in _buffer_nbytes(self.num_envs, self.n_agents).items()}
            self._buf = _buffer_views(raw, self.num_envs, self.n_agents)
            for size, start in zip(sizes, self._starts):
                parent, child = ctx.Pipe()
                # typeshed types get_context(str) as BaseContext, which lacks Process (every concrete context has it)
                proc = ctx.Process(  # type: ignore[attr-defined]
                    target=_worker, args=(child, size, self.env_kwargs, raw, self.num_envs, self.n_agents, int(start),
                                          per_worker),
                    daemon=True)
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
            for w in range(self.num_workers):
                self._receive(w)
        self._reset_done = False

    # ------------------------------------------------------------ plumbing
    def _receive(self, w: int) -> Any:
        try:
            status, value = self._conns[w].recv()
        except EOFError:
            raise WorkerError(f"worker {w} died (exit code {self._procs[w].exitcode})") from None
        if status == "error":
            err, msg, tb = value
            cause = WorkerError(f"worker {w}: {msg}\n--- worker traceback ---\n{tb}")
            if err is None:
                raise cause
            raise err from cause
        return value

    def _all(self, cmd: str, payloads: list[tuple]) -> list[Any]:
        if self._closed:
            raise ValueError("the vector env is closed")
        if self._block is not None:
            return [getattr(self._block, cmd)(*payloads[0])]
        for conn, payload in zip(self._conns, payloads):
            conn.send((cmd, payload))
        return [self._receive(w) for w in range(self.num_workers)]

    def _where(self, j: int) -> tuple[int, int]:
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 0 <= j < self.num_envs:
            raise ValueError(f"env index must be an integer in [0, {self.num_envs - 1}]; got {j!r}")
        w = int(np.searchsorted(self._starts, j, side="right") - 1)
        return w, int(j - self._starts[w])

    def _one(self, j: int, cmd: str, payload: tuple) -> Any:
        if self._closed:
            raise ValueError("the vector env is closed")
        w, local = self._where(j)
        if self._block is not None:
            return getattr(self._block, cmd)(local, *payload)
        self._conns[w].send((cmd, (local, *payload)))
        return self._receive(w)

    # ------------------------------------------------------------ API
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Reset every env: env ``j`` with ``seed + j``, or with ``seed[j]`` when ``seed`` is a sequence
        of one seed (or None) per env; None: each env continues its own stream. ``options``: None or
        empty (the huddle env takes none; partial resets are not supported).
        Returns observations (num_envs, N, 10) float32 and infos {key: (num_envs, N) array}."""
        if options:
            raise ValueError(f"options: the huddle vector env takes none (no partial reset); got {options!r}")
        def check(x: Any) -> int | None:
            if x is not None and (isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 0):
                raise ValueError(f"seed must be a non-negative integer, a sequence of {self.num_envs} of them "
                                 f"(or None), or None; got {seed!r}")
            return None if x is None else int(x)

        if isinstance(seed, Sequence) and not isinstance(seed, (str, bytes)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: a sequence needs one seed per env ({self.num_envs}); got {len(seed)}")
            seeds = [check(x) for x in seed]
        else:
            seeds = [None if (s := check(seed)) is None else s + j for j in range(self.num_envs)]
        self._all("reset", [(seeds[a:b],) for a, b in zip(self._starts[:-1], self._starts[1:])])
        if seed is not None and not isinstance(seed, Sequence):
            super().reset(seed=int(seed))  # the VectorEnv's own np_random, as Gymnasium seeds it
        self._reset_done = True
        buf = self._buf
        return buf["obs"].copy(), {k: buf[k].copy() for k in INFO_KEYS}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One decision of every env.

        :param actions: (num_envs, N, 2) real array (clipped to [−1, 1]; NaN/inf raise naming the env
            and agent, before anything moves).
        :return: observations (num_envs, N, 10) float32, rewards (num_envs, N) float64, terminations
            and truncations (num_envs, N) bool, infos {key: (num_envs, N)} plus ``final_observation``
            (num_envs, N, 10) and ``_final_observation`` (num_envs,) bool for the envs that ended and
            were reset, and Gymnasium 1.x's same-step keys ``final_obs`` (object array: (N, 10) or None),
            ``final_info`` ({key: (num_envs, N)}) with their masks ``_final_obs``, ``_final_info``.
        """
        if not self._reset_done:
            raise ValueError("step() called before reset(); call reset() first")
        act = np.asarray(actions)
        shape = (self.num_envs, self.n_agents, 2)
        if act.dtype.kind not in "biuf":
            raise TypeError(f"actions must be real numbers, shape {shape}; got dtype {act.dtype}")
        if act.shape != shape:
            raise ValueError(f"actions must have shape {shape} (env, agent, xy); got {act.shape}")
        if not np.isfinite(act).all():
            j, i = (int(v) for v in np.argwhere(~np.isfinite(act))[0, :2])
            raise ValueError(f"actions[{j}, {i}] (env {j}, penguin_{i}) holds NaN or inf: {act[j, i].tolist()}")
        buf = self._buf
        np.copyto(buf["act"], act, casting="unsafe")  # what the env's own act.astype(np.float64) gives
        self._all("step", [()] * self.num_workers)
        obs = buf["obs"].copy()
        mask = buf["trunc"].copy()
        infos: dict[str, Any] = {k: buf[k].copy() for k in INFO_KEYS}
        final = np.zeros_like(obs)
        final_obs = np.full(self.num_envs, None, dtype=object)
        if mask.any():
            final[mask] = buf["final"][mask]
            for e in np.flatnonzero(mask):
                final_obs[e] = final[e]
            infos["final_info"] = {k: np.where(mask[:, None], infos[k], np.zeros_like(infos[k])) for k in INFO_KEYS}
        else:
            infos["final_info"] = {k: np.zeros_like(infos[k]) for k in INFO_KEYS}
        infos["final_observation"] = final
        infos["_final_observation"] = mask
        infos["final_obs"], infos["_final_obs"] = final_obs, mask.copy()
        infos["_final_info"] = mask.copy()
        trunc = np.repeat(mask[:, None], self.n_agents, axis=1)
        return obs, buf["rew"].copy(), np.zeros_like(trunc), trunc, infos

    def call(self, j: int, name: str, *args: Any, **kwargs: Any) -> Any:
        """Env ``j``'s attribute ``name`` (called with the arguments if it is a method); the result
        must be picklable when the env lives in a worker."""
        return self._one(j, "call", (name, args, kwargs))

    def set_attr(self, j: int, name: str, value: Any) -> None:
        """Set attribute ``name`` of env ``j``."""
        self._one(j, "set", (name, value))

    @property
    def envs(self) -> list[HuddleParallelEnv]:
        """The env objects themselves (only with ``num_workers`` = 1: otherwise they live in the workers)."""
        if self._block is None:
            raise AttributeError("envs: the envs live in worker processes (num_workers > 1); use call()/set_attr()")
        return self._block.envs

    def close(self, **kwargs: Any) -> None:
        """Stop the workers (idempotent)."""
        super().close(**kwargs)

    def close_extras(self, **kwargs: Any) -> None:
        if self._closed:
            return
        self._closed = True
        for conn, proc in zip(self._conns, self._procs):
            try:
                conn.send(("close", ()))
                conn.recv()
            except (BrokenPipeError, EOFError, OSError):
                pass
            conn.close()
            proc.join(timeout=5)
            if proc.is_alive():  # pragma: no cover - a stuck worker
                proc.terminate()
                proc.join(timeout=5)
        self._block = None

    def __enter__(self) -> HuddleVectorEnv:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - garbage collection
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass


class ColonyMean(VectorWrapper):
    """One number per episode for Gymnasium's per-sub-environment wrappers: rewards (num_envs,) = the mean
    over the episode's agents, terminations / truncations (num_envs,) = its agents' flags (they end
    together); observations, actions and infos are passed through with their agent axis.

        env = RecordEpisodeStatistics(ColonyMean(HuddleVectorEnv(8, scene="training")))
    """

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        obs, rew, term, trunc, infos = self.env.step(actions)
        return obs, rew.mean(axis=1), term.all(axis=1), trunc.all(axis=1), infos
