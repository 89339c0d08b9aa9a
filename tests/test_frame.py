"""The frame that follows the colony on open ice (huddle_env.sim.frame, Scene.follow_colony).

- on a fully periodic field (a fringe band that holds no grid point) a run whose frame follows its colony is
  the run whose frame does not, translated by the recorded offset, to round-off (the air to the
  Gauss–Seidel tolerance: its sweep starts at the grid's first cell, which a translation moves);
- a colony driven steadily downwind on open ice never comes within 2 m of its limit line, the offset grows by
  the distance it walked, and the heat budget still closes to round-off;
- a checkpoint with a nonzero offset continues bit for bit; the walled box refuses the frame.
"""

from __future__ import annotations

import numpy as np
import pytest

import huddle_env.sim.simulation as simulation_module
from huddle_env import Scene, Simulation
from huddle_env.flow.fringe import Fringe
from huddle_env.sim.frame import follow_cells

from .conftest import framed_checkpoint


def _scene(**kw):
    return Scene.open_ice(n_penguins=30, numerics="quick", length_y=30.0, fringe_length=20.0, length_x=60.0,
                          placement_region=(10.0, 30.0, 8.0, 22.0), **kw)


def _near_the_limit(positions: np.ndarray, bounds, within: float = 2.0) -> float:
    """Share of birds whose centre is within ``within`` m of the limit line of ``bounds``."""
    x0, x1, y0, y1 = bounds
    gap = np.minimum.reduce([positions[:, 0] - x0, x1 - positions[:, 0], positions[:, 1] - y0, y1 - positions[:, 1]])
    return float(np.mean(gap < within))


