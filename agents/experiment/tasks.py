"""The experiment's tasks, each writing its own files (resumable): an episode, a training run, and the pool that runs them."""

from __future__ import annotations

import json
import os
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from agents.experiment.episodes import run_episode
from agents.train import jsonable
from huddle_env.envs.episode import EpisodeError


# ------------------------------------------------------------------ tasks (each writes its own files)
def atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def episode_done(spec: dict[str, Any]) -> bool:
    """The episode's JSON exists and was made with the same model files, env keywords and options (a retrained
    run's episodes, a test field whose scene changed, another number of deviants: they run again)."""
    path = Path(spec["path"])
    if not path.exists():
        return False
    stored = json.loads(path.read_text())["spec"]
    keys = ("env_kw", "options", "model_sha1", "resident_model_sha1", "models_sha1")
    return all(stored.get(k) == json.loads(json.dumps(jsonable(spec.get(k)))) for k in keys)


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
                          resident_model=spec.get("resident_model"), models=spec.get("models"),
                          **spec.get("options", {}))
    except EpisodeError as err:  # recorded with its reproducer; the other episodes go on
        record = {"seed": int(spec["seed"]), "residents": spec["residents"], "deviant": spec.get("deviant"),
                  "model": spec.get("model") or "", "decision": int(err.episode.decisions),
                  "time_s": float(getattr(err.cause, "time", float("nan"))),
                  "error": f"{type(err.cause).__name__}: {err.cause}", "env_kw": spec["env_kw"]}
        atomic_write(failed, json.dumps({"spec": jsonable(meta), "failed": jsonable(record)}))
        return str(path)
    failed.unlink(missing_ok=True)
    np.savez_compressed(path.with_suffix(".npz"), **res["arrays"])
    atomic_write(path, json.dumps({"spec": jsonable(meta), "row": res["row"], "series": res["series"]}))
    return str(path)


def failure_path(path: str | Path) -> Path:
    """Where a failed episode's reproducer is kept, beside the episode's JSON."""
    path = Path(path)
    return path.with_name(path.stem + ".failed.json")


def train_task(spec: dict[str, Any]) -> str:
    """Train one run unless ``done.json`` exists in its folder (a folder without it is trained afresh)."""
    from agents import train

    out = Path(spec["out"])
    done = out / "done.json"
    if done.exists():
        return str(out)
    if out.exists():
        shutil.rmtree(out)
    t0 = time.perf_counter()
    cfg = train.main(spec["argv"])
    wall = time.perf_counter() - t0
    atomic_write(done, json.dumps({"argv": spec["argv"], "wall_s": wall, "timesteps_done": cfg.get("timesteps_done"),
                                    "agent_steps_per_s": cfg.get("agent_steps_per_s")}, indent=1))
    return str(out)


def call_task(job: tuple[str, dict[str, Any]]) -> str:
    name, spec = job
    return {"episode": episode_task, "train": train_task}[name](spec)


def run_tasks(jobs: list[tuple[str, dict[str, Any]]], n_jobs: int) -> list[str]:
    """Run the tasks (each skips itself if done) in this process or in ``n_jobs`` spawned processes."""
    if not jobs:
        return []
    if n_jobs <= 1 or len(jobs) == 1:
        return [call_task(j) for j in jobs]
    import multiprocessing as mp

    from huddle_env import threads

    k = min(n_jobs, len(jobs))  # each process its share of the cores (huddle_env.threads)
    with ProcessPoolExecutor(max_workers=k, mp_context=mp.get_context("spawn"), initializer=threads.set_threads,
                             initargs=(threads.share(k),)) as ex:
        return list(ex.map(call_task, jobs))


def sha1_of(path: str | Path) -> str:
    import hashlib

    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


def load_row(path: str | Path) -> dict[str, Any]:
    """The outcome row of a finished episode; a ValueError naming its reproducer if the episode failed."""
    path = Path(path)
    failed = failure_path(path)
    if not path.exists() and failed.exists():
        error = json.loads(failed.read_text())["failed"]["error"]
        raise ValueError(f"the episode {path.name} failed ({error}); its reproducer is {failed}")
    return json.loads(path.read_text())["row"]
