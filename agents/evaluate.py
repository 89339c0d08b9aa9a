"""Compare a learned policy with the rule, random and standing-still policies on the same scene and seeds.

    python -m agents.evaluate --model runs/ppo_shared_s0/model.zip --scene training --penguins 30 --seeds 0 1 2 --out runs/eval
    python -m agents.evaluate --policies rule random still --scene training --penguins 30 --seeds 0 1 2 --out runs/eval_base
    python -m agents.evaluate ... --workers 2        # episodes in parallel processes

Every policy acts for every penguin (a ``focal``-mode model acts for
penguin 0 only; the others follow the rule). Actions of the learned policy
are deterministic (the Gaussian's mean), after the saved observation
normaliser (``vecnormalize.npz`` + ``vecnormalize.json`` beside ``model.zip``, read as data;
a pickled ``vecnormalize.pkl`` is refused: :mod:`agents.normaliser`).

A model (SB3's ``model.zip``) holds pickled objects that SB3 unpickles when it loads them,
which can run code: load only models you trust.

Per episode (policy × seed) it records: per-agent mean heat loss (W, energy
lost over the episode / time), fraction of agent-steps inside the TNZ, mean
reward per agent-step, at the end the huddle count, largest-huddle density
(members / hull area), hull area and fraction of birds in it, the time to
form (first recorded time the largest huddle holds ≥ 90 % of the birds), the
Gini coefficient of per-penguin mean heat loss (0 = all equally warm), and
penguin 0's mean heat loss and reward (the focal bird), and what the policy
does: the mean drive magnitude and the mean drive component along the heading
to the huddle (observation 6–7; both in units of ``max_drive``, 1 = full drive
straight at the huddle).

Writes to ``--out``: ``episodes.csv`` (one row per policy × seed),
``summary.csv`` and ``summary.md`` (mean ± std over seeds), ``timeseries.csv``
and ``timeseries.png`` (fraction in largest huddle and TNZ fraction over
time), ``final_snapshots.png`` (the end state of each policy, first seed, side
by side) and, when the model's run folder holds ``learning_curve.csv``,
``learning_curve.png`` with the baselines' reward per step drawn across it.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

POLICIES = ("learned", "rule", "random", "still")

#: columns of episodes.csv, in order (summary.csv has <col>_mean and <col>_std for the numeric ones)
EPISODE_COLUMNS = ["policy", "seed", "mean_heat_loss_w", "tnz_fraction", "mean_reward", "final_tnz_fraction",
                   "n_huddles", "largest_density_per_m2", "largest_area_m2", "fraction_in_largest",
                   "time_to_form_s", "heat_loss_gini", "focal_heat_loss_w", "focal_reward", "mean_distance_m",
                   "mean_drive", "drive_toward_huddle",
                   "simulated_s", "wall_s"]
METRIC_COLUMNS = EPISODE_COLUMNS[2:]


def gini(values: np.ndarray) -> float:
    """Gini coefficient of non-negative values (0 = equal, → 1 = one holds everything)."""
    x = np.sort(np.asarray(values, dtype=float).ravel())
    n = x.size
    if n == 0 or x.sum() <= 0:
        return 0.0
    k = np.arange(1, n + 1)
    return float((2.0 * np.sum(k * x) / (n * x.sum())) - (n + 1.0) / n)


class LearnedPolicy:
    """A saved SB3 PPO model (+ its VecNormalize statistics) as ``policy(obs (n, 10)) -> actions (n, 2)``.

    The statistics are read as data (:class:`agents.normaliser.NormaliserStats`; a ``.pkl`` is refused
    with :class:`agents.normaliser.NormaliserError`). The model is an SB3 ``.zip``, which SB3 unpickles:
    load only models you trust.
    """

    def __init__(self, model_path: str | Path) -> None:
        import torch
        from stable_baselines3 import PPO

        from .normaliser import NormaliserError, NormaliserStats

        torch.set_num_threads(1)
        model_path = Path(model_path)
        if model_path.is_dir():
            model_path = model_path / "model.zip"
        if not model_path.exists():
            raise FileNotFoundError(f"--model: no such file {model_path}")
        self.path = model_path
        # model.zip ↔ vecnormalize.npz/.json, model_best.zip ↔ vecnormalize_best.npz/.json (else the folder's)
        self.normaliser = None
        for stem in (model_path.with_name(model_path.stem.replace("model", "vecnormalize", 1)),
                     model_path.parent / "vecnormalize"):
            if any(stem.with_name(stem.name + ext).exists() for ext in (".npz", ".json", ".pkl")):
                self.normaliser = NormaliserStats.load(stem)  # NormaliserError for a .pkl or damaged statistics
                break
        self.model = PPO.load(model_path, device="cpu")
        n_obs = self.model.observation_space.shape
        if self.normaliser is not None and self.normaliser.obs_mean.shape != n_obs:
            raise NormaliserError(f"{model_path}: the normaliser has {self.normaliser.obs_mean.shape} observation "
                                  f"statistics; the model observes {n_obs}")
        self.config = read_config(model_path.parent / "config.json")
        self.mode = self.config.get("mode", "shared")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if self.normaliser is not None:
            obs = self.normaliser.normalize_obs(obs)
        act, _ = self.model.predict(obs, deterministic=True)
        return np.clip(act, -1.0, 1.0).astype(np.float32)


#: the largest config.json or learning_curve.csv read, bytes (a run's are a few kB)
MAX_CONFIG_BYTES = 1 << 20
MAX_CURVE_BYTES = 64 << 20


def read_config(path: Path) -> dict[str, Any]:
    """A run's ``config.json`` (JSON, data only; ``{}`` when absent), with the fields evaluation reads checked:
    ``mode`` 'shared', 'focal' or 'deviants', ``env_kwargs`` an object (its values are validated by the env)."""
    from huddle_env.validation import no_duplicate_keys, read_limited

    if not path.exists():
        return {}
    try:
        config = json.loads(read_limited(path, MAX_CONFIG_BYTES).decode("utf-8"), object_pairs_hook=no_duplicate_keys)
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise ValueError(f"{path}: not JSON ({type(err).__name__}: {err})") from None
    if not isinstance(config, dict):
        raise ValueError(f"{path}: must hold a JSON object; got {type(config).__name__}")
    if config.get("mode", "shared") not in ("shared", "focal", "deviants"):
        raise ValueError(f"{path}: mode must be 'shared', 'focal' or 'deviants'; got {config['mode']!r}")
    if not isinstance(config.get("env_kwargs", {}), dict):
        raise ValueError(f"{path}: env_kwargs must be a JSON object; got {config['env_kwargs']!r}")
    return config


def load_learned(model_path: str | Path):
    """A saved policy: an RLlib run folder of ``agents.train_rllib`` or an SB3 model of ``agents.train``."""
    from .train_rllib import RLlibPolicy, is_rllib_run

    return RLlibPolicy(model_path) if is_rllib_run(model_path) else LearnedPolicy(model_path)


def _policy_fn(name: str, env, seed: int, model_path: str | None):
    """``(obs (N, 10) -> actions (N, 2), follow_rule)`` for a policy name. ``follow_rule`` (N,) marks the
    birds that follow the scene's built-in rule (relocation included, re-evaluated every coupling step
    by the simulation, as in a rollout); their action rows are the rule's b(T_wc) ê at the decision
    (what ``mean_drive`` and ``drive_toward_huddle`` count), not what moves them."""
    from huddle_env.envs.observations import article_rule_action

    behaviour = env.scene.behaviour
    n = len(env.possible_agents)
    if name == "rule":
        return (lambda obs: article_rule_action(obs, behaviour)), np.ones(n, dtype=bool)
    if name == "still":
        return (lambda obs: np.zeros((obs.shape[0], 2), dtype=np.float32)), None
    if name == "random":
        rng = np.random.default_rng(10_000 + seed)  # its own stream, same per seed for every run
        return (lambda obs: rng.uniform(-1.0, 1.0, (obs.shape[0], 2)).astype(np.float32)), None
    if name == "learned":
        if model_path is None:
            raise ValueError("policy 'learned' needs --model")
        learned = load_learned(model_path)
        if learned.mode == "focal":
            def focal(obs):
                act = article_rule_action(obs, behaviour)
                act[0] = learned(obs[:1])[0]
                return act
            follow = np.ones(n, dtype=bool)
            follow[0] = False
            return focal, follow
        return learned, None
    raise ValueError(f"unknown policy {name!r}; choose from {POLICIES}")


def run_episode(policy: str, seed: int, env_kwargs: dict[str, Any], model_path: str | None = None,
                record_every: float = 60.0) -> dict[str, Any]:
    """One episode of one policy; returns its row, time series and final snapshot, or ``{"failure": ...}``
    (:func:`failure_record`) when the simulation raised :class:`~huddle_env.errors.NumericalInstabilityError`."""
    from huddle_env.analysis import formation_time
    from huddle_env.colony.bodies import clip_drive
    from huddle_env.envs import episode
    from huddle_env.envs.observations import OBS_HEAD_X, OBS_HEAD_Y
    from huddle_env.envs.parallel import HuddleParallelEnv

    env = HuddleParallelEnv(**env_kwargs)
    act_fn, follow = _policy_fn(policy, env, seed, model_path)
    n = len(env.possible_agents)
    drive = {"norm": 0.0, "toward": 0.0}  # Σ |drive| and Σ drive · (heading to the huddle) over agent-steps

    def on_step(s: episode.StepResult) -> None:
        eff = clip_drive(s.actions)  # the drive the env applies
        drive["norm"] += float(np.hypot(eff[:, 0], eff[:, 1]).sum())
        drive["toward"] += float(np.sum(eff * s.obs[:, OBS_HEAD_X:OBS_HEAD_Y + 1]))

    try:
        ep = episode.run_episode(env, act_fn, seed, follow_rule=follow, record_every=record_every, on_step=on_step)
    except episode.EpisodeError as err:  # the episode is recorded as failed, with its reproducer
        env.close()
        return {"failure": failure_record(policy, seed, model_path, err.episode.decisions, err.cause, env_kwargs)}
    sim = env.sim
    steps, series = ep.decisions, ep.records
    m = sim.metrics()
    per_bird_w = ep.energy / sim.time
    formed = formation_time(ep.record_times, [r["fraction_in_largest"] for r in series])
    row = {"policy": policy, "seed": seed, "mean_heat_loss_w": float(per_bird_w.mean()),
           "tnz_fraction": int(ep.tnz_decisions.sum()) / (steps * n), "mean_reward": float(ep.reward.mean() / steps),
           "final_tnz_fraction": float(m["tnz_fraction"]), "n_huddles": float(m["n_huddles"]),
           "largest_density_per_m2": float(m["largest_density_per_m2"]), "largest_area_m2": float(m["largest_area_m2"]),
           "fraction_in_largest": float(m["fraction_in_largest"]), "time_to_form_s": float(formed),
           "heat_loss_gini": gini(per_bird_w), "focal_heat_loss_w": float(per_bird_w[0]),
           "focal_reward": float(ep.reward[0] / steps), "mean_distance_m": float(ep.distance.mean()),
           "mean_drive": drive["norm"] / (steps * n), "drive_toward_huddle": drive["toward"] / (steps * n),
           "simulated_s": float(sim.time), "wall_s": ep.wall_s}
    snapshot = {"time_s": sim.time, "positions": sim.positions.copy(), "t_wc": sim.t_wc.copy(),
                "wind_speed": sim.wind_speed_field()}
    env.close()
    return {"row": row, "series": series, "snapshot": snapshot, "spacing": env.scene.domain.grid_spacing,
            "body_radius": env.scene.penguins.body_radius}


def failure_record(policy: str, seed: int, model: str | None, decision: int, err: Exception,
                   env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """A failed episode's reproducer: policy, seed, model, the decision (0-based) and simulation time it
    failed in, the one-line error and the environment's keywords."""
    return {"policy": policy, "seed": int(seed), "model": "" if model is None else str(model),
            "decision": int(decision), "time_s": float(getattr(err, "time", float("nan"))),
            "error": f"{type(err).__name__}: {err}", "env_kwargs": dict(env_kwargs)}