def test_on_a_periodic_field_the_followed_run_is_the_run_translated(monkeypatch):
    # a band [0.01, 0.02] m holds no face or centre of the 0.5 m grid: its rate is 0 everywhere, so the field is
    # fully periodic, with the band's far field as the initial wind
    def no_band(scene, wind_speed=None):
        speed = scene.air.wind_speed if wind_speed is None else wind_speed
        return Fringe(start=0.01, length=0.01, strength=24.0, velocity=(float(speed), 0.0))

    monkeypatch.setattr(simulation_module, "fringe_for", no_band)
    scene = _scene(heat_tolerance=1e-12)
    follow = Simulation(scene, seed=0)
    fixed = Simulation(scene.replace(follow_colony=False), seed=0)
    assert np.abs(follow.wind.u).max() > 5.0  # a wind blows
    drive = np.tile([0.3, 0.1], (30, 1))  # downwind and a little across: the frame shifts along x and y
    for _ in range(25):
        follow.steps(2, drive=drive)
        fixed.steps(2, drive=drive)
        kx, ky = (int(c) for c in np.rint(follow.frame_offset / scene.grid_spacing))
        assert np.array_equal(follow.frame_offset, [kx * scene.grid_spacing, ky * scene.grid_spacing])
        np.testing.assert_allclose(follow.positions + follow.frame_offset, fixed.positions, rtol=0, atol=1e-10)
        u, v = follow.wind.u[:-1], follow.wind.v[:, :-1]  # the faces n (periodic duplicates of 0) left out
        np.testing.assert_allclose(u, np.roll(fixed.wind.u[:-1], (-kx, -ky), axis=(0, 1)), rtol=0, atol=1e-11)
        np.testing.assert_allclose(v, np.roll(fixed.wind.v[:, :-1], (-kx, -ky), axis=(0, 1)), rtol=0, atol=1e-11)
        np.testing.assert_allclose(follow.heat.temperature, np.roll(fixed.heat.temperature, (-kx, -ky), axis=(0, 1)),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(follow.t_wc, fixed.t_wc, rtol=0, atol=1e-9)
        np.testing.assert_allclose(follow.solid, np.roll(fixed.solid, (-kx, -ky), axis=(0, 1)), rtol=0, atol=1e-10)
    assert follow.frame_shifts >= 5 and kx >= 5 and ky >= 1  # it followed, both ways
    assert fixed.frame_shifts == 0 and np.array_equal(fixed.frame_offset, [0.0, 0.0])


def test_a_colony_walking_downwind_never_meets_its_limit_line():
    scene = _scene()
    bounds = scene.domain.body_bounds(scene.body_radius)
    drive = np.tile([0.4, 0.0], (30, 1))
    sim = Simulation(scene, seed=3)
    rec = sim.record(every=10.0)
    start = sim.positions.mean(axis=0)
    walked0 = sim.distance_walked.copy()
    for _ in range(40):
        sim.steps(10, drive=drive)
        # the bounding box's centre stays within follow_distance of the field's centre (shifts of whole cells)
        centre = 0.5 * (sim.positions.min(axis=0) + sim.positions.max(axis=0))
        middle = np.array([0.5 * (bounds[0] + bounds[1]), 0.5 * (bounds[2] + bounds[3])])
        assert np.all(np.abs(centre - middle) <= scene.follow_distance + 0.5 * scene.grid_spacing + 1e-9)
    frames = np.array(rec.positions)
    assert max(_near_the_limit(p, bounds) for p in frames) == 0.0
    ground = rec.ground_positions()
    drift = ground[-1].mean(axis=0) - start
    walked = float(np.mean(sim.distance_walked - walked0))
    assert walked > 2.0 * (bounds[1] - bounds[0])  # farther than the field is long
    assert sim.frame_offset[0] > walked - 2.0 * scene.follow_distance - 1.0  # the frame came along
    assert drift[0] == pytest.approx(walked, rel=0.05)  # straight downwind: the ground drift is the walk
    b = sim.heat.budget
    assert b["fringe_sink"] > 0.0 and abs(b["residual"]) < 1e-9 * b["released"]
    # without the frame the same colony ends pressed against the limit line
    still = Simulation(scene.replace(follow_colony=False), seed=3)
    still.steps(400, drive=drive)
    assert _near_the_limit(still.positions, bounds) > 0.5 and np.array_equal(still.frame_offset, [0.0, 0.0])


def test_a_checkpoint_with_the_frame_moved_continues_bit_for_bit(tmp_path):
    sim = Simulation(_scene(), seed=1)
    drive = np.tile([0.4, 0.2], (30, 1))
    sim.steps(60, drive=drive)
    assert sim.frame_offset[0] > 0 and sim.frame_offset[1] > 0
    back = Simulation.load(sim.save(tmp_path / "moved.ck"))
    assert np.array_equal(back.frame_offset, sim.frame_offset) and back.frame_shifts == sim.frame_shifts
    shifts = sim.frame_shifts
    for s in (sim, back):
        s.steps(60, drive=drive)
    assert sim.frame_shifts > shifts  # the frame moved again after the restore
    assert np.array_equal(sim.frame_offset, back.frame_offset)
    assert np.array_equal(sim.positions, back.positions)
    assert np.array_equal(sim.heat.temperature, back.heat.temperature)
    assert np.array_equal(sim.wind.u, back.wind.u) and np.array_equal(sim.wind.v, back.wind.v)
    assert sim.heat.budget == back.heat.budget


def test_the_shift_keeps_every_bird_inside_and_the_box_refuses_the_frame():
    bounds = (2.0, 38.0, 2.0, 28.0)
    colony = np.array([[30.0, 15.0], [31.0, 15.5]])
    assert follow_cells(colony, bounds, 0.5, 1.0) == (21, 0)  # centre 30.5 -> 20: 10.5 m, 21 cells
    assert follow_cells(colony, bounds, 0.5, 11.0) == (0, 0)  # within the trigger distance
    straggler = np.array([[3.0, 15.0], [36.0, 15.0], [36.5, 15.0]])  # box centre 19.75 m: no shift; the centroid
    assert follow_cells(straggler, bounds, 0.25, 1.0) == (0, 0)  # (25.2 m) would move the bird at 3 m out
    rng = np.random.default_rng(0)
    for _ in range(300):  # any birds inside the bounds stay inside after the shift, which leaves the box centred
        lo, hi = np.sort(rng.uniform([2.0, 2.0], [38.0, 28.0], size=(2, 2)), axis=0)
        birds = rng.uniform(lo, hi, size=(int(rng.integers(1, 6)), 2))
        kx, ky = follow_cells(birds, bounds, 0.25, 0.5)
        moved = birds - 0.25 * np.array([kx, ky])
        assert moved[:, 0].min() >= 2.0 and moved[:, 0].max() <= 38.0
        assert moved[:, 1].min() >= 2.0 and moved[:, 1].max() <= 28.0
        centre = 0.5 * (moved.min(axis=0) + moved.max(axis=0))
        assert np.all(np.abs(centre - [20.0, 15.0]) <= 0.5 + 0.125 + 1e-12)
    assert Scene.open_ice().follow_colony and not Scene.paper().follow_colony
    with pytest.raises(ValueError, match="follow_colony = True has no meaning on the walled box"):
        Scene.paper(follow_colony=True)
    with pytest.raises(ValueError, match="follow_distance must be a finite number >= 0"):
        Scene.open_ice(follow_distance=-1.0)


def test_a_shift_leaves_what_the_birds_feel_and_observe_unchanged():
    from huddle_env.envs.observations import build_observations
    from huddle_env.sim.frame import shift_frame

    sim = Simulation(_scene(), seed=2)
    sim.run(until=30.0)
    before = build_observations(sim)
    exposure = {name: getattr(sim, name).copy() for name in Simulation._EXPOSURE}
    shift_frame(sim, 3, -2)
    assert np.array_equal(sim.frame_offset, [1.5, -1.0]) and sim.frame_shifts == 1
    sim._update_exposure()  # sampled again, at the moved birds in the moved fields
    for name, value in exposure.items():
        np.testing.assert_allclose(getattr(sim, name), value, rtol=0, atol=1e-9, err_msg=name)
    after = build_observations(sim)
    assert after.shape == before.shape
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-6)  # float32 observations


