"""The learned-policy layer: VecEnv adapter contract and seeding, PPO smoke training, evaluation, determinism."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from agents import evaluate as ev  # noqa: E402
from agents import train as tr  # noqa: E402
from agents.vec_env import SB3HuddleVecEnv, SB3ParallelVecEnv, make_huddle_vec_env  # noqa: E402
from huddle_env.envs.parallel import HuddleParallelEnv  # noqa: E402

from .conftest import TINY_ENV  # noqa: E402

N = TINY_ENV["n_penguins"]
CYCLES = TINY_ENV["max_cycles"]


def tiny_argv(tmp_path, name: str, *extra: str) -> list[str]:
    """CLI arguments of agents.train / agents.evaluate for the TINY scene."""
    x0, x1, y0, y1 = TINY_ENV["placement_region"]
    return ["--scene", "training", "--penguins", str(N), "--decision-interval", str(TINY_ENV["decision_interval"]),
            "--max-cycles", str(CYCLES), "--out", str(tmp_path / name),
            "--set", f"length_x={TINY_ENV['length_x']}", f"length_y={TINY_ENV['length_y']}",
            f"placement_region=[{x0},{x1},{y0},{y1}]", f"wind_spinup_time={TINY_ENV['wind_spinup_time']}", *extra]


# ------------------------------------------------------------------ adapter
def test_vec_env_contract_shapes_dtypes_autoreset():
    venv = make_huddle_vec_env(2, **TINY_ENV)
    assert venv.num_envs == 2 * N
    assert venv.observation_space.shape == (10,) and venv.action_space.shape == (2,)
    venv.seed(7)
    obs = venv.reset()
    assert obs.shape == (2 * N, 10) and obs.dtype == np.float32
    assert all(venv.observation_space.contains(o) for o in obs)
    acts = np.tile(np.array([0.5, -0.25], np.float32), (2 * N, 1))
    for step in range(1, CYCLES + 1):
        obs, rew, done, infos = venv.step(acts)
        assert obs.shape == (2 * N, 10) and obs.dtype == np.float32
        assert rew.shape == (2 * N,) and rew.dtype == np.float32 and np.all(rew < 0)
        assert done.shape == (2 * N,) and done.dtype == np.bool_
        assert isinstance(infos, list) and len(infos) == 2 * N
        assert all("heat_loss_w" in i and "TimeLimit.truncated" in i for i in infos)
        if step < CYCLES:
            assert not done.any() and not any("terminal_observation" in i for i in infos)
            assert not any(i["TimeLimit.truncated"] for i in infos)
    # the episode has a fixed length: every penguin is truncated together, then auto-reset
    assert done.all()
    for k, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        term = info["terminal_observation"]
        assert term.shape == (10,) and term.dtype == np.float32
        assert not np.array_equal(term, obs[k])  # the returned obs is the new episode's first
    assert all(e.sim.time == 0.0 for e in venv.envs) and all(e.agents for e in venv.envs)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 2), np.float32))
    venv.close()


def test_vec_env_attributes_and_errors():
    venv = make_huddle_vec_env(2, **TINY_ENV)
    assert venv.get_attr("decision_interval") == [TINY_ENV["decision_interval"]] * (2 * N)
    assert venv.get_attr("max_cycles", indices=[0, N]) == [CYCLES, CYCLES]
    venv.set_attr("walking_cost", 0.0, indices=[N])
    assert venv.envs[0].walking_cost != 0.0 and venv.envs[1].walking_cost == 0.0
    assert venv.env_is_wrapped(object) == [False] * (2 * N)
    venv.reset()
    states = venv.env_method("state", indices=[0, 1, N])
    assert len(states) == 3 and np.array_equal(states[0], states[1]) and not np.array_equal(states[0], states[2])
    with pytest.raises(IndexError):
        venv.get_attr("max_cycles", indices=[2 * N])
    with pytest.raises(ValueError, match="n_envs"):
        make_huddle_vec_env(0, **TINY_ENV)
    with pytest.raises(ValueError, match="same env instance"):
        env = HuddleParallelEnv(**TINY_ENV)
        SB3ParallelVecEnv([lambda: env, lambda: env])
    with pytest.raises(ValueError, match="penguins"):
        SB3ParallelVecEnv([lambda: HuddleParallelEnv(**TINY_ENV), lambda: HuddleParallelEnv(**{**TINY_ENV, "n_penguins": 3})])


def _trajectory(seed: int, steps: int = 8) -> np.ndarray:
    venv = make_huddle_vec_env(2, **TINY_ENV)
    venv.seed(seed)
    out = [venv.reset()]
    rng = np.random.default_rng(0)
    for _ in range(steps):  # crosses one auto-reset (6 decisions an episode)
        out.append(venv.step(rng.uniform(-1, 1, (venv.num_envs, 2)).astype(np.float32))[0])
    venv.close()
    return np.stack(out)


def test_vec_env_seeding_is_reproducible():
    a, b, c = _trajectory(3), _trajectory(3), _trajectory(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # the two envs of one vector get different seeds (seed + k·N): different starts
    assert not np.array_equal(a[0, :N], a[0, N:])


def _sb3_run(venv, steps: int = 8):
    venv.seed(11)
    out, infos_all = [venv.reset()], [list(venv.reset_infos)]
    rng = np.random.default_rng(0)
    for _ in range(steps):  # crosses one auto-reset
        obs, rew, done, infos = venv.step(rng.uniform(-1.2, 1.2, (venv.num_envs, 2)).astype(np.float32))
        out += [obs, rew, done]
        infos_all.append(infos)
    venv.close()
    return out, infos_all


@pytest.mark.parametrize("workers", [1, 2])
def test_array_adapter_is_the_dict_adapter_bit_for_bit(workers):
    ref, ref_infos = _sb3_run(SB3ParallelVecEnv([lambda: HuddleParallelEnv(**TINY_ENV) for _ in range(2)]))
    got, got_infos = _sb3_run(SB3HuddleVecEnv(2, num_workers=workers, **TINY_ENV))
    for a, b in zip(ref, got):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    for step_a, step_b in zip(ref_infos, got_infos):
        assert len(step_a) == len(step_b)
        for ia, ib in zip(step_a, step_b):
            assert ia.keys() == ib.keys()
            for k in ia:
                np.testing.assert_array_equal(ia[k], ib[k])
                assert type(ia[k]) is type(ib[k]), k


# ------------------------------------------------------------------ training
@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    cfg = tr.main(tiny_argv(tmp, "run", "--timesteps", "2048", "--n-steps", "32", "--seed", "0", "--no-progress"))
    return tmp / "run", cfg


def test_smoke_training_saves_everything(smoke_run):
    run, cfg = smoke_run
    for name in ("model.zip", "vecnormalize.npz", "vecnormalize.json", "config.json", "learning_curve.csv",
                 "learning_curve.png", "model_best.zip", "vecnormalize_best.npz", "vecnormalize_best.json"):
        assert (run / name).exists(), name
    assert not list(run.glob("*.pkl"))
    saved = json.loads((run / "config.json").read_text())
    assert saved["finished"] is True and saved["timesteps_done"] >= 2048
    assert saved["scene"]["n_penguins"] == N and saved["scene"]["length_x"] == TINY_ENV["length_x"]
    assert saved["ppo"]["batch_size"] == 32 * N // 4 and saved["num_envs_total"] == N
    rows = tr.read_curve(run / "learning_curve.csv")
    assert len(rows) == 2048 // (32 * N)
    assert all(r["mean_reward_per_step"] < 0 for r in rows)
    assert sum(r["episodes"] for r in rows) > 0
    best = max(r["mean_episode_reward"] for r in rows if r["episodes"] > 0)
    assert saved["best"]["mean_episode_reward"] == best
    assert ev.LearnedPolicy(run / "model_best.zip").normaliser is not None


def test_reload_and_evaluate_has_every_column(smoke_run, tmp_path):
    run, _ = smoke_run
    pol = ev.LearnedPolicy(run / "model.zip")
    assert pol.normaliser is not None and pol.mode == "shared"
    obs = np.zeros((N, 10), np.float32)
    a1, a2 = pol(obs), pol(obs)
    assert a1.shape == (N, 2) and a1.dtype == np.float32 and np.array_equal(a1, a2)  # deterministic
    argv = tiny_argv(tmp_path, "eval", "--seeds", "0", "1", "--record-every", "1")
    summary = ev.main(["--model", str(run / "model.zip"), *argv])
    with open(tmp_path / "eval" / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ev.EPISODE_COLUMNS
    assert [(r["policy"], r["seed"]) for r in rows] == [(p, s) for p in ev.POLICIES for s in ("0", "1")]
    for r in rows:
        for c in ev.METRIC_COLUMNS:
            float(r[c])  # every cell numeric (nan allowed for time_to_form and empty-huddle metrics)
        assert 0.0 <= float(r["tnz_fraction"]) <= 1.0 and float(r["mean_heat_loss_w"]) > 0
    assert [s["policy"] for s in summary] == list(ev.POLICIES)
    md = (tmp_path / "eval" / "summary.md").read_text()
    for p in ev.POLICIES:
        assert f"| {p} |" in md
    for name in ("summary.csv", "timeseries.csv", "timeseries.png", "final_snapshots.png", "learning_curve.png"):
        assert (tmp_path / "eval" / name).exists(), name


def test_same_seed_same_learning_curve_bit_for_bit(tmp_path):
    def curve(name, seed):
        tr.main(tiny_argv(tmp_path, name, "--timesteps", "256", "--n-steps", "16", "--n-epochs", "2",
                          "--seed", str(seed), "--no-progress"))
        with open(tmp_path / name / "learning_curve.csv") as fh:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]

    a, b, c = curve("a", 5), curve("b", 5), curve("c", 6)
    assert a == b
    assert a != c
    from stable_baselines3 import PPO

    pa, pb = (PPO.load(tmp_path / n / "model.zip", device="cpu").policy.state_dict() for n in ("a", "b"))
    for k in pa:
        assert np.array_equal(pa[k].numpy(), pb[k].numpy()), k


def test_focal_mode_trains_and_evaluates(tmp_path):
    tr.main(tiny_argv(tmp_path, "focal", "--mode", "focal", "--timesteps", "64", "--n-steps", "16",
                      "--n-epochs", "2", "--no-progress"))
    pol = ev.LearnedPolicy(tmp_path / "focal")
    assert pol.mode == "focal"
    res = ev.run_episode("learned", 0, dict(TINY_ENV), str(tmp_path / "focal" / "model.zip"), record_every=1.0)
    assert set(ev.EPISODE_COLUMNS) <= set(res["row"])


# ------------------------------------------------------------------ normaliser statistics as data
def test_saved_statistics_normalise_as_vecnormalize_bit_for_bit(tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.normaliser import NormaliserStats

    venv, _ = tr.build_vec_env("shared", dict(TINY_ENV), 1, "running", gamma=0.97)
    venv.seed(1)
    venv.reset()
    rng = np.random.default_rng(2)
    for _ in range(5):  # statistics that are not the initial zeros and ones
        venv.step(rng.uniform(-1, 1, (venv.num_envs, 2)).astype(np.float32))
    assert isinstance(venv, VecNormalize) and venv.obs_rms.count > 1
    back = NormaliserStats.load(NormaliserStats.from_vecnormalize(venv).save(tmp_path / "vn")[0].with_suffix(""))
    obs = rng.normal(0.0, 20.0, (64, 10)).astype(np.float32)
    want = venv.normalize_obs(obs)
    got = back.normalize_obs(obs)
    assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
    assert (back.obs_count, back.ret_count, back.gamma, back.clip_obs, back.epsilon) == (
        venv.obs_rms.count, venv.ret_rms.count, 0.97, venv.clip_obs, venv.epsilon)
    assert back.ret_var == float(venv.ret_rms.var) and back.norm_reward is True
    venv.close()


@pytest.mark.parametrize("folder", ["selfish_experiment_models/learned_s0", "selfish_experiment_models/learned_capped_s0"])
def test_committed_models_load_with_their_statistics(folder):
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / folder
    pol = ev.LearnedPolicy(path)
    assert pol.normaliser is not None and pol.normaliser.obs_mean.shape == (10,)
    assert not list(path.glob("*.pkl"))
    act = pol(np.zeros((3, 10), np.float32))
    assert act.shape == (3, 2) and np.all(np.abs(act) <= 1.0)


class _System:
    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        import os

        return (os.system, (self.command,))


@pytest.fixture()
def model_folder(smoke_run, tmp_path):
    """A copy of the smoke run's model folder to tamper with."""
    import shutil

    run, _ = smoke_run
    dst = tmp_path / "model"
    shutil.copytree(run, dst)
    return dst