def failure_line(prog: str, fail: dict[str, Any]) -> str:
    """One line naming a failed episode and how to reproduce it."""
    model = f", model {fail['model']}" if fail["model"] else ""
    return (f"{prog}: {fail['policy']} seed {fail['seed']}{model} failed in decision {fail['decision']}: "
            f"{fail['error']}")


def summarise(rows: list[dict[str, Any]], policies: list[str]) -> list[dict[str, Any]]:
    """Mean and (population) std over seeds per policy; time to form: mean over seeds that formed, + count."""
    out = []
    for p in policies:
        rs = [r for r in rows if r["policy"] == p]
        if not rs:
            continue
        s: dict[str, Any] = {"policy": p, "seeds": len(rs)}
        for c in METRIC_COLUMNS:
            vals = np.array([r[c] for r in rs], dtype=float)
            ok = vals[np.isfinite(vals)]
            s[c + "_mean"] = float(ok.mean()) if ok.size else float("nan")
            s[c + "_std"] = float(ok.std()) if ok.size else float("nan")
        s["formed_seeds"] = int(np.isfinite([r["time_to_form_s"] for r in rs]).sum())
        out.append(s)
    return out


MD_COLUMNS = [("mean_heat_loss_w", "heat loss per bird (W)", "{:.2f}"), ("tnz_fraction", "time in TNZ", "{:.2f}"),
              ("mean_reward", "reward / step", "{:.3f}"), ("n_huddles", "huddles (end)", "{:.1f}"),
              ("largest_density_per_m2", "density (birds/m², end)", "{:.2f}"),
              ("largest_area_m2", "hull area (m², end)", "{:.1f}"),
              ("fraction_in_largest", "in largest (end)", "{:.2f}"), ("time_to_form_s", "time to form (min)", None),
              ("heat_loss_gini", "Gini of heat loss", "{:.3f}"), ("focal_heat_loss_w", "penguin 0 heat loss (W)", "{:.2f}"),
              ("drive_toward_huddle", "drive toward huddle", "{:.2f}")]


