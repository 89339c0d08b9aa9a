"""Environment throughput: agent-steps per second with random actions, and where a decision's time goes.

    python benchmarks/env_throughput.py                    # every configuration, 3 repeats, then the breakdown
    python benchmarks/env_throughput.py --repeats 5 --steps 60

Configurations (the training scene: 30 penguins, 40 m × 20 m at Δ = 0.5 m,
decision interval 5 s; the paper scene: 200 penguins, 100 m × 50 m):

* ``parallel`` — :class:`HuddleParallelEnv` through its PettingZoo dict API;
* ``vector B=k`` — :class:`HuddleVectorEnv` with ``k`` episodes in this process (array API);
* ``vector B=k, W=2`` — the same over 2 worker processes (both cores);
* ``sb3 B=k, W=2`` — :class:`agents.vec_env.HuddleArrayVecEnv`, what PPO steps (per-agent info dicts included).

Each repeat is a fresh process (numba's cache warm; one numba thread) that
builds the env, resets it with seed 0, takes 7 untimed decisions (35 s: one wind refresh,
so every kernel is loaded from numba's cache before timing), then times
``--steps`` decisions of uniform random actions. Reported: agent-steps per wall
second (median and range over the repeats) and, for the in-process
configurations, per CPU second of that process. The breakdown times one
in-process training env decision by decision with timers around the solvers'
entry points; "env and Python glue" is the rest of the decision.

Writes ``benchmarks/results/env_throughput.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import time_calls, write_rows  # noqa: E402

#: untimed decisions first (35 s of simulated time: past the first wind refresh at 30 s)
WARM = 7

#: (label, kind, scene, penguins, episodes, workers)
CONFIGS = [
    ("parallel", "parallel", "training", 30, 1, 1),
    ("vector B=1", "vector", "training", 30, 1, 1),
    ("vector B=8", "vector", "training", 30, 8, 1),
    ("vector B=8, W=2", "vector", "training", 30, 8, 2),
    ("sb3 B=8, W=2", "sb3", "training", 30, 8, 2),
    ("parallel", "parallel", "paper", 200, 1, 1),
    ("vector B=2, W=2", "vector", "paper", 200, 2, 2),
]


def one(spec: dict) -> dict:
    """Child process: build, warm up, time ``steps`` decisions."""
    kind, scene, n, b, w, steps = (spec[k] for k in ("kind", "scene", "n", "b", "w", "steps"))
    kw = dict(scene=scene, n_penguins=n, decision_interval=5.0, max_cycles=10 ** 6)
    rng = np.random.default_rng(0)
    if kind == "parallel":
        from huddle_env.penguin_env import HuddleParallelEnv

        env = HuddleParallelEnv(**kw)
        env.reset(seed=0)
        acts = rng.uniform(-1, 1, (steps + WARM, n, 2)).astype(np.float32)
        names = env.possible_agents

        def step(k):
            env.step({a: acts[k, i] for i, a in enumerate(names)})
        close = env.close
    elif kind == "vector":
        from huddle_env.vector import HuddleVectorEnv

        env = HuddleVectorEnv(b, num_workers=w, **kw)
        env.reset(seed=0)
        acts = rng.uniform(-1, 1, (steps + WARM, b, n, 2)).astype(np.float32)

        def step(k):
            env.step(acts[k])
        close = env.close
    else:
        from agents.vec_env import HuddleArrayVecEnv

        env = HuddleArrayVecEnv(b, num_workers=w, **kw)
        env.seed(0)
        env.reset()
        acts = rng.uniform(-1, 1, (steps + WARM, b * n, 2)).astype(np.float32)

        def step(k):
            env.step(acts[k])
        close = env.close
    for k in range(WARM):
        step(k)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        step(WARM + k)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    close()
    agent_steps = steps * b * n
    return {"wall_s": wall, "cpu_s": cpu, "per_wall_s": agent_steps / wall,
            "per_cpu_s": agent_steps / cpu if w == 1 else float("nan")}


def breakdown(steps: int) -> dict:
    """Child process: one training env, timers around the solvers' entry points (s per decision)."""
    from huddle_env import observations, simulation
    from huddle_env.bodies import BodyIntegrator
    from huddle_env.heat import HeatSolver
    from huddle_env.penguin_env import HuddleParallelEnv
    from huddle_env.wind import WindSolver

    spent: dict[str, float] = {}

    time_calls(spent, WindSolver, "advance", "wind: time-marching after a refresh")
    time_calls(spent, WindSolver, "settle", "wind: leak-damping passes")
    time_calls(spent, WindSolver, "set_solid", "wind: new obstacle mask")
    time_calls(spent, HeatSolver, "advance", "heat: air temperature step")
    time_calls(spent, simulation, "deposit_heat", "heat: deposit")
    time_calls(spent, BodyIntegrator, "advance", "bodies: sub-steps")
    time_calls(spent, simulation.Simulation, "_update_exposure", "exposure: sampling, wind chill, heat loss")
    time_calls(spent, simulation, "solid_fraction", "solid fraction")
    time_calls(spent, observations, "build_observations", "observations")
    env = HuddleParallelEnv(scene="training", decision_interval=5.0, max_cycles=10 ** 6)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps + WARM, 30, 2)).astype(np.float32)
    for k in range(WARM):
        env.step_arrays(acts[k])
    spent.clear()
    t0 = time.perf_counter()
    for k in range(steps):
        env.step_arrays(acts[WARM + k])
    total = time.perf_counter() - t0
    out = {k: v / steps for k, v in spent.items()}
    out["env and Python glue (the rest)"] = (total - sum(spent.values())) / steps
    out["total"] = total / steps
    return out


