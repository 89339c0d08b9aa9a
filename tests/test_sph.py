"""Tests of huddle_env.colony.sph: kernel, neighbours, density, pressure, body law, stepping, direction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from huddle_env.colony import sph
from huddle_env.colony.placement import hex_lattice
from tests import reference_bodies as ref


def brute_pairs(x: np.ndarray, radius: float):
    d = x[:, None, :] - x[None, :, :]
    d2 = d[..., 0] ** 2 + d[..., 1] ** 2
    i, j = np.nonzero(np.triu(d2 < radius * radius, k=1))
    return i, j


# --------------------------------------------------------------------------- kernel
@pytest.mark.parametrize("h", [0.3, 1.0, 10.0])
def test_kernel_integrates_to_one(h):
    integral, _ = quad(lambda r: sph.cubic_spline_kernel(r, h) * 2 * math.pi * r, 0, 2 * h, points=[h], epsabs=1e-13)
    assert abs(integral - 1.0) < 1e-9


def test_kernel_values_and_support():
    h = 2.0
    sigma = 10 / (7 * math.pi)
    np.testing.assert_allclose(sph.cubic_spline_kernel(0.0, h), sigma / h**2)
    np.testing.assert_allclose(sph.cubic_spline_kernel(h, h), sigma / h**2 * 0.25)
    np.testing.assert_array_equal(sph.cubic_spline_kernel(np.array([2 * h, 3 * h]), h), 0.0)
    r = np.linspace(0, 2.5 * h, 1001)
    assert np.all(np.diff(sph.cubic_spline_kernel(r, h)) <= 1e-15)  # non-increasing
    with pytest.raises(ValueError, match="h"):
        sph.cubic_spline_kernel(1.0, 0.0)


def test_gradient_is_odd_and_matches_finite_differences():
    rng = np.random.default_rng(1)
    h = 1.5
    dx = rng.uniform(-2.2 * h, 2.2 * h, (500, 2))
    g = sph.cubic_spline_gradient(dx, None, h)
    np.testing.assert_array_equal(sph.cubic_spline_gradient(-dx, None, h), -g)
    eps = 1e-6
    fd = np.empty_like(dx)
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = eps
        wp = sph.cubic_spline_kernel(np.hypot(*(dx + step).T), h)
        wm = sph.cubic_spline_kernel(np.hypot(*(dx - step).T), h)
        fd[:, axis] = (wp - wm) / (2 * eps)
    np.testing.assert_allclose(g, fd, atol=1e-7)
    np.testing.assert_array_equal(sph.cubic_spline_gradient(np.zeros((1, 2)), None, h), 0.0)


# --------------------------------------------------------------------------- neighbours
@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(0, 80),
    radius=st.floats(0.05, 3.0),
    seed=st.integers(0, 2**31 - 1),
    grid=st.booleans(),
)
def test_neighbour_pairs_match_brute_force(n, radius, seed, grid):
    rng = np.random.default_rng(seed)
    if grid:  # lattice coordinates: many exact ties at the radius
        x = rng.integers(0, 6, (n, 2)).astype(float) * 0.5
    else:
        x = rng.uniform(0, 5, (n, 2))
    i, j = sph.neighbour_pairs(x, radius)
    bi, bj = brute_pairs(x, radius)
    np.testing.assert_array_equal(i, bi)
    np.testing.assert_array_equal(j, bj)
    assert i.dtype == np.int64 and j.dtype == np.int64


def test_neighbour_pairs_large_set_is_fast_and_sorted():
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 40, (2000, 2))
    i, j = sph.neighbour_pairs(x, 1.0)
    assert np.all(i < j)
    key = i * len(x) + j
    assert np.all(np.diff(key) > 0)


# --------------------------------------------------------------------------- density
@pytest.mark.parametrize("spacing,h", [(0.6, 10.0), (0.6, 0.9), (0.6, 1.2), (1.0, 1.0)])
def test_density_of_hexagonal_lattice(spacing, h):
    lattice = hex_lattice(spacing, radius=2 * h + 4 * spacing)
    number_density = 2 / (math.sqrt(3) * spacing**2)
    interior = lattice[np.hypot(lattice[:, 0], lattice[:, 1]) < 2 * spacing]
    rho = sph.density_at(interior, lattice, h)
    np.testing.assert_allclose(rho, number_density, rtol=0.02)


def test_density_at_matches_density_and_pairs_reuse():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 8, (150, 2))
    h = 1.3
    pairs = sph.neighbour_pairs(x, 2 * h)
    rho = sph.density(x, h)
    np.testing.assert_allclose(sph.density(x, h, pairs=pairs), rho, rtol=1e-12)
    np.testing.assert_allclose(sph.density_at(x, x, h), rho, rtol=1e-12)
    np.testing.assert_allclose(sph.density(x, h, mass=2.0), 2 * rho, rtol=1e-12)
    # an isolated bird has its self density
    np.testing.assert_allclose(sph.density(np.array([[0.0, 0.0], [100.0, 0.0]]), h), sph.SIGMA_2D / h**2)


# --------------------------------------------------------------------------- pressure
def test_equation_of_state():
    rho = np.array([0.5, 1.0, 2.0])
    np.testing.assert_allclose(sph.equation_of_state(rho, 1.0, 3.0, 1.0), [0.0, 0.0, 3.0])
    np.testing.assert_allclose(sph.equation_of_state(rho, 1.0, 1.0, 7.0), [0.0, 0.0, 127.0])
    with pytest.raises(ValueError, match="rest_density"):
        sph.equation_of_state(rho, 0.0)
    with pytest.raises(ValueError, match="exponent"):
        sph.equation_of_state(rho, exponent=0.5)


def test_pressure_acceleration_conserves_momentum_and_repels():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 6, (120, 2))
    h = 1.0
    rho = sph.density(x, h)
    p = rng.uniform(0, 2, len(x))
    a = sph.pressure_acceleration(x, rho, p, h)
    assert np.abs(a.sum(axis=0)).max() < 1e-12 * np.abs(a).sum()
    # two birds with positive pressure push each other apart
    x2 = np.array([[0.0, 0.0], [0.5, 0.0]])
    rho2 = sph.density(x2, h)
    a2 = sph.pressure_acceleration(x2, rho2, np.ones(2), h)
    assert a2[0, 0] < 0 < a2[1, 0]
    # density and pressure computed inside when not given
    p_eos = sph.equation_of_state(rho, rest_density=0.5, stiffness=0.3, exponent=2.0)
    np.testing.assert_allclose(
        sph.pressure_acceleration(x, h=h, rest_density=0.5, stiffness=0.3, exponent=2.0),
        sph.pressure_acceleration(x, rho, p_eos, h),
        rtol=1e-12, atol=1e-15,
    )


def test_contact_acceleration_law_and_momentum():
    x = np.array([[0.0, 0.0], [0.6, 0.0], [10.0, 0.0], [10.5, 0.0]])
    a = ref.contact_acceleration(x, stiffness=20.0)
    np.testing.assert_allclose(a[0], [-20.0 * 0.05, 0.0])
    np.testing.assert_allclose(a[1], [20.0 * 0.05, 0.0])
    np.testing.assert_allclose(a[3], [20.0 * 0.1, 0.0])  # capped at the hard core
    rng = np.random.default_rng(5)
    y = rng.uniform(0, 5, (200, 2))
    v = rng.normal(0, 0.3, (200, 2))
    b = ref.contact_acceleration(y, v, damping=3.0)
    assert np.abs(b.sum(axis=0)).max() < 1e-12 * max(np.abs(b).sum(), 1.0)
    with pytest.raises(ValueError, match="contact_distance"):
        ref.contact_acceleration(y, contact_distance=0.5, hard_core_distance=0.55)
    with pytest.raises(ValueError, match="velocities"):
        ref.contact_acceleration(y, damping=1.0)


# --------------------------------------------------------------------------- hard core
def test_resolve_overlaps_separates_and_is_deterministic():
    rng = np.random.default_rng(6)
    x = rng.uniform(0, 4, (150, 2))
    x[1] = x[0]  # coincident pair
    y, (sweeps, residual) = sph.resolve_overlaps(x, 0.55, return_info=True)
    assert residual <= sph.OVERLAP_TOLERANCE
    assert sph.max_overlap(y, 0.55) <= sph.OVERLAP_TOLERANCE
    np.testing.assert_allclose(y.mean(axis=0), x.mean(axis=0), atol=1e-12)
    np.testing.assert_array_equal(sph.resolve_overlaps(x, 0.55), y)
    # no overlap, nothing moves
    z = hex_lattice(0.6, radius=3.0)
    np.testing.assert_array_equal(sph.resolve_overlaps(z, 0.55), z)


@pytest.mark.parametrize("dt", [0.05, sph.stable_body_time_step()])
def test_dense_run_never_overlaps_and_respects_speed_cap(dt):
    """200 penguins driven hard to their centre for 300 steps."""
    rng = np.random.default_rng(7)
    n = 200
    r = 8.0 * np.sqrt(rng.uniform(0, 1, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    x = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1) + 20.0
    x = sph.resolve_overlaps(x)
    v = np.zeros_like(x)
    assert dt <= sph.stable_body_time_step()
    worst_core = 0.0
    for _ in range(300):
        a = 3.0 * sph.huddle_direction(x) + ref.contact_acceleration(x)
        x, v = ref.advance_bodies(x, v, a, dt)
        worst_core = max(worst_core, sph.max_overlap(x, sph.HARD_CORE_DISTANCE))
        assert np.hypot(v[:, 0], v[:, 1]).max() <= sph.MAX_SPEED * (1 + 1e-12)
    assert worst_core <= sph.OVERLAP_TOLERANCE
    assert sph.max_overlap(x, 2 * sph.BODY_RADIUS) == 0.0  # bodies never overlap
    # it did get dense: the whole group within a small disc (3/m² would be a 4.6 m radius)
    spread = np.hypot(*(x - x.mean(axis=0)).T).max()
    assert spread < 6.0


def test_advance_bodies_relaxation_cap_and_out():
    x = np.array([[0.0, 0.0], [5.0, 0.0]])
    v = np.array([[0.4, 0.0], [0.0, -0.3]])
    a = np.zeros_like(x)
    x1, v1 = ref.advance_bodies(x, v, a, 0.1, damping_time=2.0, min_distance=None)
    np.testing.assert_allclose(v1, v / (1 + 0.1 / 2.0))
    np.testing.assert_allclose(x1, x + 0.1 * v1)
    # a huge acceleration is capped at the walking speed, also after the projection
    big = np.array([[100.0, 0.0], [0.0, 100.0]])
    x2, v2 = ref.advance_bodies(x, v, big, 0.1)
    np.testing.assert_allclose(np.hypot(*v2.T), sph.MAX_SPEED)
    # velocities follow the corrected positions
    np.testing.assert_allclose(v2, (x2 - x) / 0.1)
    xo, vo = np.empty_like(x), np.empty_like(v)
    r = ref.advance_bodies(x, v, big, 0.1, out=(xo, vo))
    assert r[0] is xo and r[1] is vo
    np.testing.assert_array_equal(xo, x2)
    # no damping
    _, v3 = ref.advance_bodies(x, v, a, 0.1, damping_time=np.inf, min_distance=None)
    np.testing.assert_array_equal(v3, v)
    with pytest.raises(ValueError, match="dt"):
        ref.advance_bodies(x, v, a, 0.0)
    with pytest.raises(ValueError, match="damping_time"):
        ref.advance_bodies(x, v, a, 0.1, damping_time=0.0)


def test_advance_bodies_pressed_penguins_stop():
    # two penguins at the hard core pushed together: no motion survives the projection
    x = np.array([[0.0, 0.0], [0.55, 0.0]])
    v = np.zeros_like(x)
    a = np.array([[1.0, 0.0], [-1.0, 0.0]])
    for _ in range(20):
        x, v = ref.advance_bodies(x, v, a, 0.05)
    np.testing.assert_allclose(np.hypot(*(x[1] - x[0])), 0.55, atol=sph.OVERLAP_TOLERANCE)
    np.testing.assert_allclose(v, 0.0, atol=1e-2)


def test_stable_body_time_step():
    dt = sph.stable_body_time_step()
    np.testing.assert_allclose(dt, min(2 / math.sqrt(12 * 20.0), 0.5 * 0.1 / 0.5))  # travel-limited: 0.1 s
    assert dt >= 0.1  # the round-off of 0.65 - 0.55 does not reject a 0.1 s step
    np.testing.assert_allclose(sph.stable_body_time_step(contact_stiffness=100.0), 2 / math.sqrt(1200.0))
    np.testing.assert_allclose(sph.stable_body_time_step(contact_stiffness=100.0, safety=0.5), 1 / math.sqrt(1200.0))
    assert sph.stable_body_time_step(contact_damping=5.0) < dt
    assert sph.stable_body_time_step(contact_stiffness=0.0) == pytest.approx(0.5 * 0.1 / 0.5)
    with pytest.raises(ValueError, match="safety"):
        sph.stable_body_time_step(safety=2.0)
    assert sph.stable_body_time_step(damping_time=0.5) == dt  # implicit relaxation: no limit
    with pytest.raises(ValueError, match="damping_time"):
        sph.stable_body_time_step(damping_time=0.0)
    # the step it returns keeps a stiff contact stable: a compressed lattice
    # released at that step never holds more kinetic energy than the spring
    # energy it started with (symplectic Euler, modified-energy bound)
    k, d_hc, d_c = 200.0, 0.3, 0.65
    dt = sph.stable_body_time_step(contact_stiffness=k, hard_core_distance=d_hc, contact_distance=d_c, max_speed=1e3, safety=1.0)
    x = hex_lattice(0.6, radius=3.0) + np.random.default_rng(8).normal(0, 0.02, (len(hex_lattice(0.6, radius=3.0)), 2))

    def spring_energy(y):
        i, j = sph.neighbour_pairs(y, d_c)
        r = np.hypot(*(y[i] - y[j]).T)
        return float(np.sum(0.5 * k * (d_c - np.maximum(r, d_hc)) ** 2))

    u0 = spring_energy(x)
    v = np.zeros_like(x)
    for _ in range(300):
        a = ref.contact_acceleration(x, stiffness=k, hard_core_distance=d_hc, contact_distance=d_c)
        x, v = ref.advance_bodies(x, v, a, dt, damping_time=np.inf, min_distance=None, max_speed=1e3)
        assert 0.5 * np.sum(v * v) <= 1.5 * u0


# --------------------------------------------------------------------------- direction
def test_huddle_direction_global():
    rng = np.random.default_rng(9)
    x = rng.uniform(-5, 5, (50, 2))
    e = sph.huddle_direction(x)
    np.testing.assert_allclose(np.hypot(*e.T), 1.0)
    assert np.all(np.einsum("ij,ij->i", e, x.mean(axis=0) - x) > 0)
    e3 = sph.huddle_direction(np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 0.0]]))
    np.testing.assert_allclose(e3, [[1, 0], [-1, 0], [0, 0]])
    assert np.all(np.isfinite(sph.huddle_direction(np.zeros((1, 2)))))
    with pytest.raises(ValueError, match="mode"):
        sph.huddle_direction(x, mode="nearest")


def test_huddle_direction_local_forms_separate_targets():
    a = hex_lattice(0.6, radius=3.0, centre=(0.0, 0.0))
    b = hex_lattice(0.6, radius=3.0, centre=(60.0, 0.0))
    lone = np.array([[30.0, 30.0]])
    x = np.vstack([a, b, lone])
    e = sph.huddle_direction(x, mode="local", h=10.0)
    na = len(a)
    assert np.all(np.isfinite(e))
    # each group points to its own centre, not to the global one at x = 30 m
    for group, centre, sl in ((a, (0.0, 0.0), slice(0, na)), (b, (60.0, 0.0), slice(na, 2 * na))):
        toward = np.asarray(centre) - group
        off = np.hypot(*toward.T) > 1.0
        assert np.all(np.einsum("ij,ij->i", e[sl][off], toward[off]) > 0)
    np.testing.assert_array_equal(e[-1], 0.0)  # nobody within 2h
    centre_index = int(np.argmin(np.hypot(*a.T)))
    np.testing.assert_array_equal(e[centre_index], 0.0)  # at its local target
    np.testing.assert_allclose(np.hypot(*e[:na][np.hypot(*a.T) > 1.0].T), 1.0)
    c = sph.local_crowd_centre(x, h=10.0)
    np.testing.assert_allclose(c[centre_index], a[centre_index], atol=1e-12)
    np.testing.assert_array_equal(c[-1], lone[0])
    # a bird's centre is the kernel-weighted mean of the birds within 2h (self included)
    k = 5
    w = sph.cubic_spline_kernel(np.hypot(*(x - x[k]).T), 10.0)
    np.testing.assert_allclose(c[k], (w[:, None] * x).sum(axis=0) / w.sum(), atol=1e-12)


def test_direct_density_equals_the_pair_sum():
    """The compiled all-pairs density (N <= DIRECT_DENSITY_MAX_N) = the tree/pair-list path."""
    from huddle_env.colony.sph import density, neighbour_pairs

    rng = np.random.default_rng(7)
    for n, spread in ((1, 1.0), (2, 1.0), (200, 20.0), (300, 80.0)):
        x = rng.uniform(0, spread, size=(n, 2))
        m = rng.uniform(0.5, 1.5, size=n)
        for h in (1.0, 10.0):
            pairs = neighbour_pairs(x, 2.0 * h) if n > 1 else (np.zeros(0, int), np.zeros(0, int))
            np.testing.assert_allclose(density(x, h, m), density(x, h, m, pairs=pairs), rtol=1e-13, atol=0)
