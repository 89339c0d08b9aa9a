"""Every run's cost is known before it starts: limits, physical ranges, loaded state, interrupts, sweep resume.

One test per way a careless or hostile input used to hang, allocate without bound, run impossible physics or
corrupt a resumable output; each now ends in a one-line error (or a correct run) within seconds.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from huddle_env import Scene, Simulation, huddle_v0, limits
from huddle_env.errors import CheckpointError, NumericalInstabilityError
from huddle_env.sim.checkpoint import CHECKPOINT_MAGIC, CHECKPOINT_VERSION

from .conftest import TINY_ENV, TINY_SCENE

FIELDS = {k: v for k, v in TINY_SCENE.items() if k != "scene"}
HEAD = len(CHECKPOINT_MAGIC) + 1 + 8 + 32


def tiny(**kw) -> Scene:
    return Scene.training(**{**FIELDS, **kw})


def one_line_value_error(call, *names: str) -> str:
    with pytest.raises(ValueError) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg, msg
    for name in names:
        assert name in msg, (name, msg)
    return msg


# ------------------------------------------------------------------ 1. the cost before any work
@pytest.mark.timeout(300)
@pytest.mark.parametrize("overrides, field", [
    (dict(body_dt=1e-9), "body_dt"),
    (dict(body_dt=1e-300), "body_dt"),
    (dict(coupling_dt=1e-9, body_dt=1e-9), "coupling_dt"),
    (dict(wind_speed=1e6), "wind_speed"),
    (dict(projection_iterations=10**9), "projection_iterations"),
    (dict(wind_settle_passes=10**9), "wind_settle_passes"),
    (dict(wind_spinup_time=1e9), "wind_spinup_time"),
    (dict(wind_cfl=1e-300), "wind_cfl"),
    (dict(duration=1e300), "duration"),
    (dict(wind_refresh_interval=1e-300), "wind_refresh_interval"),
    (dict(n_penguins=10**7), "n_penguins"),
    (dict(n_penguins=10**7, placement="clump"), "n_penguins"),
])
def test_a_run_past_a_limit_is_refused_in_one_line_naming_the_field(overrides, field):
    one_line_value_error(lambda: Simulation(Scene.training(**overrides)).step(), field)


def test_the_body_step_message_names_the_value_and_the_estimate():
    msg = one_line_value_error(lambda: Scene.training(body_dt=1e-9), "body_dt")
    assert "1e-09 s gives 5e+09 body sub-steps per 5-s decision" in msg and "at most 1e+03" in msg
    assert "raise_limits(body_steps_per_second" in msg and limits.ENV_VAR in msg


def test_a_limit_can_be_raised_explicitly_and_is_restored():
    with pytest.raises(ValueError):
        Scene.training(body_dt=1e-4)  # 1e4 sub-steps per simulated s
    with limits.raised(body_steps_per_second=1e4):
        assert Scene.training(body_dt=1e-4).body_dt == 1e-4
    with pytest.raises(ValueError):
        Scene.training(body_dt=1e-4)
    with pytest.raises(ValueError, match="unknown limit"):
        limits.raise_limits(nonsense=1)


def test_the_limits_can_be_raised_from_the_environment_of_a_process():
    code = "from huddle_env import limits; print(limits.LIMITS['penguins'])"
    env = {**os.environ, limits.ENV_VAR: "penguins=50000"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "50000.0", out.stderr


def test_the_presets_and_the_largest_benchmark_colony_are_within_the_limits():
    for scene in (Scene.paper(200), Scene.paper(800), Scene.training(), Scene.paper(numerics="reference"),
                  Scene.paper(800, numerics="article"), Scene.training(numerics="accurate")):
        limits.check(scene, 5.0, placement=True)
    from benchmarks.scaling import RULE_ALONE_FAST, colony_overrides  # the 10 000-bird colony

    limits.check(Scene.paper(n_penguins=10_000, **{**RULE_ALONE_FAST, **colony_overrides(10_000)}),
                 5.0, placement=True)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("kw, field", [(dict(decision_interval=1e6), "decision_interval"),
                                       (dict(decision_interval=1e300), "decision_interval"),
                                       (dict(n_penguins=10**7), "n_penguins"),
                                       (dict(max_cycles=10**12), "max_cycles")])
def test_an_environment_past_a_limit_is_refused_before_any_agent_exists(kw, field):
    one_line_value_error(lambda: huddle_v0.parallel_env(**kw), field)


def test_birds_beyond_the_placement_capacity_are_refused_before_placement():
    msg = one_line_value_error(lambda: huddle_v0.parallel_env(**{**TINY_ENV, "n_penguins": 500}), "n_penguins")
    assert "holds at most" in msg


def test_the_rollout_refuses_an_oversized_colony_in_one_line(capsys):
    from baselines import rollout

    for argv in (["--penguins", "10000000"], ["--set", "n_penguins=10000000", "placement=clump"]):
        with pytest.raises(SystemExit) as info:
            rollout.main(["--scene", "training", "--minutes", "1", *argv])
        assert info.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "n_penguins" in err, err


# ------------------------------------------------------------------ 2. physical ranges
@pytest.mark.parametrize("field, value", [("air_temperature", -1e6), ("air_temperature", -300.0),
                                          ("body_temperature", 1e6), ("wind_speed", 61.0),
                                          ("conductance", 1e300), ("lower_critical_temperature", -1e9),
                                          ("max_speed", 1e3), ("heat_deposition_radius", 1e6)])
def test_physically_impossible_scene_values_are_refused(field, value):
    msg = one_line_value_error(lambda: Scene.training(**{field: value}), field)
    assert "outside" in msg


def test_ranges_hold_absolute_zero_and_the_wind_chill_models_validity():
    from huddle_env.scene import ABSOLUTE_ZERO, AIR_TEMPERATURE_RANGE

    assert ABSOLUTE_ZERO < AIR_TEMPERATURE_RANGE[0] and AIR_TEMPERATURE_RANGE[1] < Scene().body_temperature + 5
    Scene.training(air_temperature=AIR_TEMPERATURE_RANGE[0])
    Scene.training(air_temperature=30.0)  # warm air: the index applies no chill, T_wc = T


def test_walking_cost_is_bounded():
    one_line_value_error(lambda: huddle_v0.parallel_env(**TINY_ENV, walking_cost=1e308), "walking_cost")


# ------------------------------------------------------------------ 3. loaded state is validated like a scene
def _frame(payload: bytes) -> bytes:
    return (CHECKPOINT_MAGIC + bytes([CHECKPOINT_VERSION]) + len(payload).to_bytes(8, "little")
            + hashlib.sha256(payload).digest() + payload)


def _forge(data: bytes, meta_edit=None, arrays: dict | None = None) -> bytes:
    """A checkpoint with its state.json edited and arrays replaced, and a valid digest (a forgery)."""
    with zipfile.ZipFile(io.BytesIO(data[HEAD:])) as zf:
        members = {i.filename: zf.read(i) for i in zf.infolist()}
    meta = json.loads(members["state.json"])
    if meta_edit is not None:
        meta_edit(meta)
    members["state.json"] = json.dumps(meta).encode()
    for name, arr in (arrays or {}).items():
        buf = io.BytesIO()
        np.lib.format.write_array(buf, np.ascontiguousarray(arr, dtype=np.float64), allow_pickle=False)
        members[name + ".npy"] = buf.getvalue()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, raw in members.items():
            zf.writestr(name, raw)
    return _frame(buf.getvalue())


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    sim = Simulation(tiny(n_penguins=6, wind_refresh_interval=2.0), seed=8)
    sim.run(until=3.0)
    path = sim.save(tmp_path_factory.mktemp("ck") / "good.ck")
    return sim, path.read_bytes()


def _load(tmp_path, data: bytes):
    p = tmp_path / "forged.ck"
    p.write_bytes(data)
    return Simulation.load(p)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("what", ["time", "inflow_speed", "next_refresh", "heat_loss", "velocities",
                                  "temperature"])
def test_a_forged_checkpoint_with_a_valid_digest_is_refused_in_one_line(tmp_path, saved, what):
    sim, data = saved
    edits = {"time": lambda m: m["simulation"].update(time=1e15),
             "inflow_speed": lambda m: m["simulation"].update(inflow_speed=1e6),
             "next_refresh": lambda m: m["simulation"].update(next_refresh=1e300)}
    arrays = {"heat_loss": {"heat_loss": np.full(sim.n_penguins, 1e300)},
              "velocities": {"velocities": np.full((sim.n_penguins, 2), 1e3)},
              "temperature": {"heat_temperature": np.full(sim.grid.shape, -1e6)}}
    forged = _forge(data, edits.get(what), arrays.get(what))
    with pytest.raises(CheckpointError) as info:
        _load(tmp_path, forged)
    assert "\n" not in str(info.value)


def test_the_genuine_checkpoint_still_loads_and_continues_bit_for_bit(tmp_path, saved):
    sim, data = saved
    back = _load(tmp_path, data)
    a, b = Simulation.load(tmp_path / "forged.ck"), back
    a.step()
    b.step()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.t_wc, b.t_wc)


@pytest.mark.timeout(300)
def test_a_checkpoint_that_is_not_a_regular_file_or_too_large_is_refused_unread(tmp_path):
    big = tmp_path / "big.ck"
    with open(big, "wb") as fh:  # sparse: nothing is written to the disk
        fh.truncate(3 * 2 ** 30)
    fifo = tmp_path / "fifo.ck"
    os.mkfifo(fifo)
    for path in (big, "/dev/zero", fifo, tmp_path):
        with pytest.raises(CheckpointError) as info:
            Simulation.load(path)
        assert "\n" not in str(info.value)


@pytest.mark.timeout(300)
def test_duplicate_checks_are_linear(tmp_path, saved):
    _, data = saved
    # 40 000 keys with one repeated at the end, and 40 000 members
    keys = ",".join(f'"k{i}": 0' for i in range(40_000)) + ', "k0": 1'
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("state.json", "{" + keys + "}")
    t0 = time.perf_counter()
    with pytest.raises(CheckpointError, match="repeats the key 'k0'"):
        _load(tmp_path, _frame(buf.getvalue()))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for i in range(40_000):
            zf.writestr(f"m{i}.npy", b"")
    with pytest.raises(CheckpointError, match="members"):
        _load(tmp_path, _frame(buf.getvalue()))
    assert time.perf_counter() - t0 < 20  # a generous guard: the quadratic checks took tens of seconds


def test_normaliser_statistics_behind_a_symlink_to_a_device_or_with_a_repeated_key_are_refused(tmp_path):
    from agents.normaliser import NormaliserError, NormaliserStats

    stats = NormaliserStats(obs_mean=np.zeros(3), obs_var=np.ones(3), obs_count=1.0, ret_mean=0.0, ret_var=1.0,
                            ret_count=1.0, clip_obs=10.0, clip_reward=10.0, epsilon=1e-8, gamma=0.99,
                            norm_obs=True, norm_reward=False)
    stem = tmp_path / "vecnormalize"
    stats.save(stem)
    js = tmp_path / "vecnormalize.json"
    text = js.read_text()
    js.write_text(text.replace('"gamma"', '"gamma": 0.5, "gamma"', 1))
    with pytest.raises(NormaliserError, match="twice"):
        NormaliserStats.load(stem)
    js.unlink()
    js.symlink_to("/dev/zero")
    with pytest.raises(NormaliserError, match="regular file"):
        NormaliserStats.load(stem)


# ------------------------------------------------------------------ 4. interruptible
def test_chunked_body_sub_steps_are_the_same_sub_steps(monkeypatch):
    from huddle_env.colony.bodies import BodyIntegrator

    runs = []
    for chunk in (BodyIntegrator.CHUNK_BIRD_STEPS, 7):
        monkeypatch.setattr(BodyIntegrator, "CHUNK_BIRD_STEPS", chunk)
        sim = Simulation(tiny(n_penguins=6, body_dt=0.05), seed=2)
        for _ in range(5):
            sim.step()
        runs.append((sim.positions.copy(), sim.velocities.copy(), sim.distance_walked.copy(), sim.neighbour_builds))
    (x0, v0, d0, b0), (x1, v1, d1, b1) = runs
    assert np.array_equal(x0, x1) and np.array_equal(v0, v1) and np.array_equal(d0, d1) and b0 == b1


@pytest.mark.timeout(300)
def test_ctrl_c_stops_a_long_compiled_step_within_seconds(tmp_path):
    """One coupling step of 10^6 body sub-steps for 200 birds (tens of seconds of compiled work) stops
    at Ctrl-C: the chunks return to Python, which raises KeyboardInterrupt."""
    script = textwrap.dedent("""
        import sys
        from huddle_env import Scene, Simulation
        sim = Simulation(Scene.training(n_penguins=200, placement="clump", coupling_dt=1000.0, body_dt=0.001, wind_speed=0.0,
                                        wind_refresh_interval=0.0, duration=2000.0), seed=0)
        print("ready", flush=True)
        try:
            sim.step()
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(130)
        print("finished", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=os.path.dirname(os.path.dirname(__file__)))
    first = proc.stdout.readline().strip()
    assert first == "ready", proc.stderr.read()
    time.sleep(1.0)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    waited = time.perf_counter() - t0
    assert proc.returncode == 130 and "interrupted" in out, (out, err)
    assert waited < 10, waited  # a generous guard: the step alone takes far longer


