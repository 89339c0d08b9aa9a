"""The coupled Simulation: budgets, bodies, behaviour, determinism, checkpoints, errors."""

from __future__ import annotations

import numpy as np
import pytest

from huddle_env import REFERENCE_NUMERICS, Scene, Simulation
from huddle_env.colony.sph import max_overlap
from huddle_env.errors import CheckpointError

SMALL = dict(n_penguins=12, length_x=16.0, length_y=10.0, placement_region=(3.0, 12.0, 2.0, 8.0),
             wind_spinup_time=4.0, drive_slope=0.02)  # a strong drive (50x the calibrated slope): motion within seconds


def small(**kw) -> Scene:
    return Scene.training(**{**SMALL, **kw})


def test_heat_budget_closes_in_a_coupled_run_with_moving_penguins():
    sim = Simulation(small(), seed=1)
    start = sim.positions.copy()
    sim.run(until=60.0)
    assert np.max(np.hypot(*(sim.positions - start).T)) > 1.0  # they moved
    b = sim.heat.budget
    assert b["released"] > 0
    # released = stored change + boundary outflow + vertical loss, to round-off
    assert abs(b["released"] - b["stored_change"] - b["boundary_outflow"] - b["vertical_loss"]) < 1e-9 * b["released"]
    # and the heat released into the air is the heat the penguins lost (none pending after 120 steps)
    assert sim.n_steps % sim.scene.numerics.heat_every == 0 and sim.heat_pending == 0.0
    assert b["released"] == pytest.approx(sim.energy_lost.sum(), rel=1e-9)


@pytest.mark.parametrize("every", [1, 3, 4])
def test_multirate_heat_is_energy_exact_between_temperature_steps(every):
    """heat_every = k: the air is advanced every k-th coupling step over k·dt; in between the lost
    heat is pending, and released + pending = lost at every step."""
    sim = Simulation(small(heat_every=every), seed=1)
    dt = sim.scene.numerics.coupling_dt
    for n in range(1, 12):
        sim.step()
        b = sim.heat.budget
        assert b["released"] + sim.heat_pending == pytest.approx(sim.energy_lost.sum(), rel=1e-12)
        assert sim.heat.time == pytest.approx(dt * every * (n // every), abs=1e-9)
        assert (sim.heat_pending == 0.0) == (n % every == 0)
        assert abs(b["released"] - b["stored_change"] - b["boundary_outflow"] - b["vertical_loss"]) <= 1e-9 * b["released"] + 1e-300


def test_multirate_heat_matches_every_step_heat_closely():
    """The heat step's length barely matters for the air the birds feel: the field is quasi-steady
    on the scale of a few coupling steps (implicit step: same steady state). Same bodies forced."""
    a = Simulation(small(heat_every=1, heat_tolerance=1e-10), seed=3)
    b = Simulation(small(heat_every=4, heat_tolerance=1e-10), seed=3)
    drive = np.zeros((a.n_penguins, 2))
    for _ in range(120):  # 60 s, bodies still: only the heat differs
        a.step(drive)
        b.step(drive)
    rise = a.t_exp - a.scene.air.air_temperature
    assert rise.max() > 0.2  # the birds have warmed their air (K)
    assert np.max(np.abs(a.t_exp - b.t_exp)) < 0.05 * rise.max()


def test_heat_budget_with_vertical_exchange():
    sim = Simulation(small(vertical_exchange_time=300.0), seed=2)
    sim.run(until=30.0)
    b = sim.heat.budget
    assert b["vertical_loss"] > 0
    assert abs(b["released"] - b["stored_change"] - b["boundary_outflow"] - b["vertical_loss"]) < 1e-9 * b["released"]


def test_bodies_never_overlap_and_speed_is_capped_in_a_dense_run():
    scene = small(n_penguins=60, placement="clump", air_temperature=-45.0, max_drive=2.0, drive_slope=0.2)
    sim = Simulation(scene, seed=0)
    hc = scene.behaviour.hard_core_distance
    worst, vmax = 0.0, 0.0
    for _ in range(80):
        sim.step()
        worst = max(worst, max_overlap(sim.positions, hc))
        vmax = max(vmax, float(np.max(np.hypot(*sim.velocities.T))))
    assert worst <= 1e-3 * hc  # stated tolerance: 0.1 % of the hard-core distance
    assert vmax <= scene.behaviour.max_speed * (1 + 1e-12)


def test_calm_warm_scene_nobody_moves():
    # the article's rule alone (relocation's cohesion closes ranks even in the TNZ)
    sim = Simulation(small(wind_speed=0.0, air_temperature=5.0, relocation_drive=0.0), seed=3)
    assert sim.wind is None  # a calm scene builds no wind solver
    start = sim.positions.copy()
    sim.run(until=30.0)
    assert np.all(sim.t_wc >= -10.0) and np.all(sim.t_wc <= 20.0)
    np.testing.assert_allclose(sim.positions, start, atol=1e-12)


def _spread(x):
    return float(np.sqrt(np.mean(np.sum((x - x.mean(axis=0)) ** 2, axis=1))))


def test_cold_scene_converges():
    sim = Simulation(small(air_temperature=-30.0), seed=4)
    s0 = _spread(sim.positions)
    sim.run(until=40.0)
    assert _spread(sim.positions) < 0.6 * s0


def test_hot_scene_disperses():
    sim = Simulation(small(wind_speed=0.0, air_temperature=30.0, placement="clump"), seed=5)
    s0 = _spread(sim.positions)
    sim.run(until=20.0)
    assert _spread(sim.positions) > 1.5 * s0


def test_same_seed_same_trajectory_different_seed_differs():
    a = Simulation(small(), seed=7).run(until=10.0)
    b = Simulation(small(), seed=7).run(until=10.0)
    c = Simulation(small(), seed=8).run(until=10.0)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.air_temperature, b.air_temperature)
    np.testing.assert_array_equal(a.wind.u, b.wind.u)
    assert not np.array_equal(a.positions, c.positions)


def test_checkpoint_resume_bit_for_bit_and_refuses_damage(tmp_path):
    sim = Simulation(small(), seed=9)
    sim.run(until=5.0)
    path = sim.save(tmp_path / "ck.bin")
    other = Simulation.load(path)
    sim.run(until=12.0)
    other.run(until=12.0)
    np.testing.assert_array_equal(sim.positions, other.positions)
    np.testing.assert_array_equal(sim.air_temperature, other.air_temperature)
    data = path.read_bytes()
    (tmp_path / "trunc.bin").write_bytes(data[:-10])
    with pytest.raises(CheckpointError, match="truncated"):
        Simulation.load(tmp_path / "trunc.bin")
    flipped = bytearray(data)
    flipped[-5] ^= 0xFF
    (tmp_path / "flip.bin").write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match="corrupted"):
        Simulation.load(tmp_path / "flip.bin")
    (tmp_path / "junk.bin").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a huddle_env checkpoint"):
        Simulation.load(tmp_path / "junk.bin")


