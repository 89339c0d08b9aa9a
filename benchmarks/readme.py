"""Fill the results blocks of README.md and docs/*.md from the committed results files.

Every measured number the README and the docs quote sits in a block whose opening marker names the
committed file it comes from::

    <!-- results: benchmarks/results/two_hour.md table=1 rows=median -->
    ... generated ...
    <!-- /results -->

``table=K`` takes the K-th Markdown table (1-based; ``table=-1`` the last) of a ``.md`` results file, ``rows=REGEX`` keeps the
header and the rows whose first cell matches REGEX (quoted if it holds spaces: ``rows="^(a b|c)"``), ``cols=0,1,4`` keeps those columns;
``render=NAME`` calls a renderer of this module on the file instead (for JSON or CSV sources, or tables that
join several results files).

The tables generated from the code, not from results (the scene's parameter table and the env's observation
table), sit between their own markers (``<!-- scene-parameters:begin ... -->`` … ``<!-- scene-parameters:end -->``,
``<!-- observation-table:begin -->`` … ``<!-- observation-table:end -->``) in any document; this script fills
them too.

    python benchmarks/readme.py            # rewrite every block
    python benchmarks/readme.py --check    # exit 1 if a block differs from its source (the test does this)
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = ("README.md", "docs/*.md")
OPEN = re.compile(r"<!-- results: (?P<spec>[^>]*?) -->")
CLOSE = "<!-- /results -->"


def _tables(text: str) -> list[list[str]]:
    """The Markdown tables of a text, each as its list of lines."""
    tables: list[list[str]] = []
    current: list[str] = []
    for line in text.splitlines():
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    if current:
        tables.append(current)
    return tables


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def table(path: Path, index: int = 1, rows: str | None = None, cols: str | None = None) -> str:
    """The ``index``-th table of a Markdown file, optionally only some rows and columns."""
    tables = _tables(path.read_text())
    if not (1 <= index <= len(tables) or -len(tables) <= index <= -1):
        raise ValueError(f"{path.relative_to(ROOT)}: table={index} but the file has {len(tables)} tables")
    lines = tables[index - 1 if index > 0 else index]
    if rows is not None:
        keep = re.compile(rows)
        lines = lines[:2] + [ln for ln in lines[2:] if keep.search(_cells(ln)[0])]
        if len(lines) == 2:
            raise ValueError(f"{path.relative_to(ROOT)}: rows={rows!r} matches no row of table {index}")
    if cols is not None:
        idx = [int(c) for c in cols.split(",")]
        lines = ["| " + " | ".join(_cells(ln)[i] for i in idx) + " |" for ln in lines]
        lines[1] = "|" + "---|" * len(idx)
    return "\n".join(lines)


def _fmt(x: float | int | None, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, int) or float(x).is_integer() and abs(x) >= 10:
        return f"{int(round(x))}"
    return f"{x:.{digits}g}"


def rollout_summary(path: Path) -> str:
    """The main job's summary (``baselines.rollout --out``'s summary.json) beside the article's targets."""
    s = json.loads(path.read_text())
    form = s.get("time_to_form_s")
    rows = [
        ("huddles / fraction in the largest", f"{_fmt(s['n_huddles'])} / {s['fraction_in_largest']:.2f}", "1"),
        ("fraction of birds in the TNZ", f"{s['tnz_fraction']:.2f}", "0.70–0.75"),
        ("hull density (birds/m²)", f"{s['largest_density_per_m2']:.2f}", "≈ 3.0 (field 2.8)"),
        ("hull area (m²)", f"{s['largest_area_m2']:.1f}", "≈ 65"),
        ("second-moment ellipse (m)",
         f"{s['largest_ellipse_major_m']:.1f} × {s['largest_ellipse_minor_m']:.1f}", "9 × 7.25"),
        ("interior T_exp (°C)", f"{s['interior_t_exp']:.1f}", "≈ 5"),
        ("windward / leeward T_wc (°C)", f"{s['windward_t_wc']:.1f} / {s['leeward_t_wc']:.1f}", "windward colder"),
        ("windward / leeward heat loss (W)",
         f"{s['windward_heat_loss_w']:.2f} / {s['leeward_heat_loss_w']:.2f}", "windward loses more"),
        ("time until one huddle holds 90 % (min)", "–" if form is None else f"{form / 60:.0f}", "30–90"),
        ("wall time of the rollout (s)", f"{s['wall_time_s']:.0f}", "–"),
    ]
    out = [f"| after {s['minutes']:g} min, seed {s['seed']}, N = {s['n_penguins']} | this rollout | article |",
           "|---|---|---|"]
    out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(out)


def cell(path: Path, index: int, row: str, column: int) -> str:
    """One cell of a results table: the first row of table ``index`` whose first cell matches ``row``."""
    lines = _tables(path.read_text())[index - 1]
    for line in lines[2:]:
        cells = _cells(line)
        if re.search(row, cells[0]):
            return cells[column]
    raise ValueError(f"{path.relative_to(ROOT)}: no row {row!r} in table {index}")


