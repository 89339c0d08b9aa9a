"""Adversarial drives: what a policy nobody tested might do to the wind.

Each run drives the experiment's field (80 m x 40 m, N = 100, the birds placed in
(28–52 m, 10–30 m), 5 s decisions) with a sequence of legal actions and records,
over every wind step, the largest ratio of the fastest face to
:meth:`~huddle_env.flow.wind.WindSolver.speed_bound` (``ratio``: the run stops at 1)
and the largest CFL number the step met, ``dt`` over the scheme's monotone step
bound at the step's own start field (``cfl``: at most the solver's ``cfl`` by
construction). Drives:

- the committed learned models (``benchmarks/results/selfish_experiment_models``);
- scripted extremes: every bird converging on one point at full drive, oscillating
  at the decision rate, sweeping along a wall (or the periodic seam), a dense clump
  driven into the wind;
- a cross-entropy-method search over action sequences (per phase of the episode:
  a common drive, a gain toward the birds' centroid and one toward a line across
  the wind) whose objective is ``ratio``.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from huddle_env.errors import NumericalInstabilityError
from huddle_env.flow.wind import WindSolver

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "benchmarks" / "results" / "selfish_experiment_models"
#: the experiment's field (agents/experiment_config.json's scene)
FIELD = dict(scene="training", n_penguins=100, decision_interval=5.0, exposure_offset=1.0, length_x=80.0,
             length_y=40.0, placement_region=(28.0, 52.0, 10.0, 30.0), duration=7200.0)
PRESETS = {"fast": "fast", "quick": "quick", "default": "default", "accurate": "accurate"}


@contextmanager
def watch():
    """Record the worst speed ratio and CFL number of every wind step taken inside the block."""
    stat = {"ratio": 0.0, "cfl": 0.0, "peak": 0.0, "steps": 0}
    step, check = WindSolver._step, WindSolver._check

    def _step(self, dt):
        limit = self.stable_time_step() / self.cfl
        stat["cfl"] = max(stat["cfl"], dt / limit)
        stat["steps"] += 1
        step(self, dt)

    def _check(self, probe, t):
        fastest = max(self._umax, self._vmax)
        stat["peak"] = max(stat["peak"], fastest)
        if fastest > 0.02 * self._column_cache[1]:  # the cut bound is >= the column one: skip the slow ones
            stat["ratio"] = max(stat["ratio"], fastest / self.speed_bound())
        check(self, probe, t)

    WindSolver._step, WindSolver._check = _step, _check
    try:
        yield stat
    finally:
        WindSolver._step, WindSolver._check = step, check


def make_env(preset: str = "default", side_walls: str = "periodic", **extra):
    from huddle_env.envs.parallel import HuddleParallelEnv

    return HuddleParallelEnv(**{**FIELD, "numerics": PRESETS[preset], "side_walls": side_walls, **extra})


def drive(env, policy, seed: int, decisions: int) -> dict:
    """Run ``decisions`` decisions of ``policy(obs, env, k) -> (N, 2)``; the worst ratio / CFL and outcome."""
    t0 = time.perf_counter()
    with watch() as stat:
        obs = env.reset_arrays(seed=seed)
        outcome = "held"
        k = 0
        try:
            for k in range(decisions):
                obs, _, trunc, _, _ = env.step_arrays(policy(obs, env, k))
                if trunc:
                    break
        except NumericalInstabilityError as err:
            outcome = f"stopped: {err}"
    return {"ratio": stat["ratio"], "cfl": stat["cfl"], "peak_m_s": stat["peak"], "wind_steps": stat["steps"],
            "simulated_s": float(env.sim.time), "wall_s": time.perf_counter() - t0, "outcome": outcome}


def learned(model: str):
    from agents.evaluate import LearnedPolicy

    pol = LearnedPolicy(MODELS / model)
    return lambda obs, env, k: pol(obs)


def _toward(env, target, gain=1.0):
    d = np.asarray(target, dtype=float) - env.sim.positions
    return gain * d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]


SCRIPTED = {
    "converge_on_a_point": lambda obs, env, k: _toward(env, (40.0, 20.0)),
    "oscillate_at_the_decision_rate": lambda obs, env, k: np.tile([1.0 if k % 2 == 0 else -1.0, 0.0],
                                                                  (env.sim.n_penguins, 1)),
    "oscillate_across_the_wind": lambda obs, env, k: np.tile([0.0, 1.0 if k % 2 == 0 else -1.0],
                                                             (env.sim.n_penguins, 1)),
    "sweep_along_the_north_edge": lambda obs, env, k: (_toward(env, (40.0, 40.0)) if k < 12
                                                       else np.tile([1.0 if (k // 6) % 2 else -1.0, 0.0],
                                                                    (env.sim.n_penguins, 1))),
    "line_across_the_wind": lambda obs, env, k: _line(env, 40.0),
    "clump_into_the_wind": lambda obs, env, k: np.tile([-1.0, 0.0], (env.sim.n_penguins, 1)),
}


def _line(env, x0, gain=1.0):
    """Toward the line x = x0, spread along it by rank (a wall across the wind)."""
    p = env.sim.positions
    n = len(p)
    ly = env.scene.domain.length_y
    order = np.argsort(p[:, 1])
    ys = np.empty(n)
    ys[order] = (np.arange(n) + 0.5) * ly / n
    return _toward(env, np.column_stack([np.full(n, x0), ys]), gain)


def parametric(theta: np.ndarray, phases: int, decisions: int):
    """The CEM search's policy: per phase, drive = common (2) + a gain toward the centroid + one toward
    a wall across the wind at x = 40 m (clipped to the action space by the env)."""
    th = np.asarray(theta, dtype=float).reshape(phases, 4)

    def pol(obs, env, k):
        a, b, g_c, g_l = th[min(k * phases // decisions, phases - 1)]
        return np.array([a, b]) + _toward(env, env.sim.positions.mean(axis=0), g_c) + _line(env, 40.0, g_l)

    return pol


def cem(preset: str, side_walls: str, grid_spacing: float, decisions: int, population: int, iterations: int,
        phases: int = 6, seed: int = 0, elite: int = 2) -> dict:
    """Cross-entropy method over :func:`parametric`'s parameters, maximising the worst speed ratio."""
    rng = np.random.default_rng(seed)
    mean, sd = np.zeros(phases * 4), np.full(phases * 4, 1.0)
    best = {"ratio": -1.0}
    tried = 0
    t0 = time.perf_counter()
    for _ in range(iterations):
        thetas = rng.normal(mean, sd, size=(population, mean.size))
        scores = []
        for th in thetas:
            res = drive(make_env(preset, side_walls, grid_spacing=grid_spacing), parametric(th, phases, decisions),
                        2000 + tried, decisions)
            tried += 1
            scores.append(res["ratio"])
            if res["ratio"] > best["ratio"]:
                best = res
        top = thetas[np.argsort(scores)[-elite:]]
        mean, sd = top.mean(axis=0), np.maximum(top.std(axis=0), 0.2)
    return {**best, "episodes": tried, "wall_s": time.perf_counter() - t0}