def test_a_pickled_normaliser_is_refused_unread(model_folder, tmp_path, capsys):
    import pickle

    from agents.normaliser import NormaliserError

    marker = tmp_path / "marker"
    for f in model_folder.glob("vecnormalize*"):
        f.unlink()
    (model_folder / "vecnormalize.pkl").write_bytes(pickle.dumps(_System(f"touch {marker}")))
    with pytest.raises(NormaliserError, match="pickle format.*re-create them as vecnormalize.npz"):
        ev.LearnedPolicy(model_folder / "model.zip")
    with pytest.raises(SystemExit) as exit_:
        ev.main(["--model", str(model_folder / "model.zip"), *tiny_argv(tmp_path, "eval", "--seeds", "0")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("python -m agents.evaluate: error: ") and "pickle" in err and "\n" not in err and "Traceback" not in err
    assert not marker.exists()


def _tamper(folder, npz=None, meta=None):
    import json as _json

    if npz is not None:
        with open(folder / "vecnormalize.npz", "wb") as fh:
            np.savez(fh, **npz)
    if meta is not None:
        (folder / "vecnormalize.json").write_text(_json.dumps(meta))


def test_damaged_or_crafted_statistics_are_refused(model_folder, tmp_path):
    from agents.normaliser import NormaliserError, NormaliserStats

    marker = tmp_path / "marker"
    good_meta = json.loads((model_folder / "vecnormalize.json").read_text())
    good = NormaliserStats.load(model_folder / "vecnormalize")
    arrays = dict(obs_mean=good.obs_mean, obs_var=good.obs_var, ret_mean=np.float64(good.ret_mean),
                  ret_var=np.float64(good.ret_var))
    evil = np.empty(10, dtype=object)
    evil[:] = _System(f"touch {marker}")
    cases = [
        (dict(npz={**arrays, "obs_mean": evil}), "unreadable|float64"),
        (dict(npz={**arrays, "extra": np.zeros(2)}), "members"),
        (dict(npz={k: v for k, v in arrays.items() if k != "ret_var"}), "members"),
        (dict(npz={**arrays, "obs_var": -np.ones(10)}), "variances"),
        (dict(npz={**arrays, "obs_mean": np.zeros(10, np.float32)}), "float64"),
        (dict(npz={**arrays, "obs_mean": np.full(10, np.nan)}), "finite"),
        (dict(npz={**arrays, "obs_mean": np.zeros(4), "obs_var": np.ones(4)}), "model observes"),
        (dict(meta={**good_meta, "clip_obs": "10"}), "clip_obs must be a finite number > 0"),
        (dict(meta={**good_meta, "gamma": 1.5}), "gamma must be a number in"),
        (dict(meta={**good_meta, "norm_obs": 1}), "norm_obs must be true or false"),
        (dict(meta={**good_meta, "obs_count": True}), "obs_count must be"),
        (dict(meta={**good_meta, "__reduce__": "os.system"}), "unknown keys"),
        (dict(meta={k: v for k, v in good_meta.items() if k != "epsilon"}), "missing keys"),
        (dict(meta={**good_meta, "format": "pickle"}), "format 'pickle'"),
        (dict(meta=[1, 2]), "JSON object"),
    ]
    import shutil

    for k, (change, match) in enumerate(cases):
        folder = tmp_path / f"case{k}"
        shutil.copytree(model_folder, folder)
        _tamper(folder, **change)
        with pytest.raises(NormaliserError, match=match):
            ev.LearnedPolicy(folder / "model.zip")
    (model_folder / "vecnormalize.json").write_bytes(b"\xff not json")
    with pytest.raises(NormaliserError, match="not JSON"):
        ev.LearnedPolicy(model_folder)
    (model_folder / "vecnormalize.npz").write_bytes(b"PK garbage")
    with pytest.raises(NormaliserError, match="not an .npz|not JSON"):
        ev.LearnedPolicy(model_folder)
    assert not marker.exists()


def test_evaluate_help_says_load_only_models_you_trust(capsys):
    with pytest.raises(SystemExit):
        ev.parse_args(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "load only models you trust" in out


def test_gini():
    assert ev.gini(np.ones(5)) == pytest.approx(0.0)
    assert ev.gini(np.array([0.0, 0.0, 0.0, 1.0])) == pytest.approx(0.75)
    assert ev.gini(np.array([1.0, 2.0, 3.0])) == pytest.approx(2.0 / 9.0)


@pytest.mark.parametrize("text, match", [("[1, 2]", "JSON object"), ('{"mode": "evil"}', "mode must be"),
                                         ('{"env_kwargs": [1]}', "env_kwargs must be"), ("{nope", "not JSON")])
def test_a_damaged_run_config_is_one_line_exit_2(model_folder, tmp_path, capsys, text, match):
    (model_folder / "config.json").write_text(text)
    with pytest.raises(SystemExit) as exit_:
        ev.main(["--model", str(model_folder / "model.zip"), *tiny_argv(tmp_path, "eval", "--seeds", "0")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("python -m agents.evaluate: error: ") and "\n" not in err
    assert re.search(match, err)


@pytest.mark.parametrize("damage", ["garbage", "truncated"])
def test_a_damaged_model_file_is_one_line_exit_2(model_folder, tmp_path, capsys, damage):
    model = model_folder / "model.zip"
    data = model.read_bytes()
    model.write_bytes(bytes(range(256)) * 8 if damage == "garbage" else data[: len(data) // 2])
    with pytest.raises(SystemExit) as exit_:
        ev.main(["--model", str(model), *tiny_argv(tmp_path, "eval", "--seeds", "0", "--policies", "learned")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("python -m agents.evaluate: error: ") and "\n" not in err and "Traceback" not in err


def test_evaluate_records_a_failed_episode_and_says_it_in_one_line(tmp_path, monkeypatch, capsys):
    """An episode that raises NumericalInstabilityError is recorded with its reproducer; the other
    episodes' results are written; the job says it in one line and exits 1."""
    import json as _json

    from agents import evaluate as ev
    from huddle_env.envs.parallel import HuddleParallelEnv
    from huddle_env.errors import NumericalInstabilityError

    real = HuddleParallelEnv.step_arrays
    envs: list = []

    def step_arrays(self, actions, follow_rule=None):
        if self not in envs:
            envs.append(self)
        if envs.index(self) == 1 and self.sim.time >= 10.0:  # the second episode (seed 1), in decision 2
            raise NumericalInstabilityError("wind u", self.sim.time, index=(3, 4), value=1e3).at(
                context="decision 2")
        return real(self, actions, follow_rule)

    monkeypatch.setattr(HuddleParallelEnv, "step_arrays", step_arrays)
    monkeypatch.setattr("sys.argv", ["huddle-evaluate", "--policies", "still", "--seeds", "0", "1", "--penguins", "4",
                                     "--max-cycles", "4", "--out", str(tmp_path)])
    assert ev.cli() == 1
    out = capsys.readouterr().out.splitlines()
    failed = [line for line in out if "failed in decision" in line]
    assert len(failed) == 1 and "still seed 1" in failed[0] and "at t = 10.0000 s" in failed[0]
    record = _json.loads((tmp_path / "failed_episodes.json").read_text())
    assert [(r["policy"], r["seed"], r["decision"], r["time_s"]) for r in record] == [("still", 1, 2, 10.0)]
    assert (tmp_path / "episodes.csv").read_text().count("\n") == 2  # header + seed 0