def verification(path: Path) -> str:
    """The verification cases, one line each, every figure read from its results file (``path``: the wind's)."""
    res = path.parent
    wc, ha, st, lr = path, res / "heat_advection.md", res / "stress.md", res / "long_run.md"
    stress_rows = _tables(st.read_text())[0][2:]
    held = sum(1 for ln in stress_rows if _cells(ln)[-1] == "held")
    stopped = sum(1 for ln in stress_rows if _cells(ln)[-1] == "stopped")
    budget = re.search(r"heat budget closure: worst ([0-9.e+-]+)", lr.read_text())
    adversarial = re.search(r"(\d+) runs, total wall.*?Worst ratio reached: ([0-9.]+)", st.read_text(), flags=re.S)
    adv_rows = [ln for ln in _tables(st.read_text())[-1][2:]]
    adv_held = sum(1 for ln in adv_rows if _cells(ln)[-1] == "held")
    rows = [
        ("Taylor–Green vortex, periodic, 16² → 128²",
         f"observed order {cell(wc, 1, '^128$', 4)} (RMS), {cell(wc, 1, '^128$', 5)} (max)", wc),
        ("plane Poiseuille flow, 8 → 64 cells",
         f"observed order {cell(wc, 2, '^64$', 3)}; error {cell(wc, 2, '^32$', 1)} of u_max at 32 cells", wc),
        ("lid-driven cavity, Re = 100, against Ghia, Ghia & Shin (1982), 64²",
         f"max deviation u {cell(wc, 3, '^64$', 1)}, v {cell(wc, 3, '^64$', 2)} (lid units)", wc),
        ("Brinkman leak through 50 touching discs in a 5 m/s stream",
         f"mean {cell(wc, 5, 'incremental', 3)} m/s, max {cell(wc, 5, 'incremental', 2)} m/s inside (one pass)", wc),
        ("numerical diffusion of the heat advection, 14 m/s gap wind, Δ = 0.25 m, σ0 = 1 m",
         f"limited (MC) {_nth_cell(ha, 'limited/mc', 5, 2)} m²/s against upwind {_nth_cell(ha, 'upwind', 5, 2)} m²/s", ha),
        ("stress suite (storms, gusts, extreme air, clumps, walls, 1–10 000 birds, grids, step limits)",
         f"{held} of {len(stress_rows)} cases held every invariant; {stopped} stopped with the error they expect "
         "(a step past its stable limit)", st),
        ("adversarial drives (the learned models on every preset and wall kind, scripted extremes, a "
         "cross-entropy search for the worst action sequence; 0.5, 0.25, 0.125 m)",
         f"{adv_held} of {adversarial.group(1) if adversarial else '–'} runs held; the worst reached "
         f"{adversarial.group(2) if adversarial else '–'} of the wind's speed bound", st),
        ("long run of the training scene",
         f"heat budget closes to {budget.group(1) if budget else '–'} (relative) over the run", lr),
    ]
    out = ["| case | result | results file |", "|---|---|---|"]
    out += [f"| {a} | {b} | `{c.relative_to(ROOT)}` |" for a, b, c in rows]
    return "\n".join(out)


def _nth_cell(path: Path, row: str, column: int, occurrence: int) -> str:
    """The ``column`` cell of the ``occurrence``-th (1-based) row of the first table whose first cell is ``row``."""
    hits = [_cells(ln) for ln in _tables(path.read_text())[0][2:] if _cells(ln)[0] == row]
    if len(hits) < occurrence:
        raise ValueError(f"{path.relative_to(ROOT)}: fewer than {occurrence} rows {row!r}")
    return hits[occurrence - 1][column]


#: the numerics presets as the front page lists them: (preset, what it is for, row of convergence_2h.md's last
#: table, the two_hour results file that times it on a quiet machine or None)
PRESETS = (
    ("default", "the article's 2 h; `Scene.paper()`, `huddle-rollout`", r"^`default`$", "0.25 m",
     "two_hour.md"),
    ("fast", "minutes-long runs, sweeps, the benchmarks that pin it", r"^`fast`$", "0.5 m", "two_hour_fast.md"),
    ("quick", "RL episodes; `Scene.training()`", r"^`quick`$", "0.5 m", None),
    ("accurate", "the article's stepping on the default grid (`huddle-rollout --full`)", r"^`accurate`$", "0.25 m",
     None),
)


