"""Stability stress cases: scenes at and beyond the edge of what is physical.

Each :class:`Case` is a scene (overrides of ``Scene.training``) or a direct
solver drive (gusts, step limits), a simulated duration and a stated
expectation. :func:`run_case` runs it, checking every coupling step:

- no NaN or inf in any field (wind u, v, pressure, air temperature, bodies);
- max |∇·u| at round-off (``WindSolver.divergence``), relative to U/Δ;
- the heat budget closes: |released − stored_change − boundary_outflow −
  vertical_loss| ≤ 1e-9 × the largest of its terms;
- temperatures within physical bounds: air and T_exp in [T_a, T_b], T_wc in
  [wind_chill(T_a, V_max), T_b] (V_max = hypot(max|u|, max|v|): a bound on
  every sampled wind speed; the wind chill is non-increasing in V);
- bodies do not overlap: ``max_overlap(positions, 2 r_p)`` (discs) and the
  hard-core overlap, against the projection tolerance.

The same functions feed ``benchmarks/stress.py`` (the table of what was tried
and what held) and the tests in this folder (FAST cases in the default run,
the rest ``slow``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from huddle_env.colony import sph, thermal
from huddle_env.coupling import solid_fraction
from huddle_env.errors import NumericalInstabilityError
from huddle_env.flow.boundaries import Inflow, Outflow
from huddle_env.flow.grid import Grid
from huddle_env.flow.heat import HeatSolver, deposit_heat
from huddle_env.flow.wind import WindSolver
from huddle_env.scene import Scene
from huddle_env.sim.simulation import Simulation

#: relative closure of the heat budget
BUDGET_RTOL = 1e-9
#: max |div u| · Δ / max(U, 1 m/s): round-off of the exact transform solver
DIV_RTOL = 1e-10
#: body overlap tolerance, m: the hard-core projection converges to 1e-4 m
#: (sph.OVERLAP_TOLERANCE); discs (2 r_p = 0.5 m) sit 0.05 m inside it.
OVERLAP_TOL = 1e-3
#: slack on the temperature bounds, °C (round-off of sums of O(50 °C) values)
T_TOL = 1e-9

#: a tiny box for the fast subset: 10 m x 6 m at 0.5 m
TINY = dict(length_x=10.0, length_y=6.0, placement_region=(2.0, 7.0, 1.0, 5.0), wind_spinup_time=2.0,
            drive_slope=0.02)  # a strong drive (50x the calibrated slope): birds move within seconds


@dataclass
class Case:
    """One stress case.

    :param name: short id (also the pytest id).
    :param expect: the stated expectation, in words.
    :param scene: overrides of ``Scene.training`` (scene cases).
    :param until: simulated s.
    :param fast: part of the default test run.
    :param runner: for non-scene cases, a callable ``(case) -> row`` (dict).
    :param check: extra assertion on (sim, row) for scene cases (e.g. huddles break up).
    """

    name: str
    expect: str
    scene: dict = field(default_factory=dict)
    until: float = 60.0
    fast: bool = False
    runner: Callable[[Case], dict] | None = None
    check: Callable[[Any, dict], None] | None = None
    seed: int = 0
    #: a known defect this case exposes (the slow test is then xfail(strict=True) with this reason)
    known: str = ""


# --------------------------------------------------------------------------- measurement


class Monitor:
    """Running extremes of the invariants over a run."""

    def __init__(self) -> None:
        self.max_div_rel = 0.0
        self.max_budget_rel = 0.0
        self.t_min = math.inf
        self.t_max = -math.inf
        self.twc_min = math.inf
        self.twc_max = -math.inf
        self.max_overlap_body = 0.0
        self.max_overlap_core = 0.0
        self.bound_violation = 0.0  # °C beyond the physical bounds (0 if none)
        self.max_wind = 0.0
        self.max_speed = 0.0

    def budget(self, heat: HeatSolver) -> None:
        b = heat.budget
        scale = max(abs(b["released"]), abs(b["stored_change"]), abs(b["boundary_outflow"]),
                    abs(b["vertical_loss"]), 1e-300)
        if b["released"] == 0 and b["stored_change"] == 0 and b["boundary_outflow"] == 0:
            return
        self.max_budget_rel = max(self.max_budget_rel, abs(b["residual"]) / scale)

    def wind(self, w: WindSolver, speed_scale: float) -> None:
        for name, arr in (("wind u", w.u), ("wind v", w.v), ("pressure", w.pressure)):
            if not np.all(np.isfinite(arr)):
                raise AssertionError(f"{name} holds NaN/inf without NumericalInstabilityError")
        d = float(np.max(np.abs(w.divergence())))
        self.max_div_rel = max(self.max_div_rel, d * w.grid.spacing / max(speed_scale, 1.0))
        self.max_wind = max(self.max_wind, float(np.hypot(np.abs(w.u).max(), np.abs(w.v).max())))

    def air(self, T: np.ndarray, lo: float, hi: float) -> None:
        if not np.all(np.isfinite(T)):
            raise AssertionError("air temperature holds NaN/inf without NumericalInstabilityError")
        tmin, tmax = float(T.min()), float(T.max())
        self.t_min, self.t_max = min(self.t_min, tmin), max(self.t_max, tmax)
        self.bound_violation = max(self.bound_violation, lo - tmin, tmax - hi, 0.0)

    def sim(self, sim: Simulation, initial: bool = False) -> None:
        """Check a Simulation; ``initial``: the placement itself (lattices sit at the hard-core distance
        with 1 mm jitter, so its hard-core overlap is not counted; body overlap is)."""
        sc = sim.scene
        a, p, b = sc.air, sc.penguins, sc.behaviour
        t_b = p.body_temperature
        self.budget(sim.heat)
        v_max = 0.0
        if sim.wind is not None:
            self.wind(sim.wind, a.wind_speed)
            v_max = float(np.hypot(np.abs(sim.wind.u).max(), np.abs(sim.wind.v).max()))
        self.air(sim.heat.temperature, a.air_temperature - T_TOL, t_b + T_TOL)
        for arr in (sim.positions, sim.velocities, sim.t_wc, sim.t_exp, sim.heat_loss):
            if not np.all(np.isfinite(arr)):
                raise AssertionError("penguin state holds NaN/inf")
        twc_lo = float(thermal.wind_chill(a.air_temperature, v_max)) - T_TOL
        self.twc_min = min(self.twc_min, float(sim.t_wc.min()))
        self.twc_max = max(self.twc_max, float(sim.t_wc.max()))
        self.bound_violation = max(self.bound_violation, twc_lo - float(sim.t_wc.min()),
                                   float(sim.t_wc.max()) - t_b - T_TOL,
                                   a.air_temperature - T_TOL - float(sim.t_exp.min()),
                                   float(sim.t_exp.max()) - t_b - T_TOL, 0.0)
        if sim.n_penguins > 1:
            self.max_overlap_body = max(self.max_overlap_body, sph.max_overlap(sim.positions, 2 * p.body_radius))
            if not initial:
                self.max_overlap_core = max(self.max_overlap_core,
                                            sph.max_overlap(sim.positions, b.hard_core_distance))
        self.max_speed = max(self.max_speed, float(np.max(np.hypot(*sim.velocities.T))))

    def row(self) -> dict:
        return {"max_div_rel": self.max_div_rel, "budget_rel": self.max_budget_rel,
                "T_min": self.t_min, "T_max": self.t_max, "Twc_min": self.twc_min, "Twc_max": self.twc_max,
                "bound_violation": self.bound_violation, "overlap_body_m": self.max_overlap_body,
                "overlap_core_m": self.max_overlap_core, "max_wind_m_s": self.max_wind,
                "max_body_speed_m_s": self.max_speed}


def assert_healthy(row: dict) -> None:
    """The invariants of the module docstring, on a row of :func:`run_case`."""
    assert row["outcome"].startswith("held"), row
    assert row["max_div_rel"] <= DIV_RTOL, row
    assert row["budget_rel"] <= BUDGET_RTOL, row
    assert row["bound_violation"] <= 0.0, row
    assert row["overlap_body_m"] <= OVERLAP_TOL, row
    assert row["overlap_core_m"] <= OVERLAP_TOL, row


def spread(positions: np.ndarray) -> float:
    """RMS distance from the centre of mass, m."""
    c = positions.mean(axis=0)
    return float(np.sqrt(np.mean(np.sum((positions - c) ** 2, axis=1))))


# --------------------------------------------------------------------------- runners


def run_scene_case(case: Case) -> dict:
    """Build the scene, step to ``until`` checking every step; a row of the table."""
    scene = Scene.training(**case.scene)
    t0 = time.perf_counter()
    mon = Monitor()
    row: dict[str, Any] = {"case": case.name, "params": _params(case.scene), "expect": case.expect}
    sim = None
    try:
        sim = Simulation(scene, seed=case.seed)
        row["spread0_m"] = spread(sim.positions)
        mon.sim(sim, initial=True)
        n = int(math.ceil(case.until / scene.numerics.coupling_dt - 1e-9))
        for _ in range(n):
            sim.step()
            mon.sim(sim)
        row["outcome"] = "held"
        row["spread_m"] = spread(sim.positions)
    except NumericalInstabilityError as err:
        row["outcome"] = f"NumericalInstabilityError: {err}"
    except AssertionError as err:
        row["outcome"] = f"FAILED: {err}"
    row["simulated_s"] = sim.time if sim is not None else 0.0
    row["wall_s"] = time.perf_counter() - t0
    row.update(mon.row())
    row["_sim"] = sim
    if case.check is not None and row["outcome"] == "held":
        try:
            case.check(sim, row)
        except AssertionError as err:
            row["outcome"] = f"FAILED expectation: {err}"
    return row


def _params(d: dict) -> str:
    skip = {"length_x", "length_y", "placement_region", "wind_spinup_time"}
    items = [f"{k}={v}" for k, v in d.items() if k not in skip]
    if "length_x" in d:
        items.insert(0, f"{d['length_x']:g}x{d['length_y']:g} m")
    return ", ".join(items) or "training defaults"


def gust_boundaries(u0: float) -> dict:
    """West and south inflows (south starts at 0) with outflow east and north: a wind that can turn."""
    return {"west": Inflow(u0), "south": Inflow(0.0), "east": Outflow(), "north": Outflow()}


def run_gust_case(case: Case) -> dict:
    """Drive a WindSolver + HeatSolver directly with a time-varying, turning inflow.

    The new inflow speeds are set between steps with ``WindSolver.set_inflow``
    (``Simulation.set_wind_speed`` does the same for a scene's west inflow,
    which cannot turn: the paper domain has walls north and south).
    Speed U(t) = U0 (1 + A sin 2πt/P),
    direction θ(t) = Θ sin 2πt/P' (west component U cos θ, south U sin θ).
    """
    p = case.scene
    u0, amp, period, theta, turn_period = p["U0"], p["amplitude"], p["period"], p["turn_deg"], p["turn_period"]
    shape, h = p.get("shape", (40, 24)), p.get("spacing", 0.5)
    t0 = time.perf_counter()
    mon = Monitor()
    row: dict[str, Any] = {"case": case.name, "params": ", ".join(f"{k}={v}" for k, v in p.items()),
                           "expect": case.expect}
    grid = Grid(shape, h)
    rng = np.random.default_rng(case.seed)
    lx, ly = grid.lengths
    pos = np.column_stack([rng.uniform(0.3 * lx, 0.6 * lx, 12), rng.uniform(0.3 * ly, 0.7 * ly, 12)])
    pos = sph.resolve_overlaps(pos, 0.55)
    chi = solid_fraction(grid, pos, 0.25)
    bnd = gust_boundaries(u0)
    wind = WindSolver(shape, h, 0.02, density=1.4224, boundaries=bnd, solid=chi, cfl=0.5, advection="limited")
    heat = HeatSolver(grid, bnd, ambient=-25.0, advection="limited", implicit_tolerance=1e-8)
    q = deposit_heat(grid, pos, 6.5, 0.25)
    t_b = 37.7
    coupling = 0.5
    try:
        while wind.time < case.until - 1e-9:
            t = wind.time
            speed = u0 * (1.0 + amp * math.sin(2 * math.pi * t / period))
            ang = math.radians(theta) * math.sin(2 * math.pi * t / turn_period)
            wind.set_inflow("west", speed * math.cos(ang))
            wind.set_inflow("south", speed * math.sin(ang))
            wind.advance(coupling)
            heat.advance(coupling, wind.u, wind.v, q)
            mon.wind(wind, u0 * (1 + amp))
            mon.budget(heat)
            mon.air(heat.temperature, -25.0 - T_TOL, t_b)
        row["outcome"] = "held"
    except NumericalInstabilityError as err:
        row["outcome"] = f"NumericalInstabilityError: {err}"
    except AssertionError as err:
        row["outcome"] = f"FAILED: {err}"
    row["simulated_s"] = wind.time
    row["wall_s"] = time.perf_counter() - t0
    row.update(mon.row())
    row["max_overlap_note"] = "bodies fixed"
    return row


def _edge_solvers(u0: float = 10.0):
    """A wind round 20 discs (10 s spun up) and a heat field warmed by them: the state for the step-limit cases."""
    sc = Scene.training(wind_speed=u0)
    from huddle_env.sim.simulation import boundaries_for

    bnd = boundaries_for(sc)
    grid = Grid((60, 30), 0.5)
    rng = np.random.default_rng(0)
    pos = sph.resolve_overlaps(np.column_stack([rng.uniform(8, 20, 20), rng.uniform(5, 10, 20)]), 0.55)
    chi = solid_fraction(grid, pos, 0.25)
    wind = WindSolver(grid.shape, grid.spacing, 0.02, density=1.4224, boundaries=bnd, solid=chi, advection="limited", cfl=0.5)
    wind.advance(10.0)
    heat = HeatSolver(grid, bnd, ambient=-25.0, advection="limited", implicit_tolerance=1e-8)
    q = deposit_heat(grid, pos, 6.5, 0.25)
    heat.advance(5.0, wind.u, wind.v, q)
    return grid, bnd, wind, heat, q


def run_dt_edge_case(case: Case) -> dict:
    """At the largest stable step (cfl = 1) for ``until`` s; then one step 1e-6 above it must be refused
    (ValueError naming dt, state unchanged). With ``scene['bypass_cfl']`` the validation is bypassed
    (the attribute ``cfl`` set after construction) to see what happens past the limit."""
    p = case.scene
    solver = p["solver"]
    cfl = p.get("cfl", 1.0)
    t0 = time.perf_counter()
    mon = Monitor()
    row: dict[str, Any] = {"case": case.name, "params": ", ".join(f"{k}={v}" for k, v in p.items()),
                           "expect": case.expect}
    grid, bnd, wind, heat, q = _edge_solvers(p.get("U0", 10.0))
    start = wind.time if solver == "wind" else heat.time
    notes = []
    try:
        if solver == "wind":
            wind.cfl = cfl  # 1.0 is allowed by the constructor; above it only by bypassing validation
            n = 0
            while wind.time - start < case.until and n < p.get("max_steps", 20000):
                wind.step(wind.stable_time_step())
                n += 1
                if n % 10 == 0:
                    mon.wind(wind, p.get("U0", 10.0))
                if wind._umax > 100 * p.get("U0", 10.0):
                    raise AssertionError(f"blew up silently: max |u| = {wind._umax:.3g} m/s after {n} steps "
                                         f"(t = {wind.time - start:.3g} s), no error raised")
            mon.wind(wind, p.get("U0", 10.0))
            if cfl <= 1.0:
                before = (wind.u.copy(), wind.v.copy(), wind.pressure.copy(), wind.time)
                try:
                    wind.step(wind.stable_time_step() * (1 + 1e-6))
                    notes.append("step above the limit accepted")
                except ValueError as err:
                    same = (np.array_equal(before[0], wind.u) and np.array_equal(before[1], wind.v)
                            and np.array_equal(before[2], wind.pressure) and before[3] == wind.time)
                    notes.append(f"1e-6 above: ValueError ({'state unchanged' if same else 'STATE CHANGED'})")
                    assert "dt" in str(err) and same, err
            row["simulated_s"] = wind.time - start
        else:
            heat.cfl = cfl
            u, v = wind.u.copy(), wind.v.copy()
            n = 0
            while heat.time - start < case.until:
                heat.step(heat.stable_time_step(u, v), u, v, q)
                n += 1
                if n % 10 == 0:
                    mon.budget(heat)
                    mon.air(heat.temperature, -25.0 - T_TOL, 37.7)
            mon.budget(heat)
            mon.air(heat.temperature, -25.0 - T_TOL, 37.7)
            if cfl <= 1.0:
                before = (heat.temperature.copy(), heat.time, heat.budget)
                try:
                    heat.step(heat.stable_time_step(u, v) * (1 + 1e-6), u, v, q)
                    notes.append("step above the limit accepted")
                except ValueError as err:
                    same = (np.array_equal(before[0], heat.temperature) and before[1] == heat.time
                            and before[2] == heat.budget)
                    notes.append(f"1e-6 above: ValueError ({'state unchanged' if same else 'STATE CHANGED'})")
                    assert "dt" in str(err) and same, err
            row["simulated_s"] = heat.time - start
        row["outcome"] = "held" + (f" ({'; '.join(notes)})" if notes else "")
    except NumericalInstabilityError as err:
        row["outcome"] = f"NumericalInstabilityError: {err}"
        row["simulated_s"] = (wind.time if solver == "wind" else heat.time) - start
    except AssertionError as err:
        row["outcome"] = f"FAILED: {err}"
        row["simulated_s"] = (wind.time if solver == "wind" else heat.time) - start
    row["wall_s"] = time.perf_counter() - t0
    row.update(mon.row())
    if solver == "wind":
        row["T_min"] = row["T_max"] = math.nan
    return row


def run_case(case: Case) -> dict:
    row = (case.runner or run_scene_case)(case)
    if row["outcome"].startswith("held") and row["bound_violation"] > 0:
        row["outcome"] = (f"FAILED: left the physical bounds by {row['bound_violation']:.3g} °C with no error "
                          f"raised (air T {row['T_min']:.3g} … {row['T_max']:.3g} °C)")
    if row["Twc_min"] == math.inf:  # no penguins in this runner
        row["Twc_min"] = row["Twc_max"] = math.nan
    return row


# --------------------------------------------------------------------------- expectations


def _huddles_break_up(sim, row) -> None:
    assert row["spread_m"] > 1.5 * row["spread0_m"], f"spread {row['spread0_m']:.2f} -> {row['spread_m']:.2f} m"
    b = sim.scene.behaviour
    assert np.all(sim.t_wc > b.upper_critical_temperature), "a +30 °C bird is above the UCT"


def _gathers(sim, row) -> None:
    assert row["spread_m"] < row["spread0_m"], f"spread {row['spread0_m']:.2f} -> {row['spread_m']:.2f} m"


def _stays_in_domain(sim, row) -> None:
    r = sim.scene.penguins.body_radius
    lx, ly = sim.scene.domain.length_x, sim.scene.domain.length_y
    assert np.all(sim.positions >= r - 1e-12) and np.all(sim.positions <= np.array([lx, ly]) - r + 1e-12)


def _calm(sim, row) -> None:
    assert sim.wind is None and row["max_wind_m_s"] == 0.0
    np.testing.assert_array_equal(sim.t_wc, sim.t_exp)  # no wind, no chill


def _single(sim, row) -> None:
    # one bird: the direction to the centre of mass is undefined; it must not move on its own
    assert row["max_body_speed_m_s"] < 1e-9, f"a lone penguin walked at {row['max_body_speed_m_s']} m/s"


def _both(*checks):
    def run(sim, row):
        for c in checks:
            c(sim, row)
    return run


def cases() -> list[Case]:
    """Every case, FAST ones first. Slow cases use the training scene (40 m x 20 m at 0.5 m)."""
    out: list[Case] = []
    tiny = dict(TINY, n_penguins=4)
    # ---- fast subset (tiny box, a few s each)
    out += [
        Case("fast_storm_U50", "U = 50 m/s: stable adaptive steps, invariants hold", dict(tiny, wind_speed=50.0),
             until=5.0, fast=True, check=_stays_in_domain),
        Case("fast_calm_U0", "no wind solver; no chill; budget closes", dict(tiny, wind_speed=0.0), until=20.0,
             fast=True, check=_calm),
        Case("fast_cold_-60", "−60 °C: birds gather", dict(tiny, air_temperature=-60.0, n_penguins=6),
             until=20.0, fast=True, check=_gathers),
        Case("fast_warm_+30", "+30 °C from a clump: they break up", dict(tiny, air_temperature=30.0, placement="clump",
                                                                          n_penguins=7), until=20.0, fast=True,
             check=_huddles_break_up),
        Case("fast_clump", "dense clump: no overlap", dict(tiny, placement="clump", n_penguins=19), until=10.0, fast=True),
        Case("fast_line", "a line across the wind", dict(tiny, placement="line", n_penguins=8), until=10.0, fast=True),
        Case("fast_wall", "rows at the south wall: stay inside, no overlap", dict(tiny, placement="wall", n_penguins=10),
             until=10.0, fast=True, check=_stays_in_domain),
        Case("fast_inflow", "columns at the inflow boundary", dict(tiny, placement="inflow", n_penguins=10), until=10.0,
             fast=True, check=_stays_in_domain),
        Case("fast_n1", "one penguin: no centre-of-mass drive", dict(tiny, n_penguins=1), until=10.0, fast=True,
             check=_single),
        Case("fast_n2", "two penguins: gather, no overlap", dict(tiny, n_penguins=2), until=10.0, fast=True),
        Case("fast_coarse_1m", "coarse grid Δ = 1 m", dict(tiny, grid_spacing=1.0), until=10.0, fast=True),
        Case("fast_fine_0.125m", "fine grid Δ = 0.125 m", dict(tiny, grid_spacing=0.125), until=2.0, fast=True),
        Case("fast_implicit_dt10", "implicit heat at a 10 s coupling step, U = 20 m/s",
             dict(tiny, coupling_dt=10.0, body_dt=0.1, wind_speed=20.0, heat_advection="implicit"), until=60.0,
             fast=True),
        Case("fast_gust", "gusty turning inflow (WindSolver driven directly)",
             dict(U0=8.0, amplitude=0.75, period=4.0, turn_deg=40.0, turn_period=6.0, shape=(24, 16)),
             until=6.0, fast=True, runner=run_gust_case),
        Case("fast_wind_dt_edge", "wind at cfl = 1 (largest stable step); 1e-6 above is refused",
             dict(solver="wind", cfl=1.0), until=2.0, fast=True, runner=run_dt_edge_case),
        Case("fast_heat_dt_edge", "heat at cfl = 1 (largest stable step); 1e-6 above is refused",
             dict(solver="heat", cfl=1.0), until=5.0, fast=True, runner=run_dt_edge_case),
    ]
    # ---- slow (training scene unless stated)
    n = 30
    out += [Case(f"storm_U{u}", f"U = {u} m/s storm: invariants hold", dict(n_penguins=n, wind_speed=float(u)),
                 until=300.0, check=_stays_in_domain) for u in (20, 30, 50)]
    out += [
        Case("calm_U0", "calm: no wind solver, no chill, birds gather", dict(n_penguins=n, wind_speed=0.0),
             until=600.0, check=_both(_calm, _gathers)),
        Case("gust_turning", "gusts 2–14 m/s turning ±45° on the training domain (WindSolver driven directly)",
             dict(U0=8.0, amplitude=0.75, period=20.0, turn_deg=45.0, turn_period=60.0, shape=(80, 40)),
             until=600.0, runner=run_gust_case),
        Case("cold_-60", "−60 °C: birds gather", dict(n_penguins=n, air_temperature=-60.0), until=600.0,
             check=_gathers),
        Case("warm_+30", "+30 °C from a clump: huddle breaks up", dict(n_penguins=n, air_temperature=30.0,
                                                                        placement="clump"),
             until=300.0, check=_huddles_break_up),
    ]
    out += [Case(f"placement_{pl}", f"all {pl}: no overlap, inside the domain", dict(n_penguins=60, placement=pl),
                 until=300.0, check=_stays_in_domain)
            for pl in ("clump", "line", "wall", "inflow")]
    out += [
        Case("n1", "one penguin", dict(n_penguins=1), until=300.0, check=_single),
        Case("n2", "two penguins", dict(n_penguins=2), until=300.0),
        Case("n10000", "10 000 penguins on 200 m x 120 m at 1 m", dict(
            n_penguins=10000, length_x=200.0, length_y=120.0, grid_spacing=1.0,
            placement_region=(10.0, 190.0, 10.0, 110.0), wind_spinup_time=10.0), until=60.0),
        Case("coarse_1m", "coarse grid Δ = 1 m", dict(n_penguins=n, grid_spacing=1.0), until=300.0),
        Case("fine_0.25m", "fine grid Δ = 0.25 m", dict(n_penguins=n, grid_spacing=0.25), until=300.0),
        Case("cfl_1_coupled", "coupled run at the largest stable steps (wind_cfl = heat_cfl = 1)",
             dict(n_penguins=n, wind_cfl=1.0, heat_cfl=1.0, wind_speed=10.0), until=300.0),
        Case("implicit_heat_dt5", "implicit heat (the scene default) at a 5 s coupling step, U = 20 m/s",
             dict(n_penguins=n, coupling_dt=5.0, body_dt=0.1, wind_speed=20.0, heat_advection="implicit"),
             until=600.0),
        Case("limited_heat_cfl_1", "explicit limited heat at cfl = 1 (its largest stable step), wind cfl = 1",
             dict(n_penguins=n, heat_advection="limited", heat_cfl=1.0, wind_cfl=1.0, wind_speed=10.0), until=300.0),
        Case("upwind_heat_storm", "explicit donor-cell heat, U = 30 m/s", dict(n_penguins=n, heat_advection="upwind",
                                                                            wind_speed=30.0), until=120.0),
        Case("reference_0.02s", "fully coupled reference (0.02 s, wind every step)",
             dict(n_penguins=n, coupling_dt=0.02, body_dt=0.02, wind_refresh_interval=0.0), until=60.0),
        Case("wind_dt_edge", "wind at cfl = 1 for 30 s; 1e-6 above refused", dict(solver="wind", cfl=1.0, U0=20.0),
             until=30.0, runner=run_dt_edge_case),
        Case("heat_dt_edge", "heat at cfl = 1 for 60 s; 1e-6 above refused", dict(solver="heat", cfl=1.0),
             until=60.0, runner=run_dt_edge_case),
        Case("wind_cfl_3_bypass", "past the limit (cfl = 3 set on the attribute): stays bounded or raises naming field/place/time",
             dict(solver="wind", cfl=3.0, max_steps=3000), until=60.0, runner=run_dt_edge_case),
        Case("wind_cfl_5_bypass", "further past the limit (cfl = 5 set on the attribute): raises naming field/place/time",
             dict(solver="wind", cfl=5.0, max_steps=3000), until=60.0, runner=run_dt_edge_case),
        Case("heat_cfl_3_bypass", "past the limit (cfl = 3 set on the attribute): should raise or stay in bounds",
             dict(solver="heat", cfl=3.0), until=60.0, runner=run_dt_edge_case),
    ]
    return out


def case_by_name(name: str) -> Case:
    for c in cases():
        if c.name == name:
            return c
    raise KeyError(name)
