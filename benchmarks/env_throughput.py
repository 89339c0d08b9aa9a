"""Environment throughput: agent-steps per second with the rule's and with random actions, and where a decision's time goes.

    python benchmarks/env_throughput.py                    # every configuration, 3 repeats, then the breakdown
    python benchmarks/env_throughput.py --repeats 5 --steps 60

Configurations (the training scene: 30 penguins, 40 m × 20 m at Δ = 0.5 m, decision interval 5 s, with its
default ``numerics="training"`` and, for comparison, ``numerics="fast"``; the paper scene: 200 penguins,
100 m × 50 m), each with two policies:

* ``rule`` — the article's rule from each bird's observation (``observations.rule_action``, evaluated in the
  timed loop: a policy's own cost);
* ``random`` — uniform random drives (drawn before timing): every bird moves, every wind refresh fires.

* ``parallel`` — :class:`HuddleParallelEnv` through its PettingZoo dict API;
* ``vector B=k`` — :class:`HuddleVectorEnv` with ``k`` episodes in this process (array API);
* ``vector B=k, W=2`` — the same over 2 worker processes (both cores);
* ``sb3 B=k, W=2`` — :class:`agents.vec_env.HuddleArrayVecEnv`, what PPO steps (per-agent info dicts included).

Each repeat is a fresh process (numba's cache warm; one numba thread) that
builds the env, resets it with seed 0, takes 7 untimed decisions (35 s: one wind refresh,
so every kernel is loaded from numba's cache before timing), then times
``--steps`` decisions of the policy. Reported: agent-steps per wall
second (median and range over the repeats) and, for the in-process
configurations, per CPU second of that process. The breakdown times one
in-process training env decision by decision with timers around the solvers'
entry points, per policy; "env and Python glue" is the rest of the decision, and "env layer over the physics"
is everything outside ``Simulation.steps`` over what is inside it.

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

#: (label, kind, scene, numerics, penguins, episodes, workers); numerics None: the scene's default
CONFIGS = [
    ("parallel", "parallel", "training", None, 30, 1, 1),
    ("vector B=1", "vector", "training", None, 30, 1, 1),
    ("vector B=8", "vector", "training", None, 30, 8, 1),
    ("vector B=8, W=2", "vector", "training", None, 30, 8, 2),
    ("vector B=8, W=2", "vector", "training", "fast", 30, 8, 2),
    ("sb3 B=8, W=2", "sb3", "training", None, 30, 8, 2),
    ("parallel", "parallel", "paper", None, 200, 1, 1),
    ("vector B=2, W=2", "vector", "paper", None, 200, 2, 2),
]
POLICIES = ("rule", "random")


def one(spec: dict) -> dict:
    """Child process: build, warm up, time ``steps`` decisions of the policy."""
    from huddle_env.observations import rule_action

    kind, scene, n, b, w, steps, policy = (spec[k] for k in ("kind", "scene", "n", "b", "w", "steps", "policy"))
    kw = dict(scene=scene, n_penguins=n, decision_interval=5.0, max_cycles=10 ** 6)
    if spec.get("numerics"):
        kw["numerics"] = spec["numerics"]
    rng = np.random.default_rng(0)
    rand = rng.uniform(-1, 1, (steps + WARM, b * n, 2)).astype(np.float32)
    if kind == "parallel":
        from huddle_env.penguin_env import HuddleParallelEnv

        env = HuddleParallelEnv(**kw)
        names = env.possible_agents
        state = {"obs": env.reset(seed=0)[0]}

        def step(k):
            if policy == "rule":
                act = rule_action(np.stack([state["obs"][a] for a in names]), env.scene.behaviour)
            else:
                act = rand[k]
            state["obs"] = env.step({a: act[i] for i, a in enumerate(names)})[0]
        close = env.close
    elif kind == "vector":
        from huddle_env.vector import HuddleVectorEnv

        env = HuddleVectorEnv(b, num_workers=w, **kw)
        behaviour = env.scene.behaviour
        state = {"obs": env.reset(seed=0)[0]}

        def step(k):
            act = (rule_action(state["obs"].reshape(-1, 10), behaviour) if policy == "rule" else rand[k]).reshape(b, n, 2)
            state["obs"] = env.step(act)[0]
        close = env.close
    else:
        from agents.vec_env import HuddleArrayVecEnv

        env = HuddleArrayVecEnv(b, num_workers=w, **kw)
        behaviour = env.vector.scene.behaviour
        env.seed(0)
        state = {"obs": env.reset()}

        def step(k):
            env.step_async(rule_action(state["obs"], behaviour) if policy == "rule" else rand[k])
            state["obs"] = env.step_wait()[0]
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


def breakdown(steps: int, policy: str, numerics: str | None) -> dict:
    """Child process: one training env, timers around the solvers' entry points (s per decision)."""
    from huddle_env import observations, simulation
    from huddle_env.bodies import BodyIntegrator
    from huddle_env.heat import HeatSolver
    from huddle_env.observations import rule_action
    from huddle_env.penguin_env import HuddleParallelEnv
    from huddle_env.wind import WindSolver

    spent: dict[str, float] = {}
    outer: dict[str, float] = {}
    time_calls(outer, simulation.Simulation, "steps", "physics")
    time_calls(spent, WindSolver, "advance", "wind: time-marching after a refresh")
    time_calls(spent, WindSolver, "settle", "wind: leak-damping passes")
    time_calls(spent, WindSolver, "set_solid", "wind: new obstacle mask")
    time_calls(spent, HeatSolver, "advance", "heat: air temperature step")
    time_calls(spent, simulation, "deposit_heat", "heat: deposit")
    time_calls(spent, BodyIntegrator, "advance", "bodies: sub-steps")
    time_calls(spent, simulation.Simulation, "_update_exposure", "exposure: sampling, wind chill, heat loss")
    time_calls(spent, simulation, "solid_fraction", "solid fraction")
    time_calls(spent, observations, "build_observations", "observations")
    kw = {} if numerics is None else {"numerics": numerics}
    env = HuddleParallelEnv(scene="training", decision_interval=5.0, max_cycles=10 ** 6, **kw)
    obs = env.reset_arrays(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps + WARM, 30, 2)).astype(np.float32)
    b = env.scene.behaviour
    for k in range(WARM):
        obs = env.step_arrays(rule_action(obs, b) if policy == "rule" else acts[k])[0]
    refreshes, skipped = env.sim.wind_refreshes, env.sim.wind_refreshes_skipped
    spent.clear()
    outer.clear()
    total = 0.0
    for k in range(steps):
        act = rule_action(obs, b) if policy == "rule" else acts[WARM + k]  # the policy is not timed here
        t0 = time.perf_counter()
        obs = env.step_arrays(act)[0]
        total += time.perf_counter() - t0
    out = {k: v / steps for k, v in spent.items()}
    out["env and Python glue (the rest)"] = (total - sum(spent.values())) / steps
    out["total"] = total / steps
    out["env layer over the physics"] = (total - outer["physics"]) / outer["physics"]
    out["refreshes"] = env.sim.wind_refreshes - refreshes
    out["skipped"] = env.sim.wind_refreshes_skipped - skipped
    return out


