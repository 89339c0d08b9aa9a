"""The ``threads`` setting (huddle_env.threads): threaded kernels give the same result on any thread count and
the serial result to within a few ulp, the setting is validated, and worker processes get their share."""

from __future__ import annotations

import numpy as np
import pytest

from huddle_env import Scene, Simulation, threads
from huddle_env.flow.pressure import PoissonSolver
from huddle_env.flow.wind import advection as A
from huddle_env.flow.wind import projection as P


@pytest.fixture
def restore_threads():
    before = threads.current()
    yield
    threads.set_threads(before)


def _fields(nx=61, ny=37, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((nx + 3, ny + 2)), rng.standard_normal((nx + 2, ny + 3)),
            rng.standard_normal((nx + 2, ny + 2)), rng.standard_normal((nx, ny)))


def _numba_threads(n):
    import numba

    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))


def test_threaded_predictor_and_divergence_same_on_any_thread_count_and_close_to_serial(restore_threads):
    up, vp, pp, _ = _fields()
    nx, ny = vp.shape[0] - 2, up.shape[1] - 2
    args = (0.013, 1.5e-5, 0.25, 0.1, -0.2, 1.3, 0, nx, 1, ny - 1)
    serial = (np.zeros_like(up), np.zeros_like(vp))
    A.predictor(up, vp, pp, *serial, *args)
    r_serial = np.empty((nx, ny))
    P.divergence(up, vp, 0.25, r_serial)
    threaded = []
    for n in (1, 2):
        _numba_threads(n)
        out = (np.zeros_like(up), np.zeros_like(vp))
        A.predictor_parallel(up, vp, pp, *out, *args)
        r = np.empty((nx, ny))
        P.divergence_parallel(up, vp, 0.25, r)
        threaded.append((*out, r))
    for x, y in zip(*threaded):  # one compiled code split over 1 or 2 threads: identical
        assert np.array_equal(x, y)
    for x, y in zip(threaded[0], (*serial, r_serial)):  # compiled apart from the serial kernel: last bits only
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("codes", [(1, 3, 1, 1), (0, 0, 0, 0)])  # box (wall/inflow/outflow) and periodic
def test_threaded_correction_same_on_any_thread_count_and_close_to_serial(codes, restore_threads):
    up, vp, pp, phi = _fields(seed=1)
    nx, ny = phi.shape
    code_arr = np.array(codes, dtype=np.int64)
    runs = []
    for kernel, n in ((P.finish_pass, 1), (P.finish_pass_parallel, 1), (P.finish_pass_parallel, 2)):
        _numba_threads(n)
        a = (up.copy(), vp.copy(), pp.copy())
        r = kernel(a[0], a[1], phi, 0.25, 0, nx, 1, ny - 1, *codes, codes[0] == 0, codes[2] == 0, a[2], 7.0,
                   code_arr)
        runs.append((a, r))
    (s_arr, s_r), (one, r1), (two, r2) = runs
    for x, y in zip(one, two):
        assert np.array_equal(x, y)
    assert r1[:2] == r2[:2]  # the extremes that set the next step: exact
    for x, y in zip(one, s_arr):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-13)
    assert r1[:2] == pytest.approx(s_r[:2], rel=1e-13)


@pytest.mark.parametrize("kinds", [("NN", "NN"), ("ND", "NN"), ("P", "P")])
def test_poisson_solve_is_the_same_on_any_number_of_fft_workers(kinds):
    rhs = np.random.default_rng(2).standard_normal((48, 40))
    rhs -= rhs.mean()
    one = PoissonSolver((48, 40), 0.25, kinds, workers=1).solve(rhs.copy())
    two = PoissonSolver((48, 40), 0.25, kinds, workers=2).solve(rhs.copy())
    assert np.array_equal(one, two)


@pytest.mark.parametrize("scene", ["paper", "open_ice"])
def test_a_threaded_trajectory_is_reproducible_and_starts_as_the_serial_one(scene, restore_threads, monkeypatch):
    # the threaded kernels on a small grid (the threshold lowered); open ice: the fringe's step too
    monkeypatch.setattr(threads, "PARALLEL_MIN_CELLS", 1)
    maker = Scene.paper if scene == "paper" else Scene.open_ice
    sc = maker(n_penguins=60, grid_spacing=0.5, wind_spinup_time=5.0)
    states = []
    for n in (2, 2, 1):
        threads.set_threads(min(n, threads.available()))
        sim = Simulation(sc, seed=3)
        sim.wind.advance(0.2)  # a few steps past the spin-up: still within round-off of the serial field
        first = (sim.wind.u.copy(), sim.wind.v.copy())
        sim.run(until=40.0)
        states.append((first, (sim.positions.copy(), sim.air_temperature.copy(), sim.wind.u.copy(),
                               sim.wind.v.copy(), sim.wind.pressure.copy(), sim.wind_refreshes)))
    for x, y in zip(states[0][1], states[1][1]):  # the same thread count twice: the same run, bit for bit
        assert np.array_equal(x, y)
    for x, y in zip(states[0][0], states[2][0]):  # threaded against serial, early on: the last bits only
        np.testing.assert_allclose(x, y, rtol=1e-11, atol=1e-11)


def test_threads_setting_is_validated_with_one_line(restore_threads, monkeypatch):
    limit = threads.available()
    for bad in (0, -1, limit + 1, 1.5, "two", True, None):
        with pytest.raises(ValueError) as err:
            threads.set_threads(bad)
        assert str(err.value).startswith("threads must be an integer in [1, ") and "\n" not in str(err.value)
    monkeypatch.setattr(threads, "_threads", None)
    monkeypatch.setenv(threads.ENV, "0")
    with pytest.raises(ValueError, match=f"^{threads.ENV} must be an integer"):
        threads.current()
    monkeypatch.setenv(threads.ENV, "1")
    assert threads.current() == 1
    assert threads.set_threads(limit) == 1 and threads.current() == limit
    monkeypatch.setattr(threads, "_threads", None)
    monkeypatch.delenv(threads.ENV)
    assert threads.current() == 1  # the default


def test_workers_get_their_share_and_small_grids_stay_serial(restore_threads):
    limit = threads.available()
    threads.set_threads(1)
    assert threads.share(1) == 1  # the default: one thread everywhere
    threads.set_threads(limit)
    assert threads.share(1) == limit
    assert threads.share(limit) == 1 and threads.share(10 * limit) == 1
    assert threads.parallel(threads.PARALLEL_MIN_CELLS - 1) == 1
    threads.set_threads(1)
    assert threads.parallel(10 ** 9) == 1


def test_rollout_cli_refuses_a_bad_thread_count_with_one_line(capsys):
    from baselines import rollout

    with pytest.raises(SystemExit) as exit_:
        rollout.main(["--threads", "0", "--minutes", "1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--threads must be an integer in [1, " in err and "got 0" in err


@pytest.mark.parametrize("module", ["agents.train", "agents.evaluate"])
def test_clis_refuse_a_bad_thread_variable_with_one_line(module, monkeypatch, capsys, restore_threads):
    import importlib

    monkeypatch.setattr(threads, "_threads", None)
    monkeypatch.setenv(threads.ENV, "many")
    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as exit_:
        main(["--policies", "rule"] if module == "agents.evaluate" else ["--timesteps", "10"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{threads.ENV} must be an integer in [1, " in err
    monkeypatch.delenv(threads.ENV)
