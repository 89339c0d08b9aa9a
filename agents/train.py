"""Train selfish penguins with PPO (Stable-Baselines3).

    python -m agents.train --scene training --penguins 30 --timesteps 200000 --seed 0 --out runs/ppo_shared_s0
    python -m agents.train --mode focal --scene training --penguins 30 --timesteps 20000 --seed 0 --out runs/ppo_focal_s0
    python -m agents.train ... --max-wall-minutes 25      # stop early after a wall-clock budget

Modes:

* ``shared`` (default): ONE policy shared by all penguins. Each penguin is a
  sub-env of :class:`agents.vec_env.SB3HuddleVecEnv` (``num_envs = n_envs × N``;
  ``--workers k`` steps the ``n_envs`` episodes in k processes, same numbers);
  every bird acts on its own observation and is rewarded only for its own
  heat loss (parameter sharing, not a team reward).
* ``focal``: PPO on ``huddle_env/HuddleFocal-v0`` — penguin 0 learns, all the
  others follow the article's rule. Does a selfish deviant beat the rule?
* ``deviants``: ``--deviants k`` birds (0 … k − 1) learn one shared policy among
  residents that do not learn: the rule (``--residents rule``) or a frozen saved
  policy (``--residents runs/x/model.zip``, with its normaliser): a best response
  to the residents (:class:`agents.vec_env.SB3DeviantVecEnv`), the experiment's
  exploitability test.

Writes to ``--out``: ``model.zip`` (SB3 PPO; a zip of pickled objects: load only models you
trust), ``vecnormalize.npz`` + ``vecnormalize.json`` (the observation/reward normaliser's
statistics, needed to run the policy, as data: :mod:`agents.normaliser`), ``config.json``
(arguments, PPO hyper-parameters, env keywords, every scene parameter via
``env.scene.as_dict()``, versions, machine, wall time), ``learning_curve.csv``
and ``learning_curve.png`` (one row per PPO rollout: timesteps, mean reward
per agent-step, mean episode return per agent, mean heat loss, TNZ fraction),
and ``model_best.zip`` + ``vecnormalize_best.npz/.json``: the policy after the
rollout with the best mean training-episode return so far (stochastic actions,
so a noisy choice; evaluate both).

Reproducible from ``--seed``: ``set_random_seed`` (python, numpy, torch),
``PPO(seed=...)`` → ``VecEnv.seed`` → the env's own ``reset(seed=...)``,
torch deterministic algorithms on one CPU thread. Two runs with the same
seed and arguments give the same learning curve bit for bit (wall time
aside) — unless ``--max-wall-minutes`` cuts them at different points.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

#: PPO defaults per mode (documented in docs/experiments.md). ``n_steps`` is per sub-env;
#: the minibatch is a quarter of the rollout unless ``--batch-size`` is given.
PPO_DEFAULTS: dict[str, dict[str, Any]] = {
    "shared": dict(n_steps=64, n_epochs=10, learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                   ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, n_minibatches=4),
    "focal": dict(n_steps=128, n_epochs=10, learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                  ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, n_minibatches=4),
    "groups": dict(n_steps=64, n_epochs=10, learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                   ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, n_minibatches=4),
    "deviants": dict(n_steps=256, n_epochs=10, learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                     ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, n_minibatches=4),
}
#: policy network: two tanh layers of 64 for actor and critic; initial action std e^-0.5 ≈ 0.6 (in units of max_drive)
NET_ARCH = dict(pi=[64, 64], vf=[64, 64])
LOG_STD_INIT = -0.5

CURVE_COLUMNS = ["rollout", "timesteps", "wall_s", "mean_reward_per_step", "mean_episode_reward", "episodes",
                 "mean_heat_loss_w", "tnz_fraction", "mean_distance_m"]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    from huddle_env.tools.cli import SET_FORMAT, Parser, apply_threads, prog_name

    ap = Parser(prog=prog_name("python -m agents.train"), description=__doc__.split("\n\n")[0],
                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--mode", choices=["shared", "focal", "deviants", "groups"], default="shared",
                    help="shared: one policy for every penguin; focal: penguin 0 learns among rule followers; "
                         "groups: --groups policies learn together, each for its own group of birds")
    ap.add_argument("--groups", type=int, default=4,
                    help="groups mode: the policies learning together (the birds in this many contiguous groups)")
    ap.add_argument("--deviants", type=int, default=1,
                    help="deviants mode: the learning birds (0 … k − 1); the others are residents")
    ap.add_argument("--residents", default="rule", metavar="rule|MODEL",
                    help="deviants mode: the residents' policy, 'rule' (the scene's rule) or a saved model.zip (frozen)")
    ap.add_argument("--scene", default="training", choices=["paper", "training", "open_ice"], help="scene preset")
    ap.add_argument("--penguins", type=int, default=None, help="number of penguins (default: the preset's)")
    ap.add_argument("--timesteps", type=int, default=100_000,
                    help="PPO timesteps = agent-steps (shared: every penguin's step counts)")
    ap.add_argument("--seed", type=int, default=0, help="seed of everything (torch, numpy, envs)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default runs/ppo_<mode>_<scene>_<N>_s<seed>)")
    ap.add_argument("--n-envs", type=int, default=1, help="independent env instances (each with N penguins)")
    ap.add_argument("--workers", type=int, default=1,
                    help="shared mode: processes stepping the n-envs episodes (<= n-envs; the same numbers as 1)")
    ap.add_argument("--decision-interval", type=float, default=5.0, help="s of simulated time per action")
    ap.add_argument("--max-cycles", type=int, default=None, help="decisions per episode (default: scene duration)")
    ap.add_argument("--walking-cost", type=float, default=None, help="J per metre walked (default: the env's)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help=f"override scene fields: {SET_FORMAT}")
    ap.add_argument("--obs-norm", choices=["running", "none"], default="running",
                    help="running: VecNormalize (obs and reward, saved beside the model); none: raw")
    for key in ("n_steps", "n_epochs", "learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef"):
        ap.add_argument("--" + key.replace("_", "-"), type=type(PPO_DEFAULTS["shared"][key]), default=None,
                        help=f"PPO {key} (default shared {PPO_DEFAULTS['shared'][key]}, focal {PPO_DEFAULTS['focal'][key]})")
    ap.add_argument("--batch-size", type=int, default=None, help="PPO minibatch (default: rollout size / 4)")
    ap.add_argument("--max-wall-minutes", type=float, default=None, help="stop after this wall time (checkpointed)")
    ap.add_argument("--checkpoint-every", type=int, default=10, help="save model and curve every this many rollouts (0: only at the end)")
    ap.add_argument("--tensorboard", type=Path, default=None, help="TensorBoard log folder (optional)")
    ap.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    args = ap.parse_args(argv)
    apply_threads(args, ap.prog)  # $HUDDLE_ENV_THREADS checked here: one line, not a traceback later
    if args.penguins is not None and args.penguins < 1:
        ap.error(f"--penguins must be >= 1; got {args.penguins}")
    if args.timesteps < 1:
        ap.error(f"--timesteps must be >= 1; got {args.timesteps}")
    if args.n_envs < 1:
        ap.error(f"--n-envs must be >= 1; got {args.n_envs}")
    if not 1 <= args.workers <= args.n_envs:
        ap.error(f"--workers must be in [1, --n-envs = {args.n_envs}]; got {args.workers}")
    if args.mode == "groups":
        if args.n_envs != 1:
            ap.error("--mode groups takes one env (--n-envs 1): the groups share one colony")
        n = args.penguins if args.penguins is not None else _preset_penguins(args.scene)
        if not 2 <= args.groups <= n:
            ap.error(f"--groups must be in [2, N = {n}] (each group at least one bird); got {args.groups}")
    if args.workers > 1 and args.mode != "shared":
        ap.error("--workers > 1 needs --mode shared")
    if args.mode == "deviants":
        if args.n_envs != 1:
            ap.error("--mode deviants takes one env (--n-envs 1); its batch is the deviants' steps")
        if args.deviants < 1:
            ap.error(f"--deviants must be >= 1; got {args.deviants}")
        if args.residents != "rule" and not Path(args.residents).is_file():
            ap.error(f"--residents must be 'rule' or a saved model file; no such file {args.residents!r}")
    if args.seed < 0:
        ap.error(f"--seed must be >= 0; got {args.seed}")
    if args.max_wall_minutes is not None and not (math.isfinite(args.max_wall_minutes) and args.max_wall_minutes > 0):
        ap.error(f"--max-wall-minutes must be a positive number; got {args.max_wall_minutes}")
    for flag, val, ok, allowed in (
            ("--n-steps", args.n_steps, lambda v: v >= 1, "an integer >= 1"),
            ("--n-epochs", args.n_epochs, lambda v: v >= 1, "an integer >= 1"),
            ("--batch-size", args.batch_size, lambda v: v >= 1, "an integer >= 1"),
            ("--checkpoint-every", args.checkpoint_every, lambda v: v >= 0, "an integer >= 0 (0: only at the end)"),
            ("--learning-rate", args.learning_rate, lambda v: math.isfinite(v) and v > 0, "a positive number"),
            ("--gamma", args.gamma, lambda v: 0 < v <= 1, "in (0, 1]"),
            ("--gae-lambda", args.gae_lambda, lambda v: 0 <= v <= 1, "in [0, 1]"),
            ("--clip-range", args.clip_range, lambda v: math.isfinite(v) and v > 0, "a positive number"),
            ("--ent-coef", args.ent_coef, lambda v: math.isfinite(v) and v >= 0, "a number >= 0")):
        if val is not None and not ok(val):
            ap.error(f"{flag} must be {allowed}; got {val}")
    if args.tensorboard is not None:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            ap.error("--tensorboard needs the tensorboard package (pip install tensorboard)")
    args.prog = ap.prog
    return args


def _preset_penguins(scene: str) -> int:
    from huddle_env.scene import Scene

    return int(getattr(Scene, scene)().penguins.n_penguins)


def parse_overrides(items: list[str], prog: str = "python -m agents.train") -> dict[str, Any]:
    """``["air_temperature=-40", "placement_region=(10,40,5,15)"]`` → ``{"air_temperature": -40,
    "placement_region": (10, 40, 5, 15)}`` (:func:`huddle_env.tools.cli.parse_set`)."""
    from huddle_env.tools.cli import parse_set

    return parse_set(items, prog)


def env_kwargs_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The HuddleParallelEnv / HuddleFocalEnv keywords a run uses (also what evaluate rebuilds)."""
    kw: dict[str, Any] = dict(scene=args.scene, decision_interval=args.decision_interval)
    if args.penguins is not None:
        kw["n_penguins"] = args.penguins
    if args.max_cycles is not None:
        kw["max_cycles"] = args.max_cycles
    if args.walking_cost is not None:
        kw["walking_cost"] = args.walking_cost
    kw.update(parse_overrides(args.set, getattr(args, "prog", "python -m agents.train")))
    return kw