def test_drive_override_validation():
    sim = Simulation(small(), seed=0)
    with pytest.raises(ValueError, match="shape"):
        sim.step(drive=np.zeros((3, 2)))
    bad = np.zeros((sim.n_penguins, 2))
    bad[4, 1] = np.nan
    before = sim.positions.copy()
    with pytest.raises(ValueError, match="penguin 4"):
        sim.step(drive=bad)
    np.testing.assert_array_equal(sim.positions, before)
    assert sim.time == 0.0


def test_rule_drive_is_the_articles_rule():
    sim = Simulation(small(air_temperature=-30.0), seed=0)
    d = sim.rule_drive()
    assert d.shape == (sim.n_penguins, 2)
    assert np.all(np.hypot(*d.T) <= 1 + 1e-12)
    # toward the centre of mass (direction = "global")
    toward = sim.positions.mean(axis=0) - sim.positions
    assert np.all(np.sum(d * toward, axis=1) > 0)


def test_reference_configuration_is_one_setting_away():
    ref = small().replace(**REFERENCE_NUMERICS)
    assert ref.numerics.coupling_dt == 0.02 and ref.numerics.wind_refresh_interval == 0.0
    sim = Simulation(ref, seed=0)
    sim.run(until=0.2)
    assert sim.n_steps == 10 and sim.wind_refreshes == 10


def test_bad_arguments():
    with pytest.raises(TypeError, match="scene"):
        Simulation("paper")
    with pytest.raises(ValueError, match="seed"):
        Simulation(small(), seed=-1)
    with pytest.raises(ValueError, match="body_dt"):
        Simulation(small(body_dt=0.5, contact_stiffness=400.0), seed=0)
    sim = Simulation(small(), seed=0)
    with pytest.raises(ValueError, match="until"):
        sim.run(until=float("nan"))


def test_metrics_and_recording(tmp_path):
    sim = Simulation(small(air_temperature=-30.0), seed=0)
    rec = sim.record(every=5.0)
    sim.run(until=20.0)
    m = sim.metrics()
    for key in ("tnz_fraction", "n_huddles", "largest_density_per_m2", "largest_area_m2", "mean_t_wc",
                "interior_t_exp", "time_s"):
        assert key in m
    assert len(rec.times) == 5
    path = rec.save(tmp_path / "rec.npz")
    data = np.load(path)
    assert data["positions"].shape == (5, sim.n_penguins, 2)
    assert "metric_tnz_fraction" in data


