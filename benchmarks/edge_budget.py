"""Heat budget across the huddle's edge, from a warm restart, on two grids: what carries the heat out.

    python benchmarks/edge_budget.py                                   # the variants of VARIANTS
    python benchmarks/edge_budget.py --variant base --variant kappa0   # some of them
    python benchmarks/edge_budget.py --report                          # only rewrite the .md

A paper-scene run (N = 200, seed 0, Δ = 0.5 m, the default model) is stored at 60 min (positions,
air temperature). Each variant restarts from it (``Simulation(positions=, air_temperature=)``, the
field regridded by ``heat.sample``) on Δ = 0.5 and 0.25 m with one change and runs one more hour.
Every 5 min it records the TNZ fraction, the interior birds' mean T_exp, the excess heat of the air
within 6 m of the huddle's centroid, and the heat fluxes (W) out of the cells within R of the centroid
for R = R_h + 0.5 m, R_h + 1.5 m (R_h = √(hull area/π)), each split as the implicit scheme forms it:
the advective donor-cell flux u_f (T_up − T_a) ρ c H = central u_f (T̄_f − T_a) ρ c H + the numerical
diffusion −|u_f| (T_R − T_L)/2 ρ c H; the physical diffusion −κ (T_R − T_L)/Δ ρ c H. Fluxes are
instantaneous (the frozen wind and the field at the record); their means over the hour are reported.

Writes ``benchmarks/results/edge_budget.csv`` (one row per variant, grid, record) and ``edge_budget.md``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks._models import RULE_ALONE_FAST  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
CSV = RESULTS / "edge_budget.csv"
STATE = Path("/tmp/edge_budget_state_d0.5_s0_60min.npz")

#: the model with its lengths in grid cells: χ ramp one cell (faces penalised Δ past the body's edge), exposure
#: ring 2 cells out (on Δ = 0.5 m the same as the default's 0.5 m reach and 1 m ring)
CELLS = {"solid_reach": 0.0, "exposure_offset": 0.0}
#: variant -> (what changes, scene overrides): one change of the cell model each (then both reach and ring, the default
#: itself, then one thing of the default)
VARIANTS = {
    "base": ("the cell model (faces penalised 1 cell past the edge, ring 2 cells out)", dict(CELLS)),
    "kappa0": ("κ_eff = 0 (only the scheme's numerical diffusion)", {**CELLS, "eddy_diffusivity": 0.0}),
    "heat_every1": ("heat advanced every coupling step (1 s)", {**CELLS, "heat_every": 1}),
    "deposit_0.5m": ("heat deposited over 0.5 m radius", {**CELLS, "heat_deposition_radius": 0.5}),
    "ring_1m": ("exposure ring 1 m outside the body on every grid", {**CELLS, "exposure_offset": 1.0}),  # 0.5 m: base
    "reach_0.375m": ("faces penalised 0.375 m past the edge (χ ramp 0.5 m at Δ = 0.25 m)",
                     {**CELLS, "solid_reach": 0.375}),
    "reach_0.375m_ring_1m": ("both of the two above", {"solid_reach": 0.375, "exposure_offset": 1.0}),  # 0.5 m: base
    "default": ("the default: faces penalised 0.5 m past the edge, ring 1 m out, on every grid", {}),  # 0.5 m: base
    "default_limited_wind": ("the default with the limited (TVD) wind scheme: ~11x less numerical viscosity",
                             {"wind_advection": "limited"}),
}
#: variants that on Δ = 0.5 m are the cell model itself (0.5 m reach = one cell's ramp, 1 m = 2 cells): run on 0.25 m only
SAME_AS_BASE_AT_HALF = ("ring_1m", "reach_0.375m_ring_1m", "default")
GRIDS = (0.5, 0.25)
RECORD_S = 300.0
HOUR_S = 3600.0
FIELDS = ["variant", "grid", "t_min", "tnz_fraction", "interior_t_exp", "excess_6m_kkm2", "hull_radius_m",
          "released_w", "core_speed_m_s"] + [f"{kind}_{reg}_w" for reg in ("d0.5", "d1", "d2", "core")
                                             for kind in ("adv", "numdiff", "diff")]


def overrides_for(variant: str, grid: float) -> dict:
    return dict(VARIANTS[variant][1])


def make_state() -> None:
    from huddle_env import Scene, Simulation
    sim = Simulation(Scene.paper(n_penguins=200, grid_spacing=0.5, **{**RULE_ALONE_FAST, **CELLS}), seed=0)
    sim.run(until=HOUR_S)
    np.savez_compressed(STATE, positions=sim.positions, air_temperature=sim.heat.temperature)


def fluxes_out(sim, inside: np.ndarray) -> tuple[float, float, float]:
    """(central advective, numerical diffusion, physical diffusion) heat flux out of the cells
    ``inside`` (bool (nx, ny)), W."""
    h = sim.grid.spacing
    T = sim.heat.temperature - sim.scene.air.air_temperature
    u, v = sim.wind_faces()
    inside = inside.astype(float)
    kappa = sim.scene.air.eddy_diffusivity
    rho_c_h = sim.scene.air.air_density * sim.scene.air.air_heat_capacity * sim.scene.air.layer_height
    tot = np.zeros(3)
    # interior faces between cells L = (i-1, j) and R = (i, j) (x), L = (i, j-1) and R = (i, j) (y)
    for vel, TL, TR, inL, inR in ((u[1:-1, :], T[:-1, :], T[1:, :], inside[:-1, :], inside[1:, :]),
                                  (v[:, 1:-1], T[:, :-1], T[:, 1:], inside[:, :-1], inside[:, 1:])):
        sign = inL - inR  # +1: leaves the region along +x (+y); -1: along -x (-y)
        central = vel * 0.5 * (TL + TR)
        numdiff = -np.abs(vel) * 0.5 * (TR - TL)
        diff = -kappa * (TR - TL) / h
        for k, f in enumerate((central, numdiff, diff)):
            tot[k] += float(np.sum(sign * f)) * h * rho_c_h
    return tuple(tot)


def regions(sim, centre) -> dict:
    """Cell sets: within d of a body centre (d = 0.5, 1, 2 m) and, inside the huddle, the disc of
    radius R_h − 1.5 m round the centroid."""
    from scipy.spatial import cKDTree

    g = sim.grid
    xc, yc = np.meshgrid(g.x_centres, g.y_centres, indexing="ij")
    pts = np.column_stack([xc.ravel(), yc.ravel()])
    dist, _ = cKDTree(sim.positions).query(pts, distance_upper_bound=3.0)
    dist = dist.reshape(g.shape)
    m = sim.metrics()
    rh = math.sqrt(m["largest_area_m2"] / math.pi)
    out = {f"d{d:g}": dist <= d for d in EDGE_DISTANCES}
    out["core"] = (xc - centre[0]) ** 2 + (yc - centre[1]) ** 2 <= max(rh - 1.5, 0.5) ** 2
    return out


EDGE_DISTANCES = (0.5, 1.0, 2.0)
REGIONS = tuple(f"d{d:g}" for d in EDGE_DISTANCES) + ("core",)


def child(spec: dict) -> list[dict]:
    from huddle_env import Scene, Simulation
    from huddle_env.flow.grid import Grid
    from huddle_env.flow.heat import HeatSolver

    st = np.load(STATE)
    base = Scene.paper(n_penguins=200, grid_spacing=0.5, **RULE_ALONE_FAST)
    src = HeatSolver(Grid(base.domain.shape, 0.5))
    src.reset(st["air_temperature"])
    scene = Scene.paper(n_penguins=200, grid_spacing=spec["grid"], **{**RULE_ALONE_FAST, **spec["overrides"]})
    sim = Simulation(scene, seed=0, positions=st["positions"], air_temperature=src.sample)
    rows = []
    t = 0.0
    while True:
        m = sim.metrics()
        centre = (m["largest_centroid_x_m"], m["largest_centroid_y_m"])
        rh = math.sqrt(m["largest_area_m2"] / math.pi)
        g = sim.grid
        xc, yc = np.meshgrid(g.x_centres, g.y_centres, indexing="ij")
        near = (xc - centre[0]) ** 2 + (yc - centre[1]) ** 2 <= 36.0
        row = {"t_min": t / 60.0, "tnz_fraction": m["tnz_fraction"], "interior_t_exp": m["interior_t_exp"],
               "excess_6m_kkm2": float(np.sum(sim.heat.temperature[near] - scene.air.air_temperature)) * g.spacing ** 2 * 1e-3,
               "hull_radius_m": rh, "released_w": float(np.sum(sim.heat_loss))}
        regs = regions(sim, centre)
        for reg, mask in regs.items():
            c, nd, d = fluxes_out(sim, mask)
            row.update({f"adv_{reg}_w": c, f"numdiff_{reg}_w": nd, f"diff_{reg}_w": d})
        speed = sim.wind_speed_field()
        row["core_speed_m_s"] = float(np.mean(speed[regs["core"]]))
        rows.append(row)
        if t >= HOUR_S - 1e-9:
            break
        t += RECORD_S
        sim.run(until=t)
    return rows


def run_child(spec: dict) -> list[dict]:
    from benchmarks._timing import run_child as child

    return child(__file__, spec, cwd=ROOT)


def read_rows() -> list[dict]:
    if not CSV.exists():
        return []
    with open(CSV, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in FIELDS[1:]:
            r[k] = float(r[k])
    return rows


def report(rows: list[dict]) -> str:
    lines = ["# Heat budget across the huddle's edge (`python benchmarks/edge_budget.py`)", "",
             "Warm restart from the paper scene's 60-min state (N = 200, seed 0, Δ = 0.5 m), "
             "one change per variant (of the cell model; `default_limited_wind`: of the default), one more hour on Δ = 0.5 and 0.25 m. At the end: TNZ fraction, interior "
             "T_exp, the excess heat ∫(T − T_a) dA within 6 m of the centroid (start → end). Means of the 5-min "
             "records over the hour: the birds' release, the mean wind speed in the core (within R_h − 1.5 m of the "
             "centroid, R_h = √(hull area/π)) and the heat flux (W) out of four regions — cells within 0.5, 1 and "
             "2 m of a body centre, and the core — split as the implicit scheme forms it: advection by the "
             "central face value u_f (T̄_f − T_a), the donor cell's numerical diffusion −|u_f| (T_R − T_L)/2 (their "
             "sum is the scheme's upwind flux), and the physical diffusion −κ_eff (T_R − T_L)/Δ, each × ρ c H. "
             "On Δ = 0.5 m `ring_1m`, `reach_0.375m_ring_1m` and `default` are the cell model itself (a 0.5 m reach "
             "is that grid's one-cell ramp, 1 m its 2 cells; bit for bit): their row there is `base`'s.", "",
             "| variant | change | Δ (m) | TNZ end | interior T_exp end (°C) | excess 6 m (K·m²) | released (W) | "
             "core wind (mm/s) | core: adv / num / κ (W) | 0.5 m: adv / num / κ | 1 m: adv / num / κ | 2 m: adv / num / κ |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for var in VARIANTS:
        for g in GRIDS:
            rs = [r for r in rows if r["variant"] == var and r["grid"] == g]
            if not rs:
                continue
            rs.sort(key=lambda r: r["t_min"])
            mean = {k: float(np.mean([r[k] for r in rs[1:]])) for k in FIELDS[3:]}
            cells = [" / ".join(f"{mean[f'{kind}_{reg}_w']:.0f}" for kind in ("adv", "numdiff", "diff"))
                     for reg in ("core", "d0.5", "d1", "d2")]
            lines.append(f"| `{var}` | {VARIANTS[var][0]} | {g:g} | {rs[-1]['tnz_fraction']:.3f} | "
                         f"{rs[-1]['interior_t_exp']:.2f} | {rs[0]['excess_6m_kkm2'] * 1e3:.0f} → "
                         f"{rs[-1]['excess_6m_kkm2'] * 1e3:.0f} | {mean['released_w']:.0f} | "
                         f"{mean['core_speed_m_s'] * 1e3:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", action="append", default=None, choices=list(VARIANTS))
    ap.add_argument("--grids", type=float, nargs="+", default=list(GRIDS))
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(child(json.loads(args.child))))
        return
    rows = read_rows()
    if not args.report:
        if not STATE.exists():
            make_state()
        done = {(r["variant"], r["grid"]) for r in rows}
        new = not CSV.exists()
        for var in args.variant or list(VARIANTS):
            for g in args.grids:
                if (var, g) in done or (g == 0.5 and var in SAME_AS_BASE_AT_HALF):
                    continue
                out = run_child({"grid": g, "overrides": overrides_for(var, g)})
                with open(CSV, "a", newline="") as fh:
                    w = csv.DictWriter(fh, fieldnames=FIELDS)
                    if new:
                        w.writeheader()
                        new = False
                    for r in out:
                        w.writerow({"variant": var, "grid": g, **{k: f"{r[k]:.6g}" for k in FIELDS[2:]}})
                print(f"{var} Δ={g:g}: TNZ {out[-1]['tnz_fraction']:.3f}, interior {out[-1]['interior_t_exp']:.2f} °C, "
                      f"excess {out[0]['excess_6m_kkm2'] * 1e3:.0f} → {out[-1]['excess_6m_kkm2'] * 1e3:.0f} K·m²",
                      flush=True)
        rows = read_rows()
    (RESULTS / "edge_budget.md").write_text(report(rows))
    print(report(rows))


if __name__ == "__main__":
    main()
