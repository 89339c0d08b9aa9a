"""The experiment's command line: the scene pilot, the cost estimate and the protocol run."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluate import write_csv
from agents.experiment.config import TRAIN_RUN_OF, check_seed_splits, env_kwargs, load_config
from agents.experiment.episodes import run_episode
from agents.experiment.protocol import Protocol
from agents.experiment.tasks import atomic_write, load_row, run_tasks
from huddle_env.errors import NumericalInstabilityError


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
    from huddle_env.envs.parallel import HuddleParallelEnv

    rows = []
    for (name, s), path in zip(names, paths):
        r = load_row(path)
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
    write_csv(res / f"{cfg['name']}_scene_pilot.csv", rows, cols)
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
    atomic_write(res / f"{cfg['name']}_scene_pilot.md", "\n".join(lines) + "\n")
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

    from agents import train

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
    write_csv(res / f"{cfg['name']}_compute.csv", rows, cols)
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
    atomic_write(res / f"{cfg['name']}_compute.md", "\n".join(lines) + "\n")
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
        from huddle_env import threads

        threads.current()  # $HUDDLE_ENV_THREADS checked before anything runs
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
    except KeyboardInterrupt:
        from huddle_env.tools.cli import interrupted

        interrupted("experiment", "finished episodes are kept; run the same command again to resume")
    if p.failures:
        print(f"experiment: wrote {p.results}/{cfg['name']}.csv ({len(rows)} rows) without "
              f"{len(p.failures)} failed episode(s) (failed_episodes.json)", file=sys.stderr)
        raise SystemExit(1)
    print(f"experiment: wrote {p.results}/{cfg['name']}.csv ({len(rows)} rows), {cfg['name']}.md, figures")
    return rows