def child(spec: dict) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)], capture_output=True, text=True,
                         env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{spec} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="fresh processes per configuration (default 3)")
    ap.add_argument("--steps", type=int, default=42, help="decisions timed per repeat (default 42: 7 wind refreshes)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        spec = json.loads(args.child)
        print(json.dumps(breakdown(spec["steps"]) if spec["kind"] == "breakdown" else one(spec)))
        return
    load0 = os.getloadavg()[0]
    t_start = time.perf_counter()
    rows = []
    for rep in range(args.repeats):  # interleaved: slow drifts of the machine's load hit every configuration
        for label, kind, scene, n, b, w in CONFIGS:
            r = child({"kind": kind, "scene": scene, "n": n, "b": b, "w": w, "steps": args.steps})
            rows.append({"label": label, "scene": scene, "n": n, "b": b, "w": w, "repeat": rep, **r})
            print(f"{scene:8s} {label:18s} repeat {rep}: {r['per_wall_s']:8.0f} agent-steps/wall-s", flush=True)
    parts = child({"kind": "breakdown", "steps": args.steps})
    write(rows, parts, args, time.perf_counter() - t_start, (load0, os.getloadavg()[0]))


def write(rows, parts, args, wall_total, load) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "env_throughput.csv", rows)
    lines = ["# Environment throughput (`python benchmarks/env_throughput.py`)", "",
             f"{machine()}; {args.repeats} fresh processes per configuration (interleaved), {args.steps} decisions "
             f"timed in each (5 s of simulated time each, random actions); one numba thread per process; load average "
             f"before / after {load[0]:.1f} / {load[1]:.1f}; whole benchmark {wall_total / 60:.1f} min.", "",
             "| scene | configuration | episodes | processes | agent-steps / wall s (median, range) "
             "| agent-steps / CPU s (median) | vs `parallel` (median of per-repeat ratios) |",
             "|---|---|---|---|---|---|---|"]
    for label, kind, scene, n, b, w in CONFIGS:
        rs = [r for r in rows if r["label"] == label and r["scene"] == scene]
        base = {r["repeat"]: r["per_wall_s"] for r in rows if r["label"] == "parallel" and r["scene"] == scene}
        walls = [r["per_wall_s"] for r in rs]
        cpus = [r["per_cpu_s"] for r in rs if r["per_cpu_s"] == r["per_cpu_s"]]
        ratio = statistics.median(r["per_wall_s"] / base[r["repeat"]] for r in rs)
        lines.append(f"| {scene} ({n}) | {label} | {b} | {w} | {statistics.median(walls):.0f} "
                     f"({min(walls):.0f}–{max(walls):.0f}) | {statistics.median(cpus):.0f} | {ratio:.2f}× |"
                     if cpus else
                     f"| {scene} ({n}) | {label} | {b} | {w} | {statistics.median(walls):.0f} "
                     f"({min(walls):.0f}–{max(walls):.0f}) | – | {ratio:.2f}× |")
    total = parts["total"]
    lines += ["", "## Where a decision goes (training scene, one env in this process, array API)", "",
              f"{total * 1e3:.2f} ms per decision (5 coupling steps of 1 s; a wind refresh every 30 s, i.e. every "
              "6th decision, is averaged in).", "", "| part | ms per decision | share |", "|---|---|---|"]
    for k, v in sorted(parts.items(), key=lambda kv: -kv[1]):
        if k != "total":
            lines.append(f"| {k} | {v * 1e3:.3f} | {v / total:.0%} |")
    text = "\n".join(lines) + "\n"
    (RESULTS / "env_throughput.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