def markdown_table(summary: list[dict[str, Any]]) -> str:
    head = "| policy | " + " | ".join(label for _, label, _ in MD_COLUMNS) + " |"
    lines = [head, "|---" * (len(MD_COLUMNS) + 1) + "|"]
    for s in summary:
        cells = []
        for key, _, fmt in MD_COLUMNS:
            m, sd = s[key + "_mean"], s[key + "_std"]
            if key == "time_to_form_s":
                cells.append("never" if s["formed_seeds"] == 0 else
                             f"{m / 60:.1f} ± {sd / 60:.1f} ({s['formed_seeds']}/{s['seeds']})")
            else:
                cells.append("n/a" if not math.isfinite(m) else f"{fmt.format(m)} ± {fmt.format(sd)}")
        lines.append(f"| {s['policy']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(path: Path, rows: list[dict[str, Any]], cols: list[str]) -> None:
    """One row per dict in ``cols`` order; floats written exactly (``repr``), a missing key as ''."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([repr(r[c]) if isinstance(r.get(c), float) else r.get(c, "") for c in cols])


def plot_timeseries(results: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2), constrained_layout=True)
    policies = list(dict.fromkeys(r["row"]["policy"] for r in results))
    for k, p in enumerate(policies):
        for j, res in enumerate(r for r in results if r["row"]["policy"] == p):
            t = np.array([s["time_s"] for s in res["series"]]) / 60.0
            for ax, key in zip(axes, ("fraction_in_largest", "tnz_fraction", "mean_heat_loss_w")):
                ax.plot(t, [s[key] for s in res["series"]], color=f"C{k}", lw=1.0, alpha=0.8,
                        label=p if j == 0 else None)
    for ax, lab in zip(axes, ("fraction in largest huddle", "fraction of birds in TNZ", "mean heat loss (W)")):
        ax.set_xlabel("simulated time (min)")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_final_snapshots(results: list[dict[str, Any]], path: Path, title: str = "") -> None:
    """End state of each policy (first seed) side by side: penguins coloured by T_wc over wind speed."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from huddle_env.analysis.rendering import T_WC_RANGE, WIND_RANGE

    firsts = {}
    for r in results:
        firsts.setdefault(r["row"]["policy"], r)
    n = len(firsts)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 2.6), squeeze=False, constrained_layout=True)
    im = sc = None
    for ax, (p, res) in zip(axes[0], firsts.items()):
        snap, dx = res["snapshot"], res["spacing"]
        ws = snap["wind_speed"]
        nx, ny = ws.shape
        im = ax.imshow(ws.T, origin="lower", extent=(0, nx * dx, 0, ny * dx), cmap="Greys_r",
                       vmin=WIND_RANGE[0], vmax=WIND_RANGE[1])
        sc = ax.scatter(snap["positions"][:, 0], snap["positions"][:, 1], c=snap["t_wc"], cmap="coolwarm",
                        vmin=T_WC_RANGE[0], vmax=T_WC_RANGE[1], s=6, linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(f"{p} (seed {res['row']['seed']}, t = {snap['time_s'] / 60:.0f} min)", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.colorbar(im, ax=axes[0, -1], label="wind speed (m/s)", shrink=0.8)
    fig.colorbar(sc, ax=axes[0, -1], label="T_wc (°C)", shrink=0.8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    from huddle_env.tools.cli import SET_FORMAT, Parser, apply_threads, non_negative_int, prog_name

    ap = Parser(prog=prog_name("python -m agents.evaluate"), description=__doc__.split("\n\n")[0],
                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--model", type=Path, default=None,
                    help="model.zip (or its run folder) of agents.train; SB3 models are pickles inside a zip, "
                         "so load only models you trust")
    ap.add_argument("--policies", nargs="+", default=None, choices=list(POLICIES),
                    help="policies to run (default: learned if --model, rule, random, still); rule: the rule with relocation, the simulation's built-in rule (the article's b(T_wc) with cold edge birds walking round the huddle)")
    ap.add_argument("--scene", default="training", choices=["paper", "training", "open_ice"], help="scene preset")
    ap.add_argument("--penguins", type=int, default=None, help="number of penguins (default: the preset's)")
    ap.add_argument("--seeds", type=non_negative_int, nargs="+", default=[0, 1, 2],
                    help="env reset seeds (integers >= 0)")
    ap.add_argument("--out", type=Path, default=Path("runs/eval"), help="output folder")
    ap.add_argument("--decision-interval", type=float, default=None,
                    help="s per action (default: the model's config, else 5)")
    ap.add_argument("--max-cycles", type=int, default=None, help="decisions per episode (default: scene duration)")
    ap.add_argument("--walking-cost", type=float, default=None, help="J per metre (default: the model's config)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help=f"override scene fields: {SET_FORMAT}")
    ap.add_argument("--record-every", type=float, default=60.0, help="s between recorded huddle metrics")
    ap.add_argument("--workers", type=int, default=1, help="episodes run in parallel processes")
    args = ap.parse_args(argv)
    apply_threads(args, ap.prog)  # $HUDDLE_ENV_THREADS checked here: one line, not a traceback later
    if args.policies is None:
        args.policies = (["learned"] if args.model is not None else []) + ["rule", "random", "still"]
    if "learned" in args.policies and args.model is None:
        ap.error("policy 'learned' needs --model")
    if args.workers < 1:
        ap.error(f"--workers must be >= 1; got {args.workers}")
    if not (math.isfinite(args.record_every) and args.record_every > 0):
        ap.error(f"--record-every must be a positive number of seconds; got {args.record_every}")
    if args.model is not None:
        found = args.model / "model.zip" if args.model.is_dir() else args.model
        if not found.is_file():
            ap.error(f"--model: no such file {str(found)!r} (a model.zip of agents.train, or its run folder)")
    args.prog = ap.prog
    return args


def env_kwargs_for(args: argparse.Namespace, config: dict[str, Any]) -> dict[str, Any]:
    from .train import parse_overrides

    trained = config.get("env_kwargs", {})
    kw: dict[str, Any] = dict(scene=args.scene)
    if args.penguins is not None:
        kw["n_penguins"] = args.penguins
    di = args.decision_interval if args.decision_interval is not None else trained.get("decision_interval", 5.0)
    kw["decision_interval"] = di
    if args.max_cycles is not None:
        kw["max_cycles"] = args.max_cycles
    wc = args.walking_cost if args.walking_cost is not None else trained.get("walking_cost")
    if wc is not None:
        kw["walking_cost"] = wc
    kw.update(parse_overrides(args.set, getattr(args, "prog", "python -m agents.evaluate")))
    return kw


def _run_job(job: tuple) -> dict[str, Any]:
    return run_episode(*job)


def evaluate(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Run every policy × seed; write the tables and figures; return the summary rows."""
    from .train import git_state

    git = git_state()  # the code this evaluation loads (read before any episode)
    config: dict[str, Any] = {}
    if args.model is not None:
        try:
            config = read_config((args.model if args.model.is_dir() else args.model.parent) / "config.json")
        except ValueError as err:
            from huddle_env.tools.cli import fail

            fail(getattr(args, "prog", "python -m agents.evaluate"), str(err))
    env_kwargs = env_kwargs_for(args, config)
    from huddle_env.colony.placement import initial_positions
    from huddle_env.envs.parallel import HuddleParallelEnv
    from huddle_env.tools.cli import fail

    prog = getattr(args, "prog", "python -m agents.evaluate")
    try:
        probe = HuddleParallelEnv(**env_kwargs)
        initial_positions(probe.scene, np.random.default_rng(args.seeds[0]))  # birds that do not fit: bad input
    except ValueError as err:
        fail(prog, str(err))
    out = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        fail(prog, f"--out {str(out)!r} cannot be created: {err.strerror or err}")
    scene = probe.scene
    model_path = str(args.model) if args.model is not None else None
    if model_path is not None and "learned" in args.policies:
        try:  # fail here, in one line, rather than in every episode (NormaliserError is a ValueError)
            load_learned(model_path)
        except (ValueError, FileNotFoundError) as err:
            fail(prog, str(err))
        except Exception as err:  # a damaged or foreign model file: SB3, zipfile and torch raise many kinds
            detail = " ".join(str(err).split())
            fail(prog, f"--model {model_path}: cannot be loaded as a model of agents.train ({type(err).__name__}: {detail})")
    curve_rows = None
    if args.model is not None:  # the learning curve read now: a damaged one fails before any episode runs
        curve = (args.model if args.model.is_dir() else args.model.parent) / "learning_curve.csv"
        if curve.exists():
            from .train import read_curve

            try:
                curve_rows = read_curve(curve)
            except ValueError as err:
                fail(prog, str(err))
    jobs = [(p, s, env_kwargs, model_path, args.record_every) for p in args.policies for s in args.seeds]
    t0 = time.perf_counter()
    if args.workers > 1:
        import multiprocessing as mp

        from huddle_env import threads

        with ProcessPoolExecutor(max_workers=args.workers, mp_context=mp.get_context("spawn"),
                                 initializer=threads.set_threads, initargs=(threads.share(args.workers),)) as ex:
            results = list(ex.map(_run_job, jobs))
    else:
        results = []
        for job in jobs:
            res = run_episode(*job)
            if "failure" in res:
                print(failure_line("evaluate", res["failure"]), flush=True)
            else:
                print(f"evaluate: {job[0]} seed {job[1]}: heat loss {res['row']['mean_heat_loss_w']:.2f} W, "
                      f"TNZ {res['row']['tnz_fraction']:.2f}, wall {res['row']['wall_s']:.0f} s", flush=True)
            results.append(res)
    failures = [r["failure"] for r in results if "failure" in r]
    results = [r for r in results if "failure" not in r]
    args.failures = failures
    if failures:  # the reproducers beside the other episodes' results
        from huddle_env.tools.cli import write_json

        write_json(out / "failed_episodes.json", failures)
        if args.workers > 1:
            for f in failures:
                print(failure_line("evaluate", f), flush=True)
    if not results:
        fail(prog, f"every episode failed ({len(failures)}; reproducers in {out}/failed_episodes.json); "
                   f"the first: {failure_line('evaluate', failures[0])}")
    rows = [r["row"] for r in results]
    write_csv(out / "episodes.csv", rows, EPISODE_COLUMNS)
    summary = summarise(rows, list(args.policies))
    scols = ["policy", "seeds", "formed_seeds"] + [c + s for c in METRIC_COLUMNS for s in ("_mean", "_std")]
    write_csv(out / "summary.csv", summary, scols)
    ts_rows = [{"policy": r["row"]["policy"], "seed": r["row"]["seed"], **s} for r in results for s in r["series"]]
    write_csv(out / "timeseries.csv", ts_rows,
               ["policy", "seed", "time_s", "fraction_in_largest", "tnz_fraction", "n_huddles", "mean_heat_loss_w"])
    table = markdown_table(summary)
    header = (f"Evaluation: {scene.name} scene, N = {scene.penguins.n_penguins}, "
              f"{probe.max_cycles} decisions of {probe.decision_interval:g} s, seeds {list(args.seeds)}"
              + (f", model {args.model}" if args.model is not None else "")
              + f". Mean ± std over seeds; deterministic learned actions. Wall {time.perf_counter() - t0:.0f} s"
              + f" ({args.workers} worker(s)); code {git['commit'][:10] if git['commit'] else '?'}"
              + (f" + modified {', '.join(git['modified'])}" if git["modified"] else "") + ".")
    (out / "summary.md").write_text(header + "\n\n" + table + "\n")
    plot_timeseries(results, out / "timeseries.png")
    plot_final_snapshots(results, out / "final_snapshots.png",
                         title=f"end of episode: {scene.name} scene, N = {scene.penguins.n_penguins}")
    if curve_rows is not None:
        from .train import plot_curve

        refs = {f"{s['policy']} (eval)": s["mean_reward_mean"] for s in summary}
        plot_curve(curve_rows, out / "learning_curve.png", title=f"PPO learning curve ({args.model})",
                   references=refs)
    print(header + "\n\n" + table)
    print(f"\nwrote {out}/episodes.csv, summary.csv, summary.md, timeseries.csv/.png, final_snapshots.png")
    return summary


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    return evaluate(parse_args(argv))


def cli() -> int:
    """Console-script entry point (``huddle-evaluate``): run :func:`main` on ``sys.argv``; exit status 0, or 1
    when an episode failed (one line each, reproducers in ``failed_episodes.json``; the others' results
    are written). An error that ends the job is one line on stderr, exit status 2."""
    from huddle_env.errors import NumericalInstabilityError
    from huddle_env.tools.cli import fail, interrupted

    args = parse_args(None)
    prog = getattr(args, "prog", "huddle-evaluate")
    try:
        evaluate(args)
    except NumericalInstabilityError as err:
        fail(prog, str(err))
    except KeyboardInterrupt:
        interrupted(prog)
    return 1 if getattr(args, "failures", None) else 0


if __name__ == "__main__":
    raise SystemExit(cli())
