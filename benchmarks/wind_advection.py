"""Momentum advection schemes of the wind solver: verification, numerical viscosity, the huddle, robustness.

Compares ``advection="hybrid"`` (central blended with donor cell at cell
Péclet number > 2, forward Euler) with ``advection="limited"`` (the same
blend with the donor-cell face value replaced by a TVD-limited MUSCL face
value, Heun / SSP-RK2), see the module docstring of huddle_env.flow.wind.

Sections (each also a function, imported by tests/test_wind.py):

1. verification with both schemes (Taylor–Green, Poiseuille, Ghia cavity);
2. numerical viscosity: a Taylor–Green mode of wavelength λ (one box,
   periodic) advected by a uniform 5 m/s stream (along x or diagonally) at
   ν = 0; ν_num = −ln(E(t)/E(0)) / (4 k² t) from the kinetic energy E of the
   mode (exact: E constant at ν = 0), k = 2π/λ;
3. the huddle: 200 discs (r = 0.25 m, hex spacing 0.55 m) at (30, 25) m in a
   100 m x 50 m domain, Δ = 0.25 m, west Inflow(5), east Outflow, slip
   walls, ν = 0.02 m²/s, 30 s from a uniform start: speed profiles outside the
   windward and lateral edges, ring-averaged exposure speed of the perimeter
   birds (exposure_ring + ring_average, as coupling.py), drag, leak; and a
   single disc (speed one cell outside its side against potential flow);
4. robustness: 200 scattered discs moving (set_solid every 0.5 s), 5 m/s for
   60 s and a 20 m/s storm.

    python -m benchmarks.wind_advection [--sections 1,2,3,4] [--out benchmarks/results/wind_advection]

Each section writes its rows to ``<out>_<section>.csv`` (cells JSON-encoded); the markdown table
file ``<out>.md`` is assembled from whatever sections exist.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._machine import machine  # noqa: E402
from benchmarks._timing import write_rows  # noqa: E402
from benchmarks.wind_convergence import cavity, poiseuille, taylor_green  # noqa: E402
from huddle_env.colony.placement import hex_lattice  # noqa: E402
from huddle_env.coupling import exposure_ring, ring_average, sample_cells, solid_fraction  # noqa: E402
from huddle_env.flow.wind import DEFAULT_LIMITER, Inflow, Outflow, Periodic, Wall, WindSolver  # noqa: E402

HERE = Path(__file__).resolve().parent
SCHEMES = (("hybrid", "koren"), ("limited", "koren"), ("limited", "mc"))
CALM = 1.33  # m/s, wind-chill calm threshold (docs/model.md, "Exposure and heat loss")


def _name(adv, lim):
    return adv if adv == "hybrid" else f"limited ({lim})"


# --------------------------------------------------------------------------- 1 verification


def verification(advection: str) -> dict:
    tg = [taylor_green(n, advection=advection) for n in (16, 32, 64)]
    po = [poiseuille(n, advection=advection) for n in (8, 16, 32)]
    cv = cavity(64, advection=advection)
    o = lambda e, n: [float(np.log(e[k] / e[k + 1]) / np.log(n[k + 1] / n[k])) for k in range(len(n) - 1)]
    return {"advection": advection, "tg_rms": [r["rms"] for r in tg], "tg_order": o([r["rms"] for r in tg], [16, 32, 64]),
            "tg_div": max(r["divergence"] for r in tg), "po_err": [r["max_rel"] for r in po],
            "po_order": o([r["max_rel"] for r in po], [8, 16, 32]), "ghia_u": cv["u_dev"], "ghia_v": cv["v_dev"]}


# --------------------------------------------------------------------------- 2 numerical viscosity


def numerical_viscosity(advection: str, spacing: float, cells_per_wave: int, direction: str = "diagonal",
                        speed: float = 5.0, amplitude: float = 0.5, t_end: float = 4.0, viscosity: float = 0.0,
                        limiter: str = DEFAULT_LIMITER) -> float:
    """Effective numerical viscosity (m²/s) of a Taylor–Green mode advected by a uniform stream.

    Periodic box of one wavelength λ = cells_per_wave·Δ; u = U_x + A sin kx cos ky, v = U_y − A cos kx sin ky,
    (U_x, U_y) = speed·(1, 0) or speed·(1, 1)/√2. Exact at ν: the mode translates and decays as
    exp(−2νk²t), its kinetic energy as exp(−4νk²t); returns −ln(E(t)/E(0))/(4k²t) − ν.
    """
    n = cells_per_wave
    k = 2 * np.pi / (n * spacing)
    ux, uy = (speed, 0.0) if direction == "x" else (speed / np.sqrt(2), speed / np.sqrt(2))
    per = {s: Periodic() for s in ("west", "east", "south", "north")}
    s = WindSolver((n, n), spacing, viscosity, boundaries=per, advection=advection, limiter=limiter,
                   velocity=lambda x, y: (ux + amplitude * np.sin(k * x) * np.cos(k * y),
                                          uy - amplitude * np.cos(k * x) * np.sin(k * y)), cfl=0.5)

    def energy():
        return float(np.mean((s.u[:-1] - ux) ** 2) + np.mean((s.v[:, :-1] - uy) ** 2))

    e0 = energy()
    s.advance(t_end)
    return float(-np.log(energy() / e0) / (4 * k * k * s.time) - viscosity)


# --------------------------------------------------------------------------- 3 huddle


def huddle_scene(advection: str, positions: np.ndarray, spacing: float = 0.25, viscosity: float = 0.02,
                 speed: float = 5.0, limiter: str = DEFAULT_LIMITER, cfl: float | None = None) -> WindSolver:
    nx, ny = int(round(100.0 / spacing)), int(round(50.0 / spacing))
    kw = {"cfl": 0.5 if cfl is None else cfl}
    s = WindSolver((nx, ny), spacing, viscosity, density=1.4224, advection=advection, limiter=limiter,
                   boundaries={"west": Inflow(speed), "east": Outflow(), "south": Wall(slip=True),
                               "north": Wall(slip=True)}, **kw)
    s.set_solid(solid_fraction(s.grid, positions, 0.25))
    return s


def exposure_speed(s: WindSolver, positions: np.ndarray, radius: float = 0.25) -> np.ndarray:
    """Per bird: wind speed averaged on the ring one cell outside its body, weighted by the open fraction
    (exposure_ring + ring_average, the solid fraction sampled at the ring points, as in coupling.py)."""
    pts = exposure_ring(positions, radius, s.grid.spacing, offset_cells=1.0)
    speed = np.linalg.norm(s.sample(pts), axis=1)
    chi = sample_cells(s.grid, s.solid, pts)
    return ring_average(speed, chi)


def huddle(advection: str, limiter: str = DEFAULT_LIMITER, t_end: float = 30.0, spacing: float = 0.25) -> dict:
    pos = hex_lattice(0.55, (30.0, 25.0), n=200)
    s = huddle_scene(advection, pos, spacing, limiter=limiter)
    t0 = time.perf_counter()
    steps = s.advance(t_end)
    wall = time.perf_counter() - t0
    c = pos.mean(axis=0)
    r = np.hypot(*(pos - c).T)
    perim = r >= np.quantile(r, 0.8)
    V = exposure_speed(s, pos)
    west = perim & (pos[:, 0] < c[0] - 0.5 * r.max())
    east = perim & (pos[:, 0] > c[0] + 0.5 * r.max())
    side = perim & ~west & ~east
    # profiles: along y = c_y west of the windward edge, along x = c_x north of the lateral edge
    on_row = np.abs(pos[:, 1] - c[1]) < 0.3
    x_edge = pos[on_row, 0].min() - 0.25
    on_col = np.abs(pos[:, 0] - c[0]) < 0.3
    y_edge = pos[on_col, 1].max() + 0.25
    d = np.array([0.25, 0.5, 1.0, 2.0, 3.0, 5.0])
    wind_prof = np.linalg.norm(s.sample(np.column_stack([x_edge - d, np.full_like(d, c[1])])), axis=1)
    side_prof = np.linalg.norm(s.sample(np.column_stack([np.full_like(d, c[0]), y_edge + d])), axis=1)
    chi = s.solid
    spd = np.linalg.norm(s.velocity_at_cells(), axis=-1)
    inside = chi > 0.5
    return {"advection": advection, "limiter": limiter, "steps": steps, "dt": t_end / steps,
            "ms_per_step": 1e3 * wall / steps, "profile_d": d.tolist(), "windward": wind_prof.tolist(),
            "lateral": side_prof.tolist(), "V_perim_mean": float(V[perim].mean()), "V_perim_min": float(V[perim].min()),
            "V_perim_max": float(V[perim].max()), "V_west": float(V[west].mean()), "V_side": float(V[side].mean()),
            "V_east": float(V[east].mean()), "frac_above_calm": float((V[perim] > CALM).mean()),
            "V_all_mean": float(V.mean()), "drag_x": float(s.solid_force()[0]), "lift_y": float(s.solid_force()[1]),
            "leak_mean": float(spd[inside].mean()), "leak_max": float(spd[inside].max()),
            "max_speed": float(spd.max())}


def single_disc(advection: str, limiter: str = DEFAULT_LIMITER, t_end: float = 20.0, spacing: float = 0.25,
                radius: float = 0.25, speed: float = 5.0, domain=(40.0, 20.0)) -> dict:
    """One disc at (10 m, 10 m) in a 5 m/s stream; speed at the side points one cell outside the body
    (radius r + Δ, θ = ±90°) and the ring-averaged exposure, against potential flow past a cylinder:
    |u| = U (1 + r²/R²) at the side, U sqrt(1 − 2(r/R)² cos 2θ + (r/R)⁴) on the ring."""
    nx, ny = int(round(domain[0] / spacing)), int(round(domain[1] / spacing))
    s = WindSolver((nx, ny), spacing, 0.02, density=1.4224, advection=advection, limiter=limiter,
                   boundaries={"west": Inflow(speed), "east": Outflow(), "south": Wall(slip=True),
                               "north": Wall(slip=True)}, cfl=0.5)
    pos = np.array([[10.0, 10.0]])
    s.set_solid(solid_fraction(s.grid, pos, radius))
    s.advance(t_end)
    R = radius + spacing
    sides = np.array([[10.0, 10.0 + R], [10.0, 10.0 - R]])
    side = float(np.linalg.norm(s.sample(sides), axis=1).mean())
    ang = 2.0 * np.pi * (np.arange(8) + 0.5) / 8
    pot_ring = float((speed * np.sqrt(1 - 2 * (radius / R) ** 2 * np.cos(2 * ang) + (radius / R) ** 4)).mean())
    return {"advection": advection, "limiter": limiter, "side": side, "side_potential": speed * (1 + (radius / R) ** 2),
            "ring": float(exposure_speed(s, pos)[0]), "ring_potential": pot_ring, "surface_potential": 2 * speed}


# --------------------------------------------------------------------------- 4 robustness


def robustness(advection: str, speed: float, t_end: float, limiter: str = DEFAULT_LIMITER, seed: int = 0,
               cfl: float | None = None) -> dict:
    """200 discs scattered in a 20 m x 20 m patch round (30, 25) m, each moving by a random step of
    0.25 m (rms per axis) every 0.5 s (set_solid each time); max speed and finiteness over the run."""
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(20, 40, 200), rng.uniform(15, 35, 200)])
    s = huddle_scene(advection, pos, speed=speed, limiter=limiter, cfl=cfl)
    hist = []
    steps = 0
    t0 = time.perf_counter()
    for _m in range(int(round(t_end / 0.5))):
        pos = np.clip(pos + rng.normal(0, 0.25, pos.shape), [1, 1], [99, 49])
        s.set_solid(solid_fraction(s.grid, pos, 0.25))
        steps += s.advance(0.5)
        hist.append(max(float(np.abs(s.u).max()), float(np.abs(s.v).max())))
    wall = time.perf_counter() - t0
    finite = bool(np.all(np.isfinite(s.u)) and np.all(np.isfinite(s.v)))
    h = np.array(hist)
    return {"advection": advection, "speed": speed, "t_end": t_end, "steps": steps, "finite": finite,
            "max_speed": float(h.max()), "max_first_half": float(h[: len(h) // 2].max()),
            "max_second_half": float(h[len(h) // 2:].max()), "divergence": float(np.abs(s.divergence()).max()),
            "ms_per_step": 1e3 * wall / steps}


# --------------------------------------------------------------------------- driver


def run_section(sec: str) -> list[dict]:
    rows = []
    if sec == "1":
        for adv in ("hybrid", "limited"):
            rows.append(verification(adv))
            print(rows[-1], flush=True)
    elif sec == "2":
        for adv, lim in SCHEMES:
            for dx in (0.25, 0.5):
                for cpw in (8, 16, 32):
                    for direction in ("x", "diagonal"):
                        nu = numerical_viscosity(adv, dx, cpw, direction, limiter=lim)
                        rows.append({"scheme": _name(adv, lim), "dx": dx, "cells_per_wave": cpw,
                                     "direction": direction, "nu_num": nu})
                        print(rows[-1], flush=True)
    elif sec == "3":
        for adv, lim in SCHEMES:
            rows.append({"case": "disc", **single_disc(adv, lim)})
            print(rows[-1], flush=True)
        for adv, lim in SCHEMES[:2]:  # the MC limiter's ν_num is within 10 % of Koren's (section 2)
            rows.append({"case": "huddle", **huddle(adv, lim)})
            print(rows[-1], flush=True)
    elif sec == "4":
        for adv, speed, t_end in (("limited", 5.0, 60.0), ("limited", 20.0, 5.0), ("limited", 5.0, 20.0),
                                   ("hybrid", 5.0, 20.0)):
            rows.append(robustness(adv, speed, t_end))
            print(rows[-1], flush=True)
    return rows


def write_markdown(out: Path) -> None:
    def load(sec):
        p = Path(f"{out}_{sec}.csv")
        if not p.exists():
            return None
        with open(p, newline="") as f:
            return [{k: json.loads(v) for k, v in row.items() if v != ""} for row in csv.DictReader(f)]

    md = ["# Wind momentum advection: hybrid vs limited", "",
          "Generated by `python -m benchmarks.wind_advection` (sections written to `wind_advection_<n>.csv`, "
          "this file assembled from them). `hybrid`: central blended with donor cell where the cell Péclet "
          "number |a|Δ/ν > 2, forward Euler. `limited`: the same blend with the donor-cell face value replaced "
          "by a TVD-limited MUSCL face value (Koren κ = 1/3 or MC limiter), Heun (SSP-RK2), one projection per "
          f"step. Machine: {machine()}, shared with other jobs: wall times are noisy.", ""]
    v = load("1")
    if v:
        md += ["## 1. Verification (exact / published solutions)", "",
               "Taylor–Green (ν = 0.25, t = 1 s, n = 16, 32, 64): RMS error of u and observed orders; Poiseuille "
               "(n = 8, 16, 32): max error / u_max; Ghia cavity Re = 100 at 64²: max deviation (lid units). "
               "All cases have cell Péclet number <= 2, where both schemes use central face values; the "
               "difference in Taylor–Green is the time stepping (forward Euler's O(dt) error happens to cancel "
               "part of the O(Δ²) space error; Heun's does not: its error is the converged space error, "
               "measured unchanged at half the step).", "",
               "| scheme | TG RMS 16 / 32 / 64 | TG orders | TG max div (1/s) | Poiseuille 8 / 16 / 32 | orders | Ghia u / v |",
               "|---|---|---|---|---|---|---|"]
        for r in v:
            md.append(f"| {r['advection']} | {' / '.join(f'{x:.2e}' for x in r['tg_rms'])} | "
                      f"{' / '.join(f'{x:.2f}' for x in r['tg_order'])} | {r['tg_div']:.1e} | "
                      f"{' / '.join(f'{x:.2e}' for x in r['po_err'])} | {' / '.join(f'{x:.2f}' for x in r['po_order'])} | "
                      f"{r['ghia_u']:.4f} / {r['ghia_v']:.4f} |")
        md.append("")
    nv = load("2")
    if nv:
        md += ["## 2. Numerical viscosity (ν = 0, U = 5 m/s)", "",
               "Taylor–Green mode (A = 0.5 m/s) of wavelength λ = n_λ Δ in a periodic box of one wavelength, "
               "advected 4 s by a uniform 5 m/s stream along x or at 45°; ν_num = −ln(E(t)/E(0))/(4k²t) "
               "(m²/s) from the mode's kinetic energy (exact: constant). Compare the physical ν_eff = 0.02 m²/s "
               "and donor cell's estimate |u|Δ/2 (0.625 m²/s at Δ = 0.25 along x).", "",
               "| scheme | Δ (m) | λ/Δ | ν_num along x | ν_num at 45° |", "|---|---|---|---|---|"]
        keys = sorted({(r["scheme"], r["dx"], r["cells_per_wave"]) for r in nv},
                      key=lambda t: ([s for s in dict.fromkeys(r["scheme"] for r in nv)].index(t[0]), t[1], t[2]))
        for sc, dx, c in keys:
            g = {r["direction"]: r["nu_num"] for r in nv if (r["scheme"], r["dx"], r["cells_per_wave"]) == (sc, dx, c)}
            md.append(f"| {sc} | {dx} | {c} | {g.get('x', float('nan')):.4f} | {g.get('diagonal', float('nan')):.4f} |")
        md.append("")
    h = load("3")
    if h:
        discs = [r for r in h if r["case"] == "disc"]
        huds = [r for r in h if r["case"] == "huddle"]
        md += ["## 3. The huddle and a single disc (Δ = 0.25 m, U = 5 m/s, ν = 0.02 m²/s)", ""]
        if discs:
            r0 = discs[0]
            md += ["Single disc r = 0.25 m at (10, 10) m in a 40 m x 20 m stream, 20 s: mean speed at the two side "
                   f"points one cell outside the body (R = r + Δ = 0.5 m; potential flow U(1 + r²/R²) = "
                   f"{r0['side_potential']:.2f} m/s there, 2U = {r0['surface_potential']:.0f} m/s on the surface) "
                   f"and the ring-averaged exposure speed (potential flow: {r0['ring_potential']:.2f} m/s).", "",
                   "| scheme | side speed (m/s) | / potential | ring exposure (m/s) | / potential |", "|---|---|---|---|---|"]
            for r in discs:
                md.append(f"| {_name(r['advection'], r['limiter'])} | {r['side']:.2f} | {r['side'] / r['side_potential']:.2f} | "
                          f"{r['ring']:.2f} | {r['ring'] / r['ring_potential']:.2f} |")
            md.append("")
        if huds:
            d = huds[0]["profile_d"]
            md += ["200 discs (r = 0.25 m, hex spacing 0.55 m) round (30, 25) m, domain 100 m x 50 m (400 x 200), "
                   "30 s from a uniform start. Speed (m/s) at distance d outside the windward edge (along y = y_c) and "
                   "the lateral (north) edge (along x = x_c):", "",
                   "| scheme | edge | " + " | ".join(f"d = {x:g} m" for x in d) + " |",
                   "|---|---|" + "---|" * len(d)]
            for r in huds:
                for edge in ("windward", "lateral"):
                    md.append(f"| {_name(r['advection'], r['limiter'])} | {edge} | " +
                              " | ".join(f"{x:.2f}" for x in r[edge]) + " |")
            md += ["", "Exposure speed V (m/s; exposure_ring + ring_average, as the penguins sense it) of the "
                   "perimeter birds (the 20 % farthest from the centroid; west / side / east thirds by x), the "
                   f"fraction of them above the calm threshold {CALM} m/s, all birds' mean; drag and lift "
                   "(N/m, ρ = 1.4224 kg/m³, last step), leak (speed in χ > 0.5 cells), stable step and wall ms/step:", "",
                   "| scheme | V perim mean (min–max) | V west / side / east | > calm | V all | drag / lift | leak mean / max | dt (s) | ms/step |",
                   "|---|---|---|---|---|---|---|---|---|"]
            for r in huds:
                md.append(f"| {_name(r['advection'], r['limiter'])} | {r['V_perim_mean']:.2f} ({r['V_perim_min']:.2f}–"
                          f"{r['V_perim_max']:.2f}) | {r['V_west']:.2f} / {r['V_side']:.2f} / {r['V_east']:.2f} | "
                          f"{r['frac_above_calm']:.0%} | {r['V_all_mean']:.2f} | {r['drag_x']:.0f} / {r['lift_y']:.0f} | "
                          f"{r['leak_mean']:.1e} / {r['leak_max']:.1e} | {r['dt']:.4f} | {r['ms_per_step']:.1f} |")
            md += ["", "Drag and lift are those of the last step (instantaneous): with less numerical viscosity the "
                   "wake of the huddle is unsteady (vortex shedding), so they oscillate. The ring points lie "
                   "0.25 m (one cell) from each body: their bilinear stencils reach the penalised cells, and about "
                   "half of a perimeter bird's ring faces the gaps inside the huddle; the wind speed one cell "
                   "out of the lateral edge (profile table) is what the advection scheme changes.", ""]
    rb = load("4")
    if rb:
        md += ["## 4. Robustness: 200 scattered moving discs", "",
               "200 discs scattered in 20 m x 20 m round (30, 25) m, each moved by a random 0.25 m (rms per axis) "
               "step every 0.5 s (set_solid), Δ = 0.25 m, default cfl; max |u|, |v| over the first and second "
               "half of the run (growth would show as a larger second half).", "",
               "| scheme | U (m/s) | simulated (s) | steps | finite | max speed 1st / 2nd half | final max div (1/s) | ms/step |",
               "|---|---|---|---|---|---|---|---|"]
        for r in rb:
            md.append(f"| {r['advection']} | {r['speed']:g} | {r['t_end']:g} | {r['steps']} | {r['finite']} | "
                      f"{r['max_first_half']:.1f} / {r['max_second_half']:.1f} | {r['divergence']:.1e} | "
                      f"{r['ms_per_step']:.1f} |")
        md.append("")
    out.with_suffix(".md").write_text("\n".join(md) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default="1,2,3,4")
    ap.add_argument("--out", default=str(HERE / "results" / "wind_advection"))
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for sec in args.sections.split(","):
        if sec.strip():
            rows = run_section(sec.strip())
            write_rows(f"{out}_{sec.strip()}.csv", [{k: json.dumps(v) for k, v in r.items()} for r in rows])  # cells JSON-encoded
    write_markdown(out)
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