def test_a_cli_stopped_by_ctrl_c_prints_one_line(capsys):
    from huddle_env.tools.cli import INTERRUPTED_STATUS, run_job

    def job():
        raise KeyboardInterrupt

    with pytest.raises(SystemExit) as info:
        run_job("huddle-rollout", job)
    assert info.value.code == INTERRUPTED_STATUS
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted" in err


# ------------------------------------------------------------------ 5. a sweep resume that cannot be poisoned
def _cells():
    from huddle_env.tools.sweep import make_cells

    return make_cells({"air_temperature": [-30, -10]}, [0], scene="training", minutes=1.0)


def _good_row(t: float) -> dict:
    return {"air_temperature": t, "seed": 0, "one_huddle": 1, "n_huddles": 1, "fraction_in_largest": 1.0,
            "tnz_fraction": 0.5, "tnz_fraction_mean": 0.4, "largest_density_per_m2": 2.0, "largest_area_m2": 3.0,
            "time_to_form_s": 30.0, "mean_heat_loss_w": 4.0, "interior_t_exp": -5.0, "simulated_s": 60.0,
            "wall_s": 1.0, "worker": "h:1"}


def _write(path, rows: list[dict], tail: str = "") -> None:
    from huddle_env.tools.sweep import OUTCOME_COLUMNS, _csv_line

    cols = ["air_temperature", "seed"] + OUTCOME_COLUMNS
    path.write_text(_csv_line(cols, {c: c for c in cols}) + "".join(_csv_line(cols, r) for r in rows) + tail)