def test_birds_pressed_against_a_wall_stay_inside_and_apart():
    scene = small(n_penguins=40, placement="wall", air_temperature=-40.0)
    sim = Simulation(scene, seed=0)
    push = np.tile([0.0, -1.0], (sim.n_penguins, 1))  # everyone walks into the south wall
    r = scene.penguins.body_radius
    for _ in range(40):
        sim.step(drive=push)
        assert max_overlap(sim.positions, scene.behaviour.hard_core_distance) <= 1e-3 * scene.behaviour.hard_core_distance
        assert np.all(sim.positions[:, 1] >= r - 1e-12) and np.all(sim.positions[:, 0] >= r - 1e-12)
        assert np.all(sim.positions[:, 0] <= scene.domain.length_x - r + 1e-12)


def test_wind_is_not_re_solved_while_nothing_moves():
    # warm air (inside the TNZ): nobody walks, so every scheduled refresh is skipped
    sim = Simulation(small(air_temperature=0.0, wind_refresh_interval=5.0, relocation_drive=0.0), seed=0)
    u0 = sim.wind.u.copy()
    sim.run(until=30.0)
    assert sim.wind_refreshes == 0 and sim.wind_refreshes_skipped == 6
    np.testing.assert_array_equal(sim.wind.u, u0)
    # cold air: birds walk, the wind is refreshed on schedule
    cold = Simulation(small(air_temperature=-30.0, wind_refresh_interval=5.0), seed=0)
    cold.run(until=30.0)
    assert cold.wind_refreshes >= 5


#: m/s: the worst felt-wind miss (RMS over birds) of a skip of the χ test against a forced refresh, measured on the
#: training scene at wind_refresh_solid_tolerance 0.03 (benchmarks/results/training_numerics.md)
SKIP_FELT_WIND_RMS = 0.268


def _creeping(tolerance, **kw):
    """A run whose birds creep (0.2 mm/s): every scheduled refresh sees bodies moved (the displacement test
    off), the solid fraction changing a little at a time."""
    sim = Simulation(small(air_temperature=-30.0, wind_refresh_interval=5.0, wind_refresh_tolerance=0.0,
                           wind_refresh_solid_tolerance=tolerance, **kw), seed=2)
    return sim, np.tile([4e-4, 0.0], (sim.n_penguins, 1))  # 2e-4 m/s² along the wind: terminal speed 0.2 mm/s


def test_solid_tolerance_skips_a_refresh_only_while_the_solid_changed_less():
    """wind_refresh_solid_tolerance: a scheduled refresh is skipped exactly while Σ|Δχ|/Σχ since the last one
    is at most the tolerance; a skip reuses the field as it is; the heat budget closes as ever."""
    tol = 0.01
    sim, drive = _creeping(tol)
    skips = refreshes = 0
    for _ in range(120):
        u0, before = sim.wind.u.copy(), (sim.wind_refreshes, sim.wind_refreshes_skipped)
        sim.step(drive)
        if sim.wind_refreshes_skipped > before[1]:
            skips += 1
            assert 0.0 < sim.solid_change() <= tol
            np.testing.assert_array_equal(sim.wind.u, u0)  # the field is reused untouched
        elif sim.wind_refreshes > before[0]:
            refreshes += 1
            assert sim.solid_change() == 0.0  # the wind now sees the bodies where they are
            np.testing.assert_array_equal(sim.wind.solid, sim.solid)
    assert skips >= 5 and refreshes >= 2  # both branches ran: the criterion both skips and refreshes
    b = sim.heat.budget
    assert abs(b["released"] - b["stored_change"] - b["boundary_outflow"] - b["vertical_loss"]) < 1e-9 * b["released"]
    assert b["released"] + sim.heat_pending == pytest.approx(sim.energy_lost.sum(), rel=1e-12)


def test_solid_tolerance_zero_refreshes_on_schedule_and_the_test_changes_nothing_before_it_skips():
    """Off (0, the field default) every due refresh fires; on, the run is the same bit for bit until its first skip."""
    (a, drive), (b, _) = _creeping(0.0), _creeping(0.01)
    same_until_skip = True
    for _ in range(30):
        a.step(drive)
        b.step(drive)
        if b.wind_refreshes_skipped == 0:
            same_until_skip &= bool(np.array_equal(a.positions, b.positions)
                                    and np.array_equal(a.exposure_wind_speed, b.exposure_wind_speed))
    assert a.wind_refreshes_skipped == 0 and a.wind_refreshes == 6  # every 5 s of 30 s
    assert b.wind_refreshes_skipped > 0 and same_until_skip


