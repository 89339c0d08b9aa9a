"""PPO training throughput, RLlib (``agents.train_rllib``) beside Stable-Baselines3 (``agents.train``), one run.

    python benchmarks/rllib_vs_sb3.py                 # 5 PPO updates each, training scene, 30 birds
    python benchmarks/rllib_vs_sb3.py --updates 10

The same PPO on the same scene (training, 30 birds, 5-s decisions), one
shared policy, each update on a rollout of 64 decisions × 30 birds = 1 920
agent-steps (SB3: ``n_steps 64`` per bird; RLlib: ``--batch 64`` env steps —
RLlib's batch counts env steps), 10 epochs of minibatches of 480 agent-steps,
two tanh layers of 64. Each run is a fresh process (numba cache warm); the
clock runs from the first sample to the last update (SB3: ``model.learn``;
RLlib: ``Algorithm.train`` calls, Ray start-up and building the algorithm
excluded and reported apart). Configurations: SB3 with 1 episode in the
process; RLlib PPO with 0 env runners (sampling in the driver) and 1 env
runner (a separate process). Observation
handling differs: SB3 uses its running normaliser, RLlib a fixed scaling by
the observation bounds (``agents.train_rllib.ScaledObs``). RLlib's
``episode_return_mean`` is the sum over the 30 agents; the table gives it
per agent.

Writes ``benchmarks/results/rllib_vs_sb3.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402

N = 30
ROLLOUT_AGENT_STEPS = 64 * N


def run(cmd: list[str], out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    total = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"rc {proc.returncode}",
                "process_wall_s": total}
    cfg = json.loads((out / "config.json").read_text())
    return {"cfg": cfg, "process_wall_s": total}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, default=5, help="PPO updates per configuration (default 5)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        out = tmp / "sb3"
        r = run([sys.executable, "-m", "agents.train", "--scene", "training", "--penguins", str(N), "--timesteps",
                 str(args.updates * ROLLOUT_AGENT_STEPS), "--seed", "0", "--out", str(out), "--no-progress",
                 "--checkpoint-every", "1000"], out)
        row = {"trainer": "SB3 PPO", "env_runners": "-", "process_wall_s": r["process_wall_s"]}
        if "error" in r:
            row.update(error=r["error"])
        else:
            c = r["cfg"]
            row.update(agent_steps=c["timesteps_done"], train_wall_s=c["wall_time_s"],
                       agent_steps_per_s=c["agent_steps_per_s"], episode_return_per_agent=float("nan"))
        rows.append(row)
        print(row, flush=True)
        for algo, runners in (("PPO", 0), ("PPO", 1)):
            out = tmp / f"{algo}{runners}"
            r = run([sys.executable, "-m", "agents.train_rllib", "--algo", algo, "--scene", "training", "--penguins",
                     str(N), "--iterations", str(args.updates), "--env-runners", str(runners), "--batch", "64",
                     "--minibatch", "480", "--epochs", "10", "--seed", "0", "--out", str(out),
                     "--checkpoint-every", "1000"], out)
            row = {"trainer": f"RLlib {algo}", "env_runners": runners, "process_wall_s": r["process_wall_s"]}
            if "error" in r:
                row.update(error=r["error"])
            else:
                c = r["cfg"]
                row.update(agent_steps=c["agent_steps"], train_wall_s=c["wall_time_s"],
                           agent_steps_per_s=c["agent_steps_per_s"])
            rows.append(row)
            print(row, flush=True)
    load1 = os.getloadavg()[0]
    cols = ["trainer", "env_runners", "agent_steps", "train_wall_s", "agent_steps_per_s", "process_wall_s", "error"]
    for r in rows:
        for c in cols:
            r.setdefault(c, "")
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "rllib_vs_sb3.csv", [{c: r[c] for c in cols} for r in rows])
    sb3 = rows[0].get("agent_steps_per_s") or float("nan")
    lines = ["# PPO training throughput: RLlib beside Stable-Baselines3 (`python benchmarks/rllib_vs_sb3.py`)", "",
             f"{machine()}; load average before / after {load0:.1f} / {load1:.1f} — a shared machine: compare the "
             f"rows with each other (one run, one after the other), not with figures measured elsewhere.", "",
             f"Training scene, {N} birds, one shared policy, {args.updates} updates of {ROLLOUT_AGENT_STEPS} "
             "agent-steps (RLlib: batch 64 env steps — RLlib's batch counts env steps, one env step = 30 "
             "agent-steps), 10 epochs, minibatch 480 agent-steps. Agent-steps per second over sampling and updates; "
             "process wall time includes imports, Ray start-up and building the algorithm.", "",
             "| trainer | env runners | agent-steps | training wall (s) | agent-steps / s | vs SB3 | process wall (s) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["error"]:
            lines.append(f"| {r['trainer']} | {r['env_runners']} | failed: {r['error']} | | | | |")
            continue
        lines.append(f"| {r['trainer']} | {r['env_runners']} | {r['agent_steps']} | {r['train_wall_s']:.1f} | "
                     f"{r['agent_steps_per_s']:.0f} | {r['agent_steps_per_s'] / sb3:.2f}× | "
                     f"{r['process_wall_s']:.0f} |")
    (RESULTS / "rllib_vs_sb3.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
