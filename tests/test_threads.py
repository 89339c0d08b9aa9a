"""The ``threads`` setting (huddle_env.threads): threaded kernels give the serial result bit for bit, the
setting is validated, and worker processes get their share of the cores."""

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


@pytest.mark.parametrize("n", [1, 2])
def test_threaded_predictor_and_divergence_equal_the_serial_kernels(n, restore_threads):
    up, vp, pp, _ = _fields()
    nx, ny = vp.shape[0] - 2, up.shape[1] - 2
    threads.set_threads(min(n, threads.available()))
    threads.parallel(10 ** 9)  # numba's pool sized to it
    args = (0.013, 1.5e-5, 0.25, 0.1, -0.2, 1.3, 0, nx, 1, ny - 1)
    out = [(np.zeros_like(up), np.zeros_like(vp)) for _ in range(2)]
    A.predictor(up, vp, pp, *out[0], *args)
    A.predictor_parallel(up, vp, pp, *out[1], *args)
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    r0, r1 = np.empty((nx, ny)), np.empty((nx, ny))
    P.divergence(up, vp, 0.25, r0)
    P.divergence_parallel(up, vp, 0.25, r1)
    assert np.array_equal(r0, r1)


@pytest.mark.parametrize("codes", [(1, 3, 1, 1), (0, 0, 0, 0)])  # box (wall/inflow/outflow) and periodic
def test_threaded_correction_equals_the_serial_one(codes):
    up, vp, pp, phi = _fields(seed=1)
    nx, ny = phi.shape
    a = (up.copy(), vp.copy(), pp.copy())
    b = (up.copy(), vp.copy(), pp.copy())
    code_arr = np.array(codes, dtype=np.int64)
    ra = P.finish_pass(a[0], a[1], phi, 0.25, 0, nx, 1, ny - 1, *codes, codes[0] == 0, codes[2] == 0, a[2], 7.0,
                       code_arr)
    rb = P.finish_pass_parallel(b[0], b[1], phi, 0.25, 0, nx, 1, ny - 1, *codes, codes[0] == 0, codes[2] == 0,
                                b[2], 7.0, code_arr)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
    assert ra[:2] == rb[:2]  # the extremes that set the next step: exact
    assert ra[2] == pytest.approx(rb[2], rel=1e-12, abs=1e-9)  # the probe: a sum in another order


@pytest.mark.parametrize("kinds", [("NN", "NN"), ("ND", "NN"), ("P", "P")])
def test_poisson_solve_is_the_same_on_any_number_of_fft_workers(kinds):
    rhs = np.random.default_rng(2).standard_normal((48, 40))
    rhs -= rhs.mean()
    one = PoissonSolver((48, 40), 0.25, kinds, workers=1).solve(rhs.copy())
    two = PoissonSolver((48, 40), 0.25, kinds, workers=2).solve(rhs.copy())
    assert np.array_equal(one, two)


@pytest.mark.parametrize("scene", ["paper", "open_ice"])
def test_a_trajectory_is_the_same_bit_for_bit_on_one_and_two_threads(scene, restore_threads, monkeypatch):
    # a grid at the threshold (paper: 200 x 100 = PARALLEL_MIN_CELLS cells) so that two threads run the
    # threaded kernels; open ice: the fringe's step too
    monkeypatch.setattr(threads, "PARALLEL_MIN_CELLS", 1)
    if scene == "paper":
        sc = Scene.paper(n_penguins=60, grid_spacing=0.5, wind_spinup_time=5.0)
    else:
        sc = Scene.open_ice(n_penguins=60, grid_spacing=0.5, wind_spinup_time=5.0)
    states = []
    for n in (1, 2):
        threads.set_threads(n)
        sim = Simulation(sc, seed=3)
        sim.run(until=40.0)
        states.append((sim.positions.copy(), sim.air_temperature.copy(), sim.wind.u.copy(), sim.wind.v.copy(),
                       sim.wind.pressure.copy(), sim.wind_refreshes))
    for x, y in zip(*states):
        assert np.array_equal(x, y)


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


def test_workers_get_their_share_and_small_grids_stay_serial(restore_threads):
    limit = threads.available()
    assert threads.share(1) == limit
    assert threads.share(limit) == 1 and threads.share(10 * limit) == 1
    threads.set_threads(limit)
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