def test_a_skipped_refresh_leaves_the_felt_wind_of_a_forced_one_to_the_measured_bound():
    """At a skip the felt wind differs from a refresh forced on a copy by less than the worst miss measured on
    the training scene at the preset's tolerance (benchmarks/results/training_numerics.md); a refresh's own
    change with the bodies unmoved (an unsteady wake advanced) is part of it."""
    import copy

    tol = 0.01
    sim, drive = _creeping(tol)
    worst = 0.0
    for _ in range(120):
        skipped = sim.wind_refreshes_skipped
        sim.step(drive)
        if sim.wind_refreshes_skipped > skipped:
            forced = copy.deepcopy(sim)
            forced._refresh_wind()
            forced._update_exposure()
            worst = max(worst, float(np.sqrt(np.mean((forced.exposure_wind_speed - sim.exposure_wind_speed) ** 2))))
    assert 0.0 < worst <= SKIP_FELT_WIND_RMS


def test_warm_start_from_another_runs_state_on_another_grid():
    src = Simulation(small(air_temperature=-30.0), seed=2)
    src.run(until=30.0)
    warm = Simulation(small(air_temperature=-30.0, numerics="accurate"), seed=5,
                      positions=src.positions, air_temperature=src.heat.sample)
    np.testing.assert_array_equal(warm.positions, src.positions)
    assert warm.grid.spacing == 0.25 and src.grid.spacing == 0.5
    # the regridded field keeps the warm air: heat content agrees to the interpolation error
    assert warm.heat.heat_content() == pytest.approx(src.heat.heat_content(), rel=0.05)
    assert warm.heat.budget["stored_change"] == 0.0  # the budget starts from the given field
    warm.run(until=5.0)
    b = warm.heat.budget
    assert abs(b["residual"]) <= 1e-9 * max(abs(b["released"]), abs(b["stored_change"]))


@pytest.mark.parametrize("kw, match", [
    (dict(positions=np.zeros((3, 2))), "shape"), (dict(positions=np.full((12, 2), np.nan)), "finite"),
    (dict(positions=np.full((12, 2), -1.0)), "inside the domain"),
    (dict(air_temperature=np.zeros((5, 5))), "air_temperature"),
    (dict(air_temperature=lambda pts: np.zeros(3)), "one value per point")])
def test_warm_start_refuses_bad_state(kw, match):
    with pytest.raises(ValueError, match=match):
        Simulation(small(), seed=0, **kw)


def test_neighbour_list_reuse_gives_the_same_trajectory():
    """The Verlet skin only skips searches: the run is bit for bit the one with a search every sub-step
    (the reused list holds every pair the fresh one would, in the same sorted order; farther pairs are
    skipped by the same distance tests)."""
    runs = []
    for skin in (0.0, 0.3):
        sim = Simulation(small(air_temperature=-30.0, neighbour_skin=skin, n_penguins=30), seed=4)
        sim.run(until=40.0)
        runs.append(sim)
    np.testing.assert_array_equal(runs[1].positions, runs[0].positions)
    np.testing.assert_array_equal(runs[1].t_wc, runs[0].t_wc)
    assert 0 < runs[1].neighbour_builds < 0.5 * runs[1].n_steps * 5  # most sub-steps reuse the list


def test_birds_stay_off_the_open_boundaries():
    """Driven into the inflow or the outflow, the birds stop open_boundary_margin from it (a bird on the
    inflow blocks the prescribed wind); the side walls keep only the body radius."""
    for drive, side in (((-1.0, 0.0), "west"), ((1.0, 0.0), "east"), ((0.0, 1.0), "north")):
        scene = small(n_penguins=12, side_walls="periodic")
        sim = Simulation(scene, seed=0)
        sim.steps(90, np.tile(drive, (12, 1)))
        x, y = sim.positions[:, 0], sim.positions[:, 1]
        m, r = scene.domain.open_boundary_margin, scene.penguins.body_radius
        assert x.min() >= m - 1e-12 and x.max() <= scene.domain.length_x - m + 1e-12
        if side == "west":
            assert x.min() < m + 0.5  # they did reach it
        elif side == "east":
            assert x.max() > scene.domain.length_x - m - 0.5
        else:
            assert y.max() > scene.domain.length_y - r - 0.5
    with pytest.raises(ValueError, match="open_boundary_margin"):
        small(placement_region=(1.0, 10.0, 2.0, 8.0))
    with pytest.raises(ValueError, match="open_boundary_margin"):
        small(open_boundary_margin=25.0)
