"""The main job on this CPU beside the committed one: how far the rule's rollout of the paper scene moves across CPUs.

    python benchmarks/cross_cpu.py              # run `huddle-rollout` twice here, update this CPU's row
    python benchmarks/cross_cpu.py --repeats 1  # once (no same-machine repeat check)

Runs the README's main job (``baselines.rollout`` with its defaults: paper scene, 200 penguins, 2 h, seed 0,
the default numerics) ``--repeats`` times into ``runs/cross_cpu/<k>/`` and writes
``benchmarks/results/rollout_cross_cpu.md`` (and ``.csv``): one row per CPU model. The committed row is read
from the main job's committed output, ``benchmarks/results/rollout_paper200_2h/`` (its ``summary.json`` and
``metrics.csv``); that output was made on the CPU named in ``COMMITTED_CPU`` (the machine line of
``benchmarks/results/two_hour.md``, committed with it). A CPU's row is replaced when the script runs on it
again; the other rows are kept.

numba compiles the kernels for the host CPU (its vector width) and with ``fastmath`` on the wind's kernels, so
floating-point sums may round differently on another CPU kind; a chaotic trajectory then parts from the
committed one. The columns say when (the first recorded minute whose metrics differ from the committed
series) and how far the 2-h outcome moves; ``same-machine repeats identical`` says whether the repeats on
this CPU wrote byte-identical time series.
"""

from __future__ import annotations

import argparse
import csv
import filecmp
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._machine import machine  # noqa: E402

COMMITTED = ROOT / "benchmarks" / "results" / "rollout_paper200_2h"
#: the CPU the committed main-job output was made on (two_hour.md's machine line, same commit)
COMMITTED_CPU = "Intel(R) Xeon(R) Processor"
OUT_MD = ROOT / "benchmarks" / "results" / "rollout_cross_cpu.md"
OUT_CSV = OUT_MD.with_suffix(".csv")
FIELDS = ["cpu", "numba", "source", "tnz_fraction", "interior_t_exp", "largest_density_per_m2", "time_to_form_min",
          "wall_time_s", "first_differing_minute", "repeats_identical"]


def _cpu_model() -> str:
    return machine().split(",")[0]


def _numba() -> str:
    import numba
    import numpy
    import scipy

    return f"numba {numba.__version__}, numpy {numpy.__version__}, scipy {scipy.__version__}"


def _commit() -> str:
    import subprocess

    out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    return out.stdout.strip() or "unknown"