@pytest.mark.parametrize("damage", ["torn_line", "torn_last_field", "forged", "huge_field", "nested"])
def test_a_damaged_or_forged_row_is_dropped_and_its_cell_runs_again(tmp_path, damage):
    from huddle_env.tools.sweep import cell_key, read_done

    out = tmp_path / "sweep.csv"
    good = _good_row(-30)
    line = ",".join(str(v) for v in _good_row(-10).values())
    tail = {"torn_line": line[:20],
            "torn_last_field": line[:-2],
            "forged": "-10,0,banana,1,1,1,1,1,1,1,1,1,60,1,w\r\n",
            "huge_field": "-10," + "x" * 200_000 + "\r\n",
            "nested": "-10,0," + "[" * 100_000 + "\r\n"}[damage]
    _write(out, [good], tail)
    done = read_done(out, ["air_temperature"], _cells())
    assert done == {cell_key({"air_temperature": "-30"}, "0")}
    text = out.read_text()
    assert text.endswith("\n") and text.count("\n") == 2  # the header and the good row: the next row starts clean


def test_a_row_without_a_huddle_is_kept(tmp_path):
    """No huddle formed: no hull, so its density and area are NaN; the row is a finished cell all the same."""
    from huddle_env.tools.sweep import cell_key, read_done

    out = tmp_path / "sweep.csv"
    calm = {**_good_row(-10), "one_huddle": 0, "n_huddles": 0, "fraction_in_largest": 0.0,
            "largest_density_per_m2": "nan", "largest_area_m2": "nan", "time_to_form_s": "nan"}
    _write(out, [_good_row(-30), calm])
    assert read_done(out, ["air_temperature"], _cells()) == {cell_key({"air_temperature": "-30"}, "0"),
                                                            cell_key({"air_temperature": "-10"}, "0")}


