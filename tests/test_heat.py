"""Air-temperature solver: budget, transport, diffusion, bounds, deposition, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from huddle_env.errors import NumericalInstabilityError
from huddle_env.flow.boundaries import Inflow, Outflow, Periodic, Wall
from huddle_env.flow.grid import Grid
from huddle_env.flow.heat import LIMITERS, HeatSolver, deposit_heat
from huddle_env.scene import Scene

AMBIENT = -25.0
CLOSED = {"west": Wall(), "east": Wall(), "south": Wall(), "north": Wall()}
PERIODIC = {s: Periodic() for s in ("west", "east", "south", "north")}
CHANNEL = {"west": Inflow(5.0), "east": Outflow(), "south": Wall(slip=True), "north": Wall(slip=True)}


def faces_from_stream_function(grid: Grid, psi) -> tuple[np.ndarray, np.ndarray]:
    """Face velocities u = ∂ψ/∂y, v = −∂ψ/∂x from ψ at the cell corners: discretely divergence-free."""
    X, Y = np.meshgrid(grid.x_faces, grid.y_faces, indexing="ij")
    p = psi(X, Y)
    dx = grid.spacing
    u = (p[:, 1:] - p[:, :-1]) / dx
    v = -(p[1:, :] - p[:-1, :]) / dx
    return u, v


def swirl(grid: Grid, amplitude: float, uniform: float = 0.0):
    """One closed vortex (ψ = 0 on the sides) plus an optional uniform west→east flow."""
    lx, ly = grid.lengths
    return faces_from_stream_function(
        grid, lambda x, y: amplitude * np.sin(np.pi * x / lx) * np.sin(np.pi * y / ly) + uniform * y)


def divergence(grid, u, v):
    return (u[1:, :] - u[:-1, :] + v[:, 1:] - v[:, :-1]) / grid.spacing


def run_moving_source(heat: HeatSolver, u, v, steps: int, seed: int = 0) -> None:
    grid = heat.grid
    rng = np.random.default_rng(seed)
    lx, ly = grid.lengths
    pos = rng.uniform([0.2 * lx, 0.2 * ly], [0.8 * lx, 0.8 * ly], size=(6, 2))
    vel = rng.normal(0.0, 0.5, size=(6, 2))
    dt = 0.9 * heat.stable_time_step(u, v)
    q = np.zeros(grid.shape)
    for k in range(steps):
        power = 50.0 + 30.0 * np.sin(0.3 * k + np.arange(6))
        deposit_heat(grid, pos, power, 0.3, out=q)
        heat.step(dt, u, v, q)
        pos = np.clip(pos + vel * dt, 0.0, [lx, ly])


# --------------------------------------------------------------------------- budget


@pytest.mark.parametrize("advection", ["limited", "limited_lw", "upwind"])
def test_budget_closes_swirl_closed_box(advection):
    grid = Grid((40, 30), 0.25)
    u, v = swirl(grid, 8.0)
    assert np.max(np.abs(divergence(grid, u, v))) < 1e-12
    heat = HeatSolver(grid, CLOSED, advection=advection, vertical_exchange_time=50.0, implicit_tolerance=1e-8)
    run_moving_source(heat, u, v, 300)
    b = heat.budget
    assert b["released"] > 0 and b["vertical_loss"] > 0
    assert b["boundary_outflow"] == 0.0
    assert abs(b["residual"]) < 1e-9 * b["released"]


@pytest.mark.parametrize("advection", ["limited", "limited_lw", "upwind"])
def test_budget_closes_inflow_outflow(advection):
    grid = Grid((48, 24), 0.25)
    u, v = swirl(grid, 3.0, uniform=5.0)
    heat = HeatSolver(grid, CHANNEL, advection=advection, vertical_exchange_time=200.0,
                      diffusivity=1e-2, implicit_tolerance=1e-8)
    run_moving_source(heat, u, v, 400, seed=1)
    b = heat.budget
    assert b["boundary_outflow"] > 0.1 * b["released"]  # heat has left through the east side
    assert abs(b["residual"]) < 1e-9 * b["released"]


def test_budget_closes_even_for_a_divergent_flow():
    grid = Grid((20, 16), 0.25)
    rng = np.random.default_rng(3)
    u = rng.uniform(-2, 2, (21, 16))
    v = rng.uniform(-2, 2, (20, 17))
    heat = HeatSolver(grid, {"west": Inflow(1.0), "east": Outflow(), "south": Outflow(),
                             "north": Inflow(1.0, temperature=-20.0)}, advection="limited", implicit_tolerance=1e-8)
    run_moving_source(heat, u, v, 200, seed=2)
    b = heat.budget
    assert abs(b["residual"]) < 1e-9 * b["released"]


def test_warm_inflow_fills_the_channel_and_budget_counts_it():
    grid = Grid((20, 8), 0.5)
    bc = dict(CHANNEL, west=Inflow(5.0, temperature=-15.0))
    heat = HeatSolver(grid, bc, advection="limited", implicit_tolerance=1e-8)
    u = np.full((21, 8), 5.0)
    v = np.zeros((20, 9))
    heat.advance(10.0, u, v)  # 5 domain transits
    np.testing.assert_allclose(heat.temperature, -15.0, atol=1e-6)
    b = heat.budget
    # heat came in through the west face: negative outflow, equal to the stored gain
    assert b["boundary_outflow"] < 0
    assert abs(b["residual"]) < 1e-9 * abs(b["stored_change"])


def test_reversed_outflow_brings_in_ambient_air():
    grid = Grid((10, 6), 0.5)
    heat = HeatSolver(grid, {"west": Outflow(), "east": Outflow(), "south": Wall(), "north": Wall()},
                      diffusivity=0.0, advection="limited", implicit_tolerance=1e-8)
    heat.reset(np.full(grid.shape, 0.0))
    u = np.full((11, 6), 2.0)  # enters at the west outflow side, leaves at the east
    v = np.zeros((10, 7))
    heat.advance(10.0, u, v)
    np.testing.assert_allclose(heat.temperature, AMBIENT, atol=1e-9)


# --------------------------------------------------------------------------- transport


@pytest.mark.parametrize("advection", ["limited", "limited_lw", "upwind"])
def test_uniform_ambient_stays_uniform(advection):
    grid = Grid((32, 24), 0.25)
    u, v = swirl(grid, 6.0, uniform=5.0)
    heat = HeatSolver(grid, CHANNEL, advection=advection, implicit_tolerance=1e-8)
    heat.advance(3.0, u, v)
    assert np.max(np.abs(heat.temperature - AMBIENT)) <= 1e-12


@pytest.mark.parametrize("advection", ["limited", "limited_lw", "upwind"])
def test_periodic_box_conserves_heat(advection):
    grid = Grid((32, 32), 0.25)
    X, Y = grid.cell_centres()
    heat = HeatSolver(grid, PERIODIC, advection=advection, implicit_tolerance=1e-8)
    heat.reset(AMBIENT + 10.0 * np.exp(-((X - 3) ** 2 + (Y - 4) ** 2)))
    u = np.full((33, 32), 5.0)
    v = np.full((32, 33), -3.0)
    h0 = heat.heat_content()
    heat.advance(4.0, u, v)
    assert abs(heat.heat_content() - h0) < 1e-12 * h0
    assert abs(heat.budget["residual"]) < 1e-12 * h0


@pytest.mark.parametrize("advection", ["limited", "limited_lw"])
@pytest.mark.parametrize("limiter", LIMITERS)
@pytest.mark.parametrize("boundaries", ["closed", "periodic", "channel"])
def test_limited_scheme_maximum_principle(advection, limiter, boundaries):
    """No new extrema without a source, from a rough random field, in a swirling flow."""
    grid = Grid((24, 20), 0.25)
    rng = np.random.default_rng(7)
    t0 = AMBIENT + rng.uniform(0.0, 20.0, grid.shape) * (rng.random(grid.shape) < 0.3)
    if boundaries == "periodic":
        bc = PERIODIC
        u = np.full((25, 20), 4.0) + rng.normal(0, 0.0, (25, 20))
        v = np.full((24, 21), 2.5)
        u[-1] = u[0]
        v[:, -1] = v[:, 0]
    else:
        bc = CLOSED if boundaries == "closed" else CHANNEL
        u, v = swirl(grid, 7.0, uniform=0.0 if boundaries == "closed" else 5.0)
    heat = HeatSolver(grid, bc, advection=advection, limiter=limiter, diffusivity=1e-3, cfl=1.0, implicit_tolerance=1e-8)
    heat.reset(t0)
    lo, hi = t0.min(), t0.max()
    dt = heat.stable_time_step(u, v)
    for _ in range(200):
        heat.step(dt, u, v)
        assert heat.temperature.min() >= lo - 1e-12
        assert heat.temperature.max() <= hi + 1e-12


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), amplitude=st.floats(0.5, 15.0), limiter=st.sampled_from(LIMITERS),
       advection=st.sampled_from(["limited", "limited_lw"]), uniform=st.floats(0.0, 10.0))
def test_maximum_principle_property(seed, amplitude, limiter, advection, uniform):
    grid = Grid((12, 10), 0.5)
    rng = np.random.default_rng(seed)
    t0 = rng.uniform(-30.0, 10.0, grid.shape)
    u, v = faces_from_stream_function(
        grid, lambda x, y: amplitude * np.sin(np.pi * x / 6.0) * np.sin(2 * np.pi * y / 5.0) + uniform * y)
    bc = CHANNEL if uniform > 0 else CLOSED
    heat = HeatSolver(grid, bc, advection=advection, limiter=limiter, cfl=1.0, diffusivity=0.0, implicit_tolerance=1e-8)
    heat.reset(t0)
    dt = heat.stable_time_step(u, v)
    for _ in range(30):
        heat.step(dt, u, v)
    assert heat.temperature.min() >= t0.min() - 1e-12
    assert heat.temperature.max() <= t0.max() + 1e-12


def test_limited_scheme_is_less_diffusive_than_upwind():
    """Same time step for both (set by a 14 m/s gap wind), blob advected once at 5 m/s."""
    grid = Grid((80, 20), 0.25)
    X, Y = grid.cell_centres()
    blob = AMBIENT + 10.0 * np.exp(-((X - 5) ** 2 + (Y - 2.5) ** 2) / (2 * 1.0**2))
    u = np.full((81, 20), 5.0)
    v = np.zeros((80, 21))
    peaks = {}
    for scheme in ("limited", "limited_lw", "upwind"):
        heat = HeatSolver(grid, PERIODIC, advection=scheme, diffusivity=0.0, implicit_tolerance=1e-8)
        heat.reset(blob)
        dt = HeatSolver(grid, PERIODIC, diffusivity=0.0, advection="limited", implicit_tolerance=1e-8).stable_time_step(np.full((81, 20), 14.0), v)
        n = int(math.ceil(4.0 / dt))
        for _ in range(n):  # one transit of the 20 m box
            heat.step(4.0 / n, u, v)
        peaks[scheme] = heat.temperature.max() - AMBIENT
    assert peaks["limited"] > 0.75 * 10.0 and peaks["limited_lw"] > 0.75 * 10.0
    assert peaks["upwind"] < 0.6 * min(peaks["limited"], peaks["limited_lw"])


def sine_advection_l1_error(n: int, advection: str, limiter: str) -> float:
    """Mean |error| after one period of a sine wave (cell averages) advected at 3 m/s."""
    grid = Grid((n, 4), 10.0 / n)
    X, _ = grid.cell_centres()
    dx = grid.spacing
    k = 2 * np.pi / 10.0

    def exact(t):
        return AMBIENT + 5 * (np.cos(k * (X - dx / 2 - 3 * t)) - np.cos(k * (X + dx / 2 - 3 * t))) / (k * dx)

    heat = HeatSolver(grid, PERIODIC, advection=advection, limiter=limiter, diffusivity=0.0, implicit_tolerance=1e-8)
    heat.reset(exact(0.0))
    heat.advance(10.0 / 3.0, np.full((n + 1, 4), 3.0), np.zeros((n, 5)))
    return float(np.mean(np.abs(heat.temperature - exact(10.0 / 3.0))))


@pytest.mark.parametrize("advection", ["limited", "limited_lw"])
@pytest.mark.parametrize("limiter", LIMITERS)
def test_limited_advection_converges_near_second_order(advection, limiter):
    e64, e128 = (sine_advection_l1_error(n, advection, limiter) for n in (64, 128))
    assert math.log2(e64 / e128) > 1.7  # measured 1.82–1.94 (clipping at the extrema)
    up64, up128 = (sine_advection_l1_error(n, "upwind", "mc") for n in (64, 128))
    assert 0.8 < math.log2(up64 / up128) < 1.2  # donor cell: first order
    assert e128 < 0.4 * up128  # even though upwind runs at Courant 0.9, where it is least diffusive


# --------------------------------------------------------------------------- diffusion


def gaussian_diffusion_error(n: int) -> float:
    length, kappa, s0, t_end = 8.0, 0.05, 0.5, 2.0
    grid = Grid((n, n), length / n)
    X, Y = grid.cell_centres()
    r2 = (X - 4.0) ** 2 + (Y - 4.0) ** 2

    def exact(t):
        s2 = s0**2 + 2 * kappa * t
        return AMBIENT + 5.0 * (s0**2 / s2) * np.exp(-r2 / (2 * s2))

    heat = HeatSolver(grid, PERIODIC, diffusivity=kappa, advection="limited", implicit_tolerance=1e-8)
    heat.reset(exact(0.0))
    zero_u, zero_v = np.zeros((n + 1, n)), np.zeros((n, n + 1))
    heat.advance(t_end, zero_u, zero_v)
    return float(np.max(np.abs(heat.temperature - exact(t_end))))


def test_pure_diffusion_gaussian_second_order():
    errors = [gaussian_diffusion_error(n) for n in (32, 64, 128)]
    assert errors[-1] < 3e-3  # °C, of a 5 °C peak (measured 2.7e-3)
    orders = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(1.9 < p < 2.1 for p in orders), (errors, orders)


# --------------------------------------------------------------------------- vertical exchange


def test_vertical_exchange_exact_exponential_decay():
    grid = Grid((10, 8), 0.25)
    tau = 30.0
    heat = HeatSolver(grid, CLOSED, vertical_exchange_time=tau, diffusivity=0.0, advection="limited", implicit_tolerance=1e-8)
    heat.reset(np.full(grid.shape, AMBIENT + 10.0))
    zero_u, zero_v = np.zeros((11, 8)), np.zeros((10, 9))
    h0 = heat.heat_content()
    t = 0.0
    for dt in (0.1, 7.0, 100.0, 0.5):  # any step is stable for τ_v
        heat.step(dt, zero_u, zero_v)
        t += dt
        np.testing.assert_allclose(heat.temperature - AMBIENT, 10.0 * math.exp(-t / tau), rtol=1e-12)
    b = heat.budget
    assert b["vertical_loss"] == pytest.approx(h0 * (1 - math.exp(-t / tau)), rel=1e-12)
    assert abs(b["residual"]) < 1e-12 * h0


# --------------------------------------------------------------------------- deposition


@pytest.mark.parametrize("kernel", ["disc", "smooth"])
@pytest.mark.parametrize("radius", [0.0, 0.01, 0.1, 0.25, 0.6, 2.0])
def test_deposit_heat_conserves_power(kernel, radius):
    grid = Grid((20, 12), 0.25)
    lx, ly = grid.lengths
    rng = np.random.default_rng(5)
    pos = np.vstack([rng.uniform([0, 0], [lx, ly], size=(30, 2)),
                     [[0.0, 0.0], [lx, ly], [lx, 1.3], [0.01, ly - 0.01], [2.5, 0.0],
                      [1.0, 1.0], [1.125, 1.125]]])  # corners, edges, a face and a centre
    power = rng.uniform(20, 120, len(pos))
    q = deposit_heat(grid, pos, power, radius, kernel=kernel)
    assert q.shape == grid.shape and np.all(q >= 0)
    assert abs(q.sum() * grid.cell_area - power.sum()) < 1e-12 * power.sum()
    for k in range(len(pos)):  # each penguin on its own
        qk = deposit_heat(grid, pos[k:k + 1], power[k], radius, kernel=kernel)
        assert abs(qk.sum() * grid.cell_area - power[k]) < 1e-12 * power[k]


def test_deposit_heat_small_radius_goes_to_containing_cell_and_disc_shape():
    grid = Grid((10, 10), 0.5)
    q = deposit_heat(grid, [[1.3, 2.2]], 40.0, 0.0)
    assert q[2, 4] == pytest.approx(40.0 / 0.25) and np.count_nonzero(q) == 1
    q = deposit_heat(grid, [[2.5, 2.5]], 40.0, 1.0)  # disc of 1 m round a cell corner
    assert np.count_nonzero(q) == 16  # 4 × 4 cells touched
    np.testing.assert_allclose(q, q[::-1, :], rtol=1e-12)  # symmetric
    np.testing.assert_allclose(q, q.T, rtol=1e-12)
    out = np.full(grid.shape, 99.0)
    res = deposit_heat(grid, [[2.5, 2.5]], 40.0, 1.0, out=out)
    assert res is out and np.array_equal(out, q)


def test_deposit_heat_outside_domain_is_clamped():
    grid = Grid((10, 10), 0.5)
    q = deposit_heat(grid, [[-3.0, 20.0]], 10.0, 0.3)
    assert q.sum() * grid.cell_area == pytest.approx(10.0, rel=1e-12)
    assert q[0, -1] > 0


# --------------------------------------------------------------------------- sampling


def test_sample_bilinear_and_clamped():
    grid = Grid((10, 8), 0.5)
    heat = HeatSolver(grid, CLOSED, advection="limited", implicit_tolerance=1e-8)
    X, Y = grid.cell_centres()
    heat.reset(2.0 * X - 3.0 * Y + 1.0)
    pts = np.array([[1.1, 2.3], [0.25, 0.25], [4.75, 3.75], [2.0, 1.0]])
    np.testing.assert_allclose(heat.sample(pts), 2 * pts[:, 0] - 3 * pts[:, 1] + 1, rtol=1e-12)
    # beyond the outermost centres the value is held
    np.testing.assert_allclose(heat.sample([[0.0, 0.0], [5.0, 4.0]]),
                               [2 * 0.25 - 3 * 0.25 + 1, 2 * 4.75 - 3 * 3.75 + 1], rtol=1e-12)


def test_sample_wraps_on_periodic_sides():
    grid = Grid((8, 8), 0.5)
    heat = HeatSolver(grid, PERIODIC, advection="limited", implicit_tolerance=1e-8)
    t = np.zeros(grid.shape)
    t[0, 0], t[-1, 0] = 1.0, 3.0
    heat.reset(t)
    assert heat.sample([[0.0, 0.25]])[0] == pytest.approx(2.0)


# --------------------------------------------------------------------------- stability and errors


def test_stable_time_step_is_enforced_and_advance_substeps():
    grid = Grid((20, 10), 0.25)
    heat = HeatSolver(grid, CHANNEL, diffusivity=5e-4, advection="limited", implicit_tolerance=1e-8)
    u = np.full((21, 10), 5.0)
    v = np.zeros((20, 11))
    dt = heat.stable_time_step(u, v)
    assert dt == pytest.approx(0.9 / (10.0 / 0.25 + 5e-4 * 5 / 0.0625))
    up = HeatSolver(grid, CHANNEL, advection="upwind", implicit_tolerance=1e-8)
    assert up.stable_time_step(u, v) == pytest.approx(2 * dt, rel=2e-3)
    lw = HeatSolver(grid, CHANNEL, advection="limited_lw", diffusivity=0.0, implicit_tolerance=1e-8)
    assert lw.stable_time_step(u, v) == pytest.approx(0.9 * 0.25 / 5.0)  # Courant 0.9 in 1-D
    heat.step(dt, u, v)
    with pytest.raises(ValueError, match=r"dt = .*stable time step"):
        heat.step(1.01 * dt, u, v)
    assert heat.advance(1.0, u, v) == math.ceil(1.0 / dt)
    assert heat.advance(0.0, u, v) == 0
    calm = HeatSolver(grid, CLOSED, diffusivity=0.0, advection="limited", implicit_tolerance=1e-8)
    assert calm.stable_time_step(np.zeros((21, 10)), np.zeros((20, 11))) == math.inf


def test_nan_raises_numerical_instability_with_field_and_place():
    grid = Grid((10, 8), 0.25)
    heat = HeatSolver(grid, CLOSED, advection="limited", implicit_tolerance=1e-8)
    heat.temperature[3, 4] = np.nan
    with pytest.raises(NumericalInstabilityError, match="air temperature") as info:
        heat.step(0.01, np.zeros((11, 8)), np.zeros((10, 9)))
    assert info.value.field == "air temperature"
    assert info.value.time == pytest.approx(0.01)
    assert info.value.index is not None


@pytest.mark.parametrize("kwargs, name", [
    ({"diffusivity": -1.0}, "diffusivity"),
    ({"diffusivity": float("nan")}, "diffusivity"),
    ({"layer_height": 0.0}, "layer_height"),
    ({"air_density": -1.0}, "air_density"),
    ({"air_heat_capacity": float("inf")}, "air_heat_capacity"),
    ({"vertical_exchange_time": 0.0}, "vertical_exchange_time"),
    ({"ambient": float("nan")}, "ambient"),
    ({"advection": "central"}, "advection"),
    ({"limiter": "superbee!"}, "limiter"),
    ({"cfl": 1.5}, "cfl"),
])
def test_bad_parameters_name_themselves(kwargs, name):
    with pytest.raises(ValueError, match=name):
        HeatSolver(Grid((4, 4), 0.25), CLOSED, **kwargs)


def test_bad_arrays_name_themselves():
    grid = Grid((6, 4), 0.25)
    heat = HeatSolver(grid, CLOSED, advection="limited", implicit_tolerance=1e-8)
    u, v, q = np.zeros((7, 4)), np.zeros((6, 5)), np.zeros((6, 4))
    with pytest.raises(ValueError, match="u must"):
        heat.step(0.01, np.zeros((6, 4)), v, q)
    with pytest.raises(ValueError, match="v must"):
        heat.step(0.01, u, np.zeros((6, 4)), q)
    with pytest.raises(ValueError, match="source"):
        heat.step(0.01, u, v, np.zeros((7, 4)))
    for bad in (np.nan, np.inf):
        q_bad = q.copy()
        q_bad[2, 2] = bad
        with pytest.raises(ValueError, match="source"):
            heat.step(0.01, u, v, q_bad)
        with pytest.raises(ValueError, match="source"):
            heat.advance(0.1, u, v, q_bad)
        assert heat.time == 0.0 and np.all(heat.temperature == AMBIENT)
    with pytest.raises(ValueError, match="dt"):
        heat.step(-0.01, u, v, q)
    with pytest.raises(ValueError, match="dt"):
        heat.step(float("nan"), u, v, q)
    with pytest.raises(ValueError, match="duration"):
        heat.advance(-1.0, u, v, q)
    with pytest.raises(ValueError, match="u, v"):
        heat.stable_time_step(np.full((7, 4), np.nan), v)
    with pytest.raises(ValueError, match="temperature"):
        heat.reset(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="grid"):
        HeatSolver((6, 4), CLOSED)
    with pytest.raises(ValueError, match="points"):
        heat.sample(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="positions"):
        deposit_heat(grid, np.zeros((3,)), 1.0, 0.25)
    with pytest.raises(ValueError, match="power_w"):
        deposit_heat(grid, np.zeros((3, 2)), np.ones(2), 0.25)
    with pytest.raises(ValueError, match="radius"):
        deposit_heat(grid, np.zeros((3, 2)), 1.0, -0.25)
    with pytest.raises(ValueError, match="kernel"):
        deposit_heat(grid, np.zeros((3, 2)), 1.0, 0.25, kernel="box")
    with pytest.raises(ValueError, match="out"):
        deposit_heat(grid, np.zeros((3, 2)), 1.0, 0.25, out=np.zeros((2, 2)))


def test_defaults_have_one_home():
    import inspect

    from huddle_env.scene import default

    params = inspect.signature(HeatSolver).parameters
    scene_field = {"diffusivity": "eddy_diffusivity", "ambient": "air_temperature", "layer_height": "layer_height",
                   "air_density": "air_density", "air_heat_capacity": "air_heat_capacity",
                   "vertical_exchange_time": "vertical_exchange_time", "advection": "heat_advection",
                   "cfl": "heat_cfl", "implicit_tolerance": "heat_tolerance"}
    for name, field_name in scene_field.items():
        assert params[name].default == default(field_name), name
    air = Scene().air
    heat = HeatSolver(Grid((4, 4), 0.25))
    assert heat.diffusivity == air.eddy_diffusivity and heat.layer_height == air.layer_height
    assert heat.limiter == "mc"
    assert heat.energy_per_kelvin == pytest.approx(air.air_density * air.air_heat_capacity * air.layer_height * 0.0625)


# --------------------------------------------------------------------------- implicit scheme


def _moving_source_fixed_dt(heat, u, v, steps, dt, seed=0):
    grid = heat.grid
    rng = np.random.default_rng(seed)
    lx, ly = grid.lengths
    pos = rng.uniform([0.2 * lx, 0.2 * ly], [0.8 * lx, 0.8 * ly], size=(6, 2))
    vel = rng.normal(0.0, 0.5, size=(6, 2))
    q = np.zeros(grid.shape)
    for k in range(steps):
        deposit_heat(grid, pos, 50.0 + 30.0 * np.sin(0.3 * k + np.arange(6)), 0.3, out=q)
        heat.step(dt, u, v, q)
        pos = np.clip(pos + vel * dt, 0.0, [lx, ly])


@pytest.mark.parametrize("boundaries", ["closed", "channel", "periodic"])
def test_implicit_budget_closes_at_large_courant_numbers(boundaries):
    grid = Grid((40, 24), 0.25)
    if boundaries == "periodic":
        bc = PERIODIC
        u = np.full((41, 24), 6.0)
        v = np.full((40, 25), -3.0)
    else:
        bc = CLOSED if boundaries == "closed" else CHANNEL
        u, v = swirl(grid, 8.0, uniform=0.0 if boundaries == "closed" else 5.0)
    heat = HeatSolver(grid, bc, advection="implicit", vertical_exchange_time=600.0, implicit_tolerance=1e-8)
    assert heat.stable_time_step(u, v) == math.inf
    dt = 1.0  # Courant number ~ 40
    _moving_source_fixed_dt(heat, u, v, 30, dt)
    b = heat.budget
    assert abs(b["residual"]) < 1e-9 * b["released"]
    if boundaries == "periodic":
        assert abs(b["boundary_outflow"]) < 1e-9 * b["released"]


def test_implicit_keeps_ambient_and_obeys_the_maximum_principle():
    grid = Grid((30, 20), 0.25)
    u, v = swirl(grid, 10.0, uniform=5.0)
    heat = HeatSolver(grid, CHANNEL, advection="implicit", diffusivity=1e-3, implicit_tolerance=1e-12)
    for _ in range(5):
        heat.step(2.0, u, v)
    assert np.max(np.abs(heat.temperature - AMBIENT)) < 1e-12
    rng = np.random.default_rng(3)
    t0 = AMBIENT + rng.uniform(0.0, 20.0, grid.shape)
    heat = HeatSolver(grid, CLOSED, advection="implicit", diffusivity=1e-3, implicit_tolerance=1e-12)
    u, v = swirl(grid, 10.0)
    heat.reset(t0)
    for dt in (0.05, 0.5, 5.0, 50.0):
        heat.step(dt, u, v)
        assert heat.temperature.min() >= t0.min() - 1e-9
        assert heat.temperature.max() <= t0.max() + 1e-9


def test_implicit_converges_to_the_explicit_donor_cell_solution_as_dt_shrinks():
    """Backward Euler is first order in time: its distance to the semi-discrete solution (the
    same donor-cell operator integrated with tiny forward-Euler steps) halves with the step."""
    grid = Grid((32, 16), 0.25)
    u, v = swirl(grid, 3.0, uniform=2.0)
    t0 = AMBIENT + 10.0 * np.exp(-((grid.cell_centres()[0] - 3.0) ** 2 + (grid.cell_centres()[1] - 2.0) ** 2))
    ref = HeatSolver(grid, CHANNEL, advection="upwind", cfl=0.01)
    ref.reset(t0)
    ref.advance(2.0, u, v)
    errs = []
    for dt in (0.1, 0.05, 0.025):
        imp = HeatSolver(grid, CHANNEL, advection="implicit", implicit_tolerance=1e-13)
        imp.reset(t0)
        for _ in range(int(round(2.0 / dt))):
            imp.step(dt, u, v)
        errs.append(float(np.max(np.abs(imp.temperature - ref.temperature))))
    ratios = [errs[k] / errs[k + 1] for k in range(2)]
    assert all(1.6 < r < 2.4 for r in ratios), (errs, ratios)


def test_implicit_pure_diffusion_matches_the_exact_gaussian():
    n = 64
    grid = Grid((n, n), 8.0 / n)
    kappa, t_end, s0 = 0.01, 20.0, 0.5
    X, Y = grid.cell_centres()
    r2 = (X - 4.0) ** 2 + (Y - 4.0) ** 2
    heat = HeatSolver(grid, PERIODIC, advection="implicit", diffusivity=kappa, implicit_tolerance=1e-13)
    heat.reset(AMBIENT + 5.0 * np.exp(-r2 / (2 * s0**2)))
    zu, zv = np.zeros((n + 1, n)), np.zeros((n, n + 1))
    for _ in range(100):
        heat.step(t_end / 100, zu, zv)
    s2 = s0**2 + 2 * kappa * t_end
    exact = AMBIENT + 5.0 * (s0**2 / s2) * np.exp(-r2 / (2 * s2))
    assert np.max(np.abs(heat.temperature - exact)) < 0.02  # °C of a 5 °C peak (first order in time)


def test_the_floor_check_allows_the_implicit_solves_error_and_no_more():
    """Below the physical floor (the coldest initial/ambient air, heat sources only) by less than the
    implicit solve's slack: the step goes on; by an instability's amount: NumericalInstabilityError."""
    grid = Grid((10, 8), 0.25)
    zero_u, zero_v = np.zeros((11, 8)), np.zeros((10, 9))
    heat = HeatSolver(grid, CLOSED, advection="implicit", implicit_tolerance=1e-5, diffusivity=0.0)
    assert heat.floor_slack == pytest.approx(1e-2)
    heat.temperature[3, 4] -= 0.5 * heat.floor_slack
    heat.step(1.0, zero_u, zero_v)
    heat.temperature[3, 4] -= 2.0 * heat.floor_slack
    with pytest.raises(NumericalInstabilityError, match="fell below"):
        heat.step(1.0, zero_u, zero_v)
    explicit = HeatSolver(grid, CLOSED, advection="limited", implicit_tolerance=1e-5)
    assert explicit.floor_slack == pytest.approx(1e-6 * abs(explicit.ambient))