def _series(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def first_differing_minute(a: Path, b: Path) -> float | None:
    """The first recorded time (min) at which two metrics.csv series differ in any column; None if identical."""
    ra, rb = _series(a), _series(b)
    for x, y in zip(ra, rb):
        if x != y:
            return float(x["time_s"]) / 60.0
    return None if len(ra) == len(rb) else float(ra[min(len(ra), len(rb)) - 1]["time_s"]) / 60.0


GROWTH_MINUTES = (1, 10, 30, 60, 90, 120)


def growth(a: Path, b: Path) -> list[tuple[float, float, str]]:
    """(minute, largest relative difference over the numeric columns, its column) of two metrics.csv series."""
    ra = {float(r["time_s"]) / 60.0: r for r in _series(a)}
    rb = {float(r["time_s"]) / 60.0: r for r in _series(b)}
    out = []
    for m in GROWTH_MINUTES:
        if m not in ra or m not in rb:
            continue
        worst, name = 0.0, "–"
        for k, x in ra[m].items():
            try:
                u, v = float(x), float(rb[m][k])
            except (TypeError, ValueError):
                continue
            if u != u or v != v:  # nan
                continue
            d = abs(u - v) / max(abs(u), abs(v), 1e-300) if u != v else 0.0
            if d > worst:
                worst, name = d, k
        out.append((m, worst, name))
    return out


def _row(summary: dict, cpu: str, numba: str, source: str, differ: float | None, identical: str) -> dict:
    form = summary.get("time_to_form_s")
    return {"cpu": cpu, "numba": numba, "source": source,
            "tnz_fraction": f"{summary['tnz_fraction']:.3f}",
            "interior_t_exp": f"{summary['interior_t_exp']:.2f}",
            "largest_density_per_m2": f"{summary['largest_density_per_m2']:.2f}",
            "time_to_form_min": "–" if form is None else f"{form / 60:.0f}",
            "wall_time_s": f"{summary['wall_time_s']:.0f}",
            "first_differing_minute": "–" if differ is None else f"{differ:.0f}",
            "repeats_identical": identical}


def _read_rows() -> list[dict]:
    if not OUT_CSV.is_file():
        return []
    with open(OUT_CSV, newline="") as fh:
        return list(csv.DictReader(fh))


def write(rows: list[dict], machine_line: str, grown: list[tuple[float, float, str]], cpu: str) -> None:
    with open(OUT_CSV, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    head = ["CPU", "versions", "rollout", "TNZ fraction", "interior T_exp (°C)", "hull density (birds/m²)",
            "time to 90 % in one huddle (min)", "wall (s)", "first minute differing from the committed series",
            "same-machine repeats identical"]
    lines = [
        "# The main job across CPUs (`python benchmarks/cross_cpu.py`)",
        "",
        "`huddle-rollout` with its defaults (paper scene, 200 penguins, 120 simulated min, seed 0, the default "
        "numerics, Δ = 0.25 m), the 2-h outcome on each CPU model. The committed row is the main job's committed "
        "output (`benchmarks/results/rollout_paper200_2h/summary.json` and `metrics.csv`); the others are reruns of "
        "the same command, each compared with it minute by minute (`metrics.csv`, every column). numba compiles the "
        "kernels for the host CPU and with `fastmath` on the wind's kernels, so the rounding, and with it the "
        "trajectory, can differ between CPU kinds; on one CPU and numba version the repeats are compared byte for "
        "byte. The committed output's versions were not recorded with it (the training runs of the same machine "
        "record Python 3.11.7 and numpy 2.4.6, `selfish_experiment_models/*/config.json`; its step benchmarks numba "
        "0.68.1, `heat_step.md`). Wall time includes set-up; the machines were shared with other work.",
        "",
        f"Last run on: {machine_line}.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        lines.append("| " + " | ".join(r[f] for f in FIELDS) + " |")
    if grown:
        lines += ["", f"## How the {cpu} rerun parts from the committed series", "",
                  "Largest relative difference over the recorded metrics (every numeric column of `metrics.csv`) at "
                  "each minute, and the column it is in.", "",
                  "| minute | largest relative difference | in |", "|---|---|---|"]
        lines += [f"| {m:g} | {d:.1e} | `{k}` |" for m, d, k in grown]
    OUT_MD.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=2, help="rollouts on this CPU (>= 2 checks same-machine identity)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "cross_cpu", help="folder of the rollouts")
    ap.add_argument("--report", action="store_true", help="only rewrite the table from the rollouts already in --out")
    args = ap.parse_args(argv)
    from baselines.rollout import main as rollout

    committed = json.loads((COMMITTED / "summary.json").read_text())
    rows = [r for r in _read_rows() if r["cpu"] not in (COMMITTED_CPU, _cpu_model())]
    rows.insert(0, _row(committed, COMMITTED_CPU, "not recorded", "committed (`rollout_paper200_2h/`)", None, "–"))
    cpu = _cpu_model()
    outs = []
    for k in range(args.repeats):
        out = args.out / str(k)
        if not args.report:
            rollout(["--out", str(out), "--no-progress"])
        outs.append(out)
    here = json.loads((outs[-1] / "summary.json").read_text())  # the last: the kernels compiled by then
    identical = "–" if len(outs) < 2 else (
        "yes" if all(filecmp.cmp(outs[0] / "metrics.csv", o / "metrics.csv", shallow=False) for o in outs[1:])
        else "no")
    differ = first_differing_minute(outs[0] / "metrics.csv", COMMITTED / "metrics.csv")
    if cpu == COMMITTED_CPU:
        rows[0]["repeats_identical"] = identical
        rows[0]["first_differing_minute"] = "–" if differ is None else f"{differ:.0f}"
    else:
        rows.append(_row(here, cpu, _numba(), f"rerun ×{args.repeats}", differ, identical))
    grown = [] if cpu == COMMITTED_CPU else growth(outs[0] / "metrics.csv", COMMITTED / "metrics.csv")
    write(rows, f"{machine()}; {_numba()}; the package at commit {_commit()}", grown, cpu)
    print(OUT_MD.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
