"""Cold vs warm start: the time from a fresh process to its first decisions, with an empty and a filled numba cache.

    python benchmarks/cold_start.py                  # 2 cold, 3 warm fresh processes per case
    python benchmarks/cold_start.py --cold 3 --warm 5

Each repeat is a fresh Python process with ``NUMBA_CACHE_DIR`` pointing at a
folder of its own: cold runs get an empty folder (numba compiles every kernel
and writes it there), warm runs reuse the folder a cold run filled (numba
loads). Two cases: the **training env** (import, the env with 30 birds, reset
with seed 0, 7 decisions: 35 s, past the first wind refresh, so every kernel of
a training step has run) and the **paper scene** (import, ``Simulation(Scene.paper(),
seed=0)``, its first simulated minute: the main job's kernels, on every core
this process may run on, huddle_env.threads). Reported: wall and CPU seconds of
that (import included), whether the process printed the package's "compiling"
line on stderr, and how many progress lines followed it.

Writes ``benchmarks/results/cold_start.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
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

_HEAD = """
import json, time, resource
t0 = time.perf_counter()
import numpy as np
"""
_TAIL = """
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime}))
"""
CASES = {
    "training env": _HEAD + """
from huddle_env.envs.parallel import HuddleParallelEnv
env = HuddleParallelEnv(scene="training", n_penguins=30)
env.reset(seed=0)
zero = {a: np.zeros(2, np.float32) for a in env.possible_agents}
for _ in range(7):
    env.step(zero)
""" + _TAIL,
    "paper scene": _HEAD + """
from huddle_env import Scene, Simulation
Simulation(Scene.paper(), seed=0).run(until=60.0)
""" + _TAIL,
}


def child(case: str, cache: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    env.pop("HUDDLE_NUMBA_CACHE_BASE", None)  # the cache given here, not one a parent chose
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", CASES[case]], env=env, capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["process_wall_s"] = time.perf_counter() - t0
    res["announced"] = "compiling the numba kernels" in out.stderr
    res["progress_lines"] = out.stderr.count("huddle_env: compiling: ")
    return res


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cold", type=int, default=2, help="cold fresh processes (default 2)")
    ap.add_argument("--warm", type=int, default=3, help="warm fresh processes (default 3)")
    args = ap.parse_args(argv)
    if args.cold < 1 or args.warm < 1:
        raise SystemExit("cold_start: --cold and --warm must be >= 1")
    load0 = os.getloadavg()[0]
    t_all = time.perf_counter()
    rows = []
    for case in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            caches = []
            for k in range(args.cold):
                cache = Path(tmp) / f"cache{k}"
                caches.append(cache)
                rows.append({"case": case, "start": "cold", "repeat": k, **child(case, cache)})
                print(rows[-1], flush=True)
            for k in range(args.warm):
                rows.append({"case": case, "start": "warm", "repeat": k, **child(case, caches[k % len(caches)])})
                print(rows[-1], flush=True)
    load1 = os.getloadavg()[0]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "cold_start.csv", rows)
    med = {(c, s): {k: statistics.median(r[k] for r in rows if r["start"] == s and r["case"] == c)
                    for k in ("wall_s", "cpu_s")} for c in CASES for s in ("cold", "warm")}
    lines = ["# Cold vs warm start (`python benchmarks/cold_start.py`)", "",
             f"{machine()}; load average before / after {load0:.1f} / {load1:.1f}; whole benchmark "
             f"{(time.perf_counter() - t_all) / 60:.1f} min.",
             "", "Fresh process. *training env*: import, the training env (30 birds), reset, 7 decisions (35 s "
             "simulated). *paper scene*: import, `Simulation(Scene.paper(), seed=0)`, its first simulated minute "
             "(the main job's kernels, threaded on every core: huddle_env.threads). Cold: empty numba cache (every "
             "kernel compiled); warm: the cache a cold run filled.", "",
             "| case | start | repeat | wall (s) | CPU (s) | printed \"compiling\" | progress lines |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['start']} | {r['repeat']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                     f"{'yes' if r['announced'] else 'no'} | {r['progress_lines']} |")
    for c in CASES:
        for s in ("cold", "warm"):
            m = med[(c, s)]
            lines.append(f"| **{c}: {s} median** | | | **{m['wall_s']:.1f}** | **{m['cpu_s']:.1f}** | | |")
    lines += [""] + [f"{c}: cold / warm {med[(c, 'cold')]['cpu_s'] / med[(c, 'warm')]['cpu_s']:.0f}x the CPU time "
                     f"({med[(c, 'cold')]['cpu_s'] - med[(c, 'warm')]['cpu_s']:.0f} CPU s of compiling)." for c in CASES]
    lines += ["", "Compiling happens once per user, package location and kernel sources: every later process — env "
              "runners, sweep tasks, tests — loads from the cache. The compiling line's estimate "
              "(huddle_env.numba_cache.COLD_START_S) is the paper scene's cold median wall time, rounded."]
    (RESULTS / "cold_start.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
