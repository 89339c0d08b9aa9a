"""Environment throughput: agent-steps per second with the rule's and with random actions, and where a decision's time goes.

    python benchmarks/env_throughput.py                    # every configuration, 3 repeats, then the breakdown
    python benchmarks/env_throughput.py --repeats 5 --steps 60

Configurations (the training scene: 30 penguins, 40 m × 20 m at Δ = 0.5 m, decision interval 5 s, with its
default ``numerics="quick"`` and, for comparison, ``numerics="fast"``; the paper scene: 200 penguins,
100 m × 50 m), each with two policies:

* ``rule`` — the article's rule from each bird's observation (``observations.article_rule_action``, evaluated in the
  timed loop: a policy's own cost);
* ``random`` — uniform random drives (drawn before timing): every bird moves, every wind refresh fires.

* ``parallel`` — :class:`HuddleParallelEnv` through its PettingZoo dict API;
* ``vector B=k`` — :class:`HuddleVectorEnv` with ``k`` episodes in this process (array API);
* ``vector B=k, W=2`` — the same over 2 worker processes (both cores);
* ``sb3 B=k, W=2`` — :class:`agents.vec_env.SB3HuddleVecEnv`, what PPO steps (per-agent info dicts included);
* ``ppo B=k, W=2`` — Stable-Baselines3 PPO learning on that env as ``agents.train`` builds it (its running
  normaliser, PPO's shared-mode defaults: 64 steps per sub-env a rollout, 10 epochs of 4 minibatches, two
  tanh layers of 64, one torch thread): one untimed rollout and update, then ``--ppo-rollouts`` timed, updates
  included, with where the wall time goes (the vector env's step, the SB3 adapter and wrappers, the policy's
  forward passes and the rollout buffer, the gradient updates).

Each repeat is a fresh process (numba's cache warm; one numba thread) that
builds the env, resets it with seed 0, takes 7 untimed decisions (35 s: one wind refresh,
so every kernel is loaded from numba's cache before timing), then times
``--steps`` decisions of the policy. Reported: agent-steps per wall
second (median and range over the repeats) and, for the in-process
configurations, per CPU second of that process, and for those with workers per CPU second of the parent and
its workers together (read from ``/proc``: what a loaded machine's wall time hides). The breakdown times one
in-process training env decision by decision with timers (CPU time of that process) around the solvers'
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

#: the breakdown's clock: this process's CPU time
CPU = time.process_time

#: untimed decisions first (35 s of simulated time: past the first wind refresh at 30 s)
WARM = 7

#: (label, kind, scene, numerics, penguins, episodes, workers); numerics None: the scene's default
CONFIGS = [
    ("parallel", "parallel", "training", None, 30, 1, 1),
    ("vector B=1", "vector", "training", None, 30, 1, 1),
    ("vector B=8", "vector", "training", None, 30, 8, 1),
    ("vector B=8, W=2", "vector", "training", None, 30, 8, 2),
    ("vector B=8, W=2", "vector", "training", "fast", 30, 8, 2),
    ("vector B=16, W=2", "vector", "training", None, 30, 16, 2),
    ("sb3 B=8, W=2", "sb3", "training", None, 30, 8, 2),
    ("parallel", "parallel", "paper", None, 200, 1, 1),
    ("vector B=2, W=2", "vector", "paper", None, 200, 2, 2),
]
POLICIES = ("rule", "random")


def one(spec: dict) -> dict:
    """Child process: build, warm up, time ``steps`` decisions of the policy."""
    from huddle_env.envs.observations import article_rule_action

    kind, scene, n, b, w, steps, policy = (spec[k] for k in ("kind", "scene", "n", "b", "w", "steps", "policy"))
    kw = dict(scene=scene, n_penguins=n, decision_interval=5.0, max_cycles=10 ** 6)
    if spec.get("numerics"):
        kw["numerics"] = spec["numerics"]
    rng = np.random.default_rng(0)
    rand = rng.uniform(-1, 1, (steps + WARM, b * n, 2)).astype(np.float32)
    if kind == "parallel":
        from huddle_env.envs.parallel import HuddleParallelEnv

        env = HuddleParallelEnv(**kw)
        names = env.possible_agents
        state = {"obs": env.reset(seed=0)[0]}

        def step(k):
            if policy == "rule":
                act = article_rule_action(np.stack([state["obs"][a] for a in names]), env.scene.behaviour)
            else:
                act = rand[k]
            state["obs"] = env.step({a: act[i] for i, a in enumerate(names)})[0]
        close = env.close
    elif kind == "vector":
        from huddle_env.envs.vector import HuddleVectorEnv

        env = HuddleVectorEnv(b, num_workers=w, **kw)
        behaviour = env.scene.behaviour
        state = {"obs": env.reset(seed=0)[0]}

        def step(k):
            act = (article_rule_action(state["obs"].reshape(-1, 10), behaviour) if policy == "rule" else rand[k]).reshape(b, n, 2)
            state["obs"] = env.step(act)[0]
        close = env.close
    else:
        from agents.vec_env import SB3HuddleVecEnv

        env = SB3HuddleVecEnv(b, num_workers=w, **kw)
        behaviour = env.vector.scene.behaviour
        env.seed(0)
        state = {"obs": env.reset()}

        def step(k):
            env.step_async(article_rule_action(state["obs"], behaviour) if policy == "rule" else rand[k])
            state["obs"] = env.step_wait()[0]
        close = env.close
    for k in range(WARM):
        step(k)
    pids = _worker_pids(env)
    w0 = _cpu_of(pids)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        step(WARM + k)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    workers_cpu = _cpu_of(pids) - w0
    close()
    agent_steps = steps * b * n
    return {"wall_s": wall, "cpu_s": cpu, "workers_cpu_s": workers_cpu, "per_wall_s": agent_steps / wall,
            "per_cpu_s": agent_steps / (cpu + workers_cpu) if workers_cpu == workers_cpu else float("nan")}


def _worker_pids(env) -> list[int]:
    """The worker processes' ids of a vector env (a HuddleVectorEnv, or an SB3 adapter or wrapper over one)."""
    while not hasattr(env, "_procs"):
        env = getattr(env, "vector", None) or getattr(env, "venv", None)
        if env is None:
            return []
    return [p.pid for p in env._procs]


