"""Verification cases of the wind solver and their convergence tables.

Exact or published solutions only (docs/model.md, "Verification references"):

- Taylor–Green vortex on a periodic 2π box: u = sin x cos y e^{−2νt},
  v = −cos x sin y e^{−2νt}; RMS and max error of u at t = 1 s.
- Plane Poiseuille flow: periodic channel of height H = 1 m driven by a body
  force g, no-slip walls; u(y) = g y (H − y)/(2ν); max error / u_max at steady state.
- Lid-driven cavity, Re = 100, against Ghia, Ghia & Shin (1982), Tables I–II:
  max deviation of u on the vertical and v on the horizontal centreline
  (lid-speed units).
- Brinkman leak through a dense huddle: 50 touching discs (r = 0.25 m,
  hex spacing 0.5 m) in a 5 m/s stream at Δ = 0.25 m; max and mean speed in
  the cells with χ > 0.5, versus the penalise/project passes per step, for the
  incremental projection (default) and classical Chorin.

The functions are imported by tests/test_wind.py. ``python benchmarks/wind_convergence.py``
writes benchmarks/results/wind_convergence.{md,csv}.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from huddle_env.colony.placement import hex_lattice  # noqa: E402
from huddle_env.flow.wind import DEFAULT_PENALTY_TIME, Inflow, Outflow, Periodic, Wall, WindSolver  # noqa: E402

HERE = Path(__file__).resolve().parent


#: Ghia, Ghia & Shin (1982), Tables I–II, shipped with the tests (tests/data/README.md gives the citation)
REFERENCE_DIR = HERE.parent / "tests" / "data"


def reference_dir() -> Path:
    """The folder of the published reference tables (``tests/data`` of this repository)."""
    return REFERENCE_DIR


def load_reference(path: Path) -> np.ndarray:
    """Numeric rows of a reference CSV (comment lines '#' and the column header skipped), (n, 2)."""
    rows = []
    for line in Path(path).read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            rows.append([float(x) for x in line.split(",")])
        except ValueError:
            continue  # the header line
    return np.array(rows)


def _observed_order(errors, ns) -> list[float]:
    return [float(np.log(errors[k] / errors[k + 1]) / np.log(ns[k + 1] / ns[k])) for k in range(len(ns) - 1)]


def taylor_green(n: int, nu: float = 0.25, t_end: float = 1.0, advection: str = "hybrid") -> dict:
    """Taylor–Green vortex on an n x n periodic 2π box; errors of u at ``t_end``.

    ν = 0.25 m²/s keeps the cell Péclet number below 2 on every grid used, so
    the central scheme is tested; the stable step scales as Δ² there
    (diffusion limit), so the first-order time error also falls as Δ².
    """
    periodic = {side: Periodic() for side in ("west", "east", "south", "north")}
    s = WindSolver((n, n), 2 * np.pi / n, nu, boundaries=periodic, advection=advection,
                   velocity=lambda x, y: (np.sin(x) * np.cos(y), -np.cos(x) * np.sin(y)), cfl=0.5)
    steps = s.advance(t_end)
    g = s.grid
    xu, yu = np.meshgrid(g.x_faces, g.y_centres, indexing="ij")
    exact = np.sin(xu) * np.cos(yu) * np.exp(-2 * nu * s.time)
    err = s.u - exact
    return {"n": n, "rms": float(np.sqrt(np.mean(err**2))), "max": float(np.abs(err).max()), "steps": steps,
            "divergence": float(np.abs(s.divergence()).max())}


def poiseuille(ny: int, nu: float = 0.1, g: float = 1.0, t_end: float = 12.0, advection: str = "hybrid") -> dict:
    """Body-force-driven channel (periodic in x, no-slip walls, H = 1 m) from rest to ``t_end``.

    The slowest mode decays as exp(−π²ν t/H²): at t = 12 s its residual is
    ~7e-6 of u_max, below the space error on the grids used.
    """
    h = 1.0 / ny
    s = WindSolver((4, ny), h, nu, boundaries={"west": Periodic(), "east": Periodic(), "south": Wall(),
                                                "north": Wall()}, body_force=(g, 0.0), advection=advection, cfl=0.5)
    s.advance(t_end)
    y = s.grid.y_centres
    exact = g * y * (1.0 - y) / (2 * nu)
    umax = g / (8 * nu)
    return {"n": ny, "max_rel": float(np.abs(s.u - exact[None, :]).max() / umax),
            "v_max": float(np.abs(s.v).max())}


def cavity(n: int, t_end: float = 15.0, advection: str = "hybrid") -> dict:
    """Lid-driven cavity, Re = U L/ν = 100 (U = 1 m/s, L = 1 m), n x n cells; deviation from Ghia (1982)."""
    s = WindSolver((n, n), 1.0 / n, 0.01, boundaries={"north": Wall(velocity=1.0), "south": Wall(),
                                                       "west": Wall(), "east": Wall()}, advection=advection, cfl=0.5)
    s.advance(t_end)
    before = s.u.copy()
    s.advance(1.0)
    change = float(np.abs(s.u - before).max())
    ref = reference_dir()
    gu = load_reference(ref / "ghia1982_re100_u.csv")
    gv = load_reference(ref / "ghia1982_re100_v.csv")
    g = s.grid
    # u on the vertical centreline x = 0.5 (a column of u faces for even n), with the wall values
    if n % 2 == 0:
        uc = s.u[n // 2]
        vc = s.v[:, n // 2]
    else:
        uc = 0.5 * (s.u[n // 2] + s.u[n // 2 + 1])
        vc = 0.5 * (s.v[:, n // 2] + s.v[:, n // 2 + 1])
    yy = np.r_[0.0, g.y_centres, 1.0]
    uu = np.r_[0.0, uc, 1.0]
    xx = np.r_[0.0, g.x_centres, 1.0]
    vv = np.r_[0.0, vc, 0.0]
    du = np.abs(np.interp(gu[:, 0], yy, uu) - gu[:, 1])
    dv = np.abs(np.interp(gv[:, 0], xx, vv) - gv[:, 1])
    from scipy.interpolate import CubicSpline

    fine = np.linspace(0.05, 0.95, 90001)
    us = CubicSpline(g.y_centres, uc)(fine)
    vs = CubicSpline(g.x_centres, vc)(fine)
    extremes = {"u_min": float(us.min()), "y_u_min": float(fine[us.argmin()]), "v_max": float(vs.max()),
                "x_v_max": float(fine[vs.argmax()]), "v_min": float(vs.min()), "x_v_min": float(fine[vs.argmin()])}
    return {**extremes, "n": n, "u_dev": float(du.max()), "v_dev": float(dv.max()), "u_rms": float(np.sqrt(np.mean(du**2))),
            "v_rms": float(np.sqrt(np.mean(dv**2))), "steady_change": change,
            "u_line": np.interp(np.linspace(0, 1, 33), yy, uu), "v_line": np.interp(np.linspace(0, 1, 33), xx, vv)}


def dense_huddle_leak(iterations: int = 1, incremental: bool = True, t_end: float = 8.0,
                      viscosity: float = 0.02, penalty_time: float | None = None, advection: str = "hybrid") -> dict:
    """Flow inside a dense cluster of 50 touching discs (r = 0.25 m) in a 5 m/s stream, Δ = 0.25 m.

    Domain 40 m x 20 m (inflow west, outflow east, free-slip sides), cluster
    at (10 m, 10 m), ``t_end`` s from a uniform start (one flow-through is 8 s).
    """
    from huddle_env.coupling import solid_fraction

    s = WindSolver((160, 80), 0.25, viscosity, density=1.4224,
                   boundaries={"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True),
                               "north": Wall(slip=True)},
                   projection_iterations=iterations, incremental_pressure=incremental, advection=advection,
                   **({} if penalty_time is None else {"penalty_time": penalty_time}), cfl=0.5)
    chi = solid_fraction(s.grid, hex_lattice(0.5, (10.0, 10.0), n=50), 0.25)
    s.set_solid(chi)
    t0 = time.perf_counter()
    steps = s.advance(t_end)
    wall = time.perf_counter() - t0
    speed = np.linalg.norm(s.velocity_at_cells(), axis=-1)
    inside = chi > 0.5
    return {"iterations": iterations, "incremental": incremental, "cells": int(inside.sum()),
            "max": float(speed[inside].max()), "mean": float(speed[inside].mean()),
            "drag_x": float(s.solid_force()[0]), "drag_y": float(s.solid_force()[1]),
            "ms_per_step": 1e3 * wall / steps}


def main() -> None:
    ap = argparse.ArgumentParser(description="wind verification tables")
    ap.add_argument("--out", default=str(HERE / "results" / "wind_convergence"))
    args = ap.parse_args()
    rows = []
    md = ["# Wind solver verification", "",
          "Generated by `python benchmarks/wind_convergence.py`. Observed order p between successive grids: "
          f"log(e_coarse/e_fine)/log 2. Machine: {machine()}.", ""]

    tg = [taylor_green(n) for n in (16, 32, 64, 128)]
    ns = [r["n"] for r in tg]
    p_rms = _observed_order([r["rms"] for r in tg], ns)
    p_max = _observed_order([r["max"] for r in tg], ns)
    md += ["## Taylor–Green vortex (periodic 2π box, ν = 0.25 m²/s, t = 1 s, default cfl 0.5)", "",
           "Error of u against sin x cos y e^{−2νt}. Cell Péclet < 2: central advection; dt ∝ Δ² (diffusion limit).",
           "", "| n | steps | RMS error | max error | p (RMS) | p (max) |", "|---|---|---|---|---|---|"]
    for k, r in enumerate(tg):
        pr = f"{p_rms[k - 1]:.2f}" if k else "–"
        pm = f"{p_max[k - 1]:.2f}" if k else "–"
        md.append(f"| {r['n']} | {r['steps']} | {r['rms']:.3e} | {r['max']:.3e} | {pr} | {pm} |")
        rows.append({"case": "taylor_green", "n": r["n"], "error": r["max"], "error2": r["rms"],
                     "order": p_max[k - 1] if k else ""})

    po = [poiseuille(n) for n in (8, 16, 32, 64)]
    ns = [r["n"] for r in po]
    p = _observed_order([r["max_rel"] for r in po], ns)
    md += ["", "## Plane Poiseuille flow (periodic channel, H = 1 m, ν = 0.1 m²/s, g = 1 m/s², t = 12 s)", "",
           "Max error of u over u_max = gH²/(8ν) against u = g y (H − y)/(2ν); n cells across the channel.", "",
           "| n | max error / u_max | max abs v (m/s) | p |", "|---|---|---|---|"]
    for k, r in enumerate(po):
        md.append(f"| {r['n']} | {r['max_rel']:.3e} | {r['v_max']:.1e} | {p[k - 1]:.2f} |" if k else
                  f"| {r['n']} | {r['max_rel']:.3e} | {r['v_max']:.1e} | – |")
        rows.append({"case": "poiseuille", "n": r["n"], "error": r["max_rel"], "error2": "",
                     "order": p[k - 1] if k else ""})

    cv = [cavity(n) for n in (32, 64, 128)]
    ns = [r["n"] for r in cv]
    # self-convergence of the centreline profiles (the solver against itself on finer grids; not a test)
    d1 = max(np.abs(cv[0]["u_line"] - cv[1]["u_line"]).max(), np.abs(cv[0]["v_line"] - cv[1]["v_line"]).max())
    d2 = max(np.abs(cv[1]["u_line"] - cv[2]["u_line"]).max(), np.abs(cv[1]["v_line"] - cv[2]["v_line"]).max())
    p_self = float(np.log(d1 / d2) / np.log(2))
    p_ghia = _observed_order([max(r["u_dev"], r["v_dev"]) for r in cv], ns)
    md += ["", "## Lid-driven cavity, Re = 100, against Ghia, Ghia & Shin (1982)", "",
           "Max (and RMS) deviation over the tabulated points, lid-speed units; t = 15 s (+1 s to measure the "
           "change: 'steady change'). Ghia's own values (129², 2nd-order) carry ~1e-3 error, so the deviation "
           "stops falling once the grid is finer than that; the order vs Ghia is therefore not meaningful past "
           f"64². Self-convergence of the centreline profiles (32→64→128, 33 points): p = {p_self:.2f}.", "",
           "| n | max dev u | max dev v | RMS dev u | RMS dev v | steady change | p vs Ghia |",
           "|---|---|---|---|---|---|---|"]
    for k, r in enumerate(cv):
        pk = f"{p_ghia[k - 1]:.2f}" if k else "–"
        md.append(f"| {r['n']} | {r['u_dev']:.4f} | {r['v_dev']:.4f} | {r['u_rms']:.4f} | {r['v_rms']:.4f} | "
                  f"{r['steady_change']:.1e} | {pk} |")
        rows.append({"case": "cavity_ghia", "n": r["n"], "error": max(r["u_dev"], r["v_dev"]),
                     "error2": f"u {r['u_dev']:.5f} v {r['v_dev']:.5f}", "order": p_ghia[k - 1] if k else ""})
    gu = load_reference(reference_dir() / "ghia1982_re100_u.csv")
    gv = load_reference(reference_dir() / "ghia1982_re100_v.csv")
    md += ["", "Centreline extremes (cubic spline through the cell values):", "",
           "| source | u_min (at y) | v_max (at x) | v_min (at x) |", "|---|---|---|---|"]
    for r in cv:
        md.append(f"| this solver, {r['n']}² | {r['u_min']:.4f} ({r['y_u_min']:.3f}) | {r['v_max']:.4f} "
                  f"({r['x_v_max']:.3f}) | {r['v_min']:.4f} ({r['x_v_min']:.3f}) |")
    iu, iv = gu[:, 1].argmin(), gv[:, 1].argmin()
    md.append(f"| Ghia et al. 1982 (tabulated points) | {gu[iu, 1]:.4f} ({gu[iu, 0]:.3f}) | {gv[:, 1].max():.4f} "
              f"({gv[gv[:, 1].argmax(), 0]:.3f}) | {gv[iv, 1]:.4f} ({gv[iv, 0]:.3f}) |")
    md += ["", "High-accuracy solutions in the later literature are commonly quoted as u_min ≈ −0.2140 at "
           "y ≈ 0.458, v_max ≈ 0.1796 at x ≈ 0.237, v_min ≈ −0.2538 at x ≈ 0.810 (quoted from memory, not a "
           "stored reference; not used by any test): the deviation from Ghia that remains at 128² is Ghia's "
           "own grid error, which is why the test bound (0.02) is checked at 64²."]
    rows.append({"case": "cavity_self_convergence", "n": "32-64-128", "error": d2, "error2": d1, "order": p_self})

    md += ["", "## Brinkman leak through a dense huddle", "",
           "50 touching discs (r = 0.25 m, hex spacing 0.5 m) in a 5 m/s stream, Δ = 0.25 m, ν = 0.02 m²/s, "
           f"η = {DEFAULT_PENALTY_TIME:g} s (default), 160 x 80 cells, 8 s from a uniform start. Speed (m/s) in the cells with χ > 0.5; "
           "drag = solid_force()[0] (N/m) with ρ = 1.4224 kg/m³. ms/step: wall time on a shared machine "
           "(noisy; each extra pass costs one more pressure solve).", "",
           "| projection | passes per step | max speed inside | mean speed inside | drag (N/m) | ms/step |",
           "|---|---|---|---|---|---|"]
    for incremental in (True, False):
        for it in (1, 2, 3, 5, 10, 20):
            r = dense_huddle_leak(it, incremental)
            name = "incremental (default)" if incremental else "classical Chorin"
            md.append(f"| {name} | {it} | {r['max']:.2e} | {r['mean']:.2e} | {r['drag_x']:.1f} | "
                      f"{r['ms_per_step']:.2f} |")
            rows.append({"case": f"leak_{'incremental' if incremental else 'chorin'}", "n": it,
                         "error": r["max"], "error2": r["mean"], "order": ""})
            print(md[-1], flush=True)
    md += ["", "Leak versus the penalty time η (incremental projection, 1 pass): the Darcy leak η∇p/(ρχ).", "",
           "| η (s) | max speed inside | mean speed inside | drag (N/m) |", "|---|---|---|---|"]
    for eta in (1e-3, 1e-4, 1e-5, 1e-6):
        r = dense_huddle_leak(1, True, penalty_time=eta)
        md.append(f"| {eta:g} | {r['max']:.2e} | {r['mean']:.2e} | {r['drag_x']:.1f} |")
        rows.append({"case": "leak_vs_penalty_time", "n": eta, "error": r["max"], "error2": r["mean"], "order": ""})
        print(md[-1], flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    write_rows(out.with_suffix(".csv"), rows, ["case", "n", "error", "error2", "order"])
    print("\n".join(md))


if __name__ == "__main__":
    main()
