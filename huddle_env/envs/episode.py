"""One episode of a policy on a :class:`~huddle_env.envs.parallel.HuddleParallelEnv`: the loop every runner shares
(the rule's rollout, ``huddle-evaluate``, the experiment protocol).

:func:`run_episode` resets the env with a seed, asks the policy for an (N, 2) action array each decision, steps
the array API (birds marked in ``follow_rule`` follow the simulation's rule with relocation instead), and keeps,
per bird, the heat lost, the reward, the distance walked and the decisions ended in the thermo-neutral zone; every
``record_every`` simulated seconds (and at the start and the end) it records ``record(sim)`` with the time and
the positions. What a caller measures beyond that it measures in ``on_step``.

A step the simulation refuses (:class:`~huddle_env.errors.NumericalInstabilityError`) is re-raised as an
:class:`EpisodeError` that names the seed and the decision, with the episode so far attached, so that a runner can
record the failure and its reproducer and go on.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from huddle_env.errors import NumericalInstabilityError

#: the time series every runner records (``series_row``): simulated time, s; share of the birds in the largest
#: huddle; share in the TNZ; number of huddles; the largest huddle's density, birds/m²; mean heat loss, W
SERIES_KEYS = ("time_s", "fraction_in_largest", "tnz_fraction", "n_huddles", "largest_density_per_m2",
               "mean_heat_loss_w")


def series_row(sim: Any) -> dict[str, float]:
    """The :data:`SERIES_KEYS` of ``sim.metrics()`` as floats."""
    m = sim.metrics()
    return {k: float(m[k]) for k in SERIES_KEYS}


@dataclass
class StepResult:
    """One decision as :func:`run_episode` saw it: the observations it acted on, the actions, and what the env
    returned (observations after, rewards, truncation, heat lost J and distance m over the decision, the birds in
    the TNZ at its end)."""

    decision: int
    obs: np.ndarray
    actions: np.ndarray
    next_obs: np.ndarray
    reward: np.ndarray
    truncated: bool
    energy: np.ndarray
    distance: np.ndarray
    in_tnz: np.ndarray


@dataclass
class Episode:
    """What :func:`run_episode` kept: per bird (N,) the heat lost (J), the reward, the distance (m) and the decisions
    ended in the TNZ; the decisions taken; the records with their times (s), positions (N, 2) m in the simulation's
    frame and the frame's offsets (2,) m (ground position = position + offset: on open ice the frame follows the
    colony, ``Scene.follow_colony``); the wall time."""

    seed: int | None
    energy: np.ndarray
    reward: np.ndarray
    distance: np.ndarray
    tnz_decisions: np.ndarray
    decisions: int = 0
    records: list[Any] = field(default_factory=list)
    record_times: list[float] = field(default_factory=list)
    record_positions: list[np.ndarray] = field(default_factory=list)
    record_frame_offsets: list[np.ndarray] = field(default_factory=list)
    wall_s: float = 0.0


class EpisodeError(RuntimeError):
    """A step of an episode failed: names the seed and the decision; ``episode`` holds what ran before it, and
    ``cause`` the simulation's error."""

    def __init__(self, message: str, episode: Episode, cause: BaseException) -> None:
        super().__init__(message)
        self.episode = episode
        self.cause = cause


def run_episode(env: Any, policy: Callable[[np.ndarray], np.ndarray], seed: int | None, *,
                follow_rule: np.ndarray | None = None, record_every: float = 60.0,
                record: Callable[[Any], Any] = series_row,
                on_step: Callable[[StepResult], None] | None = None,
                start_obs: np.ndarray | None = None) -> Episode:
    """Run one episode of ``policy`` (observations (N, 10) -> actions (N, 2)) from ``env.reset_arrays(seed)`` to
    its truncation; see the module docstring. ``start_obs``: the observations of an env the caller has just reset
    with ``seed`` (it is not reset again). The env stays open (the caller owns it)."""
    t0 = time.perf_counter()
    obs = env.reset_arrays(seed=seed) if start_obs is None else start_obs
    sim = env.sim
    n = sim.n_penguins
    ep = Episode(seed=seed, energy=np.zeros(n), reward=np.zeros(n), distance=np.zeros(n),
                 tnz_decisions=np.zeros(n, dtype=np.int64))

    def keep() -> None:
        ep.records.append(record(sim))
        ep.record_times.append(float(sim.time))
        ep.record_positions.append(sim.positions.copy())
        ep.record_frame_offsets.append(sim.frame_offset.copy())

    keep()
    next_record = record_every
    while True:
        act = policy(obs)
        try:
            new_obs, rew, trunc, e, d = env.step_arrays(act, follow_rule=follow_rule)
        except NumericalInstabilityError as err:  # it names the time, the decision and its actions
            ep.wall_s = time.perf_counter() - t0
            raise EpisodeError(f"seed {seed}: {err}", ep, err) from err
        ep.decisions += 1
        ep.energy += e
        ep.reward += rew
        ep.distance += d
        in_tnz = env.info_arrays(e, d)["in_tnz"]
        ep.tnz_decisions += in_tnz
        if on_step is not None:
            on_step(StepResult(ep.decisions, obs, act, new_obs, rew, bool(trunc), e, d, in_tnz))
        obs = new_obs
        if sim.time >= next_record - 1e-9 or trunc:
            keep()
            while next_record <= sim.time + 1e-9:
                next_record += record_every
        if trunc:
            break
    ep.wall_s = time.perf_counter() - t0
    return ep