def test_an_empty_output_file_is_a_new_sweep(tmp_path):
    from huddle_env.tools.sweep import read_done

    out = tmp_path / "sweep.csv"
    out.write_text("")
    assert read_done(out, ["air_temperature"], _cells()) == set()


# ------------------------------------------------------------------ the smaller findings
def test_set_duration_is_the_run_length_and_conflicts_with_minutes(capsys):
    from baselines import rollout

    with pytest.raises(SystemExit) as info:
        rollout.main(["--scene", "training", "--minutes", "1", "--set", "duration=30"])
    assert info.value.code == 2 and "--minutes" in capsys.readouterr().err


def test_aec_observe_and_last_after_the_end_are_one_line_value_errors():
    env = huddle_v0.env(**TINY_ENV)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown agent"):
        env.observe("nobody")
    for _agent in env.agent_iter():
        obs, rew, term, trunc, info = env.last()
        env.step(None if term or trunc else np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match="call reset"):
        env.last()


def test_record_refuses_a_zero_snapshot_stride():
    sim = Simulation(tiny(), seed=0)
    one_line_value_error(lambda: sim.record(snapshot_stride=0), "snapshot_stride")


def test_a_garbage_learning_curve_is_refused_before_any_episode(tmp_path):
    from agents.train import read_curve

    path = tmp_path / "learning_curve.csv"
    path.write_text("timesteps,mean_reward_per_step\n1,banana\n")
    one_line_value_error(lambda: read_curve(path), "learning_curve.csv")


