"""Open ice: the fringe band against a long inflow/outflow channel, and the open-ice scene under the rule.

``python benchmarks/open_ice.py [--quick]`` writes ``benchmarks/results/open_ice.md``:

1. *Obstacles.* A fixed disc (D = 2 m) and a fixed block of 200 discs (the bodies of a 200-bird huddle,
   hex-packed at the hard-core distance, with the scene's χ ramp) in the open field (periodic both ways,
   a 100 m physical field + the fringe) against the same obstacle in a long channel of the same width
   (inflow 30 m upstream, outflow 130 m downstream, periodic sides as the open field's): the time-mean
   drag and the time-mean wake deficit 5 D downstream on the centre line, for several fringe lengths and
   strengths; with the deviation of the wind entering the physical field (x = 0) from the far field.
   The scene's air and numerics (Δ = 0.25 m, ν = 0.02 m²/s, U = 5 m/s, hybrid wind at cfl 0.9).
2. *Empty field.* The uniform wind and the ambient air through 200 s of the open-ice scene with no
   birds: the largest change (m/s, K).
3. *The rule on open ice.* Scene.open_ice (its frame following the colony, and with follow_colony off)
   against Scene.paper (N = 200, default numerics, same seeds, the same process): TNZ fraction, hull
   density, interior T_exp, the closest approach of a bird to its bounds (the fringe band's margin and the
   seam), the share of bird-time within 2 m of them, the frame's offset at the end, the warmest air
   entering the physical field above ambient, the heat budget's residual, and the wall time.

``--skip-obstacles`` keeps the obstacle table of the results file as it stands and reruns the rest.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huddle_env import Scene, Simulation  # noqa: E402
from huddle_env.colony.placement import hex_lattice  # noqa: E402
from huddle_env.coupling import ramp_width_for_reach, solid_fraction  # noqa: E402
from huddle_env.flow.boundaries import Inflow, Outflow, Periodic  # noqa: E402
from huddle_env.flow.fringe import Fringe  # noqa: E402
from huddle_env.flow.grid import Grid  # noqa: E402
from huddle_env.flow.wind import WindSolver  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "open_ice.md"
HEAT_RESULTS = ROOT / "benchmarks" / "results" / "open_ice_heat.md"

H = 0.25
NU = 0.02
U = 5.0
RHO = 1.4224
WIDTH = 50.0
UPSTREAM = 30.0  # obstacle centre from the inflow (channel) / from the fringe's downstream end (open field)
FIELD = 100.0  # physical field of the open domain
CHANNEL = 160.0


def obstacle_mask(kind: str, length: float, x_centre: float) -> tuple[np.ndarray, float]:
    """(χ at cell centres, obstacle width across the wind D, m) of a disc or the 200-body block."""
    grid = Grid((round(length / H), round(WIDTH / H)), H)
    yc = 0.5 * WIDTH
    if kind == "disc":
        d = 2.0
        xc, ycc = np.meshgrid(grid.x_centres, grid.y_centres, indexing="ij")
        r = np.hypot(xc - x_centre, ycc - yc)
        return np.clip((0.5 * d - r) / H + 0.5, 0.0, 1.0), d
    scene = Scene.paper()
    pts = hex_lattice(scene.hard_core_distance, (x_centre, yc), n=200)
    chi = np.zeros(grid.shape)
    solid_fraction(grid, pts, scene.body_radius, out=chi,
                   ramp_width=ramp_width_for_reach(scene.solid_reach, H))
    width = float(pts[:, 1].max() - pts[:, 1].min()) + 2 * scene.body_radius
    return chi, width


def run_case(kind: str, domain: str, fringe_length: float = 28.0, strength: float = 24.0,
             spinup: float = 40.0, average: float = 60.0) -> dict:
    """Time-mean drag (N/m), wake deficit 5 D downstream, and the largest |u − U|, |v| entering the field."""
    if domain == "channel":
        length, x0 = CHANNEL, UPSTREAM
        bnd = {"west": Inflow(U), "east": Outflow(), "south": Periodic(), "north": Periodic()}
        fringe = None
    else:
        length, x0 = FIELD + fringe_length, UPSTREAM
        bnd = {s: Periodic() for s in ("west", "east", "south", "north")}
        fringe = Fringe(start=FIELD, length=fringe_length, strength=strength, velocity=(U, 0.0))
    chi, d = obstacle_mask(kind, length, x0)
    w = WindSolver((round(length / H), round(WIDTH / H)), H, NU, RHO, boundaries=bnd, solid=chi, fringe=fringe)
    t0 = time.perf_counter()
    w.advance(spinup)
    i_wake = round((x0 + 5 * d) / H)  # u face 5 D downstream
    j_mid = round(0.5 * WIDTH / H)  # the centre line between two cell rows: mean of both
    drag = wake = 0.0
    inflow_dev = 0.0
    t = 0.0
    while t < average - 1e-9:
        dt = min(w.stable_time_step(), average - t)
        w.step(dt)
        t += dt
        drag += w.solid_force()[0] * dt
        wake += (1.0 - 0.5 * (w.u[i_wake, j_mid - 1] + w.u[i_wake, j_mid]) / U) * dt
        inflow_dev = max(inflow_dev, float(np.abs(w.u[0] - U).max()), float(np.abs(w.v[0]).max()))
    return {"drag": drag / average, "wake": wake / average, "inflow_dev": inflow_dev, "D": d,
            "seconds": time.perf_counter() - t0}


def heat_in_solve_or_split() -> list[str]:
    """The air the band returns to the field: λ inside the implicit solve (what HeatSolver does) against the
    band applied after each step (split), for a warm patch upstream of the band, at the 20 s heat step and at 1 s."""
    from huddle_env.flow.heat.solver import HeatSolver

    grid = Grid((256, 100), 0.5)  # 128 m x 50 m, the band at 100..128 m
    fringe = Fringe(start=100.0, length=28.0, strength=Scene.open_ice().fringe_strength, velocity=(U, 0.0))
    periodic = {s: Periodic() for s in ("west", "east", "south", "north")}
    u, v = np.full((257, 100), U), np.zeros((256, 101))
    src = np.zeros(grid.shape)
    src[76:92, 42:58] = 60.0  # an 8 m x 8 m warm patch at x = 38..46 m, 60 W/m²
    lam = fringe.rate(grid.x_centres)[:, None]
    rows = ["| heat step (s) | λ in the implicit solve: warm inflow (K) | λ after each step (split): warm inflow (K) |",
            "|---|---|---|"]
    for dt in (1.0, 20.0):
        inside = HeatSolver(grid, periodic, fringe=fringe, ambient=-25.0)
        split = HeatSolver(grid, periodic, ambient=-25.0)
        for _ in range(int(1200.0 / dt)):
            inside.step(dt, u, v, src)
            split.step(dt, u, v, src)
            split.temperature[...] = -25.0 + (split.temperature + 25.0) / (1.0 + lam * dt)
        rows.append(f"| {dt:g} | {np.abs(inside.temperature[0] + 25.0).max():.1e} | "
                    f"{np.abs(split.temperature[0] + 25.0).max():.1e} |")
    return ["# Open ice: the band on the air temperature, in the solve or split", "",
            "`python benchmarks/open_ice.py --heat-only`. A uniform 5 m/s wind, Δ = 0.5 m, the scene's band "
            "(28 m, λ_max = fringe_strength), a warm patch 54 m upstream of it, 20 min: the largest |T − T_a| on "
            "the physical field's first column.", "", *rows, ""]


def empty_field() -> tuple[float, float]:
    sim = Simulation(Scene.open_ice(n_penguins=1, placement="clump", body_radius=0.25), seed=0)
    # a scene needs a bird; the empty-field test is on the solvers with no solid
    w, h = sim.wind, sim.heat
    w.set_solid(None)
    w.reset()
    w.advance(200.0)
    h.advance(200.0, w.u, w.v)
    return float(max(np.abs(w.u - U).max(), np.abs(w.v).max())), float(np.abs(h.temperature - sim.scene.air_temperature).max())


def rule_run(scene: Scene, seed: int, until: float) -> dict:
    t0 = time.perf_counter()
    sim = Simulation(scene, seed=seed)
    x0, x1, y0, y1 = scene.domain.body_bounds(scene.body_radius)
    closest = math.inf
    warm_in = 0.0
    step = 10.0
    near, samples = 0, 0
    while sim.time < until - 1e-9:
        sim.run(until=min(until, sim.time + step))
        p = sim.positions
        gap = np.min([p[:, 0] - x0, x1 - p[:, 0], p[:, 1] - y0, y1 - p[:, 1]], axis=0)
        closest = min(closest, float(gap.min()))
        near += int(np.sum(gap < 2.0))
        samples += len(gap)
        if scene.domain_kind == "open_ice":
            warm_in = max(warm_in, float(np.abs(sim.heat.temperature[0] - scene.air_temperature).max()))
    wall = time.perf_counter() - t0
    m = sim.metrics()
    b = sim.heat.budget
    return {"tnz": m["tnz_fraction"], "density": m["largest_density_per_m2"],
            "interior": m["interior_t_exp"], "closest": closest, "warm_in": warm_in, "near": near / samples,
            "offset": sim.frame_offset.copy(),
            "residual": abs(b["residual"]) / max(b["released"], 1e-300), "fringe_share": b["fringe_sink"] / max(b["released"], 1e-300),
            "wall": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter averages and runs (a smoke test)")
    ap.add_argument("--until", type=float, default=1800.0, help="length of the rule runs, s")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--skip-obstacles", action="store_true")
    ap.add_argument("--heat-only", action="store_true", help=f"only the band on the air: {HEAT_RESULTS.name}")
    args = ap.parse_args()
    HEAT_RESULTS.write_text("\n".join(heat_in_solve_or_split()) + "\n")
    print(f"wrote {HEAT_RESULTS}")
    if args.heat_only:
        return
    spin, avg = (10.0, 10.0) if args.quick else (40.0, 60.0)
    lines = ["# Open ice: the fringe band", "",
             f"`python benchmarks/open_ice.py{' --quick' if args.quick else ''}{' --skip-obstacles' if args.skip_obstacles else ''} --until {args.until:g} --seeds {args.seeds}`"
             f" on {platform.processor() or platform.machine()}, {time.strftime('%Y-%m-%d')}.", ""]
    if args.skip_obstacles and RESULTS.exists():  # the obstacle table as it stands
        old = RESULTS.read_text()
        start, end = old.find("## A fixed obstacle"), old.find("## The empty field")
        if 0 <= start < end:
            lines += ["The obstacle table is the last full run's (kept by `--skip-obstacles`); the rest is this run's.",
                      "", *old[start:end].rstrip("\n").split("\n"), ""]
    if not args.skip_obstacles:
        lines += ["## A fixed obstacle: open field against a long channel", "",
                  f"Δ = {H} m, ν = {NU} m²/s, U = {U} m/s, width {WIDTH} m (periodic across the wind in both), "
                  f"obstacle {UPSTREAM} m downstream of the inflow / of the fringe's end, channel {CHANNEL} m long, "
                  f"open field {FIELD} m + the fringe; means over {avg:g} s after {spin:g} s. Drag and wake: the "
                  "open field's relative to the channel's; inflow: the largest |u − U|, |v| on the field's west "
                  "face (x = 0) over the average.", "",
                  "| obstacle | fringe length (m) | λ_max (1/s) | drag (N/m) | drag vs channel | wake deficit 5 D | "
                  "wake vs channel | inflow deviation (m/s) | s |", "|---|---|---|---|---|---|---|---|---|"]
        cases = {"disc": [(12.0, 2.0), (12.0, 24.0), (28.0, 0.5), (28.0, 2.0), (28.0, 8.0), (28.0, 24.0), (44.0, 2.0),
                          (44.0, 8.0)],
                 "block": [(12.0, 24.0), (28.0, 2.0), (28.0, 8.0), (28.0, 24.0), (44.0, 8.0), (44.0, 24.0)]}
        for kind, combos in cases.items():
            ref = run_case(kind, "channel", spinup=spin, average=avg)
            print(kind, "channel", ref, flush=True)
            lines.append(f"| {kind} (D = {ref['D']:.2f} m) | channel | – | {ref['drag']:.2f} | – | {ref['wake']:.4f} | – | – | "
                         f"{ref['seconds']:.0f} |")
            for lf, lam in combos:
                r = run_case(kind, "open", lf, lam, spinup=spin, average=avg)
                print(kind, lf, lam, r, flush=True)
                lines.append(f"| {kind} | {lf:g} | {lam:g} | {r['drag']:.2f} | {100 * (r['drag'] / ref['drag'] - 1):+.2f} % | "
                             f"{r['wake']:.4f} | {100 * (r['wake'] / ref['wake'] - 1):+.2f} % | {r['inflow_dev']:.2e} | "
                             f"{r['seconds']:.0f} |")
        lines.append("")
    du, dT = empty_field()
    lines += ["## The empty field", "", f"Scene.open_ice with no solid, 200 s of wind and air: the largest |u − U|, |v| "
              f"{du:.1e} m/s, the largest |T − T_a| {dT:.1e} K.", ""]
    print("empty", du, dT, flush=True)
    lines += ["## The rule on open ice against the walled paper scene", "",
              f"N = 200, default numerics, {args.until:g} s, seeds 0..{args.seeds - 1}, one after the other in this "
              "process; open_ice: its frame follows the colony (follow_colony, the default), open_ice_fixed: "
              "follow_colony off. Closest: the nearest any bird came to its bounds (m; open ice: the physical "
              "field less open_boundary_margin off the fringe band and the seam); near limit: the share of "
              "bird-time within 2 m of them (every 10 s); offset: the frame's offset at the end (m, x and y). "
              "Warm inflow: the largest |T − T_a| on the "
              "physical field's first column (the air the fringe returns). Residual: |budget residual| / released.", "",
              "| scene | seed | TNZ fraction | hull density (birds/m²) | interior T_exp (°C) | closest (m) | near limit | "
              "offset (m) | warm inflow (K) | fringe sink / released | residual | wall (s) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    walls: dict[str, list[float]] = {"paper": [], "open_ice": [], "open_ice_fixed": []}
    scenes = (("paper", Scene.paper(n_penguins=200)), ("open_ice", Scene.open_ice(n_penguins=200)),
              ("open_ice_fixed", Scene.open_ice(n_penguins=200, follow_colony=False)))
    for seed in range(args.seeds):
        for name, scene in scenes:
            r = rule_run(scene, seed, args.until)
            walls[name].append(r["wall"])
            print(name, seed, r, flush=True)
            lines.append(f"| {name} | {seed} | {r['tnz']:.3f} | {r['density']:.3f} | {r['interior']:.2f} | {r['closest']:.2f} | "
                         f"{r['near']:.3f} | ({r['offset'][0]:.2f}, {r['offset'][1]:.2f}) | {r['warm_in']:.1e} | {r['fringe_share']:.3f} | {r['residual']:.1e} | {r['wall']:.0f} |")
    ratio = sum(walls["open_ice"]) / sum(walls["paper"])
    fixed = sum(walls["open_ice_fixed"]) / sum(walls["paper"])
    lines += ["", f"Cost: open ice / walled paper scene wall time = {ratio:.2f} (frame following; {fixed:.2f} with it off; "
              "same process, one after the other).", ""]
    RESULTS.write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
