"""What relocation costs: an environment decision and a rule step, with relocation off and on.

    python benchmarks/relocation_cost.py                 # training (30 birds) and paper (200) scenes
    python benchmarks/relocation_cost.py --decisions 40 --repeats 5

One process; for each scene, two simulations (relocation off: the article's rule alone; on: the
settings of ``--set``), built with seed 0 and advanced 60 min untimed on the rule (a
formed huddle, every kernel compiled). Then, interleaved off/on, ``--repeats`` times:
``--decisions`` environment decisions (``Simulation.steps(5, drive)`` with a fixed random drive:
what an env step does) and as many rule decisions (``Simulation.steps(5)``). Reported: the median
wall time per decision, ms, the on/off ratio, and the wind refreshes done while timing (a
scheduled refresh is skipped while no bird has moved more than ``wind_refresh_tolerance``).

Writes ``benchmarks/results/relocation_cost.md`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from huddle_env import Scene, Simulation  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
ON = {"relocation_drive": 0.05}  # the other relocation_* fields at their defaults (the chosen model)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--decisions", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--set", nargs="*", default=None, metavar="FIELD=VALUE", help="the relocation settings (default: "
                    + json.dumps(ON) + ")")
    args = ap.parse_args(argv)
    if args.decisions < 1 or args.repeats < 1:
        print(f"relocation_cost: --decisions and --repeats must be >= 1; got {args.decisions}, {args.repeats}",
              file=sys.stderr)
        return 2
    on = dict(ON) if args.set is None else {k: json.loads(v) for k, v in (i.split("=", 1) for i in args.set)}
    rows = []
    for name, scene in (("training, 30 birds", Scene.training(relocation_drive=0.0)),
                        ("paper, 200 birds", Scene.paper(numerics="fast", relocation_drive=0.0))):
        sims = {"off": Simulation(scene, seed=0), "on": Simulation(scene.replace(**on), seed=0)}
        for s in sims.values():
            s.run(until=3600.0)
        rng = np.random.default_rng(0)
        drive = rng.uniform(-1, 1, (scene.penguins.n_penguins, 2))
        times = {(m, k): [] for m in sims for k in ("env", "rule")}
        refreshes = {(m, k): 0 for m in sims for k in ("env", "rule")}
        for _ in range(args.repeats):
            for mode, sim in sims.items():
                for kind in ("env", "rule"):
                    before = sim.wind_refreshes
                    t0 = time.perf_counter()
                    for _ in range(args.decisions):
                        sim.steps(5, drive if kind == "env" else None)
                    times[(mode, kind)].append((time.perf_counter() - t0) / args.decisions * 1e3)
                    refreshes[(mode, kind)] += sim.wind_refreshes - before
        for kind in ("env", "rule"):
            off, onv = float(np.median(times[("off", kind)])), float(np.median(times[("on", kind)]))
            rows.append({"scene": name, "decision": kind, "off_ms": off, "on_ms": onv, "ratio": onv / off,
                         "off_refreshes": refreshes[("off", kind)], "on_refreshes": refreshes[("on", kind)]})
            print(rows[-1], flush=True)
    write_rows(RESULTS / "relocation_cost.csv", rows)
    lines = ["# What relocation costs (benchmarks/relocation_cost.py)", "",
             f"Machine: {machine()} (shared with other jobs: ratios measured in one process, interleaved). "
             f"Relocation on: {json.dumps(on)}. A decision is 5 coupling steps (5 s); env: a fixed random drive "
             f"(the caller's actions), rule: the built-in rule. Median over {args.repeats} repeats of "
             f"{args.decisions} decisions, after 60 simulated min untimed (a formed huddle).", "",
             "| scene | decision | off (ms) | on (ms) | on / off | wind refreshes done, off / on |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['scene']} | {r['decision']} | {r['off_ms']:.2f} | {r['on_ms']:.2f} | {r['ratio']:.2f} | "
              f"{r['off_refreshes']} / {r['on_refreshes']} |" for r in rows]
    (RESULTS / "relocation_cost.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
