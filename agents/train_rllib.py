"""Train selfish penguins with RLlib (Ray): PPO, one policy shared by every penguin.

    python -m agents.train_rllib --scene training --penguins 30 --iterations 20 --env-runners 1 --out runs/rllib_ppo_s0
    python -m agents.train_rllib --env-runners 2 --iterations 20 --out runs/rllib_ppo_2runners_s0
    python -m agents.train_rllib --resume runs/rllib_ppo_s0 --iterations 40     # on from its last checkpoint
    python -m agents.evaluate --model runs/rllib_ppo_s0 --scene training --penguins 30 --seeds 0 1 2 --out runs/eval_rllib
    RAY_ADDRESS=auto python -m agents.train_rllib ...                            # on a running Ray cluster

The env is :class:`huddle_env.envs.parallel.HuddleParallelEnv` through RLlib's
``ParallelPettingZooEnv`` (a ``MultiAgentEnv``); every penguin maps to the one
module ``shared`` (parameter sharing; each bird acts on its own observation
and is rewarded for its own heat loss only). Observations are scaled to
[−1, 1] by the bounds of the observation space (:class:`ScaledObs`, also used
by the evaluation policy), so no running normaliser has to travel with the
model. Network: two tanh layers of 64 (as ``agents.train``).

RLlib's own counts, as it reports them: ``episode_return_mean`` is the
**sum over all agents** of an episode's return (divide by N for a bird's),
and ``--batch`` (``train_batch_size_per_learner``) counts **env steps** (one
env step = N agent-steps). ``rllib_curve.csv`` holds both the raw figures
and the per-agent ones.

Writes to ``--out``: ``checkpoint/`` (``Algorithm.save_to_path``, every
``--checkpoint-every`` iterations and at the end), ``config.json``
(arguments, env keywords, scene, versions, wall time, throughput),
``rllib_curve.csv``. ``--resume`` restores the algorithm from
``checkpoint/`` and continues the curve up to ``--iterations`` in all.

Every env runner is a separate process: the driver loads (or compiles) the
kernels before the runners start, and they all read them from the per-user
numba cache (``huddle_env/numba_cache.py``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

#: APPO is not offered: with 0 learners and 1 env runner its iterations receive no episodes (ray 2.61)
ALGOS = ("PPO",)
ENV_NAME = "huddle_env_parallel"
MODULE_ID = "shared"
CURVE_COLUMNS = ["iteration", "env_steps", "agent_steps", "wall_s", "episodes", "episode_return_mean_sum_agents",
                 "episode_return_mean_per_agent", "episode_len_mean", "env_steps_per_s", "agent_steps_per_s"]


class ScaledObs:
    """Observation (…, 10) → (…, 10) in [−1, 1] by the observation space's bounds (finite bounds only)."""

    def __init__(self, space) -> None:
        low, high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
        ok = np.isfinite(low) & np.isfinite(high) & (high > low)
        self.centre = np.where(ok, 0.5 * (low + high), 0.0).astype(np.float32)
        self.half = np.where(ok, 0.5 * (high - low), 1.0).astype(np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return ((np.asarray(obs, dtype=np.float32) - self.centre) / self.half).astype(np.float32)


def make_env(env_config: dict[str, Any]):
    """The RLlib env: HuddleParallelEnv(**env_config) as a MultiAgentEnv with scaled observations."""
    import gymnasium as gym
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from huddle_env.envs.parallel import HuddleParallelEnv

    class _Scaled(ParallelPettingZooEnv):
        def __init__(self, par_env):
            super().__init__(par_env)
            aid = par_env.possible_agents[0]
            self._scale = ScaledObs(par_env.observation_space(aid))
            box = gym.spaces.Box(-1.0, 1.0, (self._scale.centre.size,), np.float32)
            self.observation_space = gym.spaces.Dict({a: box for a in self._agent_ids})
            self.observation_spaces = {a: box for a in self._agent_ids}
            self.action_spaces = {a: par_env.action_space(a) for a in self._agent_ids}

        def _scaled(self, obs):
            return {a: np.clip(self._scale(o), -1.0, 1.0) for a, o in obs.items()}

        def reset(self, *, seed=None, options=None):
            obs, info = super().reset(seed=seed, options=options)
            return self._scaled(obs), info

        def step(self, action_dict):
            obs, rew, term, trunc, info = super().step(action_dict)
            return self._scaled(obs), rew, term, trunc, info

    return _Scaled(HuddleParallelEnv(**env_config))


def build_config(algo: str, env_kwargs: dict[str, Any], env_runners: int, batch: int, minibatch: int,
                 epochs: int, lr: float, seed: int):
    """The RLlib AlgorithmConfig (new API stack): one shared module, ``env_runners`` runner processes."""
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}; got {algo!r}")
    from ray.rllib.algorithms.ppo import PPOConfig as Config

    cfg = (Config()
           .environment(ENV_NAME, env_config=env_kwargs)
           .framework("torch")
           .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1, num_cpus_per_env_runner=1)
           .learners(num_learners=0)
           .multi_agent(policies={MODULE_ID}, policy_mapping_fn=lambda agent_id, *a, **k: MODULE_ID)
           .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={MODULE_ID: RLModuleSpec(
               model_config={"fcnet_hiddens": [64, 64], "fcnet_activation": "tanh", "vf_share_layers": False})}))
           .training(train_batch_size_per_learner=batch, lr=lr, gamma=0.99)
           .debugging(seed=seed)
           .training(minibatch_size=minibatch, num_epochs=epochs, lambda_=0.95, clip_param=0.2))
    if minibatch > batch:
        # a minibatch takes ``minibatch`` rows per module (agent-steps of the shared module) while the batch
        # counts env steps (x N rows); RLlib's config check compares the two numbers as if one unit
        cfg = cfg.experimental(_validate_config=False)
    return cfg