def child(spec: dict) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)], capture_output=True, text=True,
                         env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{spec} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


#: the breakdowns: (policy, numerics of the training scene; None: its default)
BREAKDOWNS = [("rule", None), ("random", None), ("rule", "fast"), ("random", "fast")]


def _numerics_name(scene: str, numerics: str | None) -> str:
    return numerics or ("training" if scene == "training" else "converged")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="fresh processes per configuration (default 3)")
    ap.add_argument("--steps", type=int, default=42, help="decisions timed per repeat (default 42: 7 wind refreshes)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        spec = json.loads(args.child)
        print(json.dumps(breakdown(spec["steps"], spec["policy"], spec["numerics"]) if spec["kind"] == "breakdown"
                         else one(spec)))
        return
    load0 = os.getloadavg()[0]
    t_start = time.perf_counter()
    rows = []
    for rep in range(args.repeats):  # interleaved: slow drifts of the machine's load hit every configuration
        for label, kind, scene, numerics, n, b, w in CONFIGS:
            for policy in POLICIES:
                r = child({"kind": kind, "scene": scene, "numerics": numerics, "n": n, "b": b, "w": w,
                           "steps": args.steps, "policy": policy})
                rows.append({"label": label, "scene": scene, "numerics": _numerics_name(scene, numerics),
                             "policy": policy, "n": n, "b": b, "w": w, "repeat": rep, **r})
                print(f"{scene:8s} {rows[-1]['numerics']:8s} {label:18s} {policy:6s} repeat {rep}: "
                      f"{r['per_wall_s']:8.0f} agent-steps/wall-s", flush=True)
    parts = {(pol, _numerics_name("training", nm)): child({"kind": "breakdown", "steps": args.steps, "policy": pol,
                                                          "numerics": nm}) for pol, nm in BREAKDOWNS}
    write(rows, parts, args, time.perf_counter() - t_start, (load0, os.getloadavg()[0]))


def write(rows, parts, args, wall_total, load) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "env_throughput.csv", rows)
    lines = ["# Environment throughput (`python benchmarks/env_throughput.py`)", "",
             f"{machine()}, shared with other work (the figures are noisy: compare rows of this run only); "
             f"{args.repeats} fresh processes per configuration and policy (interleaved), {args.steps} decisions "
             f"timed in each (5 s of simulated time each); one numba thread per process; load average "
             f"before / after {load[0]:.1f} / {load[1]:.1f}; whole benchmark {wall_total / 60:.1f} min.", "",
             "| scene | numerics | configuration | policy | episodes | processes | agent-steps / wall s (median, range) "
             "| agent-steps / CPU s (median) | vs `parallel` (median of per-repeat ratios) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, kind, scene, numerics, n, b, w in CONFIGS:
        nm = _numerics_name(scene, numerics)
        for policy in POLICIES:
            rs = [r for r in rows if r["label"] == label and r["scene"] == scene and r["numerics"] == nm
                  and r["policy"] == policy]
            base = {r["repeat"]: r["per_wall_s"] for r in rows if r["label"] == "parallel" and r["scene"] == scene
                    and r["policy"] == policy and r["numerics"] == _numerics_name(scene, None)}
            walls = [r["per_wall_s"] for r in rs]
            cpus = [r["per_cpu_s"] for r in rs if r["per_cpu_s"] == r["per_cpu_s"]]
            ratio = statistics.median(r["per_wall_s"] / base[r["repeat"]] for r in rs)
            lines.append(f"| {scene} ({n}) | {nm} | {label} | {policy} | {b} | {w} | {statistics.median(walls):.0f} "
                         f"({min(walls):.0f}–{max(walls):.0f}) | "
                         f"{f'{statistics.median(cpus):.0f}' if cpus else '–'} | {ratio:.2f}× |")
    keys = list(parts)
    names = sorted({k for p in parts.values() for k in p} - {"total", "env layer over the physics", "refreshes", "skipped"},
                   key=lambda k: -parts[keys[0]].get(k, 0.0))
    lines += ["", "## Where a decision goes (training scene, one env in this process, array API; ms per decision)", "",
              "5 coupling steps of 1 s; the wind refreshes (every 30 s, i.e. every 6th decision, unless skipped) "
              "averaged in; the policy's own time is not counted here.", "",
              "| part | " + " | ".join(f"{pol}, {nm}" for pol, nm in keys) + " |",
              "|---|" + "---|" * len(keys)]
    for k in names:
        lines.append(f"| {k} | " + " | ".join(f"{parts[c].get(k, 0.0) * 1e3:.3f} ({parts[c].get(k, 0.0) / parts[c]['total']:.0%})"
                                            for c in keys) + " |")
    lines.append("| **total** | " + " | ".join(f"**{parts[c]['total'] * 1e3:.3f}**" for c in keys) + " |")
    lines.append("| env layer over the physics (outside `Simulation.steps` / inside) | "
                 + " | ".join(f"{parts[c]['env layer over the physics']:.0%}" for c in keys) + " |")
    lines.append("| wind refreshes done / skipped in the timed decisions | "
                 + " | ".join(f"{parts[c]['refreshes']} / {parts[c]['skipped']}" for c in keys) + " |")
    text = "\n".join(lines) + "\n"
    (RESULTS / "env_throughput.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
