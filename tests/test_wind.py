"""Verification of huddle_env.flow.wind against exact and published solutions, plus API contracts.

The cases (Taylor–Green, Poiseuille, Ghia cavity, dense-huddle leak) live in
benchmarks/wind_convergence.py, which also writes the convergence tables.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.wind_advection import numerical_viscosity
from benchmarks.wind_convergence import (
    cavity,
    dense_huddle_leak,
    load_reference,
    poiseuille,
    reference_dir,
    taylor_green,
)
from huddle_env.colony.placement import hex_lattice
from huddle_env.coupling import solid_fraction
from huddle_env.errors import NumericalInstabilityError
from huddle_env.flow.grid import Grid
from huddle_env.flow.wind import Inflow, Outflow, Periodic, Wall, WindSolver

STREAM = {"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True), "north": Wall(slip=True)}


def _order(e, n):
    return [np.log(e[k] / e[k + 1]) / np.log(n[k + 1] / n[k]) for k in range(len(n) - 1)]


# --------------------------------------------------------------------------- verification


@pytest.mark.parametrize("advection, bound", [("hybrid", 1e-4), ("limited", 1.5e-4)])
def test_taylor_green_decay_second_order(advection, bound):
    """Exact decay exp(−2νk²t) with k = 1 (u = sin x cos y): the RMS error falls as Δ² (observed order > 1.8).

    Cell Péclet < 2: both schemes use central face values. The hybrid's forward-Euler O(dt) error cancels
    part of the space error (6.0e-5 at 64², 3.0e-5 at half the step); Heun's does not, so the limited
    scheme shows the converged space error (1.2e-4, unchanged at half the step)."""
    res = [taylor_green(n, advection=advection) for n in (16, 32, 64)]
    rms = [r["rms"] for r in res]
    p = _order(rms, [16, 32, 64])
    print("Taylor-Green RMS errors", rms, "orders", p)
    assert min(p) > 1.8
    assert rms[-1] < bound  # amplitude e^{-0.5} = 0.61 at t = 1 s
    assert all(r["divergence"] < 1e-12 for r in res)


@pytest.mark.parametrize("advection", ["hybrid", "limited"])
def test_poiseuille_parabola(advection):
    """Body-force-driven periodic channel reaches the exact parabola; error O(Δ²) from the no-slip ghost."""
    res = [poiseuille(n, advection=advection) for n in (8, 16, 32)]
    err = [r["max_rel"] for r in res]
    p = _order(err, [8, 16, 32])
    print("Poiseuille max error / u_max", err, "orders", p)
    assert err[-1] < 2e-3
    assert min(p) > 1.8
    assert all(r["v_max"] < 1e-12 for r in res)


@pytest.mark.parametrize("advection", ["hybrid", "limited"])
def test_lid_driven_cavity_matches_ghia_re100(advection):
    r = cavity(64, advection=advection)
    print(f"Ghia Re=100, 64x64: max |u - u_Ghia| = {r['u_dev']:.4f}, max |v - v_Ghia| = {r['v_dev']:.4f} "
          f"(lid-speed units); steady change over the last 1 s {r['steady_change']:.1e}")
    assert r["u_dev"] < 0.02 and r["v_dev"] < 0.02
    assert r["steady_change"] < 1e-3


def _translating_taylor_green(n, advection, box=4.0, nu=0.01, speed=5.0, amplitude=0.5, t_end=0.5):
    """Taylor–Green mode of wavelength ``box`` carried at 45° by a uniform stream: exact (Galilean invariance)
    u = U_x + A sin k(x − U_x t) cos k(y − U_y t) e^{−2νk²t}. RMS error of u at t_end."""
    k = 2 * np.pi / box
    ux = uy = speed / np.sqrt(2)

    def exact(t):
        d = amplitude * np.exp(-2 * nu * k * k * t)
        return lambda x, y: (ux + d * np.sin(k * (x - ux * t)) * np.cos(k * (y - uy * t)),
                             uy - d * np.cos(k * (x - ux * t)) * np.sin(k * (y - uy * t)))

    periodic = {side: Periodic() for side in ("west", "east", "south", "north")}
    s = WindSolver((n, n), box / n, nu, boundaries=periodic, advection=advection, velocity=exact(0.0), cfl=0.5)
    s.advance(t_end)
    xu, yu = np.meshgrid(s.grid.x_faces, s.grid.y_centres, indexing="ij")
    return float(np.sqrt(np.mean((s.u - exact(s.time)(xu, yu)[0]) ** 2)))


def test_limited_scheme_second_order_at_high_cell_reynolds_number():
    """Exact translating Taylor–Green at cell Reynolds numbers 125, 62, 31 (U = 5 m/s, ν = 0.01 m²/s,
    Δ = 0.25, 0.125, 0.0625 m): the limited scheme converges at order > 1.8 (measured ~2.4 at t = 1 s);
    the hybrid (donor cell there) is first order at best and ~6x less accurate at 32 cells a wave."""
    e = [_translating_taylor_green(n, "limited") for n in (16, 32, 64)]
    p = _order(e, [16, 32, 64])
    hybrid = _translating_taylor_green(32, "hybrid")
    print("translating Taylor-Green RMS errors (limited)", e, "orders", p, "hybrid at 32:", hybrid)
    assert min(p) > 1.8
    assert e[1] < 0.2 * hybrid


@pytest.mark.parametrize("direction", ["x", "diagonal"])
def test_limited_numerical_viscosity_below_bound(direction):
    """Numerical viscosity at ν = 0, U = 5 m/s, Δ = 0.25 m, wavelength 16 Δ (4 m), from the energy decay
    of an advected Taylor–Green mode (exact: none): limited < 0.03 m²/s (1.5 x ν_eff; measured 0.015 along x,
    0.020 at 45°), hybrid > 0.15 m²/s (donor cell; measured 0.17 / 0.25)."""
    lim = numerical_viscosity("limited", 0.25, 16, direction)
    hyb = numerical_viscosity("hybrid", 0.25, 16, direction)
    print(f"nu_num along {direction}: limited {lim:.4f}, hybrid {hyb:.4f} m²/s")
    assert 0.0 <= lim < 0.03
    assert hyb > 0.15


def test_ghia_tables_ship_with_the_tests():
    """The published tables live inside the repository (tests/data), whole: Ghia et al.'s 17 points per
    centreline, the walls' no-slip values at both ends, the lid's u = 1 and the centre values of Tables I–II."""
    assert reference_dir().resolve().is_relative_to(Path(__file__).resolve().parent)
    u = load_reference(reference_dir() / "ghia1982_re100_u.csv")
    v = load_reference(reference_dir() / "ghia1982_re100_v.csv")
    assert u.shape == v.shape == (17, 2)
    assert tuple(u[0]) == (1.0, 1.0) and tuple(u[-1]) == (0.0, 0.0)
    assert tuple(v[0]) == (1.0, 0.0) and tuple(v[-1]) == (0.0, 0.0)
    assert u[u[:, 0] == 0.5, 1].tolist() == [-0.20581] and v[v[:, 0] == 0.5, 1].tolist() == [0.05454]


def test_divergence_round_off_with_moving_obstacles():
    nx, ny, dx, U = 96, 48, 0.25, 5.0
    s = WindSolver((nx, ny), dx, 0.02, boundaries={"west": Inflow(lambda y: U * (1 + 0.2 * np.sin(y))),
                                                    "east": Outflow(), "south": Wall(), "north": Wall(slip=True)}, advection="limited", cfl=0.5)
    rng = np.random.default_rng(3)
    pos = np.column_stack([rng.uniform(4, 20, 40), rng.uniform(2, 10, 40)])
    worst = 0.0
    for _k in range(12):
        pos += rng.normal(0, 0.1, pos.shape)
        s.set_solid(solid_fraction(s.grid, pos, 0.25))
        s.advance(0.05)
        worst = max(worst, np.abs(s.divergence()).max() / (U / dx))
    print("max relative divergence", worst)
    assert worst < 1e-10
    assert np.all(np.isfinite(s.u)) and np.abs(s.u).max() < 5 * U


def test_outflow_takes_the_inflow_flux():
    s = WindSolver((40, 20), 0.25, 0.02, boundaries=STREAM, advection="limited", cfl=0.5)
    s.advance(0.5)
    assert np.isclose(s.u[-1].sum(), s.u[0].sum(), rtol=1e-12)


# --------------------------------------------------------------------------- stability contract


def test_advance_respects_stable_time_step_and_step_rejects_larger():
    s = WindSolver((40, 20), 0.25, 0.02, boundaries=STREAM,
                   solid=solid_fraction(Grid((40, 20), 0.25), np.array([[3.0, 2.5]]), 0.5), advection="limited", cfl=0.5)
    seen = []
    original = s._step  # the unchecked step that advance() takes (step() checks, then takes it)

    def recording_step(dt):
        seen.append((dt, s.stable_time_step()))
        original(dt)

    s._step = recording_step
    n = s.advance(1.0)
    assert n == len(seen) and n > 1
    assert all(dt <= lim * (1 + 1e-12) for dt, lim in seen)
    assert np.isclose(s.time, 1.0)
    limit = s.stable_time_step()
    with pytest.raises(ValueError, match=r"dt = .* exceeds the stable time step"):
        s.step(2 * limit)


def test_stable_time_step_formula():
    for advection in ("hybrid", "limited"):
        s = WindSolver((10, 10), 0.1, 0.5, advection=advection, cfl=0.5)  # no flow: explicit diffusion limit cfl Δ²/(4ν)
        assert np.isclose(s.stable_time_step(), 0.5 * 0.01 / (4 * 0.5))
    s = WindSolver((10, 10), 0.1, 0.0, boundaries={"west": Inflow(2.0), "east": Outflow()}, advection="hybrid", cfl=0.5)
    assert np.isclose(s.stable_time_step(), 0.5 * 0.1 / 2.0)  # advective: cfl Δ/|u| for max(ν, |u|Δ/2) = |u|Δ/2
    s = WindSolver((10, 10), 0.1, 0.01, boundaries={"west": Inflow(2.0), "east": Outflow()}, advection="limited", cfl=0.5)
    assert np.isclose(s.stable_time_step(), 0.5 / (2 * 2.0 / 0.1 + 4 * 0.01 / 0.01))  # cfl/(2(|u|+|v|)/Δ + 4ν/Δ²)
    still = WindSolver((8, 8), 0.25, 0.0, advection="limited", cfl=0.5)  # no flow, no viscosity: no limit, one step
    assert still.stable_time_step() == np.inf and still.advance(1.0) == 1 and still.time == 1.0


@pytest.mark.parametrize("advection", ["hybrid", "limited"])
def test_high_cell_reynolds_number_stays_bounded(advection):
    """ν = 0 at cell Re = ∞: donor cell (hybrid) or the limiter keeps the flow round a body bounded."""
    s = WindSolver((80, 40), 0.25, 0.0, boundaries=STREAM, advection=advection,
                   solid=solid_fraction(Grid((80, 40), 0.25), np.array([[5.0, 5.0]]), 1.0), cfl=0.5)
    s.advance(10.0)
    assert np.abs(s.u).max() < 3 * 5.0


def test_non_finite_field_raises_instability_error():
    s = WindSolver((20, 10), 0.25, 0.02, boundaries=STREAM, advection="limited", cfl=0.5)
    s.u[7, 4] = np.nan
    with pytest.raises(NumericalInstabilityError) as info:
        s.step(0.5 * s.stable_time_step() if np.isfinite(s.stable_time_step()) else 1e-3)
    assert info.value.field in ("wind u", "wind v", "pressure")
    assert "t = " in str(info.value)


# --------------------------------------------------------------------------- obstacles


def test_disc_in_uniform_stream_blocks_flow_and_drags_downstream():
    s = WindSolver((120, 60), 0.1, 0.02, density=1.4224, boundaries={"west": Inflow(1.0), "east": Outflow(),
                                                                       "south": Wall(slip=True),
                                                                       "north": Wall(slip=True)}, advection="limited", cfl=0.5)
    chi = solid_fraction(s.grid, np.array([[3.0, 3.0]]), 0.5)
    s.set_solid(chi)
    s.advance(6.0)
    speed = np.linalg.norm(s.velocity_at_cells(), axis=-1)
    inside = chi >= 1.0
    print("max speed inside the disc / U", speed[inside].max())
    assert speed[inside].max() < 0.01 * 1.0
    f = s.solid_force()
    print("force on the disc (N/m)", f)
    assert f[0] > 0 and abs(f[1]) < 0.2 * f[0]
    # drag coefficient of a cylinder at Re = U D/ν = 50 is ~1.4-1.5 (unconfined); blockage 1/6 raises it
    cd = f[0] / (0.5 * 1.4224 * 1.0**2 * 1.0)
    assert 1.0 < cd < 3.0
    dens = s.solid_force_density()
    assert dens.shape == (120, 60, 2)
    assert np.allclose(dens.sum(axis=(0, 1)) * s.grid.cell_area, f, rtol=1e-12)


def test_dense_huddle_interior_is_calm():
    """50 touching discs at Δ = 0.25 m: the defaults (incremental projection, 1 pass, η = 1e-5 s) keep the
    interior below 1e-3 x U at most and 2e-4 x U on average (measured ~8e-4 and ~1.1e-4 m/s at U = 5 m/s)."""
    r = dense_huddle_leak(iterations=1, incremental=True, advection="limited")
    print("dense huddle, incremental, 1 pass:", r)
    assert r["max"] < 5e-3 and r["mean"] < 1e-3
    assert r["drag_x"] > 0


def test_classical_chorin_leaks_and_iterations_cut_it():
    """Penalise-then-project (Chorin) leaks ~dt·∇p through a huddle; repeated passes cut it."""
    one = dense_huddle_leak(iterations=1, incremental=False, t_end=4.0)
    ten = dense_huddle_leak(iterations=10, incremental=False, t_end=4.0)
    print("Chorin leak mean: 1 pass", one["mean"], "10 passes", ten["mean"])
    assert one["mean"] > 0.01
    assert ten["mean"] < 0.05 * one["mean"]


def test_settle_reduces_leak():
    s = WindSolver((160, 80), 0.25, 0.02, boundaries=STREAM, incremental_pressure=False, advection="limited", cfl=0.5)
    chi = solid_fraction(s.grid, hex_lattice(0.5, (10.0, 10.0), n=50), 0.25)
    s.set_solid(chi)
    s.advance(2.0)
    inside = chi > 0.5
    before = np.linalg.norm(s.velocity_at_cells(), axis=-1)[inside].mean()
    s.settle(10)
    after = np.linalg.norm(s.velocity_at_cells(), axis=-1)[inside].mean()
    assert after < 0.1 * before
    assert np.abs(s.divergence()).max() * 0.25 / 5.0 < 1e-10


# --------------------------------------------------------------------------- API


def test_api_shapes_sample_and_reset():
    s = WindSolver((30, 20), 0.5, 0.02, boundaries=STREAM, advection="limited", cfl=0.5)
    assert s.u.shape == (31, 20) and s.v.shape == (30, 21) and s.pressure.shape == (30, 20)
    assert np.allclose(s.u, 5.0) and np.allclose(s.v, 0.0)  # default: uniform field matching the inflow
    assert s.velocity_at_cells().shape == (30, 20, 2)
    pts = np.array([[0.0, 0.0], [7.3, 4.1], [14.9, 9.9]])
    assert np.allclose(s.sample(pts), [[5.0, 0.0]] * 3)
    # bilinear sampling reproduces a linear field exactly away from the walls
    periodic = {side: Periodic() for side in ("west", "east", "south", "north")}
    t = WindSolver((16, 16), 1.0, 0.1, boundaries=periodic,
                   velocity=lambda x, y: (np.sin(2 * np.pi * x / 16), np.cos(2 * np.pi * y / 16)), advection="limited", cfl=0.5)
    xf = t.grid.x_faces[3]
    yc = t.grid.y_centres[5]
    assert np.isclose(t.sample(np.array([[xf, yc]]))[0, 0], t.u[3, 5])
    mid = t.sample(np.array([[0.5 * (t.grid.x_faces[3] + t.grid.x_faces[4]), yc]]))[0, 0]
    assert np.isclose(mid, 0.5 * (t.u[3, 5] + t.u[4, 5]))
    s.advance(0.2)
    assert s.time > 0
    s.reset()
    assert s.time == 0.0 and np.allclose(s.u, 5.0)


def test_moving_lid_and_profile_inflow():
    s = WindSolver((20, 10), 0.1, 0.1, boundaries={"west": Inflow(lambda y: 4 * y * (1 - y)), "east": Outflow(),
                                                   "south": Wall(), "north": Wall()}, advection="limited", cfl=0.5)
    assert np.allclose(s.u[0], 4 * s.grid.y_centres * (1 - s.grid.y_centres))
    s.advance(0.1)
    assert np.allclose(s.u[0], 4 * s.grid.y_centres * (1 - s.grid.y_centres))


@pytest.mark.parametrize("kwargs, name", [
    ({"shape": (1, 10)}, "shape"),
    ({"shape": (10.5, 10)}, "shape"),
    ({"spacing": 0.0}, "spacing"),
    ({"spacing": -1.0}, "spacing"),
    ({"viscosity": -0.1}, "viscosity"),
    ({"viscosity": float("nan")}, "viscosity"),
    ({"density": 0.0}, "density"),
    ({"solid": np.zeros((5, 5))}, "solid"),
    ({"solid": np.full((10, 8), np.nan)}, "solid"),
    ({"solid": np.full((10, 8), 1.5)}, "solid"),
    ({"boundaries": {"up": Wall()}}, "up"),
    ({"penalty_time": 0.0}, "penalty_time"),
    ({"projection_iterations": 0}, "projection_iterations"),
    ({"cfl": 1.5}, "cfl"),
    ({"advection": "quick"}, "advection"),
    ({"limiter": "minmod"}, "limiter"),
    ({"boundaries": {"west": Inflow(1.0)}}, "Outflow"),
])
def test_bad_input_names_the_parameter(kwargs, name):
    args = {"shape": (10, 8), "spacing": 0.25, "viscosity": 0.01}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        WindSolver(**args)


def test_set_solid_validates():
    s = WindSolver((10, 8), 0.25, 0.01, advection="limited", cfl=0.5)
    with pytest.raises(ValueError, match="solid"):
        s.set_solid(np.zeros((8, 10)))
    with pytest.raises(ValueError, match="solid"):
        s.set_solid(-np.ones((10, 8)))


@pytest.mark.parametrize("inflow_side", ["west", "east", "south", "north"])
def test_stream_from_every_side_is_exactly_uniform_and_solenoidal(inflow_side):
    """A uniform stream between an Inflow side and the opposite Outflow, slip walls elsewhere, is an exact
    steady solution; it exercises each mixed Neumann/Dirichlet transform (DCT-IV, DST-IV)."""
    from huddle_env.flow.boundaries import OPPOSITE

    b = {side: Wall(slip=True) for side in ("west", "east", "south", "north")}
    b[inflow_side] = Inflow(3.0)
    b[OPPOSITE[inflow_side]] = Outflow()
    s = WindSolver((24, 16), 0.5, 0.05, boundaries=b, advection="limited", cfl=0.5)
    s.advance(1.0)
    sign = 1.0 if inflow_side in ("west", "south") else -1.0
    along_x = inflow_side in ("west", "east")
    normal, other = (s.u, s.v) if along_x else (s.v, s.u)
    assert np.allclose(normal, sign * 3.0, atol=1e-12) and np.allclose(other, 0.0, atol=1e-12)
    assert np.abs(s.divergence()).max() * 0.5 / 3.0 < 1e-12


def test_outflow_on_two_sides_with_obstacle():
    """Dirichlet pressure at both ends of an axis (DST-II): inflow south, outflow north, west and east."""
    s = WindSolver((32, 32), 0.25, 0.02, boundaries={"south": Inflow(2.0), "north": Outflow(), "west": Outflow(),
                                                     "east": Outflow()}, advection="limited", cfl=0.5)
    s.set_solid(solid_fraction(s.grid, np.array([[4.0, 3.0]]), 0.75))
    s.advance(2.0)
    assert np.abs(s.divergence()).max() * 0.25 / 2.0 < 1e-10
    assert s.solid_force()[1] > 0  # drag along the stream (+y)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), n_discs=st.integers(1, 60))
def test_random_obstacles_keep_divergence_at_round_off(seed, n_discs):
    rng = np.random.default_rng(seed)
    s = WindSolver((48, 24), 0.25, 0.02, boundaries=STREAM, advection="limited", cfl=0.5)
    pos = np.column_stack([rng.uniform(0, 12, n_discs), rng.uniform(0, 6, n_discs)])
    s.set_solid(solid_fraction(s.grid, pos, 0.25))
    for _ in range(3):
        s.step(s.stable_time_step())
    assert np.abs(s.divergence()).max() * 0.25 / 5.0 < 1e-10


# ------------------------------------------------------------------ the speed bound across a blocked channel
def _channel(solid=None, cfl=0.9):
    b = {"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True), "north": Wall(slip=True)}
    return WindSolver((80, 40), 0.25, 0.02, density=1.3, boundaries=b, solid=solid, cfl=cfl, advection="hybrid")


def _slanting_wall(gap: float) -> np.ndarray:
    """A chain of touching discs (r = 0.25 m) from the south wall of a 20 m x 10 m channel to `gap` m
    below the north wall, slanting 6 m downstream: no straight grid column crosses much of it."""
    ys = np.arange(0.25, 10.0 - gap - 0.25 + 1e-9, 0.45)
    return solid_fraction(Grid((80, 40), 0.25), np.column_stack([8.0 + 0.6 * ys, ys]), 0.25, ramp_width=0.75)


def test_blockage_is_the_narrowest_open_cut_exactly():
    """A closed band across the channel with one open run of k cells: the open cross-section is k Δ
    along any path (the blockage L / (k Δ)); a slanting copy of it (each row shifted one cell) too."""
    for k in (1, 4):
        chi = np.zeros((80, 40))
        chi[30:33, k:] = 1.0  # a band three cells thick, open at the bottom k cells
        w = _channel(chi)
        assert w._blockage[0] == pytest.approx(10.0 / (k * 0.25), rel=1e-12)
        slant = np.zeros((80, 40))
        for j in range(k, 40):
            slant[20 + j, j] = 1.0  # one cell per row, diagonal neighbours: closed to the 4-connected flux
        assert _channel(slant)._blockage[0] == pytest.approx(10.0 / (k * 0.25), rel=1e-12)
        assert _channel(slant)._column_blockage[0] < 1.1  # what the straight columns see


@given(st.integers(0, 2**31 - 1))
@settings(max_examples=20, deadline=None)
def test_cut_blockage_is_never_below_the_column_blockage(seed):
    """The check tests the column bound first: it must never exceed the cut bound."""
    rng = np.random.default_rng(seed)
    chi = np.where(rng.random((80, 40)) < rng.uniform(0.1, 0.7), rng.random((80, 40)), 0.0)
    w = _channel(chi)
    assert w._blockage[0] >= w._column_blockage[0] and w._blockage[1] >= w._column_blockage[1]
    assert w.speed_bound() >= w.SPEED_BOUND_FACTOR * w._column_speed_scale()


def test_jump_of_a_slanting_wall_is_a_stable_transient_below_the_bound():
    """The mask jumps (a wall across the channel closes from a 3 m gap to 0.5 m at once, as a wind
    refresh after bodies walked): the inflow is forced through the gap at ~40x U, past the bound of the
    straight columns (which stopped it before), below the bound of the narrowest cut. The transient
    is the same at cfl 0.9 and 0.3 (0.8 % apart on the peak, measured): a resolved flow, not a step
    past its stability limit (that would grow with the step)."""
    peaks = {}
    for cfl in (0.9, 0.3):
        w = _channel(_slanting_wall(3.0), cfl=cfl)
        w.advance(3.0)
        w.set_solid(_slanting_wall(0.5))
        column_bound = w.SPEED_BOUND_FACTOR * w._column_speed_scale()
        peak, start = 0.0, w.time
        while w.time - start < 0.3:
            dt = w.stable_time_step()
            w.step(dt)
            peak = max(peak, w._umax, w._vmax)
        assert peak < w.speed_bound()
        peaks[cfl] = peak
    assert peaks[0.9] > column_bound
    assert peaks[0.9] == pytest.approx(peaks[0.3], rel=0.02)