def _cpu_of(pids: list[int]) -> float:
    """CPU seconds (user + system) the processes have used so far (Linux ``/proc``; NaN elsewhere)."""
    total = 0.0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return float("nan")
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def ppo(spec: dict) -> dict:
    """Child process: SB3 PPO on the training scene as ``agents.train`` builds it; one untimed rollout and
    update, then ``rollouts`` timed, with the wall time of each part (s)."""
    from stable_baselines3 import PPO

    from agents.train import LOG_STD_INIT, NET_ARCH, PPO_DEFAULTS, build_vec_env, configure_determinism

    b, w, rollouts = spec["b"], spec["w"], spec["rollouts"]
    configure_determinism(0)
    hp = dict(PPO_DEFAULTS["shared"])
    kw = dict(scene=spec["scene"], n_penguins=spec["n"], decision_interval=5.0, max_cycles=10 ** 6)
    venv, _ = build_vec_env("shared", kw, b, "running", hp["gamma"], workers=w)
    hp["batch_size"] = hp["n_steps"] * venv.num_envs // hp.pop("n_minibatches")
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", verbose=0,
                policy_kwargs=dict(net_arch=NET_ARCH, log_std_init=LOG_STD_INIT), **hp)
    rollout = hp["n_steps"] * venv.num_envs
    model.learn(rollout)  # untimed: the first rollout (numba's cache loaded, the first wind refreshes) and update
    spent: dict[str, float] = {}
    time_calls(spent, model, "collect_rollouts", "rollout")
    time_calls(spent, model, "train", "updates")
    time_calls(spent, venv, "step_wait", "env")
    time_calls(spent, _vector_of(venv), "step", "vector")
    pids = _worker_pids(venv)
    w0 = _cpu_of(pids)
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(rollouts * rollout, reset_num_timesteps=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    workers_cpu = _cpu_of(pids) - w0
    venv.close()
    steps = rollouts * rollout
    return {"wall_s": wall, "cpu_s": cpu, "workers_cpu_s": workers_cpu, "per_wall_s": steps / wall,
            "per_cpu_s": steps / (cpu + workers_cpu) if workers_cpu == workers_cpu else float("nan"),
            "agent_steps": steps, "n_steps": hp["n_steps"], "batch_size": hp["batch_size"], "n_epochs": hp["n_epochs"],
            "vector_s": spent["vector"], "adapter_s": spent["env"] - spent["vector"],
            "policy_buffer_s": spent["rollout"] - spent["env"], "updates_s": spent["updates"],
            "other_s": wall - spent["rollout"] - spent["updates"]}


def _vector_of(venv):
    """The HuddleVectorEnv under SB3's wrappers and the adapter."""
    while not hasattr(venv, "vector"):
        venv = venv.venv
    return venv.vector


def breakdown(steps: int, policy: str, numerics: str | None) -> dict:
    """Child process: one training env, timers around the solvers' entry points (CPU s of this process per
    decision: the time other work takes on a loaded machine is not counted)."""
    from huddle_env.colony.bodies import BodyIntegrator
    from huddle_env.envs import observations
    from huddle_env.envs.observations import article_rule_action
    from huddle_env.envs.parallel import HuddleParallelEnv
    from huddle_env.flow.heat import HeatSolver
    from huddle_env.flow.wind import WindSolver
    from huddle_env.sim import simulation

    spent: dict[str, float] = {}
    outer: dict[str, float] = {}
    time_calls(outer, simulation.Simulation, "steps", "physics", CPU)
    time_calls(spent, WindSolver, "advance", "wind: time-marching after a refresh", CPU)
    time_calls(spent, WindSolver, "settle", "wind: leak-damping passes", CPU)
    time_calls(spent, WindSolver, "set_solid", "wind: new obstacle mask", CPU)
    time_calls(spent, HeatSolver, "advance", "heat: air temperature step", CPU)
    time_calls(spent, simulation, "deposit_heat", "heat: deposit", CPU)
    time_calls(spent, BodyIntegrator, "advance_checked", "bodies: sub-steps", CPU)
    time_calls(spent, simulation.Simulation, "_update_exposure", "exposure: sampling, wind chill, heat loss", CPU)
    time_calls(spent, simulation, "solid_fraction", "solid fraction", CPU)
    time_calls(spent, observations, "build_observations", "observations", CPU)
    kw = {} if numerics is None else {"numerics": numerics}
    env = HuddleParallelEnv(scene="training", decision_interval=5.0, max_cycles=10 ** 6, **kw)
    obs = env.reset_arrays(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps + WARM, 30, 2)).astype(np.float32)
    b = env.scene.behaviour
    for k in range(WARM):
        obs = env.step_arrays(article_rule_action(obs, b) if policy == "rule" else acts[k])[0]
    refreshes, skipped = env.sim.wind_refreshes, env.sim.wind_refreshes_skipped
    spent.clear()
    outer.clear()
    total = 0.0
    rest = slow = 0
    for k in range(steps):
        act = article_rule_action(obs, b) if policy == "rule" else acts[WARM + k]  # the policy is not timed here
        t0 = CPU()
        obs = env.step_arrays(act)[0]
        total += CPU() - t0
        speed = np.hypot(env.sim.velocities[:, 0], env.sim.velocities[:, 1])
        rest += int(np.count_nonzero(speed == 0.0))
        slow += int(np.count_nonzero(speed < 1e-3))
    out = {k: v / steps for k, v in spent.items()}
    out["env and Python glue (the rest)"] = (total - sum(spent.values())) / steps
    out["total"] = total / steps
    out["env layer over the physics"] = (total - outer["physics"]) / outer["physics"]
    out["refreshes"] = env.sim.wind_refreshes - refreshes
    out["skipped"] = env.sim.wind_refreshes_skipped - skipped
    out["at_rest"] = rest / (steps * env.sim.n_penguins)
    out["slow"] = slow / (steps * env.sim.n_penguins)
    return out