def configure_determinism(seed: int) -> None:
    """Seed python/numpy/torch and make torch deterministic on one CPU thread."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(1)  # small MLPs: one thread is fastest and avoids thread-count-dependent sums
    torch.use_deterministic_algorithms(True)
    set_random_seed(seed)


def build_vec_env(mode: str, env_kwargs: dict[str, Any], n_envs: int, obs_norm: str, gamma: float,
                  training: bool = True, workers: int = 1, deviants: int = 1, residents: str = "rule"):
    """The (normalised, monitored) SB3 VecEnv of a mode; returns (venv, one raw env for its scene). Deviants
    mode: ``deviants`` learning birds among residents following ``residents`` ('rule' or a model file)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    if mode == "shared":
        from huddle_env.envs.parallel import HuddleParallelEnv

        from .vec_env import make_huddle_vec_env

        base = make_huddle_vec_env(n_envs, num_workers=workers, **env_kwargs)
        scene_env = base.envs[0] if workers == 1 else HuddleParallelEnv(**env_kwargs)  # for its scene only
    elif mode == "focal":
        import gymnasium as gym

        import huddle_env  # noqa: F401  (registers HuddleFocal-v0)

        base = DummyVecEnv([lambda: gym.make("huddle_env/HuddleFocal-v0", disable_env_checker=True, **env_kwargs)
                            for _ in range(n_envs)])
        focal_env = base.envs[0].unwrapped
        # HuddleFocalEnv exposes scene/sim but not decision_interval, max_cycles, walking_cost: read its parallel env
        scene_env = getattr(focal_env, "_penv", focal_env)
    elif mode == "deviants":
        from .vec_env import SB3DeviantVecEnv

        policy: Any = "rule"
        if residents != "rule":
            from .evaluate import LearnedPolicy

            policy = LearnedPolicy(residents)
        base = SB3DeviantVecEnv(deviants, policy, **env_kwargs)
        scene_env = base.env
    else:
        raise ValueError(f"mode must be 'shared', 'focal' or 'deviants'; got {mode!r}")
    return monitored(base, obs_norm, gamma, training), scene_env


