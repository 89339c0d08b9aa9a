"""The protocol: the training runs, the checkpoint choice on validation starts, the measurements, the test episodes, in order, resumably."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.experiment.config import (
    BR_RESIDENTS,
    CONDITION_SPEC,
    DEFAULTS,
    METRICS,
    TRAIN_RUN_OF,
    check_seed_splits,
    check_weather_training,
    deviants_of,
    env_kwargs,
    resume_views,
    train_mode,
)
from agents.experiment.episodes import completed_row
from agents.experiment.tables import write_results
from agents.experiment.tasks import atomic_write, episode_done, failure_path, load_row, run_tasks, sha1_of
from agents.train import jsonable


# ------------------------------------------------------------------ the protocol
def _run_arguments(argv: list[str]) -> dict[str, Any]:
    """A training run's arguments as ``{flag: values}`` (``--set`` items sorted: the order of a config's keys is no
    argument), its run folder left out and the experiment folder it lies in written ``<out>`` (so a folder
    moved or copied whole is the same run)."""
    out = argv[argv.index("--out") + 1] if "--out" in argv else None
    root = None if out is None else str(Path(out).parent.parent)
    flags: dict[str, Any] = {}
    key = ""
    for a in argv:
        if a.startswith("--"):
            key = a
            flags.setdefault(key, [])
        elif key != "--out":
            if root is not None and (a == root or a.startswith(root + os.sep)):
                a = "<out>" + a[len(root):]
            flags.setdefault(key, []).append(a)
    flags.pop("--out", None)
    if "--set" in flags:
        flags["--set"] = sorted(flags["--set"])
    return flags


def check_same_run(run: Path, argv: list[str]) -> None:
    """ValueError unless the finished training run in ``run`` was made with ``argv`` (its ``done.json``), the
    order of the scene fields aside: a changed config (a scene field, a weather, a PPO setting) must not reuse a
    run made with the old one."""
    stored = json.loads((run / "done.json").read_text()).get("argv")
    if stored is None:
        return
    mine, theirs = _run_arguments(argv), _run_arguments(stored)
    if mine != theirs:
        diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise ValueError(f"{run}: this finished training run was made with other arguments (differing: {diff}); "
                         "remove the folder to train it again, or give the experiment another out")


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
        atomic_write(self.measurements_path(), json.dumps(jsonable(m), indent=1))

    def _episode(self, split: str, name: str, seed: int, residents: str, deviant: str | None = None,
                 model: str | None = None, n_deviants: int = 1, resident_model: str | None = None,
                 **scene_extra: Any) -> tuple[str, dict[str, Any]]:
        """An episode task; ``split`` is the folder under ``<out>/episodes`` (test episodes: ``test/<field>``)."""
        options = dict(self.options, **({"n_deviants": int(n_deviants)} if n_deviants != 1 else {}))
        spec = {"path": str(self.out / "episodes" / split / f"{name}_e{seed}.json"),
                "env_kw": env_kwargs(self.scene, **scene_extra), "seed": int(seed), "residents": residents,
                "deviant": deviant, "model": model, "options": options, "model_sha1": sha1_of(model) if model else None}
        if resident_model is not None:
            spec.update(resident_model=resident_model, resident_model_sha1=sha1_of(resident_model))
        return ("episode", spec)

    def cross_play_models(self, sels: dict, i: int) -> list[str]:
        """Unit i of cross_play: the chosen learned checkpoints of train_seeds[i], [i + 1], … (cyclically), one
        per group."""
        seeds = self.cfg["train_seeds"]
        pick = [seeds[(i + j) % len(seeds)] for j in range(int(self.cfg["cross_play_groups"]))]
        return [str(self.run_dir("learned", s) / sels[("learned", s)]["checkpoint"]) for s in pick]

    def group_models(self, seed: int, checkpoint: str) -> list[str]:
        """A learned_groups run's ``checkpoint`` (model.zip or model_best.zip) of every group, group 0 first."""
        d = self.run_dir("groups", seed)
        return [str(d / f"group_{g}" / checkpoint) for g in range(int(self.cfg["cross_play_groups"]))]

    @staticmethod
    def _with_models(job: tuple[str, dict[str, Any]], models: list[str]) -> tuple[str, dict[str, Any]]:
        """The episode task ``job`` with its birds in len(models) groups, group g acting with models[g]."""
        job[1].update(models=models, models_sha1=[sha1_of(m) for m in models])
        return job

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
        self._measure("rule_speed_episodes", [load_row(p)[self.cfg["speed_statistic"]] for p in paths])
        self.say(f"rule walking speed {v:.4g} m/s ({self.cfg['speed_statistic']}, median of the validation starts)")
        return v

    # stage 2: training
    def train_runs(self) -> dict[str, list[int]]:
        """{training run kind: seeds} the requested conditions need."""
        need: dict[str, list[int]] = {}
        for c in self.conditions:
            kind = TRAIN_RUN_OF.get(c)
            if kind is not None:
                need[kind] = self.seeds_of(kind)
        return need

    def seeds_of(self, kind: str) -> list[int]:
        """The seeds of a training run kind."""
        if kind == "focal":
            return list(self.cfg["focal_seeds"])
        if kind in BR_RESIDENTS:
            return list(self.cfg["br_seeds"])
        return list(self.cfg["train_seeds"])

    def residents_model(self, kind: str, seed: int) -> str | None:
        """A best-response run's residents' model: the chosen checkpoint of the learned run it pairs with
        (``br_seeds[i]`` with ``train_seeds[i]``); None for rule residents and other kinds."""
        if BR_RESIDENTS.get(kind) != "learned":
            return None
        s = self.cfg["train_seeds"][self.cfg["br_seeds"].index(seed)]
        return str(self.run_dir("learned", s) / self.select("learned", s)["checkpoint"])

    def paired_train_seed(self, kind: str, seed: int) -> int:
        """The training seed a run's rows carry: a best response among learned residents carries its residents'
        (so its rows pair with theirs); every other run its own."""
        if BR_RESIDENTS.get(kind) == "learned":
            return int(self.cfg["train_seeds"][self.cfg["br_seeds"].index(seed)])
        return int(seed)

    def run_dir(self, kind: str, seed: int) -> Path:
        return self.out / "train" / f"{kind}_s{seed}"

    def scene_extra(self, kind: str) -> dict[str, Any]:
        """The scene fields a training run kind trains and is validated with, beyond the training scene's."""
        if kind == "learned_capped":
            return {"max_speed": self.rule_speed()}
        if kind == "learned_weather":
            return dict(self.cfg["weather_training"])
        return {}

    def train_argv(self, kind: str, seed: int) -> list[str]:
        mode = train_mode(kind)
        tc = self.cfg["train"]
        mc = tc.get(mode, {})
        sc = self.scene
        argv = ["--mode", mode, "--scene", sc.get("preset", "training"), "--timesteps", str(int(mc.get("timesteps", DEFAULTS["train"]["deviants"]["timesteps"]))),
                "--seed", str(int(seed)), "--out", str(self.run_dir(kind, seed)), "--n-envs", str(int(mc.get("n_envs", 1))),
                "--decision-interval", str(float(sc.get("decision_interval", 5.0))), "--obs-norm", tc["obs_norm"],
                "--checkpoint-every", str(int(tc.get("checkpoint_every", 10))), "--no-progress"]
        if mode == "shared":
            argv += ["--workers", str(int(mc.get("workers", 1)))]
        if mode == "groups":
            argv += ["--groups", str(int(self.cfg["cross_play_groups"]))]
        if mode == "deviants":
            argv += ["--deviants", str(deviants_of(kind, self.cfg)),
                     "--residents", self.residents_model(kind, seed) or "rule"]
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

    def train(self, kinds: list[str] | None = None) -> None:
        """Train the runs of ``kinds`` (default all); best responses to learned residents need those residents'
        checkpoint choice, so :meth:`run` trains them after the others."""
        jobs = [("train", {"out": str(self.run_dir(k, s)), "argv": self.train_argv(k, s)})
                for k, seeds in self.train_runs().items() if kinds is None or k in kinds for s in seeds]
        todo = []
        for job in jobs:
            if (Path(job[1]["out"]) / "done.json").exists():
                check_same_run(Path(job[1]["out"]), job[1]["argv"])
            else:
                todo.append(job)
        self.say(f"training: {len(jobs) - len(todo)} of {len(jobs)} runs done before, {len(todo)} to run")
        self._run(todo)

    # stage 3: checkpoints chosen on validation starts
    def select(self, kind: str, seed: int) -> dict[str, Any]:
        d = self.run_dir(kind, seed)
        sel_path = d / "selection.json"
        if sel_path.exists():
            return json.loads(sel_path.read_text())
        groups = kind == "groups"  # a checkpoint of a groups run: that file of every group, chosen together
        cands = sorted(p.name for p in (d / "group_0" if groups else d).glob("model*.zip"))
        if not cands:
            raise FileNotFoundError(f"{d}: no model*.zip to choose from")
        residents, deviant = ("rule", "learned") if kind == "focal" else ("learned", None)
        n_dev = 1
        if kind in BR_RESIDENTS:
            residents, deviant, n_dev = BR_RESIDENTS[kind], "learned", deviants_of(kind, self.cfg)
        key = "reward_per_step" if deviant is None else "deviant_reward_per_step"
        res_model = self.residents_model(kind, seed)

        def job(c: str, v: int) -> tuple[str, dict[str, Any]]:
            name = f"{kind}_s{seed}_{Path(c).stem}"
            if groups:
                return self._with_models(self._episode("validation", name, v, "mixed"), self.group_models(seed, c))
            return self._episode("validation", name, v, residents, deviant, str(d / c), n_dev, res_model,
                                 **self.scene_extra(kind))

        jobs = [job(c, v) for c in cands for v in self.cfg["validation_seeds"]]
        paths = self._run(jobs)
        nv = len(self.cfg["validation_seeds"])
        scores = {c: float(np.mean([load_row(p)[key] for p in paths[i * nv:(i + 1) * nv]])) for i, c in enumerate(cands)}
        speeds = {c: [load_row(p)[self.cfg["speed_statistic"]] for p in paths[i * nv:(i + 1) * nv]]
                  for i, c in enumerate(cands)}
        best = max(cands, key=lambda c: scores[c])
        sel = {"checkpoint": best, "score_key": key, "validation_scores": scores,
               "validation_walking_speed": speeds[best], "validation_seeds": self.cfg["validation_seeds"]}
        atomic_write(sel_path, json.dumps(sel, indent=1))
        self.say(f"{kind} s{seed}: {best} chosen on the validation starts ({key} {scores[best]:.4f})")
        return sel

    def selections(self) -> dict[tuple[str, int], dict[str, Any]]:
        return {(k, s): self.select(k, s) for k, seeds in self.train_runs().items() for s in seeds}

    def train_all(self) -> dict[tuple[str, int], dict[str, Any]]:
        """Every training run and its checkpoint choice: first the runs that need no chosen residents, then the
        best responses to the learned residents."""
        first = [k for k in self.train_runs() if BR_RESIDENTS.get(k) != "learned"]
        self.train(first)
        for k in first:
            for s in self.seeds_of(k):
                self.select(k, s)
        self.train()
        return self.selections()

    # stage 4: the rule at the learned birds' walking speed
    def learned_speed(self, sels: dict) -> float:
        v = [float(np.median(sel["validation_walking_speed"])) for (k, _), sel in sels.items() if k == "learned"]
        return float(np.median(v)) if v else float("nan")

    def _speed(self, paths: list[str]) -> float:
        """The matched walking-speed statistic (config ``speed_statistic``), median over episodes."""
        return float(np.median([load_row(p)[self.cfg["speed_statistic"]] for p in paths]))

    def fast_rule_slope(self, sels: dict) -> float:
        """The rule's drive_slope whose birds walk closest to the learned birds' speed (validation starts):
        a geometric grid of ``speed_match_slopes`` slopes from the scene's to one that saturates the drive
        1 °C below the LCT, then one slope interpolated (log-log) between the two trials that bracket the
        target. Every trial is recorded; the speed need not rise monotonically with the slope."""
        m = self.measurements()
        if "rule_fast_drive_slope" in m:
            return float(m["rule_fast_drive_slope"])
        from huddle_env.envs.parallel import HuddleParallelEnv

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

    # stage 5: test episodes, on every test field
    def test_fields(self) -> dict[str, dict[str, Any]]:
        """Test field name → the scene fields its episodes change from the training scene."""
        return dict(self.cfg["test_fields"])

    def field_numerics(self, field: str) -> str:
        """The numerics preset the test field's scene matches (``huddle_env.scene.numerics_preset_of``)."""
        from huddle_env.envs.parallel import HuddleParallelEnv
        from huddle_env.scene import numerics_preset_of

        return numerics_preset_of(HuddleParallelEnv(**env_kwargs(self.scene, **self.test_fields()[field])).scene)

    def test_jobs(self, sels: dict) -> list[tuple[str, dict[str, Any]]]:
        jobs = []
        for field, changes in self.test_fields().items():
            split = f"test/{field}"
            for c in self.conditions:
                mode, residents, deviant = CONDITION_SPEC[c]
                extra: dict[str, Any] = dict(changes)
                if c == "learned_capped":
                    extra["max_speed"] = self.rule_speed()
                if c == "rule_fast":
                    extra["drive_slope"] = self.fast_rule_slope(sels)
                if mode is None:
                    jobs += [self._tag(self._episode(split, f"{c}_t-1", e, residents, deviant, None, **extra), c, -1,
                                       field) for e in self.cfg["test_seeds"]]
                    continue
                kind = TRAIN_RUN_OF[c]
                if c in ("cross_play", "learned_groups"):  # the birds in groups, each group its own policy
                    for i, s in enumerate(self.seeds_of(kind)):
                        models = (self.cross_play_models(sels, i) if c == "cross_play"
                                  else self.group_models(s, sels[(kind, s)]["checkpoint"]))
                        jobs += [self._tag(self._with_models(self._episode(split, f"{c}_t{s}", e, residents, None, None,
                                                                           **extra), models), c, int(s), field)
                                 for e in self.cfg["test_seeds"]]
                    continue
                n_dev = deviants_of(kind, self.cfg)
                for s in self.seeds_of(kind):
                    model = str(self.run_dir(kind, s) / sels[(kind, s)]["checkpoint"])
                    res_model = self.residents_model(kind, s)
                    label = self.paired_train_seed(kind, s)
                    jobs += [self._tag(self._episode(split, f"{c}_t{label}", e, residents, deviant, model, n_dev,
                                                     res_model, **extra), c, label, field)
                             for e in self.cfg["test_seeds"]]
        return jobs

    @staticmethod
    def _tag(job: tuple[str, dict[str, Any]], condition: str, train_seed: int, field: str) -> tuple[str, dict[str, Any]]:
        job[1].update(condition=condition, train_seed=int(train_seed), field=field)
        return job

    def rows(self, sels: dict) -> list[dict[str, Any]]:
        out = []
        self.failures = []
        numerics = {f: self.field_numerics(f) for f in self.test_fields()}
        for _, spec in self.test_jobs(sels):
            failed = failure_path(spec["path"])
            if not Path(spec["path"]).exists() and failed.exists():  # kept out of the tables, reported
                self.failures.append({"condition": spec["condition"], "field": spec["field"],
                                      "train_seed": spec["train_seed"], **json.loads(failed.read_text())["failed"]})
                continue
            r = completed_row(spec["path"], load_row(spec["path"]))
            ckpt = Path(spec["model"]).name if spec["model"] else "+".join(
                f"{Path(m).parent.name}/{Path(m).name}" for m in spec.get("models", []))
            out.append({"condition": spec["condition"], "field": spec["field"], "numerics": numerics[spec["field"]],
                        "train_seed": spec["train_seed"], "eval_seed": spec["seed"], "checkpoint": ckpt,
                        **{k: r.get(k, float("nan")) for k in METRICS},
                        **({"group_heat_loss_w": r["group_heat_loss_w"]} if "group_heat_loss_w" in r else {})})
        return out

    def run(self) -> list[dict[str, Any]]:
        t0 = time.perf_counter()
        check_seed_splits(self.cfg)
        check_weather_training(self.cfg)
        self.out.mkdir(parents=True, exist_ok=True)
        stored = self.out / "config.json"
        if stored.exists():
            mine, theirs = resume_views(jsonable(self.cfg), json.loads(stored.read_text()))
            diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
            if diff:
                raise ValueError(f"--out {self.out} holds a run of another config (differs in {diff}); "
                                 "resume it with that config or choose another --out")
        atomic_write(stored, json.dumps(jsonable(self.cfg), indent=1))
        if "learned_capped" in self.conditions:
            self.rule_speed()
        sels = self.train_all()
        jobs = self.test_jobs(sels)
        todo = [j for j in jobs if not episode_done(j[1])]
        self.say(f"test episodes: {len(jobs) - len(todo)} of {len(jobs)} done before, {len(todo)} to run")
        self._run(todo)
        rows = self.rows(sels)
        write_results(self, rows, sels)
        if self.failures:
            self.results.mkdir(parents=True, exist_ok=True)
            atomic_write(self.results / "failed_episodes.json", json.dumps(jsonable(self.failures), indent=1))
            for f in self.failures:
                model = f", model {f['model']}" if f["model"] else ""
                self.say(f"{f['condition']} seed {f['seed']}{model} failed: {f['error']}")
            self.say(f"{len(self.failures)} episode(s) failed; reproducers in {self.results}/failed_episodes.json")
        self.say(f"wall {time.perf_counter() - t0:.0f} s")
        return rows