def register() -> None:
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env)


class RLlibPolicy:
    """A saved RLlib run (its ``checkpoint/``) as ``policy(obs (n, 10)) -> actions (n, 2)``: the shared module's
    deterministic action (the Gaussian's mean), after the same observation scaling as training."""

    def __init__(self, run_dir: str | Path) -> None:
        import torch
        from ray.rllib.core.rl_module.rl_module import RLModule

        from huddle_env.envs.parallel import HuddleParallelEnv

        torch.set_num_threads(1)
        run_dir = Path(run_dir)
        module_dir = run_dir / "checkpoint" / "learner_group" / "learner" / "rl_module" / MODULE_ID
        if not module_dir.exists():
            raise FileNotFoundError(f"--model: no RLlib module at {module_dir}")
        self.module = RLModule.from_checkpoint(module_dir)
        self.config = json.loads((run_dir / "config.json").read_text()) if (run_dir / "config.json").exists() else {}
        self.mode = "shared"
        probe = HuddleParallelEnv(**self.config.get("env_kwargs", {}))
        self.scale = ScaledObs(probe.observation_space(probe.possible_agents[0]))
        self._torch = torch

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = self._torch.as_tensor(np.clip(self.scale(obs), -1.0, 1.0))
        with self._torch.no_grad():
            out = self.module.forward_inference({"obs": x})
        mean = out["action_dist_inputs"][:, :2].numpy()  # [mean, log_std] of the diagonal Gaussian
        return np.clip(mean, -1.0, 1.0).astype(np.float32)