def monitored(base: Any, obs_norm: str, gamma: float, training: bool = True) -> Any:
    """``base`` with episode statistics (VecMonitor) and, for ``obs_norm="running"``, VecNormalize (observations
    and rewards, running statistics)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv: Any = VecMonitor(base)
    if obs_norm == "running":
        venv = VecNormalize(venv, training=training, norm_obs=True, norm_reward=True, clip_obs=10.0,
                            clip_reward=10.0, gamma=gamma)
    elif obs_norm != "none":
        raise ValueError(f"obs_norm must be 'running' or 'none'; got {obs_norm!r}")
    return venv


def _mean_or_nan(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def _make_callback(n_envs_total: int, decision_interval: float, total: int, progress: bool,
                   max_wall_s: float | None, checkpoint_every: int, save_fn, save_best_fn,
                   should_stop=None, is_best=None):
    from stable_baselines3.common.callbacks import BaseCallback

    class LearningCurveCallback(BaseCallback):
        """Records one learning-curve row per rollout (raw, un-normalised rewards); tqdm; wall budget; checkpoints."""

        def __init__(self) -> None:
            super().__init__()
            self.rows: list[dict[str, float]] = []
            self.t0 = time.perf_counter()
            self.bar = None
            self.best = -math.inf
            self._reset_acc()

        def _reset_acc(self) -> None:
            self.rew_sum, self.n = 0.0, 0
            self.heat, self.tnz, self.dist = [], [], []
            self.ep_returns: list[float] = []

        def _on_training_start(self) -> None:
            if progress:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, unit="agent-step", unit_scale=True, desc="PPO", mininterval=1.0,
                                smoothing=0.1)

        def _on_step(self) -> bool:
            env = self.training_env
            raw = env.get_original_reward() if hasattr(env, "get_original_reward") else self.locals["rewards"]
            self.rew_sum += float(np.sum(raw))
            self.n += len(raw)
            infos = self.locals["infos"]
            heat = [i["energy_lost_j"] for i in infos if "energy_lost_j" in i]
            if heat:
                self.heat.append(float(np.mean(heat)))
                self.tnz.append(float(np.mean([i["in_tnz"] for i in infos])))
                self.dist.append(float(np.mean([i["distance_m"] for i in infos])))
            for i in infos:
                if "episode" in i:
                    self.ep_returns.append(float(i["episode"]["r"]))
            if self.bar is not None:
                self.bar.update(n_envs_total)
            if max_wall_s is not None and time.perf_counter() - self.t0 > max_wall_s:
                return False
            return should_stop is None or not should_stop()

        def _on_rollout_end(self) -> None:
            dt = decision_interval
            row = {"rollout": len(self.rows) + 1, "timesteps": int(self.num_timesteps),
                   "wall_s": time.perf_counter() - self.t0,
                   "mean_reward_per_step": self.rew_sum / max(1, self.n),
                   "mean_episode_reward": _mean_or_nan(self.ep_returns), "episodes": len(self.ep_returns),
                   "mean_heat_loss_w": _mean_or_nan(self.heat) / dt,
                   "tnz_fraction": _mean_or_nan(self.tnz), "mean_distance_m": _mean_or_nan(self.dist)}
            self.rows.append(row)
            self._reset_acc()
            if self.bar is not None:
                self.bar.set_postfix(r_step=f"{row['mean_reward_per_step']:.3f}", tnz=f"{row['tnz_fraction']:.2f}",
                                     refresh=False)
            if checkpoint_every > 0 and len(self.rows) % checkpoint_every == 0:
                save_fn(self.rows, final=False)
            if is_best is not None:  # a criterion from outside (groups: the colony's, the same for every group)
                if is_best():
                    save_best_fn(row)
            elif row["episodes"] > 0 and row["mean_episode_reward"] > self.best:
                self.best = row["mean_episode_reward"]
                save_best_fn(row)

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return LearningCurveCallback()


def write_curve(rows: list[dict[str, float]], out: Path, title: str = "") -> None:
    """learning_curve.csv and learning_curve.png (reward per step, episode return, TNZ fraction vs timesteps)."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "learning_curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CURVE_COLUMNS)
        for r in rows:
            w.writerow([repr(r[c]) if isinstance(r[c], float) else r[c] for c in CURVE_COLUMNS])
    plot_curve(rows, out / "learning_curve.png", title=title)


