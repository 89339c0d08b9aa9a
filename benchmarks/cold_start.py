"""Cold vs warm start: the time from a fresh process to its first decisions, with an empty and a filled numba cache.

    python benchmarks/cold_start.py                  # 2 cold, 3 warm fresh processes
    python benchmarks/cold_start.py --cold 3 --warm 5

Each repeat is a fresh Python process with ``NUMBA_CACHE_DIR`` pointing at a
folder of its own: cold runs get an empty folder (numba compiles every kernel
and writes it there), warm runs reuse the folder a cold run filled (numba
loads). The process imports the package, builds the training env (30 birds),
resets it with seed 0 and takes 7 decisions (35 s: past the first wind
refresh, so every kernel of a training step has run). Reported: wall and CPU
seconds of that (import included), and whether the process printed the
package's "compiling kernels" line on stderr.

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

CHILD = """
import json, time, resource
t0 = time.perf_counter()
import numpy as np
from huddle_env.envs.parallel import HuddleParallelEnv
env = HuddleParallelEnv(scene="training", n_penguins=30)
env.reset(seed=0)
zero = {a: np.zeros(2, np.float32) for a in env.possible_agents}
for _ in range(7):
    env.step(zero)
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime}))
"""


def child(cache: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["process_wall_s"] = time.perf_counter() - t0
    res["announced"] = "compiling kernels, once" in out.stderr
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
    with tempfile.TemporaryDirectory() as tmp:
        caches = []
        for k in range(args.cold):
            cache = Path(tmp) / f"cache{k}"
            caches.append(cache)
            rows.append({"start": "cold", "repeat": k, **child(cache)})
            print(rows[-1], flush=True)
        for k in range(args.warm):
            rows.append({"start": "warm", "repeat": k, **child(caches[k % len(caches)])})
            print(rows[-1], flush=True)
    load1 = os.getloadavg()[0]
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_rows(RESULTS / "cold_start.csv", rows)
    med = {s: {k: statistics.median(r[k] for r in rows if r["start"] == s) for k in ("wall_s", "cpu_s")}
           for s in ("cold", "warm")}
    lines = ["# Cold vs warm start (`python benchmarks/cold_start.py`)", "",
             f"{machine()}; load average before / after {load0:.1f} / {load1:.1f} (the machine was shared: "
             f"wall times are inflated, CPU times less so); whole benchmark {(time.perf_counter() - t_all) / 60:.1f} min.",
             "", "Fresh process: import, training env (30 birds), reset, 7 decisions (35 s simulated). "
             "Cold: empty numba cache (every kernel compiled); warm: the cache a cold run filled.", "",
             "| start | repeat | wall (s) | CPU (s) | printed \"compiling kernels\" |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['start']} | {r['repeat']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                     f"{'yes' if r['announced'] else 'no'} |")
    for s in ("cold", "warm"):
        lines.append(f"| **{s} median** | | **{med[s]['wall_s']:.1f}** | **{med[s]['cpu_s']:.1f}** | |")
    lines += ["", f"Cold / warm: {med['cold']['cpu_s'] / med['warm']['cpu_s']:.0f}x the CPU time "
              f"({med['cold']['cpu_s'] - med['warm']['cpu_s']:.0f} CPU s of compiling, once per user and package "
              f"location: every later process — env runners, sweep tasks, tests — loads from the cache)."]
    (RESULTS / "cold_start.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