def test_a_checkpoint_from_before_the_frame_followed_loads_with_no_offset(tmp_path):

    from huddle_env.sim import checkpoint

    sim = Simulation(_scene(follow_colony=False), seed=0)
    sim.run(until=10.0)
    meta, arrays = checkpoint._state(sim)
    for key in ("frame_offset_x", "frame_offset_y", "frame_shifts"):
        del meta["simulation"][key]
    for key in ("follow_colony", "follow_distance"):
        del meta["scene"][key]
    (tmp_path / "old.ck").write_bytes(framed_checkpoint(meta, arrays))
    back = Simulation.load(tmp_path / "old.ck")
    assert not back.scene.follow_colony and np.array_equal(back.frame_offset, [0.0, 0.0]) and back.frame_shifts == 0
    assert np.array_equal(back.positions, sim.positions)


def test_an_episode_on_open_ice_records_the_frame_with_the_positions():
    from huddle_env import huddle_v0
    from huddle_env.envs.episode import run_episode

    env = huddle_v0.parallel_env(scene="open_ice", n_penguins=20, numerics="quick", length_x=60.0, fringe_length=20.0,
                                 length_y=30.0, placement_region=(10.0, 30.0, 8.0, 22.0), duration=120.0)
    ep = run_episode(env, lambda obs: np.tile([1.0, 0.0], (len(obs), 1)), seed=0, record_every=20.0)
    env.close()
    assert len(ep.record_frame_offsets) == len(ep.record_positions) >= 6
    ground = [p.mean(axis=0) + o for p, o in zip(ep.record_positions, ep.record_frame_offsets)]
    assert ep.record_frame_offsets[-1][0] > 10.0  # the frame came along with the walk downwind
    assert ground[-1][0] - ground[0][0] == pytest.approx(float(np.mean(ep.distance)), rel=0.05)
