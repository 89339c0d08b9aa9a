"""BodyIntegrator: the compiled body sub-steps equal the Python loop of Simulation.step bit for bit."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from huddle_env.colony import sph
from huddle_env.colony.bodies import BodyIntegrator, neighbour_pairs
from huddle_env.colony.placement import hex_lattice
from huddle_env.scene import Scene
from tests import reference_bodies as ref

B = Scene.paper().behaviour
BODY_DT = 0.1  # s, Scene numerics default
R_BODY = 0.25  # m
LX, LY = 100.0, 50.0  # m
BOUNDS = (R_BODY, LX - R_BODY, R_BODY, LY - R_BODY)
DT, N_SUB = 0.5, 5  # s; n_sub = ceil(0.5 / 0.1)
LAW = dict(hard_core_distance=B.hard_core_distance, contact_distance=B.contact_distance,
           stiffness=B.contact_stiffness, max_speed=B.max_speed, damping_time=B.damping_time)


class ReferenceLoop:
    """The body loop of Simulation.step and Simulation._neighbour_list, copied (the reference)."""

    def __init__(self, skin, bounds=BOUNDS, law=None):
        self.skin = skin
        self.bounds = bounds
        self.law = dict(LAW if law is None else law)
        self._nl = None
        self.neighbour_builds = 0

    def _neighbour_list(self):
        skin = self.skin
        if skin <= 0.0:
            return None, None
        radius = self.law["contact_distance"] + skin
        nl = self._nl
        if nl is None or float(np.max(np.abs(self.positions - nl[2]), initial=0.0)) > 0.5 * skin:
            i, j = sph.neighbour_pairs(self.positions, radius)
            nl = self._nl = (i, j, self.positions.copy())
            self.neighbour_builds += 1
        return (nl[0], nl[1]), (nl[0], nl[1], nl[2], radius)

    def advance(self, positions, velocities, acc_drive, dt, n_sub):
        b = self.law
        self.positions, self.velocities = positions, velocities
        h_sub = dt / n_sub
        walked = np.zeros(len(positions))
        lo0, hi0, lo1, hi1 = self.bounds
        for _ in range(n_sub):
            pairs, cand = self._neighbour_list()
            acc = acc_drive + ref.contact_acceleration(self.positions, hard_core_distance=b["hard_core_distance"],
                                                       contact_distance=b["contact_distance"],
                                                       stiffness=b["stiffness"], pairs=pairs)
            before = self.positions
            self.positions, self.velocities = ref.advance_bodies(
                self.positions, self.velocities, acc, h_sub, max_speed=b["max_speed"],
                damping_time=b["damping_time"], min_distance=b["hard_core_distance"],
                bounds=(lo0, hi0, lo1, hi1), candidates=cand)
            walked += np.hypot(*(self.positions - before).T)
        return self.positions, self.velocities, walked


def toward_centre(x, strength=0.5):
    """acc_drive = strength (m/s²) × unit vector toward the centre of mass."""
    return strength * sph.huddle_direction(x)


def toward_west(x, strength=0.5):
    return np.tile([-strength, 0.0], (len(x), 1))


def start(case, rng):
    if case == "random":
        x = np.column_stack([rng.uniform(*BOUNDS[:2], 200), rng.uniform(*BOUNDS[2:], 200)])
        return x, toward_centre
    if case == "clump":
        return hex_lattice(0.4, (50.0, 25.0), n=200), toward_centre
    if case == "wall":  # an overlapping clump pushed into the west wall
        x = hex_lattice(0.45, (2.0, 25.0), n=120)
        x[:, 0] = np.maximum(x[:, 0], BOUNDS[0])
        return x, toward_west
    if case == "coincident":  # duplicates: zero-distance pairs for the contact filter and the projection
        x = hex_lattice(0.6, (30.0, 20.0), n=60)
        x[10:20] = x[0]
        return x, toward_centre
    if case == "n1":
        return np.array([[BOUNDS[0] + 0.1, 10.0]]), toward_west
    if case == "n2":
        return np.array([[40.0, 20.0], [43.0, 20.0]]), toward_centre
    if case == "n2_same":
        return np.array([[40.0, 20.0], [40.0, 20.0]]), toward_centre
    raise AssertionError(case)


CASES = ["random", "clump", "wall", "coincident", "n1", "n2", "n2_same"]


@pytest.mark.parametrize("skin", [0.3, 0.0])
@pytest.mark.parametrize("case", CASES)
def test_bit_for_bit_equal_to_python_loop(case, skin):
    _compare(case, skin, LAW, N_SUB)


@pytest.mark.parametrize("skin", [0.3, 0.1])
@pytest.mark.parametrize("case", ["random", "clump", "wall"])
def test_bit_for_bit_with_moves_beyond_the_verlet_skin(case, skin):
    """Fast birds and long sub-steps (0.5 m a sub-step): the projection's candidate list is often stale,
    so resolve_overlaps falls back to a fresh search before its first sweep."""
    _compare(case, skin, dict(LAW, max_speed=2.0), 2)


def _compare(case, skin, law, n_sub):
    rng = np.random.default_rng(7)
    x0, drive = start(case, rng)
    v0 = rng.uniform(-0.3, 0.3, x0.shape)
    ref = ReferenceLoop(skin, law=law)
    fast = BodyIntegrator(**law, bounds=BOUNDS, skin=skin)
    xr, vr = x0.copy(), v0.copy()
    xf, vf = x0.copy(), v0.copy()
    walked_r = np.zeros(len(x0))
    walked_f = np.zeros(len(x0))
    close_pairs = 0
    projected = 0.0
    for step in range(100):
        a = drive(xr)
        xr, vr, wr = ref.advance(xr, vr, a, DT, n_sub)
        xf, vf, wf = fast.advance(xf, vf, a, DT, n_sub)
        assert np.array_equal(xf, xr), f"positions differ at step {step}: {np.max(np.abs(xf - xr))} m"
        assert np.array_equal(vf, vr), f"velocities differ at step {step}"
        assert np.array_equal(wf, wr), f"walked differs at step {step}"
        assert fast.neighbour_builds == ref.neighbour_builds
        walked_r += wr
        walked_f += wf
        close_pairs = max(close_pairs, len(sph.neighbour_pairs(xf, B.contact_distance)[0]))
        # the projection/walls acted if the walked distance exceeds what the (capped) velocity allows
        projected = max(projected, float(np.max(wf, initial=0.0)) - DT * law["max_speed"])
    assert np.array_equal(walked_f, walked_r)
    if skin > 0:
        assert fast.neighbour_builds > 0
        assert fast.neighbour_list is not None
        i, j, origin, radius = fast.neighbour_list
        assert radius == B.contact_distance + skin
        assert np.array_equal(i, ref._nl[0]) and np.array_equal(j, ref._nl[1]) and np.array_equal(origin, ref._nl[2])
    else:
        assert fast.neighbour_builds == 0 and fast.neighbour_list is None
    if case in ("random", "clump", "wall", "coincident"):
        assert close_pairs > 10  # the soft contacts acted
    if case in ("clump", "wall", "coincident", "n2_same"):
        assert projected > 1e-6  # the hard core moved birds beyond max_speed · dt


def test_inputs_not_modified_and_outputs_fresh():
    x = hex_lattice(0.4, (20.0, 20.0), n=50)
    v = np.zeros_like(x)
    a = toward_centre(x)
    xc, vc, ac = x.copy(), v.copy(), a.copy()
    fast = BodyIntegrator(**LAW, bounds=BOUNDS, skin=0.3)
    x1, v1, w1 = fast.advance(x, v, a, DT, N_SUB)
    assert np.array_equal(x, xc) and np.array_equal(v, vc) and np.array_equal(a, ac)
    for out in (x1, v1, w1):
        assert not np.shares_memory(out, x) and not np.shares_memory(out, v) and not np.shares_memory(out, a)
    origin = fast.neighbour_list[2]
    assert not np.shares_memory(origin, x1)


def test_pickled_integrator_continues_identically():
    rng = np.random.default_rng(3)
    x, _ = start("clump", rng)
    v = np.zeros_like(x)
    fast = BodyIntegrator(**LAW, bounds=BOUNDS, skin=0.3)
    for _ in range(3):
        x, v, _ = fast.advance(x, v, toward_centre(x), DT, N_SUB)
    copy = pickle.loads(pickle.dumps(fast))
    assert copy.neighbour_builds == fast.neighbour_builds
    xa, va, wa = fast.advance(x, v, toward_centre(x), DT, N_SUB)
    xb, vb, wb = copy.advance(x, v, toward_centre(x), DT, N_SUB)
    assert np.array_equal(xa, xb) and np.array_equal(va, vb) and np.array_equal(wa, wb)
    assert copy.neighbour_builds == fast.neighbour_builds


def test_no_birds():
    fast = BodyIntegrator(**LAW, bounds=BOUNDS, skin=0.3)
    x, v, w = fast.advance(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), DT, N_SUB)
    assert x.shape == (0, 2) and v.shape == (0, 2) and w.shape == (0,)


# --------------------------------------------------------------------------- neighbour search
def _same_pairs(x, radius):
    a = neighbour_pairs(x, radius)
    b = sph.neighbour_pairs(x, radius)
    assert a[0].dtype == np.int64 and a[1].dtype == np.int64
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    return len(a[0])


@pytest.mark.parametrize("n", [0, 1, 2, 3, 50, 400])
@pytest.mark.parametrize("radius", [1e-6, 0.55, 0.825, 0.95, 4.0, 1e3])
def test_neighbour_search_equals_sph(n, radius):
    rng = np.random.default_rng(n)
    x = rng.uniform(0.0, 30.0, (n, 2))
    if n >= 50:
        x[10:15] = x[3]  # duplicates (distance 0)
        x[20] = x[3] + [radius, 0.0]  # exactly at the radius: not a pair
        x[21] = x[3] + [0.0, -radius]
        x[22] = x[3] + [0.6 * radius, 0.8 * radius]  # at the radius up to round-off
        x[23] = x[3] + [radius * (1 - 1e-16), 0.0]
    _same_pairs(x, radius)


def test_neighbour_search_on_lattices_and_far_flung_points():
    # a lattice with spacing = radius: rounding decides dx² + dy² < radius² for the diagonal pairs
    g = np.arange(30) * 0.1
    x = np.column_stack([np.repeat(g, 30), np.tile(g, 30)])
    for radius in (0.1, 0.1 * math.sqrt(2), 0.2, 0.3):
        assert _same_pairs(x, radius) > 0
    assert _same_pairs(x + 1e6, 0.1 * math.sqrt(2)) > 0  # large offsets
    # a few clusters far apart (the cell count is capped): still exact
    rng = np.random.default_rng(5)
    clusters = np.concatenate([rng.normal(c, 0.3, (40, 2)) for c in ((0.0, 0.0), (1e7, -1e7), (-3e9, 5.0))])
    assert _same_pairs(clusters, 0.5) > 0
    # all points identical: every pair
    same = np.full((30, 2), 4.2)
    assert _same_pairs(same, 0.1) == 30 * 29 // 2


# --------------------------------------------------------------------------- physics
def test_free_crowd_keeps_its_centre_of_mass_and_projects_overlaps():
    """No walls, no drive, no cap active: contact forces and projection are symmetric, so the centre stays."""
    x0 = hex_lattice(0.4, (10.0, 10.0), n=200)
    inf = math.inf
    # projection only (no soft force): one sub-step from rest moves the birds by the projection alone
    proj = BodyIntegrator(**dict(LAW, stiffness=0.0), bounds=(-inf, inf, -inf, inf), skin=0.3)
    x1, _, _ = proj.advance(x0, np.zeros_like(x0), np.zeros_like(x0), BODY_DT, 1)
    assert np.allclose(x1.mean(axis=0), x0.mean(axis=0), rtol=0, atol=1e-12)
    assert np.max(np.abs(x1 - x0)) > 0.1  # the projection had work to do
    # soft contact and projection over many steps, with a cap that never binds
    free = BodyIntegrator(**dict(LAW, max_speed=1e3), bounds=(-inf, inf, -inf, inf), skin=0.3)
    x, v = x0, np.zeros_like(x0)
    for _ in range(20):
        x, v, _ = free.advance(x, v, np.zeros_like(x), DT, N_SUB)
        assert np.allclose(x.mean(axis=0), x0.mean(axis=0), rtol=0, atol=1e-10)
        assert np.max(np.abs(v.sum(axis=0))) < 1e-9


@pytest.mark.parametrize("case", ["random", "clump", "wall"])
def test_no_overlap_and_speed_cap_after_each_step(case):
    rng = np.random.default_rng(11)
    x, drive = start(case, rng)
    v = np.zeros_like(x)
    fast = BodyIntegrator(**LAW, bounds=BOUNDS, skin=0.3)
    for _ in range(20):
        x, v, w = fast.advance(x, v, drive(x), DT, N_SUB)
        assert sph.max_overlap(x, B.hard_core_distance) <= sph.OVERLAP_TOLERANCE
        assert sph.max_overlap(x, 2 * R_BODY) == 0.0  # bodies (discs touching at 0.5 m) never overlap
        assert np.all(np.hypot(v[:, 0], v[:, 1]) <= B.max_speed * (1 + 1e-12))
        assert np.all(x[:, 0] >= BOUNDS[0]) and np.all(x[:, 0] <= BOUNDS[1])
        assert np.all(x[:, 1] >= BOUNDS[2]) and np.all(x[:, 1] <= BOUNDS[3])
        assert np.all(w >= 0.0)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("name, value", [
    ("hard_core_distance", 0.0), ("hard_core_distance", math.nan), ("contact_distance", 0.5),
    ("stiffness", -1.0), ("max_speed", 0.0), ("damping_time", 0.0), ("damping_time", -1.0),
    ("bounds", (1.0, 0.0, 0.0, 1.0)), ("bounds", (0.0, 1.0, math.nan, 1.0)), ("bounds", (0.0, 1.0)),
    ("bounds", "wall"), ("skin", -0.1), ("skin", math.inf), ("overlap_iterations", 0),
    ("overlap_iterations", 2.5), ("overlap_iterations", True), ("overlap_tolerance", -1e-4),
])
def test_bad_constructor_arguments_name_the_parameter(name, value):
    kw = dict(LAW, bounds=BOUNDS, skin=0.3)
    kw[name] = value
    with pytest.raises(ValueError, match=name):
        BodyIntegrator(**kw)


def test_bad_advance_arguments_name_the_parameter():
    fast = BodyIntegrator(**LAW, bounds=BOUNDS, skin=0.3)
    x = np.array([[1.0, 1.0], [2.0, 1.0]])
    z = np.zeros((2, 2))
    bad = [
        (dict(positions=np.zeros((2, 3))), "positions"),
        (dict(positions=np.array([[1.0, np.nan], [2.0, 1.0]])), "positions"),
        (dict(velocities=np.zeros((3, 2))), "velocities"),
        (dict(velocities=np.array([[np.inf, 0.0], [0.0, 0.0]])), "velocities"),
        (dict(acc_drive=np.zeros(2)), "acc_drive"),
        (dict(acc_drive=np.array([[np.nan, 0.0], [0.0, 0.0]])), "acc_drive"),
        (dict(dt=0.0), "dt"), (dict(dt=-0.5), "dt"), (dict(dt=math.inf), "dt"), (dict(dt="x"), "dt"),
        (dict(n_sub=0), "n_sub"), (dict(n_sub=2.0), "n_sub"), (dict(n_sub=True), "n_sub"),
    ]
    for change, name in bad:
        kw = dict(positions=x, velocities=z, acc_drive=z, dt=DT, n_sub=N_SUB)
        kw.update(change)
        with pytest.raises(ValueError, match=name):
            fast.advance(**kw)
    with pytest.raises(ValueError, match="radius"):
        neighbour_pairs(x, 0.0)
    assert fast.neighbour_builds == 0  # nothing ran