#: the columns a learning_curve.csv read back must hold (what plot_curve draws first)
CURVE_REQUIRED = ("timesteps", "mean_reward_per_step")


def read_curve(path: Path, max_bytes: int = 64 << 20) -> list[dict[str, float]]:
    """The rows of a ``learning_curve.csv`` (numbers), ValueError in one line for anything else: not a regular
    file, larger than ``max_bytes``, not CSV, a column missing, a value that is not a number."""
    import io

    from huddle_env.validation import read_limited

    raw = read_limited(path, max_bytes)
    try:
        reader = csv.DictReader(io.StringIO(raw.decode("utf-8")))
        rows = []
        for r in reader:
            if None in r or any(v is None for v in r.values()):
                raise ValueError("a row of the wrong width")
            rows.append({k: float(v) for k, v in r.items()})
        columns = reader.fieldnames or []
    except (UnicodeDecodeError, csv.Error, ValueError) as err:
        raise ValueError(f"{path}: not a learning curve of agents.train ({type(err).__name__}: "
                         f"{' '.join(str(err).split())[:200]})") from None
    missing = [c for c in CURVE_REQUIRED if c not in columns]
    if missing:
        raise ValueError(f"{path}: not a learning curve of agents.train (no column(s) {missing})")
    return rows


def plot_curve(rows: list[dict[str, float]], path: Path, title: str = "",
               references: dict[str, float] | None = None) -> None:
    """Learning-curve figure; ``references`` = {label: mean reward per step} drawn as horizontal lines."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ts = np.array([r["timesteps"] for r in rows], dtype=float)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2), constrained_layout=True)
    axes[0].plot(ts, [r["mean_reward_per_step"] for r in rows], "-", lw=1.2, label="PPO (training, stochastic)")
    for k, (label, val) in enumerate((references or {}).items()):
        axes[0].axhline(val, ls="--", lw=0.9, color=f"C{k + 1}", label=label)
    axes[0].set_ylabel("mean reward per agent-step")
    if references:
        axes[0].legend(fontsize=7)
    ep = [(r["timesteps"], r["mean_episode_reward"]) for r in rows
          if r["episodes"] > 0 and math.isfinite(r["mean_episode_reward"])]
    if ep:
        axes[1].plot(*zip(*ep), "o-", ms=3)
    axes[1].set_ylabel("mean episode reward per agent")
    axes[2].plot(ts, [r["tnz_fraction"] for r in rows], "-", lw=1.2)
    axes[2].set_ylabel("fraction of agent-steps in TNZ")
    axes[2].set_ylim(-0.02, 1.02)
    for ax in axes:
        ax.set_xlabel("timesteps (agent-steps)")
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers, paths as strings, tuples as lists, keys as strings."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                              cwd=Path(__file__).resolve().parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def git_state() -> dict[str, Any]:
    """HEAD commit and the tracked files modified in the work tree (the code a run actually used)."""
    try:
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, timeout=5, cwd=Path(__file__).resolve().parent).stdout.split("\n")
    except (OSError, subprocess.SubprocessError):
        dirty = []
    return {"commit": _git_commit(), "modified": [ln[3:] for ln in dirty if ln.strip()]}


def ppo_hyperparameters(args: argparse.Namespace, num_envs: int) -> dict[str, Any]:
    """PPO keywords: the mode's defaults, overridden by any CLI flag given."""
    hp = dict(PPO_DEFAULTS[args.mode])
    for key in ("n_steps", "n_epochs", "learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef"):
        val = getattr(args, key)
        if val is not None:
            hp[key] = val
    n_mini = hp.pop("n_minibatches")
    rollout = hp["n_steps"] * num_envs
    hp["batch_size"] = args.batch_size if args.batch_size is not None else max(1, rollout // n_mini)
    return hp


def _ppo(args: argparse.Namespace, venv: Any, hp: dict[str, Any], seed: int) -> Any:
    """The PPO learner of a run (SB3; one CPU, the policy network of :data:`NET_ARCH`)."""
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
               policy_kwargs=dict(net_arch=NET_ARCH, log_std_init=LOG_STD_INIT),
               tensorboard_log=str(args.tensorboard) if args.tensorboard else None, **hp)


