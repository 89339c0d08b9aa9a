"""Sweeps over scene fields × seeds on Ray: each cell a Ray task, all rows in one CSV.

    python -m huddle_env.tools.sweep --grid air_temperature=-50,-30,-10,0 wind_speed=0,5,10,20 n_penguins=200 \\
        --seeds 0 --out runs/sweep.csv --workers 2
    RAY_ADDRESS=auto python -m huddle_env.tools.sweep ...          # the same on a running Ray cluster
    python -m huddle_env.tools.sweep ... --minutes 10 --scene training

A cell is one scene (the preset ``--scene`` with the cell's fields replaced)
run from one seed for ``--minutes`` with the article's rule (the simulation's
built-in b(T_wc) ê drive, as ``python benchmarks/two_hour.py`` runs it). Its
row holds the cell's fields and seed, then the outcome at the end:
``one_huddle`` (exactly one huddle), ``n_huddles``, ``fraction_in_largest``,
``tnz_fraction`` (at the end) and ``tnz_fraction_mean`` (over the recorded
minutes), ``largest_density_per_m2`` (members / hull area),
``largest_area_m2``, ``time_to_form_s`` (first recorded time the largest
huddle holds ≥ 90 % of the birds; empty if never), ``mean_heat_loss_w``,
``interior_t_exp``, the cell's wall time and the process that ran it.

Runs on Ray: a local ``ray.init(num_cpus=--workers)``, or the cluster named
by ``RAY_ADDRESS``. At most ``--workers`` cells run at a time. Rows are
appended to ``--out`` as cells finish (a progress bar counts them), so a
sweep stopped at any point (Ctrl-C included) resumes where it was: finished
cells (already in the CSV) are not run again. Each row is one flushed write; on
resume a torn last line, a row of the wrong width, an oversized line and a row
whose outcome its cell cannot have produced (every column parsed and
range-checked) are dropped, the file rewritten atomically, and their cells run
again; an empty file is a new sweep. A cell that raises, or whose worker process dies,
is retried (``--retries`` times: Ray's ``max_retries`` with
``retry_exceptions``); one that still fails is printed and written to
``<out stem>.failed.csv`` (cell, error), and the command exits 1 — a failed
cell is never silently missing. Ray is imported only by :func:`run_sweep`;
:func:`rule_cell` runs without it.
"""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: outcome columns of a row, after the grid's fields and ``seed``
OUTCOME_COLUMNS = ["one_huddle", "n_huddles", "fraction_in_largest", "tnz_fraction", "tnz_fraction_mean",
                   "largest_density_per_m2", "largest_area_m2", "time_to_form_s", "mean_heat_loss_w",
                   "interior_t_exp", "simulated_s", "wall_s", "worker"]


def rule_cell(cell: dict[str, Any]) -> dict[str, Any]:
    """Run one cell with the article's rule: ``cell`` = {scene, fields, seed, minutes, record_every}."""
    from huddle_env.analysis import formation_time
    from huddle_env.scene import Scene
    from huddle_env.sim.simulation import Simulation

    t0 = time.perf_counter()
    scene = Scene.preset(cell["scene"], **{**cell.get("base", {}), **cell["fields"]})
    sim = Simulation(scene, seed=cell["seed"])
    end = cell["minutes"] * 60.0
    every = cell["record_every"]
    times, fractions, tnz = [], [], []
    t = 0.0
    while sim.time < end - 1e-9:
        t = min(end, t + every)
        sim.run(until=t)
        m = sim.metrics()
        tnz.append(float(m["tnz_fraction"]))
        times.append(float(m["time_s"]))
        fractions.append(float(m["fraction_in_largest"]))
    formed = formation_time(times, fractions) if times else math.nan
    m = sim.metrics()
    return {"one_huddle": int(m["n_huddles"] == 1), "n_huddles": int(m["n_huddles"]),
            "fraction_in_largest": float(m["fraction_in_largest"]), "tnz_fraction": float(m["tnz_fraction"]),
            "tnz_fraction_mean": float(sum(tnz) / len(tnz)) if tnz else float(m["tnz_fraction"]),
            "largest_density_per_m2": float(m["largest_density_per_m2"]),
            "largest_area_m2": float(m["largest_area_m2"]), "time_to_form_s": formed,
            "mean_heat_loss_w": float(m["mean_heat_loss_w"]), "interior_t_exp": float(m["interior_t_exp"]),
            "simulated_s": float(sim.time), "wall_s": time.perf_counter() - t0,
            "worker": f"{os.uname().nodename}:{os.getpid()}"}


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["air_temperature=-50,-30", "n_penguins=200"]`` → ``{"air_temperature": [-50, -30], "n_penguins": [200]}``."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--grid: expected FIELD=V1,V2,..., got {item!r}")
        name, vals = item.split("=", 1)
        if name in grid or name == "seed":
            raise ValueError(f"--grid: field {name!r} given twice (seeds go in --seeds)")
        try:  # numbers, strings in quotes, lists: JSON values separated by commas
            values = json.loads("[" + vals + "]")
        except json.JSONDecodeError:  # bare words: placement=uniform,clump
            values = vals.split(",")
        if not values:
            raise ValueError(f"--grid: field {name!r} has no values")
        grid[name] = [tuple(v) if isinstance(v, list) else v for v in values]
    return grid