# ------------------------------------------------------------------ 6. every scene field, any value
def _values(default):
    if isinstance(default, bool):
        return st.one_of(st.booleans(), st.integers(), st.text(max_size=5))
    if isinstance(default, int):
        return st.one_of(st.integers(-2, 2 * default + 5), st.integers(-10**30, 10**30), st.floats(), st.none())
    if isinstance(default, float):
        scaled = st.floats(0.25, 4.0).map(lambda k: default * k if default else k - 1.0)
        return st.one_of(scaled, st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                         st.text(max_size=3))
    if isinstance(default, str):
        return st.one_of(st.just(default), st.text(max_size=8), st.floats())
    return st.one_of(st.tuples(*[st.floats(-1e3, 1e3)] * 4), st.just((2.0, 7.0, 1.0, 5.0)), st.floats())


_BASE = tiny(duration=20.0)
RAN: list[str] = []  # the fields of the examples that ran a decision
_CASES = st.sampled_from(Scene.field_names()).flatmap(
    lambda name: st.tuples(st.just(name), _values(_BASE.get(name))))


@pytest.mark.timeout(240)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=_CASES)
def test_any_value_of_any_scene_field_is_refused_in_one_line_or_runs_within_its_estimate(case):
    """Either a one-line ValueError, or the first decision (5 coupling steps) does exactly the body sub-steps
    the estimate counts and no more wind pressure solves than its bound."""
    from huddle_env.colony.bodies import BodyIntegrator
    from huddle_env.flow.wind import WindSolver

    name, value = case
    try:
        scene = _BASE.replace(**{name: value})
        sim = Simulation(scene, seed=0)
    except ValueError as err:
        assert "\n" not in str(err), str(err)
        return
    est = limits.estimate(scene, 5.0 * scene.coupling_dt)
    counts = {"body": 0, "wind": 0}
    advance, step, settle = BodyIntegrator.advance_checked, WindSolver._step, WindSolver.settle

    def count_body(self, x, v, a, h, n_sub):
        counts["body"] += n_sub
        return advance(self, x, v, a, h, n_sub)

    def count_wind(self, dt):
        counts["wind"] += self.projection_iterations
        return step(self, dt)

    def count_settle(self, iterations=10, dt=None):
        counts["wind"] += iterations
        return settle(self, iterations, dt)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(BodyIntegrator, "advance_checked", count_body)
        mp.setattr(WindSolver, "_step", count_wind)
        mp.setattr(WindSolver, "settle", count_settle)
        try:
            sim.steps(5)
        except NumericalInstabilityError as err:  # a run may still end in a numerical error: one line
            assert "\n" not in str(err), str(err)
            return
    RAN.append(name)
    assert counts["body"] == est.body_steps_per_decision
    assert counts["wind"] <= est.wind_solves_per_refresh * est.wind_refreshes_per_decision + 1
    assert math.isfinite(float(sim.heat_loss.sum()))