def is_rllib_run(path: str | Path) -> bool:
    """True for a folder written by this module (it holds ``checkpoint/`` and a config naming RLlib)."""
    path = Path(path)
    cfg = path / "config.json"
    return path.is_dir() and (path / "checkpoint").is_dir() and cfg.exists() and \
        json.loads(cfg.read_text()).get("trainer") == "rllib"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m agents.train_rllib", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--algo", choices=ALGOS, default="PPO", help="RLlib algorithm (default PPO)")
    ap.add_argument("--scene", default="training", choices=["paper", "training", "open_ice"], help="scene preset")
    ap.add_argument("--penguins", type=int, default=None, help="number of penguins (default: the preset's)")
    ap.add_argument("--decision-interval", type=float, default=5.0, help="s of simulated time per action")
    ap.add_argument("--max-cycles", type=int, default=None, help="decisions per episode (default: scene duration)")
    ap.add_argument("--walking-cost", type=float, default=None, help="J per metre walked (default: the env's)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="override scene fields")
    ap.add_argument("--iterations", type=int, default=10, help="training iterations in all (with --resume too)")
    ap.add_argument("--env-runners", type=int, default=1, help="env runner processes (0: sample in the driver)")
    ap.add_argument("--batch", type=int, default=64,
                    help="train_batch_size_per_learner, in ENV steps (x N agent-steps); default 64")
    ap.add_argument("--minibatch", type=int, default=480,
                    help="PPO minibatch, in rows of the shared module = agent-steps (default 480: a quarter of "
                         "64 env steps x 30 birds, as agents.train)")
    ap.add_argument("--epochs", type=int, default=10, help="PPO epochs per batch (default 10)")
    ap.add_argument("--lr", type=float, default=3e-4, help="learning rate (default 3e-4)")
    ap.add_argument("--seed", type=int, default=0, help="seed (RLlib debugging seed; env runners' resets)")
    ap.add_argument("--out", type=Path, default=None, help="run folder (default runs/rllib_<algo>_<scene>_s<seed>)")
    ap.add_argument("--resume", type=Path, default=None, help="run folder to continue (its checkpoint/)")
    ap.add_argument("--checkpoint-every", type=int, default=5, help="save every this many iterations (and at the end)")
    args = ap.parse_args(argv)
    for name, val, ok in (("--iterations", args.iterations, args.iterations >= 1),
                          ("--env-runners", args.env_runners, args.env_runners >= 0),
                          ("--batch", args.batch, args.batch >= 1), ("--minibatch", args.minibatch, args.minibatch >= 1),
                          ("--epochs", args.epochs, args.epochs >= 1), ("--seed", args.seed, args.seed >= 0),
                          ("--checkpoint-every", args.checkpoint_every, args.checkpoint_every >= 1),
                          ("--lr", args.lr, math.isfinite(args.lr) and args.lr > 0)):
        if not ok:
            ap.error(f"{name} must be {'>= 0' if name == '--env-runners' else 'positive'}; got {val}")
    if args.penguins is not None and args.penguins < 1:
        ap.error(f"--penguins must be >= 1; got {args.penguins}")
    if args.resume is not None:
        if not is_rllib_run(args.resume):
            ap.error(f"--resume: {args.resume} is not a run folder of agents.train_rllib (no checkpoint/ or config.json)")
        args.out = args.resume
    if args.out is None:
        args.out = Path("runs") / f"rllib_{args.algo.lower()}_{args.scene}_s{args.seed}"
    return args


def _get(d: dict, *path, default=float("nan")):
    """``d[path[0]][path[1]]...``; a per-agent dict at the end is summed over its agents."""
    for p in path:
        if not isinstance(d, dict) or p not in d:
            return default
        d = d[p]
    if isinstance(d, dict):
        return sum(float(v) for v in d.values())
    return d


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Build (or restore) the algorithm, run it to ``--iterations``, checkpoint, write the curve; return config."""
    from .train import env_kwargs_from_args, git_state

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    curve_path = out / "rllib_curve.csv"
    if args.resume is not None:
        config = json.loads((out / "config.json").read_text())
        env_kwargs = config["env_kwargs"]
        for key in ("algo", "env_runners", "batch", "minibatch", "epochs", "lr", "seed"):
            setattr(args, key, config["args"][key])  # the run's own settings
        rows = list(csv.DictReader(open(curve_path))) if curve_path.exists() else []
    else:
        env_kwargs = env_kwargs_from_args(args)
        rows = []
    from huddle_env import numba_cache
    from huddle_env.envs.parallel import HuddleParallelEnv
    from huddle_env.sim.warm import warm_kernels

    try:
        probe = HuddleParallelEnv(**env_kwargs)
    except ValueError as err:
        raise SystemExit(f"train_rllib: {err}") from None
    n_agents = len(probe.possible_agents)
    if numba_cache.is_cold():
        warm_kernels(env_kwargs.get("scene", "training"))  # once here, before the runner processes start
    import ray

    if not ray.is_initialized():
        kw: dict[str, Any] = dict(include_dashboard=False, logging_level="ERROR")
        if not os.environ.get("RAY_ADDRESS"):
            kw.update(num_cpus=max(1, args.env_runners) + 1, object_store_memory=200 * 2 ** 20)
        ray.init(**kw)
    register()
    cfg = build_config(args.algo, env_kwargs, args.env_runners, args.batch, args.minibatch, args.epochs, args.lr,
                       args.seed)
    if args.resume is not None:
        from ray.rllib.algorithms.algorithm import Algorithm

        algo = Algorithm.from_checkpoint(str((out / "checkpoint").resolve()))
    else:
        algo = cfg.build_algo()
    config = {"trainer": "rllib", "algo": args.algo, "args": {k: (str(v) if isinstance(v, Path) else v)
                                                              for k, v in vars(args).items()},
              "env_kwargs": env_kwargs, "scene": probe.scene.as_dict(), "n_agents": n_agents,
              "git": git_state(), "versions": _versions(),
              "counts": "episode_return_mean: sum over agents (RLlib); batch: env steps (x n_agents agent-steps)"}
    (out / "config.json").write_text(json.dumps(config, indent=1, default=str))  # a resume needs it
    t0 = time.perf_counter()
    wall_before = float(rows[-1]["wall_s"]) if rows else 0.0
    start = int(rows[-1]["iteration"]) if rows else 0
    for it in range(start + 1, args.iterations + 1):
        res = algo.train()
        env_steps = int(_get(res, "num_env_steps_sampled_lifetime", default=0) or
                        _get(res, "env_runners", "num_env_steps_sampled_lifetime", default=0))
        agent_steps = int(_get(res, "num_agent_steps_sampled_lifetime", default=0) or
                          _get(res, "env_runners", "num_agent_steps_sampled_lifetime", default=0) or
                          env_steps * n_agents)
        ret = float(_get(res, "env_runners", "episode_return_mean"))
        wall = wall_before + time.perf_counter() - t0
        rows.append({"iteration": it, "env_steps": env_steps, "agent_steps": agent_steps, "wall_s": wall,
                     "episodes": int(_get(res, "env_runners", "num_episodes_lifetime", default=0) or 0),
                     "episode_return_mean_sum_agents": ret, "episode_return_mean_per_agent": ret / n_agents,
                     "episode_len_mean": float(_get(res, "env_runners", "episode_len_mean")),
                     "env_steps_per_s": env_steps / wall if wall > 0 else float("nan"),
                     "agent_steps_per_s": agent_steps / wall if wall > 0 else float("nan")})
        print(f"train_rllib: iteration {it}: {env_steps} env-steps ({agent_steps} agent-steps) in {wall:.1f} s, "
              f"episode return {ret:.2f} (sum over {n_agents} agents)", flush=True)
        if it % args.checkpoint_every == 0 or it == args.iterations:
            algo.save_to_path(str((out / "checkpoint").resolve()))
            _write_curve(curve_path, rows)
    last = rows[-1] if rows else {}
    config.update({"iterations_done": int(last.get("iteration", 0)), "wall_time_s": float(last.get("wall_s", 0.0)),
                   "env_steps": int(last.get("env_steps", 0)), "agent_steps": int(last.get("agent_steps", 0)),
                   "agent_steps_per_s": float(last.get("agent_steps_per_s", float("nan")))})
    (out / "config.json").write_text(json.dumps(config, indent=1, default=str))
    algo.stop()
    print(f"train_rllib: wrote {out}/checkpoint, config.json, rllib_curve.csv")
    return config


def _write_curve(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CURVE_COLUMNS)
        w.writeheader()
        w.writerows(rows)


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"python": sys.version.split()[0]}
    for pkg in ("ray", "torch", "gymnasium", "pettingzoo", "numba", "numpy"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "-"
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    return train(parse_args(argv))


if __name__ == "__main__":
    main()