def child(spec: dict) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)], capture_output=True, text=True,
                         env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{spec} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


#: PPO learning (label, scene, penguins, episodes, workers), the scene's default numerics
PPO_CONFIGS = [("ppo B=8, W=2", "training", 30, 8, 2)]

#: the breakdowns: (policy, numerics of the training scene; None: its default)
BREAKDOWNS = [("rule", None), ("random", None), ("rule", "fast"), ("random", "fast")]


def _numerics_name(scene: str, numerics: str | None) -> str:
    return numerics or ("quick" if scene == "training" else "default")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="fresh processes per configuration (default 3)")
    ap.add_argument("--steps", type=int, default=42, help="decisions timed per repeat (default 42: 7 wind refreshes)")
    ap.add_argument("--ppo-rollouts", type=int, default=3,
                    help="PPO rollouts (and updates) timed per repeat (default 3: 46 080 agent-steps at B = 8)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        spec = json.loads(args.child)
        run = {"breakdown": lambda: breakdown(spec["steps"], spec["policy"], spec["numerics"]),
               "ppo": lambda: ppo(spec)}.get(spec["kind"], lambda: one(spec))
        print(json.dumps(run()))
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
        for label, scene, n, b, w in PPO_CONFIGS:
            r = child({"kind": "ppo", "scene": scene, "n": n, "b": b, "w": w, "rollouts": args.ppo_rollouts})
            rows.append({"label": label, "scene": scene, "numerics": _numerics_name(scene, None), "policy": "ppo",
                         "n": n, "b": b, "w": w, "repeat": rep, **r})
            print(f"{scene:8s} {rows[-1]['numerics']:8s} {label:18s} ppo    repeat {rep}: "
                  f"{r['per_wall_s']:8.0f} agent-steps/wall-s, updates included", flush=True)
    parts = {(pol, _numerics_name("training", nm)): child({"kind": "breakdown", "steps": args.steps, "policy": pol,
                                                          "numerics": nm}) for pol, nm in BREAKDOWNS}
    write(rows, parts, args, time.perf_counter() - t_start, (load0, os.getloadavg()[0]))


def _cores(rs: list[dict]) -> str:
    """Median CPU s of every process per wall s of the timed loop: the cores a configuration kept busy."""
    busy = [(r["cpu_s"] + r["workers_cpu_s"]) / r["wall_s"] for r in rs if r["workers_cpu_s"] == r["workers_cpu_s"]]
    return f"{statistics.median(busy):.2f}" if busy else "–"


def _two_cores(rs: list[dict]) -> str:
    """Median agent-steps / (parent CPU s + workers' CPU s / 2): the CPU-time bound on 2 free cores (workers only)."""
    if rs[0]["w"] < 2:
        return "–"
    bound = [r["per_wall_s"] * r["wall_s"] / (r["cpu_s"] + r["workers_cpu_s"] / 2) for r in rs
             if r["workers_cpu_s"] == r["workers_cpu_s"]]
    return f"{statistics.median(bound):.0f}" if bound else "–"


def write(rows, parts, args, wall_total, load) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "env_throughput.csv", rows)
    lines = ["# Environment throughput (`python benchmarks/env_throughput.py`)", "",
             f"{machine()}, shared with other work (the figures are noisy: compare rows of this run only); "
             f"{args.repeats} fresh processes per configuration and policy (interleaved), {args.steps} decisions "
             f"timed in each (5 s of simulated time each); one numba thread per process; load average "
             f"before / after {load[0]:.1f} / {load[1]:.1f}; whole benchmark {wall_total / 60:.1f} min.", "",
             "| scene | numerics | configuration | policy | episodes | processes | agent-steps / wall s (median, range) "
             "| agent-steps / CPU s, every process (median) | cores busy: CPU s / wall s (median) "
             "| 2 free cores, CPU-time bound (median) | vs `parallel` (median of per-repeat ratios) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, _kind, scene, numerics, n, b, w in CONFIGS:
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
                         f"{f'{statistics.median(cpus):.0f}' if cpus else '–'} | {_cores(rs)} | {_two_cores(rs)} | {ratio:.2f}× |")
    lines += ["", "Cores busy below the number of processes: the machine's other work had the rest of them (on a "
              "shared machine, the wall figure of the configurations with workers is the one this hits). "
              "*2 free cores, CPU-time bound*: agent-steps / (parent's CPU s + workers' CPU s / 2), what the measured "
              "CPU time allows when each worker has a core and the parent's share runs alone (no imbalance or "
              "wake-up latency counted): a bound, not a measurement."]
    for label, scene, n, b, w in PPO_CONFIGS:
        rs = [r for r in rows if r["label"] == label and r["scene"] == scene]
        med = {k: statistics.median(r[k] for r in rs) for k in ("per_wall_s", "per_cpu_s", "wall_s", "vector_s",
                                                                 "adapter_s", "policy_buffer_s", "updates_s")}
        walls = [r["per_wall_s"] for r in rs]
        lines += ["", f"## Stable-Baselines3 PPO, updates included ({scene} scene, {n} birds, {b} episodes over {w} "
                  f"workers: {b * n} sub-envs)", "",
                  f"PPO as `agents.train` runs it (`--n-envs {b} --workers {w}`): rollouts of {rs[0]['n_steps']} decisions "
                  f"per sub-env = {rs[0]['n_steps'] * b * n} agent-steps, each followed by its update ({rs[0]['n_epochs']} "
                  f"epochs, minibatches of {rs[0]['batch_size']}, two tanh layers of 64, one torch thread); {args.ppo_rollouts} rollouts timed "
                  f"after one untimed, {len(rs)} fresh processes (medians).", "",
                  "| agent-steps / wall s, updates included (median, range) | agent-steps / CPU s, every process "
                  "| cores busy: CPU s / wall s | 2 free cores, CPU-time bound |",
                  "|---|---|---|---|",
                  f"| {med['per_wall_s']:.0f} ({min(walls):.0f}–{max(walls):.0f}) | {med['per_cpu_s']:.0f} | "
                  f"{_cores(rs)} | {_two_cores(rs)} |", "",
                  "| where the wall time goes | s per rollout and update | share |", "|---|---|---|"]
        per = {"stepping the envs (`HuddleVectorEnv.step`: the workers' physics, waited for)": "vector_s",
               "SB3 adapter and wrappers (per-agent info dicts, VecMonitor, VecNormalize)": "adapter_s",
               "policy forward passes and the rollout buffer (`collect_rollouts` less the env)": "policy_buffer_s",
               "gradient updates (`PPO.train`)": "updates_s"}
        for name, key in per.items():
            lines.append(f"| {name} | {med[key] / args.ppo_rollouts:.3f} | {med[key] / med['wall_s']:.0%} |")
    keys = list(parts)
    names = sorted({k for p in parts.values() for k in p} - {"total", "env layer over the physics", "refreshes", "skipped",
                                                             "at_rest", "slow"},
                   key=lambda k: -parts[keys[0]].get(k, 0.0))
    lines += ["", "## Where a decision goes (training scene, one env in this process, array API; CPU ms per decision)", "",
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
    lines.append("| birds exactly at rest (v = 0) after a decision / slower than 1 mm/s | "
                 + " | ".join(f"{parts[c]['at_rest']:.1%} / {parts[c]['slow']:.1%}" for c in keys) + " |")
    lines += ["", "A bird's body sub-steps could be skipped exactly only at a fixed point of the sub-step (v = 0 "
              "and no move); an undriven bird that has moved keeps creeping by a few rounding units of its position a "
              "sub-step (the relaxation's 1/(1 + h/τ) rounds them back up), so it does not reach one, and the body "
              "integrator skips nothing."]
    text = "\n".join(lines) + "\n"
    (RESULTS / "env_throughput.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