def make_cells(grid: dict[str, list[Any]], seeds: list[int], scene: str = "paper", minutes: float = 120.0,
               record_every: float = 60.0, base: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Every combination of the grid's values × seeds, each checked by building its scene (ValueError if bad).
    ``base``: scene fields every cell shares (not part of a cell's key in the rows file)."""
    base = dict(base or {})
    from huddle_env.scene import Scene

    if not (isinstance(minutes, (int, float)) and math.isfinite(minutes) and minutes > 0):
        raise ValueError(f"minutes must be a positive number; got {minutes!r}")
    if not (isinstance(record_every, (int, float)) and math.isfinite(record_every) and record_every > 0):
        raise ValueError(f"record_every must be a positive time in s; got {record_every!r}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ValueError(f"seeds must be integers >= 0; got {s!r}")
    names = list(grid)
    cells = []
    for values in itertools.product(*(grid[n] for n in names)):
        fields = dict(zip(names, values))
        Scene.preset(scene, **{**base, **fields})  # a bad field or value fails here, before any task
        for seed in seeds:
            cells.append({"scene": scene, "fields": fields, "seed": seed, "minutes": float(minutes),
                          "record_every": float(record_every), "base": base})
    return cells


def cell_key(fields: dict[str, Any], seed: Any) -> tuple:
    return tuple(sorted((k, _norm(v)) for k, v in fields.items())) + (("seed", _norm(seed)),)


def _csv_fields(fields: dict[str, Any]) -> dict[str, Any]:
    """Field values as the CSV holds them: numbers and words as they are, tuples and booleans as JSON."""
    return {k: json.dumps(list(v) if isinstance(v, tuple) else v) if isinstance(v, (tuple, bool)) else v
            for k, v in fields.items()}


#: the longest line and field a resumed CSV may hold, bytes (a row is ~300), and the deepest JSON nesting of a
#: field value (a placement_region is one list)
MAX_LINE_BYTES = 65536
MAX_FIELD_BYTES = 4096
MAX_NESTING = 4


def _norm(v: Any) -> Any:
    if isinstance(v, str):
        if len(v) > MAX_FIELD_BYTES or v.count("[") > MAX_NESTING:
            return v  # compared as the text it is: never the key of a cell
        try:
            v = json.loads(v)
        except (json.JSONDecodeError, RecursionError):
            return v
    if isinstance(v, list):
        return tuple(_norm(x) if isinstance(x, list) else x for x in v)
    return v


def _number(text: str | None, integer: bool = False) -> float | None:
    if text is None:
        return None
    try:
        x = int(text) if integer else float(text)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _row_ok(row: dict[str, str], cell: dict[str, Any]) -> bool:
    """Whether a resumed row's outcome is one its cell can have produced: every column parsed and in range."""
    one, n = _number(row.get("one_huddle"), True), _number(row.get("n_huddles"), True)
    if one not in (0, 1) or n is None or n < 0 or (one == 1) != (n == 1):
        return False
    for name in ("fraction_in_largest", "tnz_fraction", "tnz_fraction_mean"):
        x = _number(row.get(name))
        if x is None or not 0.0 <= x <= 1.0:
            return False
    for name in ("largest_density_per_m2", "largest_area_m2", "wall_s"):
        if name != "wall_s" and n == 0 and row.get(name) in ("nan", ""):  # no huddle: no hull
            continue
        x = _number(row.get(name))
        if x is None or x < 0:
            return False
    for name in ("mean_heat_loss_w", "interior_t_exp"):
        if row.get(name) not in ("nan", "") and _number(row.get(name)) is None:
            return False
    formed = row.get("time_to_form_s")
    formed_s = _number(formed)
    if formed not in ("nan", "") and (formed_s is None or not 0 <= formed_s <= cell["minutes"] * 60.0):
        return False
    sim_s = _number(row.get("simulated_s"))
    return sim_s is not None and abs(sim_s - cell["minutes"] * 60.0) <= 1e-6 * max(1.0, sim_s)


def _csv_line(columns: list[str], row: dict[str, Any]) -> str:
    buf = io.StringIO()
    csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore").writerow(row)  # csv's \r\n
    return buf.getvalue()


def read_done(path: Path, field_names: list[str], cells: list[dict[str, Any]] | None = None) -> set[tuple]:
    """Keys of the cells already in the CSV at ``path``: complete rows only, each parsed and range-checked
    against its cell of ``cells`` (when given). An empty file holds none. The file is repaired first
    (:func:`repair`): a torn last line (no newline) and the rows of ``cells`` that fail the checks are
    dropped, so that their cells run again and the next row starts on a line of its own."""
    if not path.exists() or path.stat().st_size == 0:
        return set()
    header, rows = repair(path, field_names, cells)
    return {cell_key({n: row[n] for n in field_names}, row["seed"]) for row in rows}


def repair(path: Path, field_names: list[str], cells: list[dict[str, Any]] | None = None
           ) -> tuple[list[str], list[dict[str, str]]]:
    """(header, the rows of ``cells`` that stand): the CSV at ``path`` rewritten (atomically, only if something
    is dropped) without a torn last line, lines over :data:`MAX_LINE_BYTES`, rows of the wrong width and the
    rows of ``cells`` whose values fail the checks; rows of other cells are kept as they are."""
    if not path.is_file():
        raise ValueError(f"out: {path} is not a regular file")
    data = path.read_bytes()
    lines = data.split(b"\n")
    torn = lines.pop()  # after the last newline: b"" for a complete file
    try:
        header = next(csv.reader([lines[0].decode("utf-8")])) if lines else []
    except (UnicodeDecodeError, csv.Error):
        header = []
    if not lines or len(lines[0]) > MAX_LINE_BYTES:
        header = []
    missing = [n for n in field_names + ["seed"] if n not in header]
    if missing:
        raise ValueError(f"out: {path} has no column(s) {missing}; its columns are {header[:40]}")
    by_key = {cell_key(c["fields"], c["seed"]): c for c in cells or []}
    kept, stand, dropped = [lines[0]], [], bool(torn)
    for raw in lines[1:]:
        if len(raw) > MAX_LINE_BYTES:
            dropped = True
            continue
        try:
            values = next(csv.reader([raw.decode("utf-8")]), [])
        except (UnicodeDecodeError, csv.Error):
            dropped = True
            continue
        if len(values) != len(header):
            dropped = True
            continue
        row = dict(zip(header, values))
        key = cell_key({n: row[n] for n in field_names}, row["seed"])
        if cells is not None and key in by_key:
            if not _row_ok(row, by_key[key]):
                dropped = True
                continue
        elif cells is not None:
            kept.append(raw)  # another grid's row: kept, not trusted
            continue
        kept.append(raw)
        stand.append(row)
    if dropped:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(b"\n".join(kept) + b"\n")
        os.replace(tmp, path)
        print(f"sweep: {path}: dropped {len(lines) + bool(torn) - len(kept)} torn or invalid line(s); "
              "their cells run again", file=sys.stderr)
    return header, stand


def _cell_repr(cell: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in cell["fields"].items()) + f", seed={cell['seed']}"


def run_sweep(cells: list[dict[str, Any]], out: Path, workers: int = 1, retries: int = 2,
              cell_fn: Callable[[dict[str, Any]], dict[str, Any]] = rule_cell, progress: bool = True,
              ray_init: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run the cells not yet in ``out`` as Ray tasks, ``workers`` at a time; append each row as it finishes.

    Returns ``{"ran", "skipped", "failed": [(cell, error)], "wall_s"}``; failed cells are also written to
    ``<out stem>.failed.csv`` (which keeps earlier failures of cells this run did not cover). Uses the running Ray if one is initialised, else ``ray.init`` (``RAY_ADDRESS``
    if set, else a local node with ``num_cpus=workers``) and shuts it down at the end.
    """
    import ray
    from tqdm.auto import tqdm

    from huddle_env import threads

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1; got {workers!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0; got {retries!r}")
    out = Path(out)
    names = list(cells[0]["fields"]) if cells else []
    done = read_done(out, names, cells)
    todo = [c for c in cells if cell_key(c["fields"], c["seed"]) not in done]
    failed_path = out.with_name(out.stem + ".failed.csv")
    columns = names + ["seed"] + OUTCOME_COLUMNS
    t0 = time.perf_counter()
    result: dict[str, Any] = {"ran": 0, "skipped": len(cells) - len(todo), "failed": [], "wall_s": 0.0}
    started = False
    if todo:
        from huddle_env import numba_cache
        from huddle_env.sim.warm import warm_kernels

        if numba_cache.is_cold() and not os.environ.get("RAY_ADDRESS"):
            warm_kernels(todo[0]["scene"])  # compile once here; local workers then load from the cache
        if not ray.is_initialized():
            # one core per task, so one thread in each worker (huddle_env.threads)
            kw = dict(include_dashboard=False, logging_level="ERROR", configure_logging=True,
                      runtime_env={"env_vars": {threads.ENV: "1"}})
            if not os.environ.get("RAY_ADDRESS"):
                kw.update(num_cpus=workers, object_store_memory=100 * 2 ** 20)
            kw.update(ray_init or {})
            ray.init(**kw)
            started = True
        task = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=True)(cell_fn)
        out.parent.mkdir(parents=True, exist_ok=True)
        new_file = not out.exists() or out.stat().st_size == 0
        if not new_file:  # append in the file's own column order
            with open(out, newline="") as fh:
                header = next(csv.reader(fh), [])
            if sorted(header) != sorted(columns):
                raise ValueError(f"out: {out} has columns {header}; this sweep writes {columns}")
            columns = header
        fh = open(out, "a", newline="")
        if new_file:
            fh.write(_csv_line(columns, {c: c for c in columns}))
            fh.flush()
        bar = tqdm(total=len(cells), initial=result["skipped"], unit="cell", desc="sweep", disable=not progress,
                   mininterval=0.5)
        pending: dict[Any, dict[str, Any]] = {}
        queue = list(todo)
        try:
            while queue or pending:
                while queue and len(pending) < workers:
                    c = queue.pop(0)
                    pending[task.remote(c)] = c
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    c = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except Exception as err:  # the cell's own error after its retries, or its worker died
                        msg = f"{type(err).__name__}: {str(err).strip().splitlines()[-1] if str(err).strip() else ''}"
                        result["failed"].append((c, msg))
                        bar.write(f"sweep: cell {_cell_repr(c)} failed after {retries} retries: {msg}")
                    else:  # one write of the whole line, flushed: a crash leaves at most a torn last line
                        fh.write(_csv_line(columns, {**_csv_fields(c["fields"]), "seed": c["seed"], **row}))
                        fh.flush()
                        result["ran"] += 1
                    bar.update(1)
        finally:
            bar.close()
            fh.close()
            if started:
                ray.shutdown()
    # the failure record: this run's failures, and earlier ones of cells this run did not cover
    ran_keys = {cell_key(c["fields"], c["seed"]) for c in todo}
    kept = []
    if failed_path.is_file():
        try:
            with open(failed_path, newline="") as fh:
                for r in csv.DictReader(fh):
                    if None not in r and all(n in r for n in names + ["seed", "error"]) and \
                            cell_key({n: r[n] for n in names}, r["seed"]) not in ran_keys:
                        kept.append([r[n] for n in names] + [r["seed"], r["error"]])
        except (csv.Error, UnicodeDecodeError):  # a damaged record of old failures: rewritten from this run's
            kept = []
    fresh = [[_csv_fields(c["fields"])[n] for n in names] + [c["seed"], msg] for c, msg in result["failed"]]
    if kept or fresh:
        with open(failed_path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names + ["seed", "error"])
            w.writerows(kept + fresh)
    elif failed_path.exists():
        failed_path.unlink()  # every failed cell has run since
    result["wall_s"] = time.perf_counter() - t0
    return result


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m huddle_env.tools.sweep", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--grid", nargs="+", required=True, metavar="FIELD=V1,V2,...",
                    help="scene fields and their values (every combination is a cell)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0], help="seeds of every combination (default 0)")
    ap.add_argument("--scene", default="paper", choices=["paper", "training", "open_ice"], help="scene preset (default paper)")
    ap.add_argument("--minutes", type=float, default=120.0, help="simulated minutes per cell (default 120)")
    ap.add_argument("--record-every", type=float, default=60.0, help="s between recorded metrics (formation time)")
    ap.add_argument("--out", type=Path, required=True, help="CSV of the rows (appended; finished cells are skipped)")
    ap.add_argument("--workers", type=int, default=1, help="cells at a time (local Ray: its CPUs); default 1")
    ap.add_argument("--retries", type=int, default=2, help="retries of a failed cell or dead worker (default 2)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        from huddle_env import threads

        threads.current()  # $HUDDLE_ENV_THREADS checked before anything runs
        cells = make_cells(parse_grid(args.grid), list(args.seeds), scene=args.scene, minutes=args.minutes,
                           record_every=args.record_every)
        if args.workers < 1:
            raise ValueError(f"workers must be an integer >= 1; got {args.workers}")
        if args.retries < 0:
            raise ValueError(f"retries must be an integer >= 0; got {args.retries}")
        res = run_sweep(cells, args.out, workers=args.workers, retries=args.retries, progress=not args.no_progress)
    except ValueError as err:
        print(f"sweep: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sweep: interrupted (Ctrl-C); the finished rows are in {args.out}: run the same command again "
              "to resume", file=sys.stderr)
        return 130
    print(f"sweep: {len(cells)} cells, {res['ran']} run, {res['skipped']} already in {args.out}, "
          f"{len(res['failed'])} failed; wall {res['wall_s']:.1f} s")
    return 1 if res["failed"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