def run_config(args: argparse.Namespace, scene_env: Any, num_envs: int, hp: dict[str, Any],
               env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The ``config.json`` of a run: its arguments, PPO settings, env keywords, scene, versions, machine, code."""
    import stable_baselines3
    import torch

    extra: dict[str, Any] = {}
    if args.mode == "deviants":
        extra = {"deviants": args.deviants, "residents": args.residents}
    elif args.mode == "groups":
        extra = {"groups": args.groups}
    return {
        "mode": args.mode, **extra,
        "seed": args.seed, "timesteps_requested": args.timesteps, "n_envs": args.n_envs, "workers": args.workers,
        "num_envs_total": num_envs, "obs_norm": args.obs_norm,
        "env_kwargs": env_kwargs, "decision_interval_s": scene_env.decision_interval,
        "max_cycles": scene_env.max_cycles, "walking_cost_j_per_m": scene_env.walking_cost,
        "ppo": {**hp, "policy": "MlpPolicy", "net_arch": NET_ARCH, "activation": "tanh",
                "log_std_init": LOG_STD_INIT},
        "scene": scene_env.scene.as_dict(),
        "versions": {"python": platform.python_version(), "torch": torch.__version__,
                     "stable_baselines3": stable_baselines3.__version__, "numpy": np.__version__},
        "machine": {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count()},
        "git": git_state(), "command": getattr(args, "command", " ".join(sys.argv)),
    }


def _check_start_and_out(prog: str, scene: Any, seed: int, out: Path, close) -> None:
    """One line and exit (``close`` called first) if the scene's birds do not fit in their placement region or
    ``out`` cannot be created: bad input, before any learner is built."""
    from huddle_env.colony.placement import initial_positions
    from huddle_env.tools.cli import fail

    try:
        initial_positions(scene, np.random.default_rng(seed))
    except ValueError as err:
        close()
        fail(prog, str(err))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        fail(prog, f"--out {str(out)!r} cannot be created: {err.strerror or err}")


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Run one training; returns the config dict that was written."""
    from huddle_env.tools.cli import fail

    from .normaliser import NormaliserStats

    if args.mode == "groups":
        return train_groups(args)
    prog = getattr(args, "prog", "python -m agents.train")
    out = args.out
    configure_determinism(args.seed)
    env_kwargs = env_kwargs_from_args(args)
    gamma = args.gamma if args.gamma is not None else PPO_DEFAULTS[args.mode]["gamma"]
    try:
        venv, scene_env = build_vec_env(args.mode, env_kwargs, args.n_envs, args.obs_norm, gamma, workers=args.workers,
                                        deviants=args.deviants, residents=args.residents)
    except ValueError as err:
        fail(prog, str(err))
    _check_start_and_out(prog, scene_env.scene, args.seed, out, venv.close)
    hp = ppo_hyperparameters(args, venv.num_envs)
    model = _ppo(args, venv, hp, args.seed)
    scene = scene_env.scene
    config = run_config(args, scene_env, venv.num_envs, hp, env_kwargs)
    title = (f"PPO {args.mode}: {scene.name} scene, N = {scene.penguins.n_penguins}, seed {args.seed}")

    def save(rows: list[dict[str, float]], final: bool) -> None:
        model.save(out / "model.zip")
        if args.obs_norm == "running":
            NormaliserStats.from_vecnormalize(venv).save(out / "vecnormalize")
        write_curve(rows, out, title=title)
        config["timesteps_done"] = int(model.num_timesteps)
        config["rollouts"] = len(rows)
        config["wall_time_s"] = time.perf_counter() - t0
        config["finished"] = final
        (out / "config.json").write_text(json.dumps(jsonable(config), indent=1))

    def save_best(row: dict[str, float]) -> None:
        model.save(out / "model_best.zip")
        if args.obs_norm == "running":
            NormaliserStats.from_vecnormalize(venv).save(out / "vecnormalize_best")
        config["best"] = {"timesteps": int(row["timesteps"]), "mean_episode_reward": row["mean_episode_reward"]}

    t0 = time.perf_counter()
    cb = _make_callback(venv.num_envs, scene_env.decision_interval, args.timesteps, not args.no_progress,
                        None if args.max_wall_minutes is None else 60.0 * args.max_wall_minutes,
                        args.checkpoint_every, save, save_best)
    model.learn(total_timesteps=args.timesteps, callback=cb, progress_bar=False)
    wall = time.perf_counter() - t0
    config["agent_steps_per_s"] = model.num_timesteps / wall if wall > 0 else float("nan")
    save(cb.rows, final=True)
    venv.close()
    print(f"train: {model.num_timesteps} agent-steps in {wall:.1f} s ({config['agent_steps_per_s']:.0f} agent-steps/s); "
          f"wrote {out}/model.zip, config.json, learning_curve.csv/.png"
          + (", vecnormalize.npz/.json" if args.obs_norm == "running" else ""))
    return config


#: groups mode: group g's learner is built with seed args.seed + GROUP_SEED_STRIDE × g (its initial weights; group 0:
#: the run's seed, which also seeds the colony's first episode); the learners then draw in turn from the global
#: generators (agents.groups)
GROUP_SEED_STRIDE = 1000


def train_groups(args: argparse.Namespace) -> dict[str, Any]:
    """Groups mode: ``args.groups`` PPO learners, one per contiguous group of birds of one colony, learning
    together in lock-step (:mod:`agents.groups`). Writes ``group_<g>/`` per learner (model.zip, model_best.zip,
    the normalisers, its learning curve) and, at the top, ``config.json`` and the colony's learning curve
    (every group's rows pooled). Each learner takes the same number of rollouts, ``ceil(timesteps / (n_steps ×
    N))``, so the colony's agent-steps are those of a shared run of ``timesteps``; each policy learns from
    its group's share of them."""
    from huddle_env.tools.cli import fail

    from .groups import Colony
    from .normaliser import NormaliserStats

    prog = getattr(args, "prog", "python -m agents.train")
    out = args.out
    configure_determinism(args.seed)
    env_kwargs = env_kwargs_from_args(args)
    gamma = args.gamma if args.gamma is not None else PPO_DEFAULTS["groups"]["gamma"]
    try:
        colony = Colony(args.groups, **env_kwargs)
    except ValueError as err:
        fail(prog, str(err))
    _check_start_and_out(prog, colony.env.scene, args.seed, out, colony.close)
    n = colony.n_birds
    hp0 = ppo_hyperparameters(args, n)
    rollouts = max(1, math.ceil(args.timesteps / (hp0["n_steps"] * n)))
    scene_env = colony.env
    config = run_config(args, scene_env, n, hp0, env_kwargs)
    config["group_slices"] = [[sl.start, sl.stop] for sl in colony.slices]
    config["rollouts_per_group"] = rollouts
    config["group_seeds"] = [args.seed + GROUP_SEED_STRIDE * g for g in range(colony.groups)]
    t0 = time.perf_counter()
    if args.max_wall_minutes is not None:
        colony.stop_at = t0 + 60.0 * args.max_wall_minutes
    models, venvs, callbacks, hps = [], [], [], []
    for g, view in enumerate(colony.views):
        venv = monitored(view, args.obs_norm, gamma)
        hp = ppo_hyperparameters(args, view.num_envs)
        venvs.append(venv)
        hps.append(hp)
        models.append(_ppo(args, venv, hp, config["group_seeds"][g]))
    config["ppo"].update(hps[0])  # group 0's (the minibatch is a quarter of each group's rollout)
    config["ppo_per_group"] = hps
    colony.rollout_steps = int(hps[0]["n_steps"])
    gdirs = [out / f"group_{g}" for g in range(colony.groups)]
    title = f"PPO groups ({colony.groups}): {scene_env.scene.name} scene, N = {n}, seed {args.seed}"

    def save_group(g: int, rows: list[dict[str, float]], best: bool = False) -> None:
        gdirs[g].mkdir(parents=True, exist_ok=True)
        models[g].save(gdirs[g] / ("model_best.zip" if best else "model.zip"))
        if args.obs_norm == "running":
            NormaliserStats.from_vecnormalize(venvs[g]).save(gdirs[g] / ("vecnormalize_best" if best else "vecnormalize"))
        if not best:
            write_curve(rows, gdirs[g], title=f"{title}, group {g}")

    def save_all(final: bool, groups_too: bool = True) -> None:
        for g in range(colony.groups if groups_too else 0):
            save_group(g, callbacks[g].rows)
        write_curve(pool_curves([cb.rows for cb in callbacks]), out, title=title)
        config["timesteps_done"] = int(sum(m.num_timesteps for m in models))
        config["rollouts"] = min(len(cb.rows) for cb in callbacks)
        config["wall_time_s"] = time.perf_counter() - t0
        config["finished"] = final
        (out / "config.json").write_text(json.dumps(jsonable(config), indent=1))

    for g, view in enumerate(colony.views):
        def save_fn(rows: list[dict[str, float]], final: bool, g: int = g) -> None:
            # a checkpoint: each group after its rollout (before that rollout's update), then the colony's files
            save_group(g, rows)
            if g == colony.groups - 1:
                save_all(final, groups_too=False)

        def save_best_fn(row: dict[str, float], g: int = g) -> None:
            save_group(g, [], best=True)

        callbacks.append(_make_callback(view.num_envs, scene_env.decision_interval, rollouts * hps[g]["n_steps"] * view.num_envs,
                                        False, None, args.checkpoint_every, save_fn, save_best_fn,
                                        should_stop=lambda: colony.stopped, is_best=lambda: colony.best_rollout))
    learners = [(lambda m=m, cb=cb, h=h, v=v: m.learn(total_timesteps=rollouts * h["n_steps"] * v.num_envs,
                                                       callback=cb, progress_bar=False))
                for m, cb, h, v in zip(models, callbacks, hps, colony.views)]
    try:
        colony.run(learners)
    finally:
        colony.close()
    wall = time.perf_counter() - t0
    steps = sum(m.num_timesteps for m in models)
    config["agent_steps_per_s"] = steps / wall if wall > 0 else float("nan")
    if colony.best_step is not None:  # model_best of every group: after the same rollout
        config["best"] = {"timesteps": int(colony.best_step * n), "mean_episode_reward": colony.best_return}
    config["stopped_by_wall_budget"] = colony.stopped
    save_all(final=True)
    print(f"train: {colony.groups} groups, {steps} agent-steps in {wall:.1f} s ({config['agent_steps_per_s']:.0f} "
          f"agent-steps/s); wrote {out}/group_*/model.zip, config.json, learning_curve.csv/.png")
    return config


def pool_curves(curves: list[list[dict[str, float]]]) -> list[dict[str, float]]:
    """The colony's learning curve from its groups' (one row per rollout, the rollouts of every group taken at
    the same steps): timesteps and episodes summed, the means weighted by each group's agent-steps."""
    rows = []
    for parts in zip(*curves):
        steps = np.array([r["timesteps"] for r in parts], dtype=float)
        w = steps / steps.sum()
        row = {"rollout": parts[0]["rollout"], "timesteps": int(steps.sum()),
               "wall_s": max(r["wall_s"] for r in parts), "episodes": int(sum(r["episodes"] for r in parts))}
        for c in ("mean_reward_per_step", "mean_episode_reward", "mean_heat_loss_w", "tnz_fraction", "mean_distance_m"):
            row[c] = float(np.dot(w, [r[c] for r in parts]))
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> dict[str, Any]:
    import shlex

    args = parse_args(argv)
    if argv is not None:  # called from Python (the experiment): the command line that reruns it from the repository
        args.command = "python -m agents.train " + shlex.join(argv)
    if args.out is None:
        n = args.penguins if args.penguins is not None else "default"
        args.out = Path("runs") / f"ppo_{args.mode}_{args.scene}_{n}_s{args.seed}"
    return train(args)


def cli() -> int:
    """Console-script entry point (``huddle-train``): run :func:`main` on ``sys.argv``, exit status 0 (1, with one
    line, when the simulation became numerically unstable)."""
    from huddle_env.tools.cli import prog_name, run_job

    return run_job(prog_name("python -m agents.train"), main)


if __name__ == "__main__":
    raise SystemExit(cli())