def presets(path: Path) -> str:
    """One row per numerics preset: grid, use, 2-h wall time and error against the finest grid (``path``:
    convergence_2h.md; the quiet-machine wall times from two_hour*.md beside it)."""
    lines = _tables(path.read_text())[-1]
    head = _cells(lines[0])
    col = {name: i for i, name in enumerate(head)}
    tnz = next(i for n, i in col.items() if "TNZ" in n)
    dens = next(i for n, i in col.items() if "density" in n)
    inner = next(i for n, i in col.items() if "interior" in n)
    wall = next(i for n, i in col.items() if n.startswith("wall"))
    grid = next(i for n, i in col.items() if n.startswith("grid"))
    out = ["| preset | grid | use | 2-h wall, timed alone (s) | 2-h wall, beside other jobs (s) | − finest: TNZ (points) "
           "| / finest: density (%) | − finest: interior T_exp (°C) |",
           "|---|---|---|---|---|---|---|---|"]
    for name, use, row, spacing, quiet in PRESETS:
        hits = [_cells(ln) for ln in lines[2:] if re.search(row, _cells(ln)[0]) and _cells(ln)[grid].startswith(spacing)]
        if not hits:
            raise ValueError(f"{path.relative_to(ROOT)}: no row {row!r} on {spacing} in its last table")
        c = hits[0]
        q = "–" if quiet is None else cell(path.parent / quiet, 1, "median", 2).strip("*")  # the 1-thread median
        out.append(f"| `{name}` | {spacing} | {use} | {q} | {c[wall]} | {c[tnz]} | {c[dens]} | {c[inner]} |")
    return "\n".join(out)


RENDERERS: dict[str, Callable[[Path], str]] = {"rollout_summary": rollout_summary, "verification": verification,
                                               "presets": presets}


def _generated() -> dict[str, tuple[str, str, Callable[[], str]]]:
    """The tables generated from the code: name -> (begin marker, end marker, table)."""
    from huddle_env import limits, scene

    try:
        from huddle_env.envs import observations
    except ImportError:  # the package's flat layout
        from huddle_env import observations
    return {"scene-parameters": (scene.README_BEGIN, scene.README_END, scene.parameter_table),
            "scene-ranges": (scene.RANGES_BEGIN, scene.RANGES_END, scene.ranges_table),
            "run-limits": (limits.LIMITS_BEGIN, limits.LIMITS_END, limits.limits_table),
            "observation-table": (observations.OBS_README_BEGIN, observations.OBS_README_END,
                                  observations.observation_markdown)}


def fill_generated(text: str) -> str:
    """The document with every code-generated table rewritten between its markers."""
    for begin, end, make in _generated().values():
        start = 0
        while (i := text.find(begin, start)) >= 0:
            j = text.find(end, i)
            if j < 0:
                raise ValueError(f"{begin!r} has no {end!r}")
            body = "\n" + make().strip() + "\n"
            text = text[:i + len(begin)] + body + text[j:]
            start = i + len(begin) + len(body) + len(end)
    return text


def render(spec: str) -> str:
    """The generated body of one block from its marker's spec (``SOURCE key=value ...``)."""
    source, *opts = shlex.split(spec)
    kw = dict(o.split("=", 1) for o in opts)
    path = ROOT / source
    if not path.is_file():
        raise ValueError(f"results block names {source!r}, which is not a committed file")
    if "render" in kw:
        if kw["render"] not in RENDERERS:
            raise ValueError(f"results block: render={kw['render']!r}; choose one of {sorted(RENDERERS)}")
        return RENDERERS[kw["render"]](path)
    return table(path, int(kw.get("table", 1)), kw.get("rows"), kw.get("cols"))


def blocks(text: str) -> list[tuple[str, str]]:
    """(spec, current body) of every results block of a document."""
    out = []
    for m in OPEN.finditer(text):
        end = text.find(CLOSE, m.end())
        if end < 0:
            raise ValueError(f"results block {m.group('spec')!r} has no {CLOSE}")
        out.append((m.group("spec"), text[m.end():end].strip()))
    return out


def regenerate(text: str) -> str:
    """The document with every results block rewritten from its source."""
    def fill(m: re.Match) -> str:
        return f"{m.group(1)}\n{render(m.group('spec'))}\n{CLOSE}"

    pattern = re.compile(r"(<!-- results: (?P<spec>[^>]*?) -->).*?" + re.escape(CLOSE), re.S)
    return fill_generated(pattern.sub(fill, text))


def documents() -> list[Path]:
    paths: list[Path] = []
    for pat in DOCUMENTS:
        paths += sorted(ROOT.glob(pat))
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="only report blocks that differ; exit 1 if any")
    args = ap.parse_args(argv)
    stale = []
    for path in documents():
        text = path.read_text()
        try:
            new = regenerate(text)
        except ValueError as err:
            print(f"readme: {path.relative_to(ROOT)}: {err}", file=sys.stderr)
            return 2
        if new != text:
            stale.append(path.relative_to(ROOT))
            if not args.check:
                path.write_text(new)
    verb = "out of date" if args.check else "rewritten"
    print("\n".join(f"{p}: {verb}" for p in stale) or "every results block is up to date")
    return 1 if (stale and args.check) else 0


if __name__ == "__main__":
    sys.exit(main())
