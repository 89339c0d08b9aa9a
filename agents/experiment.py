"""Does selfishness make huddles? The experiment, resumable, from one command.

    python -m agents.experiment --config agents/experiment_config.json            # the full protocol
    python -m agents.experiment --config agents/experiment_config.json --out /tmp/x --results-dir /tmp/x/results
    python -m agents.experiment scenes --config agents/experiment_config.json     # rule pilot of the candidate scenes
    python -m agents.experiment cost --config agents/experiment_config.json       # measured cost of one training run

Conditions (``conditions`` in the config):

* ``learned``: one PPO policy shared by every bird (each rewarded for its own heat loss);
* ``learned_capped``: the same, trained and tested with the walking-speed cap ``max_speed`` set to the
  rule's measured walking speed (speed-matched: learned birds no faster than the rule's);
* ``rule``: the article's rule b(T_wc) ê with the scene's calibrated drive;
* ``rule_fast``: the rule with its ``drive_slope`` raised until its birds walk at the learned birds'
  measured walking speed (speed-matched: the rule as fast as the learned birds);
* ``random``, ``still``: uniform random drives, no drive;
* ``learned_in_rule`` (invasion): one learned bird (bird 0, ``HuddleFocal-v0``, its own training runs)
  among rule birds;
* ``rule_in_learned`` (invasion): one rule bird (bird 0) among birds of a shared learned policy.

Seeds: training runs use ``agents.train --seed s`` (its envs reset with s … s + n_envs·N − 1);
checkpoints (every ``model*.zip`` a run leaves) are chosen on the validation start seeds; every
condition is tested on the test start seeds. The three sets are checked disjoint before anything runs.

Resumable: every training run is a folder ``<out>/train/<condition>_s<seed>`` with ``done.json`` once
finished (an unfinished one is trained again from scratch), every episode one
``<out>/episodes/<split>/<name>.json`` (+ ``.npz``); the measurements (walking speeds, the fast rule's
slope) and checkpoint choices are files too. A rerun does only what is missing, then rewrites the
results from the stored episodes: ``<results-dir>/selfish_experiment.csv`` (one row per condition ×
training seed × test seed), ``selfish_experiment.md`` (means with 95 % percentile-bootstrap intervals
over training seeds, paired differences, invasion tests), figures ``selfish_experiment_*.png`` and the
chosen models with their configs under ``selfish_experiment_models/``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from huddle_env.errors import NumericalInstabilityError

from .evaluate import write_csv
from .train import _jsonable
from .stats import BOOT_SEED, N_BOOT, bootstrap_ci, paired_differences, unit_means

CONDITIONS = ("learned", "learned_capped", "rule", "rule_fast", "random", "still", "learned_in_rule",
              "rule_in_learned")
#: condition → (training mode or None, resident policy, deviant policy of bird 0 or None)
CONDITION_SPEC: dict[str, tuple[str | None, str, str | None]] = {
    "learned": ("shared", "learned", None),
    "learned_capped": ("shared", "learned", None),
    "rule": (None, "rule", None),
    "rule_fast": (None, "rule", None),
    "random": (None, "random", None),
    "still": (None, "still", None),
    "learned_in_rule": ("focal", "rule", "learned"),
    "rule_in_learned": ("shared", "learned", "rule"),
}
#: the training runs a trained condition uses (rule_in_learned evaluates the ``learned`` runs)
TRAIN_RUN_OF = {"learned": "learned", "learned_capped": "learned_capped", "learned_in_rule": "focal",
                "rule_in_learned": "learned"}

#: dynamics measures (huddle_env.metrics: turnover, residence_times) over the recorded positions
DYNAMICS_COLUMNS = ["turnover_per_bird_hour", "interior_residence_median_s"]

METRICS = ["heat_loss_w", "deviant_heat_loss_w", "resident_heat_loss_w", "deviant_minus_resident_w",
           "reward_per_step", "deviant_reward_per_step", "tnz_fraction", "tnz_last_window", "deviant_tnz_fraction",
           "n_huddles_end", "density_end", "fraction_in_largest_end", "n_huddles_last_window",
           "density_last_window", "fraction_in_largest_last_window", "time_to_form_s", "distance_m",
           "walking_speed_median", "walking_speed_p90", "moving_fraction", "heat_loss_gini", "boundary_share",
           *DYNAMICS_COLUMNS, "simulated_s", "wall_s"]
CSV_COLUMNS = ["condition", "train_seed", "eval_seed", "checkpoint", *METRICS]
#: config keys a resumed run may change: where things go, how many processes, and which conditions (each
#: training run and episode is keyed by its condition and seeds, so adding one reuses the others)
RESUME_FREE = ("out", "results_dir", "jobs", "comment", "scene_candidates", "scene_pilot_seeds", "cost_timesteps",
               "conditions")
#: fraction of the birds in the largest huddle that counts as formed
FORMED_FRACTION = 0.9

DEFAULTS: dict[str, Any] = {
    "out": "runs/selfish_experiment",
    "results_dir": "benchmarks/results",
    "scene": {"preset": "training", "n_penguins": 30, "decision_interval": 5.0, "max_cycles": None, "overrides": {}},
    "train": {"shared": {"timesteps": 1_000_000, "n_envs": 1, "workers": 1, "ppo": {}},
              "focal": {"timesteps": 100_000, "n_envs": 1, "ppo": {}},
              "obs_norm": "running", "checkpoint_every": 10},
    "conditions": list(CONDITIONS),
    "train_seeds": [0, 1, 2, 3, 4],
    "focal_seeds": None,  # default: the training seeds
    "validation_seeds": [1000, 1001, 1002],
    "test_seeds": list(range(2000, 2010)),
    "jobs": 1,
    "record_every": 60.0,
    "boundary_margin_m": 2.0,
    "last_window_s": 1800.0,
    "moving_speed_m_s": 0.001,
    "speed_statistic": "walking_speed_p90",
    "speed_match_slopes": 6,
    "copy_models_max_bytes": 5_000_000,
    "scene_candidates": {},
    "scene_pilot_seeds": [3000, 3001],
    "cost_timesteps": {"shared": 3840, "focal": 256},
}


# ------------------------------------------------------------------ config
def load_config(path: str | Path | None = None, **overrides: Any) -> dict[str, Any]:
    """DEFAULTS, updated by the JSON file at ``path`` and then by ``overrides`` (top-level keys)."""
    cfg = json.loads(json.dumps(DEFAULTS))
    if path is not None:
        given = json.loads(Path(path).read_text())
        unknown = sorted(set(given) - set(DEFAULTS) - {"comment"})
        if unknown:
            raise ValueError(f"config {path}: unknown key(s) {unknown}; allowed: {sorted(DEFAULTS)}")
        for k, v in given.items():
            if isinstance(v, dict) and isinstance(cfg.get(k), dict) and k != "scene_candidates":
                cfg[k] = {**cfg[k], **v}
            else:
                cfg[k] = v
    cfg.update({k: v for k, v in overrides.items() if v is not None})
    bad = [c for c in cfg["conditions"] if c not in CONDITIONS]
    if bad:
        raise ValueError(f"conditions: {bad} not known; choose from {list(CONDITIONS)}")
    if cfg["focal_seeds"] is None:
        cfg["focal_seeds"] = list(cfg["train_seeds"])
    if cfg["speed_statistic"] not in ("walking_speed_median", "walking_speed_p90"):
        raise ValueError(f"speed_statistic must be walking_speed_median or walking_speed_p90; got {cfg['speed_statistic']!r}")
    if not isinstance(cfg["speed_match_slopes"], int) or cfg["speed_match_slopes"] < 2:
        raise ValueError(f"speed_match_slopes must be an integer >= 2; got {cfg['speed_match_slopes']!r}")
    if not isinstance(cfg["jobs"], int) or cfg["jobs"] < 1:
        raise ValueError(f"jobs must be an integer >= 1; got {cfg['jobs']!r}")
    return cfg


def env_kwargs(scene_cfg: dict[str, Any], **extra: Any) -> dict[str, Any]:
    """HuddleParallelEnv keywords of a scene entry of the config (``extra`` scene fields win)."""
    kw: dict[str, Any] = {"scene": scene_cfg.get("preset", "training"),
                          "decision_interval": float(scene_cfg.get("decision_interval", 5.0))}
    if scene_cfg.get("n_penguins") is not None:
        kw["n_penguins"] = int(scene_cfg["n_penguins"])
    if scene_cfg.get("max_cycles") is not None:
        kw["max_cycles"] = int(scene_cfg["max_cycles"])
    for k, v in {**scene_cfg.get("overrides", {}), **extra}.items():
        kw[k] = tuple(v) if isinstance(v, list) else v
    return kw


def _n_penguins(scene_cfg: dict[str, Any]) -> int:
    from huddle_env.penguin_env import HuddleParallelEnv

    return len(HuddleParallelEnv(**env_kwargs(scene_cfg)).possible_agents)


def training_reset_seeds(mode: str, seed: int, n_envs: int, n_penguins: int) -> set[int]:
    """Every integer reset seed a training run of ``agents.train --seed seed`` can hand its envs:
    ``VecEnv.seed(s)`` gives sub-env k the seed s + k (shared: n_envs × N sub-envs; focal: n_envs)."""
    n = n_envs * n_penguins if mode == "shared" else n_envs
    return set(range(seed, seed + n))


def check_seed_splits(cfg: dict[str, Any]) -> dict[str, list[int]]:
    """Raise ValueError unless training, validation and test start seeds are disjoint; returns the splits."""
    n = _n_penguins(cfg["scene"])
    val, test = set(cfg["validation_seeds"]), set(cfg["test_seeds"])
    if len(val) != len(cfg["validation_seeds"]) or len(test) != len(cfg["test_seeds"]):
        raise ValueError("validation_seeds and test_seeds must not repeat a seed")
    if not val or not test:
        raise ValueError("validation_seeds and test_seeds must each hold at least one seed")
    if val & test:
        raise ValueError(f"validation and test seeds overlap: {sorted(val & test)[:5]}")
    train: set[int] = set()
    for mode, seeds in (("shared", cfg["train_seeds"]), ("focal", cfg["focal_seeds"])):
        for s in seeds:
            train |= training_reset_seeds(mode, int(s), int(cfg["train"][mode].get("n_envs", 1)), n)
    for name, split in (("validation", val), ("test", test)):
        if train & split:
            raise ValueError(f"training reset seeds overlap the {name} seeds: {sorted(train & split)[:5]}; "
                             f"training seed s uses s … s + n_envs·N − 1 (N = {n})")
    pilot = set(cfg.get("scene_pilot_seeds") or [])
    if pilot & test:
        raise ValueError(f"scene_pilot_seeds overlap the test seeds: {sorted(pilot & test)[:5]}")
    return {"train": sorted(train), "validation": sorted(val), "test": sorted(test)}


# ------------------------------------------------------------------ episodes
_POLICY_CACHE: dict[str, Any] = {}


def _learned(model: str):
    from .evaluate import LearnedPolicy

    if model not in _POLICY_CACHE:
        _POLICY_CACHE[model] = LearnedPolicy(model)
    return _POLICY_CACHE[model]


def make_policy(env, seed: int, residents: str, deviant: str | None = None, model: str | None = None):
    """``obs (N, 10) -> actions (N, 2)``: every bird follows ``residents``, bird 0 ``deviant`` if given.

    Policies: ``learned`` (the saved model at ``model``, deterministic), ``rule`` (the scene's built-in
    rule: its rows are placeholders, :func:`follow_rule_mask` hands those birds to the simulation, which
    re-evaluates the rule every coupling step, relocation included), ``random`` (uniform, its own stream
    seeded 10 000 + seed), ``still``.
    """
    def one(name: str):
        if name in ("rule", "still"):
            return lambda obs: np.zeros((obs.shape[0], 2), dtype=np.float32)
        if name == "random":
            rng = np.random.default_rng(10_000 + seed)
            return lambda obs: rng.uniform(-1.0, 1.0, (obs.shape[0], 2)).astype(np.float32)
        if name == "learned":
            if model is None:
                raise ValueError("policy 'learned' needs a model")
            return _learned(str(model))
        raise ValueError(f"policy must be one of learned, rule, random, still; got {name!r}")

    res = one(residents)
    if deviant is None:
        return res
    dev = one(deviant)

    def mixed(obs):
        act = np.array(res(obs), dtype=np.float32)
        act[0] = dev(obs[:1])[0]
        return act
    return mixed


def follow_rule_mask(n: int, residents: str, deviant: str | None = None) -> np.ndarray | None:
    """(n,) booleans: the birds that follow the built-in rule (bird 0 is the deviant); None if none do."""
    mask = np.full(n, residents == "rule")
    if deviant is not None:
        mask[0] = deviant == "rule"
    return mask if mask.any() else None


def dynamics_outcomes(times: np.ndarray, positions: np.ndarray) -> dict[str, float]:
    """Turnover and interior residence (:data:`DYNAMICS_COLUMNS`) from the recorded positions (T, N, 2) at
    ``times`` (T,), over the whole record (``huddle_env.metrics.class_history``, ``turnover``,
    ``residence_times``; the median counts censored stays at their recorded length). NaN with fewer than
    two frames."""
    from huddle_env import metrics

    if len(times) < 2:
        return {c: float("nan") for c in DYNAMICS_COLUMNS}
    classes, _ = metrics.class_history(positions, (1.0, 0.0))
    turn = metrics.turnover(classes, times)
    stays, _censored = metrics.residence_times(classes, times, [metrics.INTERIOR])
    return {"turnover_per_bird_hour": float(turn["transitions_per_bird_hour"]),
            "interior_residence_median_s": float(np.median(stays)) if len(stays) else float("nan")}


def run_episode(env_kw: dict[str, Any], seed: int, residents: str, deviant: str | None = None,
                model: str | None = None, record_every: float = 60.0, boundary_margin: float = 2.0,
                last_window: float = 1800.0, moving_speed: float = 0.001) -> dict[str, Any]:
    """One episode; returns ``{"row": metrics, "series": [...], "arrays": {...}}``.

    Bird 0 is the deviant (when ``deviant`` is given; otherwise simply bird 0): its heat loss, reward and
    TNZ time are kept beside the residents' (birds 1 … N−1). Walking speed = distance walked in a
    decision / its length, median and 90th percentile over the bird-decisions faster than
    ``moving_speed``; boundary share = fraction of bird-decisions ending within ``boundary_margin`` of
    any edge of the domain; the last window = the last ``last_window`` s of the episode (all of it if
    shorter).
    """
    from huddle_env.penguin_env import HuddleParallelEnv

    from .evaluate import gini

    env = HuddleParallelEnv(**env_kw)
    policy = make_policy(env, seed, residents, deviant, model)
    t0 = time.perf_counter()
    obs = env.reset_arrays(seed=seed)
    sim, scene = env.sim, env.scene
    n = sim.n_penguins
    lx, ly = scene.domain.length_x, scene.domain.length_y
    b = scene.behaviour
    di = env.decision_interval
    t_end = env.max_cycles * di
    w_start = t_end - min(last_window, t_end)
    energy, reward, dist, tnz = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    tnz_w = steps_w = 0
    near = 0
    speeds: list[np.ndarray] = []
    steps = 0
    series = [_series_row(sim)]
    times, pos = [sim.time], [sim.positions.copy()]
    next_record = record_every
    follow = follow_rule_mask(n, residents, deviant)
    while True:
        act = policy(obs)
        obs, rew, trunc, e, d = env.step_arrays(act, follow_rule=follow)
        steps += 1
        energy += e
        reward += rew
        dist += d
        in_tnz = (sim.t_wc >= b.lower_critical_temperature) & (sim.t_wc <= b.upper_critical_temperature)
        tnz += in_tnz
        if sim.time > w_start + 1e-9:
            tnz_w += int(in_tnz.sum())
            steps_w += 1
        x, y = sim.positions[:, 0], sim.positions[:, 1]
        near += int(np.sum((x < boundary_margin) | (x > lx - boundary_margin) | (y < boundary_margin)
                           | (y > ly - boundary_margin)))
        speeds.append(d / di)
        if sim.time >= next_record - 1e-9 or trunc:
            series.append(_series_row(sim))
            times.append(sim.time)
            pos.append(sim.positions.copy())
            next_record += record_every
        if trunc:
            break
    wall = time.perf_counter() - t0
    per_bird = energy / sim.time
    sp = np.concatenate(speeds)
    moving = sp[sp > moving_speed]
    m = sim.metrics()
    win = [s for s in series if s["time_s"] > w_start + 1e-9]
    dens = [s["largest_density_per_m2"] for s in win if math.isfinite(s["largest_density_per_m2"])]
    formed = next((s["time_s"] for s in series if s["fraction_in_largest"] >= FORMED_FRACTION), float("nan"))
    res_w = float(per_bird[1:].mean()) if n > 1 else float("nan")
    row = {"heat_loss_w": float(per_bird.mean()), "deviant_heat_loss_w": float(per_bird[0]),
           "resident_heat_loss_w": res_w, "deviant_minus_resident_w": float(per_bird[0]) - res_w,
           "reward_per_step": float(reward.mean() / steps), "deviant_reward_per_step": float(reward[0] / steps),
           "tnz_fraction": float(tnz.sum() / (steps * n)),
           "tnz_last_window": tnz_w / (steps_w * n) if steps_w else float("nan"),
           "deviant_tnz_fraction": float(tnz[0] / steps),
           "n_huddles_end": float(m["n_huddles"]), "density_end": float(m["largest_density_per_m2"]),
           "fraction_in_largest_end": float(m["fraction_in_largest"]),
           "n_huddles_last_window": float(np.mean([s["n_huddles"] for s in win])) if win else float("nan"),
           "density_last_window": float(np.mean(dens)) if dens else float("nan"),
           "fraction_in_largest_last_window": float(np.mean([s["fraction_in_largest"] for s in win]))
           if win else float("nan"),
           "time_to_form_s": float(formed), "distance_m": float(dist.mean()),
           "walking_speed_median": float(np.median(moving)) if moving.size else 0.0,
           "walking_speed_p90": float(np.quantile(moving, 0.9)) if moving.size else 0.0,
           "moving_fraction": float(moving.size / sp.size), "heat_loss_gini": gini(per_bird),
           "boundary_share": near / (steps * n), "simulated_s": float(sim.time), "wall_s": wall}
    times_a, pos_a = np.asarray(times), np.asarray(pos)
    row.update(dynamics_outcomes(times_a, pos_a))
    arrays = {"times": times_a, "positions": pos_a, "t_wc": sim.t_wc.copy(),
              "wind_speed": sim.wind_speed_field().astype(np.float32),
              "extent": np.array([lx, ly, scene.domain.grid_spacing])}
    env.close()
    return {"row": row, "series": series, "arrays": arrays}


def _series_row(sim) -> dict[str, float]:
    m = sim.metrics()
    return {k: float(m[k]) for k in ("time_s", "fraction_in_largest", "tnz_fraction", "n_huddles",
                                     "largest_density_per_m2", "mean_heat_loss_w")}


# ------------------------------------------------------------------ tasks (each writes its own files)
def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def episode_done(spec: dict[str, Any]) -> bool:
    """The episode's JSON exists and was made with the same model file (a retrained run's episodes run again)."""
    path = Path(spec["path"])
    return path.exists() and json.loads(path.read_text())["spec"].get("model_sha1") == spec.get("model_sha1")


def episode_task(spec: dict[str, Any]) -> str:
    """Run one episode unless its JSON exists; ``spec``: path, env_kw, seed, residents, deviant, model,
    options. Returns the path."""
    path = Path(spec["path"])
    if episode_done(spec):
        return str(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {k: v for k, v in spec.items() if k != "path"}
    failed = failure_path(path)
    try:
        res = run_episode(spec["env_kw"], spec["seed"], spec["residents"], spec.get("deviant"), spec.get("model"),
                          **spec.get("options", {}))
    except NumericalInstabilityError as err:  # recorded with its reproducer; the other episodes go on
        record = {"seed": int(spec["seed"]), "residents": spec["residents"], "deviant": spec.get("deviant"),
                  "model": spec.get("model") or "", "time_s": err.time, "error": f"{type(err).__name__}: {err}",
                  "env_kw": spec["env_kw"]}
        _atomic_write(failed, json.dumps({"spec": _jsonable(meta), "failed": _jsonable(record)}))
        return str(path)
    failed.unlink(missing_ok=True)
    np.savez_compressed(path.with_suffix(".npz"), **res["arrays"])
    _atomic_write(path, json.dumps({"spec": _jsonable(meta), "row": res["row"], "series": res["series"]}))
    return str(path)


def failure_path(path: str | Path) -> Path:
    """Where a failed episode's reproducer is kept, beside the episode's JSON."""
    path = Path(path)
    return path.with_name(path.stem + ".failed.json")


def train_task(spec: dict[str, Any]) -> str:
    """Train one run unless ``done.json`` exists in its folder (a folder without it is trained afresh)."""
    from . import train

    out = Path(spec["out"])
    done = out / "done.json"
    if done.exists():
        return str(out)
    if out.exists():
        shutil.rmtree(out)
    t0 = time.perf_counter()
    cfg = train.main(spec["argv"])
    wall = time.perf_counter() - t0
    _atomic_write(done, json.dumps({"argv": spec["argv"], "wall_s": wall, "timesteps_done": cfg.get("timesteps_done"),
                                    "agent_steps_per_s": cfg.get("agent_steps_per_s")}, indent=1))
    return str(out)


def _call(job: tuple[str, dict[str, Any]]) -> str:
    name, spec = job
    return {"episode": episode_task, "train": train_task}[name](spec)


def run_tasks(jobs: list[tuple[str, dict[str, Any]]], n_jobs: int) -> list[str]:
    """Run the tasks (each skips itself if done) in this process or in ``n_jobs`` spawned processes."""
    if not jobs:
        return []
    if n_jobs <= 1 or len(jobs) == 1:
        return [_call(j) for j in jobs]
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=min(n_jobs, len(jobs)), mp_context=mp.get_context("spawn")) as ex:
        return list(ex.map(_call, jobs))


def _sha1(path: str | Path) -> str:
    import hashlib

    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


def _load_row(path: str | Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text())["row"]


# ------------------------------------------------------------------ the protocol
class Protocol:
    """The stages of the experiment over one config; every stage reads what earlier ones stored."""

    def __init__(self, cfg: dict[str, Any]) -> None:
        self.cfg = cfg
        self.out = Path(cfg["out"])
        self.results = Path(cfg["results_dir"])
        self.scene = cfg["scene"]
        self.options = {"record_every": float(cfg["record_every"]), "boundary_margin": float(cfg["boundary_margin_m"]),
                        "last_window": float(cfg["last_window_s"]), "moving_speed": float(cfg["moving_speed_m_s"])}
        self.conditions = list(cfg["conditions"])
        self.log: list[str] = []
        self.failures: list[dict[str, Any]] = []  # test episodes that raised (rows() fills it)

    def say(self, msg: str) -> None:
        """Progress line (printed now, kept in ``log``)."""
        self.log.append(msg)
        print(f"experiment: {msg}", flush=True)

    # paths
    def measurements_path(self) -> Path:
        return self.out / "measurements.json"

    def measurements(self) -> dict[str, Any]:
        p = self.measurements_path()
        return json.loads(p.read_text()) if p.exists() else {}

    def _measure(self, key: str, value: Any) -> None:
        m = self.measurements()
        m[key] = value
        self.out.mkdir(parents=True, exist_ok=True)
        _atomic_write(self.measurements_path(), json.dumps(_jsonable(m), indent=1))

    def _episode(self, split: str, name: str, seed: int, residents: str, deviant: str | None = None,
                 model: str | None = None, **scene_extra: Any) -> tuple[str, dict[str, Any]]:
        return ("episode", {"path": str(self.out / "episodes" / split / f"{name}_e{seed}.json"),
                            "env_kw": env_kwargs(self.scene, **scene_extra), "seed": int(seed),
                            "residents": residents, "deviant": deviant, "model": model, "options": self.options,
                            "model_sha1": _sha1(model) if model else None})

    def _run(self, jobs: list) -> list[str]:
        return run_tasks(jobs, int(self.cfg["jobs"]))

    # stage 1: the rule's walking speed (validation starts)
    def rule_speed(self) -> float:
        m = self.measurements()
        if "rule_speed_m_s" in m:
            return float(m["rule_speed_m_s"])
        paths = self._run([self._episode("validation", "rule", s, "rule") for s in self.cfg["validation_seeds"]])
        v = self._speed(paths)
        self._measure("rule_speed_m_s", v)
        self._measure("rule_speed_episodes", [_load_row(p)[self.cfg["speed_statistic"]] for p in paths])
        self.say(f"rule walking speed {v:.4g} m/s ({self.cfg['speed_statistic']}, median of the validation starts)")
        return v

    # stage 2: training
    def train_runs(self) -> dict[str, list[int]]:
        """{training run kind: seeds} the requested conditions need."""
        need: dict[str, list[int]] = {}
        for c in self.conditions:
            kind = TRAIN_RUN_OF.get(c)
            if kind is not None:
                need[kind] = list(self.cfg["focal_seeds"] if kind == "focal" else self.cfg["train_seeds"])
        return need

    def run_dir(self, kind: str, seed: int) -> Path:
        return self.out / "train" / f"{kind}_s{seed}"

    def scene_extra(self, kind: str) -> dict[str, Any]:
        if kind == "learned_capped":
            return {"max_speed": self.rule_speed()}
        return {}

    def train_argv(self, kind: str, seed: int) -> list[str]:
        mode = "focal" if kind == "focal" else "shared"
        tc = self.cfg["train"]
        mc = tc[mode]
        sc = self.scene
        argv = ["--mode", mode, "--scene", sc.get("preset", "training"), "--timesteps", str(int(mc["timesteps"])),
                "--seed", str(int(seed)), "--out", str(self.run_dir(kind, seed)), "--n-envs", str(int(mc.get("n_envs", 1))),
                "--decision-interval", str(float(sc.get("decision_interval", 5.0))), "--obs-norm", tc["obs_norm"],
                "--checkpoint-every", str(int(tc.get("checkpoint_every", 10))), "--no-progress"]
        if mode == "shared":
            argv += ["--workers", str(int(mc.get("workers", 1)))]
        if sc.get("n_penguins") is not None:
            argv += ["--penguins", str(int(sc["n_penguins"]))]
        if sc.get("max_cycles") is not None:
            argv += ["--max-cycles", str(int(sc["max_cycles"]))]
        for k, v in mc.get("ppo", {}).items():
            argv += ["--" + k.replace("_", "-"), str(v)]
        sets = [f"{k}={json.dumps(list(v) if isinstance(v, tuple) else v)}"
                for k, v in {**sc.get("overrides", {}), **self.scene_extra(kind)}.items()]
        if sets:
            argv += ["--set", *sets]
        return argv

    def train(self) -> None:
        jobs = [("train", {"out": str(self.run_dir(k, s)), "argv": self.train_argv(k, s)})
                for k, seeds in self.train_runs().items() for s in seeds]
        todo = [j for j in jobs if not (Path(j[1]["out"]) / "done.json").exists()]
        self.say(f"training: {len(jobs) - len(todo)} of {len(jobs)} runs done before, {len(todo)} to run")
        self._run(todo)

    # stage 3: checkpoints chosen on validation starts
    def select(self, kind: str, seed: int) -> dict[str, Any]:
        d = self.run_dir(kind, seed)
        sel_path = d / "selection.json"
        if sel_path.exists():
            return json.loads(sel_path.read_text())
        cands = sorted(p.name for p in d.glob("model*.zip"))
        if not cands:
            raise FileNotFoundError(f"{d}: no model*.zip to choose from")
        residents, deviant = ("rule", "learned") if kind == "focal" else ("learned", None)
        key = "deviant_reward_per_step" if kind == "focal" else "reward_per_step"
        jobs = [self._episode("validation", f"{kind}_s{seed}_{Path(c).stem}", v, residents, deviant, str(d / c),
                              **self.scene_extra(kind))
                for c in cands for v in self.cfg["validation_seeds"]]
        paths = self._run(jobs)
        nv = len(self.cfg["validation_seeds"])
        scores = {c: float(np.mean([_load_row(p)[key] for p in paths[i * nv:(i + 1) * nv]])) for i, c in enumerate(cands)}
        speeds = {c: [_load_row(p)[self.cfg["speed_statistic"]] for p in paths[i * nv:(i + 1) * nv]]
                  for i, c in enumerate(cands)}
        best = max(cands, key=lambda c: scores[c])
        sel = {"checkpoint": best, "score_key": key, "validation_scores": scores,
               "validation_walking_speed": speeds[best], "validation_seeds": self.cfg["validation_seeds"]}
        _atomic_write(sel_path, json.dumps(sel, indent=1))
        self.say(f"{kind} s{seed}: {best} chosen on the validation starts ({key} {scores[best]:.4f})")
        return sel

    def selections(self) -> dict[tuple[str, int], dict[str, Any]]:
        return {(k, s): self.select(k, s) for k, seeds in self.train_runs().items() for s in seeds}

    # stage 4: the rule at the learned birds' walking speed
    def learned_speed(self, sels: dict) -> float:
        v = [float(np.median(sel["validation_walking_speed"])) for (k, _), sel in sels.items() if k == "learned"]
        return float(np.median(v)) if v else float("nan")

    def _speed(self, paths: list[str]) -> float:
        """The matched walking-speed statistic (config ``speed_statistic``), median over episodes."""
        return float(np.median([_load_row(p)[self.cfg["speed_statistic"]] for p in paths]))

    def fast_rule_slope(self, sels: dict) -> float:
        """The rule's drive_slope whose birds walk closest to the learned birds' speed (validation starts):
        a geometric grid of ``speed_match_slopes`` slopes from the scene's to one that saturates the drive
        1 °C below the LCT, then one slope interpolated (log-log) between the two trials that bracket the
        target. Every trial is recorded; the speed need not rise monotonically with the slope."""
        m = self.measurements()
        if "rule_fast_drive_slope" in m:
            return float(m["rule_fast_drive_slope"])
        from huddle_env.penguin_env import HuddleParallelEnv

        target = self.learned_speed(sels)
        if not (math.isfinite(target) and target > 0):
            raise ValueError(f"rule_fast needs the learned condition's walking speed > 0; got {target}")
        b = HuddleParallelEnv(**env_kwargs(self.scene)).scene.behaviour
        slopes = list(np.geomspace(b.drive_slope, b.max_drive / 1.0, int(self.cfg["speed_match_slopes"])))
        vs = self.cfg["validation_seeds"]

        def trial(slopes_: list[float]) -> list[dict[str, float]]:
            jobs = [self._episode("validation", f"rule_slope{x:.6g}", v, "rule", drive_slope=float(x))
                    for x in slopes_ for v in vs]
            paths = self._run(jobs)
            return [{"drive_slope": float(x), "walking_speed_m_s": self._speed(paths[i * len(vs):(i + 1) * len(vs)])}
                    for i, x in enumerate(slopes_)]

        trials = trial(slopes)
        for lo, hi in zip(trials, trials[1:]):
            v0, v1 = lo["walking_speed_m_s"], hi["walking_speed_m_s"]
            if min(v0, v1) < target < max(v0, v1) and min(v0, v1) > 0:
                f = math.log(target / v0) / math.log(v1 / v0)
                trials += trial([math.exp(math.log(lo["drive_slope"]) + f * math.log(hi["drive_slope"] / lo["drive_slope"]))])
                break
        best = min(trials, key=lambda t: abs(math.log(max(t["walking_speed_m_s"], 1e-9) / target)))
        self._measure("learned_speed_m_s", target)
        self._measure("rule_fast_trials", trials)
        self._measure("rule_fast_walking_speed_m_s", best["walking_speed_m_s"])
        self._measure("rule_fast_drive_slope", best["drive_slope"])
        self.say(f"rule_fast: drive_slope {best['drive_slope']:.4g} walks at {best['walking_speed_m_s']:.4g} m/s "
                 f"(learned {target:.4g} m/s)")
        return best["drive_slope"]

    # stage 5: test episodes
    def test_jobs(self, sels: dict) -> list[tuple[str, dict[str, Any]]]:
        jobs = []
        for c in self.conditions:
            mode, residents, deviant = CONDITION_SPEC[c]
            extra: dict[str, Any] = {}
            if c == "learned_capped":
                extra = {"max_speed": self.rule_speed()}
            if c == "rule_fast":
                extra = {"drive_slope": self.fast_rule_slope(sels)}
            if mode is None:
                jobs += [self._tag(self._episode("test", f"{c}_t-1", e, residents, deviant, None, **extra), c, -1)
                         for e in self.cfg["test_seeds"]]
                continue
            kind = TRAIN_RUN_OF[c]
            for s in (self.cfg["focal_seeds"] if kind == "focal" else self.cfg["train_seeds"]):
                model = str(self.run_dir(kind, s) / sels[(kind, s)]["checkpoint"])
                jobs += [self._tag(self._episode("test", f"{c}_t{s}", e, residents, deviant, model, **extra), c, s)
                         for e in self.cfg["test_seeds"]]
        return jobs

    @staticmethod
    def _tag(job: tuple[str, dict[str, Any]], condition: str, train_seed: int) -> tuple[str, dict[str, Any]]:
        job[1].update(condition=condition, train_seed=int(train_seed))
        return job

    def rows(self, sels: dict) -> list[dict[str, Any]]:
        out = []
        self.failures = []
        for _, spec in self.test_jobs(sels):
            failed = failure_path(spec["path"])
            if not Path(spec["path"]).exists() and failed.exists():  # kept out of the tables, reported
                self.failures.append({"condition": spec["condition"], "train_seed": spec["train_seed"],
                                      **json.loads(failed.read_text())["failed"]})
                continue
            r = _load_row(spec["path"])
            out.append({"condition": spec["condition"], "train_seed": spec["train_seed"], "eval_seed": spec["seed"],
                        "checkpoint": Path(spec["model"]).name if spec["model"] else "", **r})
        return out

    def run(self) -> list[dict[str, Any]]:
        t0 = time.perf_counter()
        check_seed_splits(self.cfg)
        self.out.mkdir(parents=True, exist_ok=True)
        stored = self.out / "config.json"
        mine = {k: v for k, v in _jsonable(self.cfg).items() if k not in RESUME_FREE}
        if stored.exists():
            theirs = {k: v for k, v in json.loads(stored.read_text()).items() if k not in RESUME_FREE}
            diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
            if diff:
                raise ValueError(f"--out {self.out} holds a run of another config (differs in {diff}); "
                                 "resume it with that config or choose another --out")
        _atomic_write(stored, json.dumps(_jsonable(self.cfg), indent=1))
        if "learned_capped" in self.conditions:
            self.rule_speed()
        self.train()
        sels = self.selections()
        jobs = self.test_jobs(sels)
        todo = [j for j in jobs if not episode_done(j[1])]
        self.say(f"test episodes: {len(jobs) - len(todo)} of {len(jobs)} done before, {len(todo)} to run")
        self._run(todo)
        rows = self.rows(sels)
        write_results(self, rows, sels)
        if self.failures:
            self.results.mkdir(parents=True, exist_ok=True)
            _atomic_write(self.results / "failed_episodes.json", json.dumps(_jsonable(self.failures), indent=1))
            for f in self.failures:
                model = f", model {f['model']}" if f["model"] else ""
                self.say(f"{f['condition']} seed {f['seed']}{model} failed: {f['error']}")
            self.say(f"{len(self.failures)} episode(s) failed; reproducers in {self.results}/failed_episodes.json")
        self.say(f"wall {time.perf_counter() - t0:.0f} s")
        return rows


# ------------------------------------------------------------------ results
SUMMARY_METRICS = [("heat_loss_w", "heat loss per bird (W)", "{:.3f}"), ("tnz_fraction", "time in TNZ", "{:.3f}"),
                   ("tnz_last_window", "TNZ, last window", "{:.3f}"),
                   ("n_huddles_last_window", "huddles (last window)", "{:.2f}"),
                   ("density_last_window", "density (birds/m², last window)", "{:.2f}"),
                   ("distance_m", "distance walked (m)", "{:.1f}"),
                   ("walking_speed_median", "walking speed (m/s, median)", "{:.4f}"),
                   ("walking_speed_p90", "walking speed (m/s, 90th percentile)", "{:.4f}"),
                   ("heat_loss_gini", "Gini of heat loss", "{:.3f}"), ("boundary_share", "within 2 m of a boundary", "{:.3f}"),
                   *[(c, c.replace("_", " "), "{:.2f}") for c in DYNAMICS_COLUMNS]]
#: (label, condition a, key a, condition b or None, key b): a − b paired by test seed (b None: a's key alone)
COMPARISONS = [
    ("learned − rule", "learned", "heat_loss_w", "rule", "heat_loss_w"),
    ("learned − rule, TNZ last window", "learned", "tnz_last_window", "rule", "tnz_last_window"),
    ("learned − rule at the learned speed", "learned", "heat_loss_w", "rule_fast", "heat_loss_w"),
    ("learned at the rule's speed − rule", "learned_capped", "heat_loss_w", "rule", "heat_loss_w"),
    ("invasion: learned deviant − its rule residents", "learned_in_rule", "deviant_minus_resident_w", None, None),
    ("invasion: learned deviant − a rule bird 0 among rule birds", "learned_in_rule", "deviant_heat_loss_w", "rule",
     "deviant_heat_loss_w"),
    ("invasion: rule deviant − its learned residents", "rule_in_learned", "deviant_minus_resident_w", None, None),
    ("invasion: rule deviant − a learned bird 0 among learned birds", "rule_in_learned", "deviant_heat_loss_w",
     "learned", "deviant_heat_loss_w"),
    ("control: rule bird 0 − the other rule birds", "rule", "deviant_minus_resident_w", None, None),
]


def _ci_cell(vals: dict[Any, float], fmt: str) -> str:
    est, lo, hi = bootstrap_ci(list(vals.values()))
    if not math.isfinite(est):
        return "n/a"
    return f"{fmt.format(est)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def _unit(rows: list[dict[str, Any]]) -> str:
    return "eval_seed" if all(r["train_seed"] < 0 for r in rows) else "train_seed"


def summary_table(rows: list[dict[str, Any]], conditions: list[str]) -> str:
    head = "| condition | units | " + " | ".join(lab for _, lab, _ in SUMMARY_METRICS) + " |"
    lines = [head, "|---" * (len(SUMMARY_METRICS) + 2) + "|"]
    for c in conditions:
        rs = [r for r in rows if r["condition"] == c]
        if not rs:
            continue
        unit = _unit(rs)
        n = len({r[unit] for r in rs})
        cells = [_ci_cell(unit_means(rs, k, unit=unit), fmt) for k, _, fmt in SUMMARY_METRICS]
        lines.append(f"| {c} | {n} {'training' if unit == 'train_seed' else 'test'} seeds | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparison_table(rows: list[dict[str, Any]]) -> str:
    lines = ["| comparison | units | mean difference [95 % CI] | per-unit values |", "|---|---|---|---|"]
    for label, ca, ka, cb, kb in COMPARISONS:
        a = [r for r in rows if r["condition"] == ca]
        b = [r for r in rows if r["condition"] == cb] if cb else []
        if not a or (cb and not b):
            continue
        if cb is None:
            vals = unit_means(a, ka, unit=_unit(a))
        else:
            vals = paired_differences(a, b, ka, kb)
        per = ", ".join(f"{v:.3f}" for _, v in sorted(vals.items()))
        lines.append(f"| {label} | {len(vals)} | {_ci_cell(vals, '{:.3f}')} | {per} |")
    return "\n".join(lines)


def plateau_table(p: Protocol) -> str:
    """Per trained run kind: last fifth of training minus the fifth before (mean episode return per bird)."""
    from .train import read_curve

    lines = ["| training runs | seeds | return, last fifth − the fifth before [95 % CI] |", "|---|---|---|"]
    for kind, seeds in p.train_runs().items():
        diffs = {}
        for s in seeds:
            f = p.run_dir(kind, s) / "learning_curve.csv"
            if not f.exists():
                continue
            rs = [r for r in read_curve(f) if r["episodes"] > 0 and math.isfinite(r["mean_episode_reward"])]
            if len(rs) < 2:
                continue
            t = np.array([r["timesteps"] for r in rs])
            y = np.array([r["mean_episode_reward"] for r in rs])
            tmax = t.max()
            last, prev = y[t > 0.8 * tmax], y[(t > 0.6 * tmax) & (t <= 0.8 * tmax)]
            if last.size and prev.size:
                diffs[s] = float(last.mean() - prev.mean())
        lines.append(f"| {kind} | {len(diffs)} | {_ci_cell(diffs, '{:.2f}')} |")
    return "\n".join(lines)


def write_results(p: Protocol, rows: list[dict[str, Any]], sels: dict) -> None:
    from .train import git_state

    res = p.results
    res.mkdir(parents=True, exist_ok=True)
    write_csv(res / "selfish_experiment.csv", rows, CSV_COLUMNS)
    m = p.measurements()
    cfg = p.cfg
    walls = {}
    for (k, s) in sels:
        done = p.run_dir(k, s) / "done.json"
        if done.exists():
            walls.setdefault(k, []).append(json.loads(done.read_text())["wall_s"])
    train_cost = "; ".join(f"{k}: {len(v)} runs, median {np.median(v):.0f} s each" for k, v in walls.items()) or "none"
    ep_wall = [r["wall_s"] for r in rows]
    git = git_state()
    speed_lines = []
    if "rule_speed_m_s" in m:
        speed_lines.append(f"- rule walking speed (`{cfg['speed_statistic']}` over bird-decisions faster than "
                           f"{cfg['moving_speed_m_s']:g} m/s, median of the validation starts): "
                           f"{m['rule_speed_m_s']:.4g} m/s; `learned_capped` trains and tests with max_speed = that")
    if "learned_speed_m_s" in m:
        speed_lines.append(f"- learned walking speed (chosen checkpoints, validation starts): {m['learned_speed_m_s']:.4g} m/s; "
                           f"`rule_fast`: drive_slope {m['rule_fast_drive_slope']:.4g} (m/s²)/°C walks at "
                           f"{m['rule_fast_walking_speed_m_s']:.4g} m/s (trials: "
                           + ", ".join(f"{t['drive_slope']:.3g} → {t['walking_speed_m_s']:.3g}" for t in m["rule_fast_trials"])
                           + ")")
    chosen = ", ".join(f"{k} s{s}: {v['checkpoint']}" for (k, s), v in sorted(sels.items()))
    sc = p.scene
    header = [
        "# Selfish huddling: learned birds against the rule",
        "",
        f"Written by `python -m agents.experiment` (code {(git['commit'] or '?')[:10]}"
        + (f" + modified {', '.join(git['modified'])}" if git["modified"] else "") + ").",
        f"Scene: preset `{sc.get('preset')}`, N = {sc.get('n_penguins')}, decisions of {sc.get('decision_interval')} s, "
        f"overrides `{json.dumps(sc.get('overrides', {}))}`.",
        f"Training seeds {cfg['train_seeds']} (focal {cfg['focal_seeds']}); validation starts {cfg['validation_seeds']}; "
        f"test starts {cfg['test_seeds']}; training timesteps shared {cfg['train']['shared']['timesteps']}, "
        f"focal {cfg['train']['focal']['timesteps']}; normalisation `{cfg['train']['obs_norm']}`.",
        f"Cells: mean over units of the per-unit mean over test starts, [95 % percentile bootstrap interval, "
        f"{N_BOOT} resamples, RNG seed {BOOT_SEED}]; units are training seeds (trained conditions) or test starts. "
        f"Last window: the last {cfg['last_window_s']:g} s of each episode.",
        "",
        "## Speed matching", "", *(speed_lines or ["- (no speed-matched condition run)"]), "",
        f"Checkpoints chosen on validation starts (highest mean reward per step): {chosen or 'none'}.", "",
        "## Outcomes per condition", "", summary_table(rows, p.conditions), "",
        "## Paired differences (a − b, paired by training seed and test start)", "", comparison_table(rows), "",
        "## Plateau check", "", plateau_table(p), "",
        "## Compute", "",
        f"Training: {train_cost}. Test episodes: {len(rows)}, median {np.median(ep_wall) if ep_wall else float('nan'):.1f} s of wall each.",
        "",
    ]
    _atomic_write(res / "selfish_experiment.md", "\n".join(header))
    plot_learning_curves(p, res / "selfish_experiment_learning_curves.png")
    plot_outcomes(rows, p.conditions, res / "selfish_experiment_outcomes.png")
    plot_snapshots(p, rows, res / "selfish_experiment_snapshots.png")
    copy_models(p, sels, res / "selfish_experiment_models")


def copy_models(p: Protocol, sels: dict, dest: Path) -> None:
    """The chosen checkpoint of each training run with its normaliser and config (if small enough)."""
    for (k, s), sel in sels.items():
        src = p.run_dir(k, s)
        model = src / sel["checkpoint"]
        stem = model.stem.replace("model", "vecnormalize", 1)  # the normaliser's statistics: data, not pickle
        norms = [src / (stem + ext) for ext in (".npz", ".json")]
        files = [f for f in (model, *norms, src / "config.json", src / "learning_curve.csv", src / "selection.json")
                 if f.exists()]
        if sum(f.stat().st_size for f in files) > int(p.cfg["copy_models_max_bytes"]):
            continue
        d = dest / f"{k}_s{s}"
        d.mkdir(parents=True, exist_ok=True)
        rename = {model.name: "model.zip", norms[0].name: "vecnormalize.npz", norms[1].name: "vecnormalize.json"}
        for f in files:
            shutil.copyfile(f, d / rename.get(f.name, f.name))


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_learning_curves(p: Protocol, path: Path) -> None:
    """Mean episode return per bird against timesteps: mean over seeds, band = pointwise 95 % bootstrap."""
    from .train import read_curve

    plt = _plt()
    kinds = p.train_runs()
    fig, axes = plt.subplots(1, max(1, len(kinds)), figsize=(4.2 * max(1, len(kinds)), 3.2), squeeze=False,
                             constrained_layout=True)
    for ax, (kind, seeds) in zip(axes[0], kinds.items()):
        curves = []
        for s in seeds:
            f = p.run_dir(kind, s) / "learning_curve.csv"
            if f.exists():
                rs = [r for r in read_curve(f) if r["episodes"] > 0 and math.isfinite(r["mean_episode_reward"])]
                if rs:
                    curves.append((np.array([r["timesteps"] for r in rs]), np.array([r["mean_episode_reward"] for r in rs])))
        if not curves:
            continue
        grid = np.unique(np.concatenate([c[0] for c in curves]))
        ys = np.array([np.interp(grid, t, y) for t, y in curves])
        for t, y in curves:
            ax.plot(t, y, lw=0.6, alpha=0.4, color="C0")
        bands = np.array([bootstrap_ci(ys[:, j], n_boot=1000) for j in range(grid.size)])
        ax.plot(grid, bands[:, 0], "o-", ms=2, color="C0", lw=1.5, label=f"mean of {len(curves)} seeds")
        ax.fill_between(grid, bands[:, 1], bands[:, 2], color="C0", alpha=0.25, label="95 % bootstrap band")
        ax.set_title(kind, fontsize=9)
        ax.set_xlabel("timesteps (agent-steps)")
        ax.set_ylabel("episode return per bird")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_outcomes(rows: list[dict[str, Any]], conditions: list[str], path: Path) -> None:
    """Per-unit values (dots) and their mean with its 95 % interval (bar) per condition."""
    plt = _plt()
    keys = [("heat_loss_w", "heat loss per bird (W)"), ("tnz_last_window", "TNZ, last window"),
            ("walking_speed_p90", "walking speed (m/s, 90th pct)"), ("boundary_share", "within 2 m of a boundary"),
            ("deviant_minus_resident_w", "bird 0 − others (W)")]
    conds = [c for c in conditions if any(r["condition"] == c for r in rows)]
    fig, axes = plt.subplots(1, len(keys), figsize=(3.3 * len(keys), 3.4), constrained_layout=True)
    for ax, (k, lab) in zip(axes, keys):
        for i, c in enumerate(conds):
            rs = [r for r in rows if r["condition"] == c]
            vals = np.array(list(unit_means(rs, k, unit=_unit(rs)).values()))
            ax.plot(np.full(vals.size, i) + np.linspace(-0.15, 0.15, vals.size), vals, "o", ms=3, alpha=0.6,
                    color=f"C{i}")
            est, lo, hi = bootstrap_ci(vals)
            if math.isfinite(est):
                ax.errorbar([i + 0.3], [est], yerr=[[est - lo], [hi - est]], fmt="s", ms=4, color="k", capsize=2)
        ax.set_xticks(range(len(conds)))
        ax.set_xticklabels(conds, rotation=60, ha="right", fontsize=7)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_snapshots(p: Protocol, rows: list[dict[str, Any]], path: Path) -> None:
    """End state of each condition (its first unit, first test start): birds by T_wc over the wind speed."""
    plt = _plt()
    from huddle_env.rendering import T_WC_RANGE, WIND_RANGE

    firsts = {}
    for r in rows:
        firsts.setdefault(r["condition"], r)
    n = len(firsts)
    if not n:
        return
    ncol = min(4, n)
    nrow = int(math.ceil(n / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.3 * nrow), squeeze=False, constrained_layout=True)
    for ax in axes.ravel()[n:]:
        ax.set_axis_off()
    for ax, (c, r) in zip(axes.ravel(), firsts.items()):
        f = p.out / "episodes" / "test" / f"{c}_t{r['train_seed']}_e{r['eval_seed']}.npz"
        a = np.load(f)
        lx, ly, _ = a["extent"]
        ax.imshow(a["wind_speed"].T, origin="lower", extent=(0, lx, 0, ly), cmap="Greys_r", vmin=WIND_RANGE[0],
                  vmax=WIND_RANGE[1])
        pos = a["positions"][-1]
        ax.scatter(pos[:, 0], pos[:, 1], c=a["t_wc"], cmap="coolwarm", vmin=T_WC_RANGE[0], vmax=T_WC_RANGE[1], s=5,
                   linewidths=0)
        ax.scatter(pos[:1, 0], pos[:1, 1], s=30, facecolors="none", edgecolors="lime", linewidths=0.8)
        ax.set_aspect("equal")
        ax.set_title(f"{c} (t{r['train_seed']}, e{r['eval_seed']}, {a['times'][-1] / 60:.0f} min)", fontsize=8)
        ax.set_xlabel("x (m), wind →", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------ scene pilot and cost
def scene_pilot(cfg: dict[str, Any]) -> list[dict[str, Any]]:
    """The rule on every candidate scene × pilot seed: TNZ share of the last window, boundary share, cost."""
    p = Protocol(cfg)
    opts = p.options
    jobs, names = [], []
    for name, sc in cfg["scene_candidates"].items():
        for s in cfg["scene_pilot_seeds"]:
            jobs.append(("episode", {"path": str(p.out / "episodes" / "scene_pilot" / f"{name}_e{s}.json"),
                                     "env_kw": env_kwargs(sc), "seed": int(s), "residents": "rule", "deviant": None,
                                     "model": None, "options": opts}))
            names.append((name, s))
    paths = run_tasks(jobs, int(cfg["jobs"]))
    from huddle_env.penguin_env import HuddleParallelEnv

    rows = []
    for (name, s), path in zip(names, paths):
        r = _load_row(path)
        series = json.loads(Path(path).read_text())["series"]
        for lo, hi in ((30, 60), (90, 120)):  # the rule's trajectory does not depend on the episode length
            vals = [x["tnz_fraction"] for x in series if lo * 60 < x["time_s"] <= hi * 60 + 1e-9]
            r[f"tnz_min{lo}_{hi}"] = float(np.mean(vals)) if vals else float("nan")
        env = HuddleParallelEnv(**env_kwargs(cfg["scene_candidates"][name]))
        sc = env.scene
        rows.append({"scene": name, "seed": s, "n_penguins": sc.penguins.n_penguins, "length_x_m": sc.domain.length_x,
                     "length_y_m": sc.domain.length_y, "side_walls": sc.domain.side_walls,
                     "duration_s": env.max_cycles * env.decision_interval,
                     "agent_steps_per_episode": env.max_cycles * sc.penguins.n_penguins, **r,
                     "env_agent_steps_per_s": env.max_cycles * sc.penguins.n_penguins / r["wall_s"]})
    cols = ["scene", "seed", "n_penguins", "length_x_m", "length_y_m", "side_walls", "duration_s",
            "agent_steps_per_episode", "tnz_last_window", "tnz_min30_60", "tnz_min90_120", "tnz_fraction", "heat_loss_w", "fraction_in_largest_end",
            "n_huddles_end", "density_end", "time_to_form_s", "walking_speed_median", "boundary_share", "wall_s",
            "env_agent_steps_per_s"]
    res = Path(cfg["results_dir"])
    res.mkdir(parents=True, exist_ok=True)
    write_csv(res / "selfish_scene_pilot.csv", rows, cols)
    lines = ["# Candidate scenes under the rule", "",
             f"Written by `python -m agents.experiment scenes` (seeds {cfg['scene_pilot_seeds']}; rule actions; "
             f"last window = the last {cfg['last_window_s']:g} s; minutes 30-60 and 90-120 from the state sampled every "
             f"{cfg['record_every']:g} s). Mean over seeds; wall time on a shared 2-core machine.",
             "", "| scene | N | domain (m) | side walls | duration (min) | TNZ, last window | TNZ, whole episode | "
             "TNZ, minutes 30-60 | TNZ, minutes 90-120 | heat loss (W) | in largest (end) | within 2 m of a boundary | "
             "wall per episode (s) | env agent-steps/s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in cfg["scene_candidates"]:
        rs = [r for r in rows if r["scene"] == name]
        mean = {k: float(np.mean([r[k] for r in rs])) for k in cols[7:]}
        r0 = rs[0]
        lines.append(f"| {name} | {r0['n_penguins']} | {r0['length_x_m']:g} × {r0['length_y_m']:g} | {r0['side_walls']} | "
                     f"{r0['duration_s'] / 60:g} | {mean['tnz_last_window']:.3f} | {mean['tnz_fraction']:.3f} | "
                     f"{mean['tnz_min30_60']:.3f} | {mean['tnz_min90_120']:.3f} | "
                     f"{mean['heat_loss_w']:.2f} | {mean['fraction_in_largest_end']:.2f} | {mean['boundary_share']:.3f} | "
                     f"{mean['wall_s']:.1f} | {mean['env_agent_steps_per_s']:.0f} |")
    _atomic_write(res / "selfish_scene_pilot.md", "\n".join(lines) + "\n")
    return rows


def episode_count(cfg: dict[str, Any]) -> dict[str, int]:
    """Episodes the protocol simulates besides training: checkpoint choice, speed matching, test."""
    p = Protocol(cfg)
    runs = p.train_runs()
    n_runs = sum(len(v) for v in runs.values())
    nv, nt = len(cfg["validation_seeds"]), len(cfg["test_seeds"])
    test = 0
    for c in p.conditions:
        kind = TRAIN_RUN_OF.get(c)
        test += nt * (len(runs[kind]) if kind else 1)
    speed = nv * (("learned_capped" in p.conditions) + (int(cfg["speed_match_slopes"]) + 1) * ("rule_fast" in p.conditions))
    return {"validation": 2 * nv * n_runs, "speed_matching_at_most": speed, "test": test}


def cost(cfg: dict[str, Any]) -> dict[str, Any]:
    """Train each mode briefly on the configured scene and time one test episode; the measured rates ×
    the configured timesteps and episode counts."""
    import tempfile

    from . import train

    out: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        p = Protocol({**cfg, "out": tmp})
        for mode in ("shared", "focal"):
            argv = p.train_argv("focal" if mode == "focal" else "learned", 0)
            argv[argv.index("--timesteps") + 1] = str(int(cfg["cost_timesteps"][mode]))
            t0 = time.perf_counter()
            c = train.main(argv)
            wall = time.perf_counter() - t0
            rate = float(c["agent_steps_per_s"])  # PPO's learn(): env steps and updates
            out[mode] = {"timesteps_measured": c["timesteps_done"], "wall_s": wall, "learn_s": c["timesteps_done"] / rate,
                         "agent_steps_per_s": rate, "timesteps_per_run": cfg["train"][mode]["timesteps"],
                         "hours_per_run": (cfg["train"][mode]["timesteps"] / rate + wall - c["timesteps_done"] / rate) / 3600.0}
        model = str(p.run_dir("learned", 0) / "model.zip")
        episode = {name: run_episode(env_kwargs(cfg["scene"]), 1000, res, None, model if res == "learned" else None,
                                     **p.options)["row"]["wall_s"] for name, res in (("learned", "learned"), ("rule", "rule"))}
    runs = {"shared": 0, "focal": 0}
    for kind, seeds in Protocol(cfg).train_runs().items():
        runs["focal" if kind == "focal" else "shared"] += len(seeds)
    train_h = sum(out[m]["hours_per_run"] * runs[m] for m in runs)
    counts = episode_count(cfg)
    ep_s = max(episode.values())
    eval_h = sum(counts.values()) * ep_s / 3600.0
    res = Path(cfg["results_dir"])
    res.mkdir(parents=True, exist_ok=True)
    rows = [{"mode": m, "runs": runs[m], **out[m]} for m in ("shared", "focal")]
    cols = ["mode", "runs", "timesteps_measured", "wall_s", "learn_s", "agent_steps_per_s", "timesteps_per_run",
            "hours_per_run"]
    write_csv(res / "selfish_compute.csv", rows, cols)
    sc = cfg["scene"]
    lines = ["# Cost of the experiment", "",
             f"Written by `python -m agents.experiment cost` on the configured scene (N = {sc.get('n_penguins')}, "
             f"overrides `{json.dumps(sc.get('overrides', {}))}`), one process on a shared 2-core machine. "
             "Rate: agent-steps per wall s of PPO's learn() (env steps and updates) over the first rollouts of a run; "
             "hours per run add the measured start-up (imports, compilation, model set-up).", "",
             "| mode | runs | agent-steps measured | wall (s) | of which learn() (s) | agent-steps/s | timesteps per run | "
             "hours per run |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mode']} | {r['runs']} | {r['timesteps_measured']} | {r['wall_s']:.1f} | {r['learn_s']:.1f} | "
                     f"{r['agent_steps_per_s']:.0f} | {r['timesteps_per_run']} | {r['hours_per_run']:.2f} |")
    lines += ["", f"One test episode: learned policy {episode['learned']:.1f} s, rule {episode['rule']:.1f} s of wall. "
              f"Episodes besides training: {counts['validation']} for checkpoint choice, at most "
              f"{counts['speed_matching_at_most']} for speed matching, {counts['test']} test.", "",
              f"Total, one process: training {train_h:.1f} h, episodes {eval_h:.1f} h (each at the slower "
              f"{ep_s:.1f} s), {train_h + eval_h:.1f} h in all; with `jobs` = {cfg['jobs']} on free cores about "
              f"{(train_h + eval_h) / max(1, int(cfg['jobs'])):.1f} h."]
    _atomic_write(res / "selfish_compute.md", "\n".join(lines) + "\n")
    return {"rows": rows, "train_hours": train_h, "episode_hours": eval_h}


# ------------------------------------------------------------------ CLI
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m agents.experiment", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("command", nargs="?", default="run", choices=["run", "scenes", "cost"],
                    help="run: the protocol (default); scenes: rule pilot of the candidate scenes; cost: training cost")
    ap.add_argument("--config", type=Path, default=None, help="JSON config (keys of agents.experiment.DEFAULTS)")
    ap.add_argument("--out", type=Path, default=None, help="run folder (training runs, episodes, measurements)")
    ap.add_argument("--results-dir", type=Path, default=None, help="where the results tables and figures go")
    ap.add_argument("--jobs", type=int, default=None, help="processes running training runs and episodes")
    args = ap.parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        ap.error(f"--jobs must be >= 1; got {args.jobs}")
    if args.config is not None and not args.config.is_file():
        ap.error(f"--config: no such file {args.config}")
    return args


def main(argv: list[str] | None = None) -> Any:
    args = parse_args(argv)
    try:
        cfg = load_config(args.config, out=str(args.out) if args.out else None,
                          results_dir=str(args.results_dir) if args.results_dir else None, jobs=args.jobs)
        if args.command == "scenes":
            return scene_pilot(cfg)
        if args.command == "cost":
            return cost(cfg)
        p = Protocol(cfg)
        check_seed_splits(cfg)
        rows = p.run()
    except (ValueError, json.JSONDecodeError, NumericalInstabilityError) as err:
        print(f"experiment: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    if getattr(p, "failures", None):
        print(f"experiment: wrote {p.results}/selfish_experiment.csv ({len(rows)} rows) without "
              f"{len(p.failures)} failed episode(s) (failed_episodes.json)", file=sys.stderr)
        raise SystemExit(1)
    print(f"experiment: wrote {p.results}/selfish_experiment.csv ({len(rows)} rows), selfish_experiment.md, figures")
    return rows


if __name__ == "__main__":
    main()
