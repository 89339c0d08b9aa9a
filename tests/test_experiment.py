"""The experiment protocol (agents.experiment) on a micro config, and its statistics (agents.stats)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from agents import stats

from .conftest import TINY_OPEN_ICE_ENV, TINY_SCENE

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from agents import experiment as ex  # noqa: E402

OVERRIDES = {k: v for k, v in TINY_SCENE.items() if k not in ("scene", "n_penguins")}


def micro_config(tmp_path) -> dict:
    return {
        "out": str(tmp_path / "runs"), "results_dir": str(tmp_path / "results"),
        "scene": {"preset": "training", "n_penguins": 4, "decision_interval": 1.0, "max_cycles": 6,
                  "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in OVERRIDES.items()}},
        "train": {"shared": {"timesteps": 64, "n_envs": 1, "workers": 1, "ppo": {"n_steps": 16, "n_epochs": 1}},
                  "focal": {"timesteps": 32, "n_envs": 1, "ppo": {"n_steps": 16, "n_epochs": 1}},
                  "deviants": {"timesteps": 32, "ppo": {"n_steps": 16, "n_epochs": 1}},
                  "groups": {"timesteps": 64, "ppo": {"n_steps": 16, "n_epochs": 1}},
                  "obs_norm": "running", "checkpoint_every": 0},
        "train_seeds": [0, 1], "focal_seeds": [10, 11], "br_seeds": [20, 21], "validation_seeds": [1000],
        "test_seeds": [2000, 2001], "cross_play_groups": 2, "jobs": 1, "record_every": 2.0, "last_window_s": 3.0, "speed_match_slopes": 2,
    }


@pytest.fixture(scope="module")
def protocol(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("experiment")
    path = tmp / "config.json"
    path.write_text(json.dumps(micro_config(tmp)))
    cfg = ex.load_config(path)
    p = ex.Protocol(cfg)
    rows = p.run()
    return p, rows, path


# ------------------------------------------------------------------ statistics
def test_bootstrap_two_points_is_exact():
    # resampling {0, 1} twice: mean 0 (p 1/4), 0.5 (1/2), 1 (1/4) -> the 95 % percentile interval is [0, 1]
    assert stats.bootstrap_ci([0.0, 1.0]) == (0.5, 0.0, 1.0)


def test_bootstrap_degenerate_cases():
    assert stats.bootstrap_ci([2.5] * 7) == (2.5, 2.5, 2.5)
    assert stats.bootstrap_ci([3.0]) == (3.0, 3.0, 3.0)
    assert all(np.isnan(stats.bootstrap_ci([])))
    assert stats.bootstrap_ci([1.0, float("nan"), 1.0]) == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="level"):
        stats.bootstrap_ci([1.0, 2.0], level=95)


def test_bootstrap_matches_the_normal_interval_of_a_mean():
    x = np.random.default_rng(3).normal(10.0, 2.0, 400)
    est, lo, hi = stats.bootstrap_ci(x)
    half = 1.959964 * x.std(ddof=1) / np.sqrt(x.size)
    assert est == pytest.approx(x.mean())
    assert lo == pytest.approx(x.mean() - half, abs=0.1 * half)
    assert hi == pytest.approx(x.mean() + half, abs=0.1 * half)
    assert stats.bootstrap_ci(x) == (est, lo, hi)  # fixed RNG seed


def test_t_interval_is_the_students_t_interval_of_the_mean():
    # x = 1..5: mean 3, s = sqrt(2.5), t(0.975, 4) = 2.7764451: half-width 2.7764451 * sqrt(2.5) / sqrt(5)
    est, lo, hi = stats.t_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    half = 2.7764451 * np.sqrt(2.5) / np.sqrt(5.0)
    assert est == 3.0 and lo == pytest.approx(3.0 - half, rel=1e-7) and hi == pytest.approx(3.0 + half, rel=1e-7)
    assert stats.t_interval([4.0]) == (4.0, 4.0, 4.0) and stats.t_interval([2.0, 2.0]) == (2.0, 2.0, 2.0)
    assert all(np.isnan(stats.t_interval([])))
    with pytest.raises(ValueError, match="level"):
        stats.t_interval([1.0, 2.0], level=95)


def test_bca_is_scipys_bca_and_covers_the_normal_interval():
    from scipy.stats import bootstrap

    x = np.random.default_rng(4).normal(10.0, 2.0, 200)
    est, lo, hi = stats.bootstrap_ci(x, method="BCa", n_boot=2000)
    ref = bootstrap((x,), np.mean, n_resamples=2000, method="BCa", random_state=np.random.default_rng(stats.BOOT_SEED))
    assert (lo, hi) == pytest.approx((ref.confidence_interval.low, ref.confidence_interval.high), rel=1e-12)
    half = 1.959964 * x.std(ddof=1) / np.sqrt(x.size)
    assert lo == pytest.approx(x.mean() - half, abs=0.15 * half) and hi == pytest.approx(x.mean() + half, abs=0.15 * half)
    with pytest.raises(ValueError, match="method"):
        stats.bootstrap_ci(x, method="studentized")


def test_paired_differences_pair_by_seed():
    a = [{"train_seed": s, "eval_seed": e, "v": 10.0 * s + e} for s in (0, 1) for e in (5, 6)]
    b = [{"train_seed": -1, "eval_seed": e, "v": float(e)} for e in (5, 6)]
    assert stats.paired_differences(a, b, "v") == {0: 0.0, 1: 10.0}
    c = [{"train_seed": s, "eval_seed": e, "v": 1.0 * s} for s in (0, 1) for e in (5, 6)]
    assert stats.paired_differences(a, c, "v") == {0: 5.5, 1: 14.5}
    assert stats.unit_means(a, "v") == {0: 5.5, 1: 15.5}
    with pytest.raises(ValueError, match="trained"):
        stats.paired_differences(b, a, "v")


# ------------------------------------------------------------------ seeds
def test_seed_splits_must_be_disjoint(tmp_path):
    cfg = ex.load_config(None, **micro_config(tmp_path))
    splits = ex.check_seed_splits(cfg)
    assert splits["train"] == [0, 1, 2, 3, 4, 10, 11, 20, 21]  # shared: s … s + N − 1 (N = 4); focal, deviants: s
    bad = ex.load_config(None, **{**micro_config(tmp_path), "train_seeds": [997, 998], "br_seeds": [1997, 1998]})
    with pytest.raises(ValueError, match="overlap the validation"):  # 997 … 1000 reaches validation seed 1000
        ex.check_seed_splits(bad)
    with pytest.raises(ValueError, match="validation and test seeds overlap"):
        ex.check_seed_splits(ex.load_config(None, **{**micro_config(tmp_path), "test_seeds": [1000, 2000]}))
    with pytest.raises(ValueError, match="test"):
        ex.check_seed_splits(ex.load_config(None, **{**micro_config(tmp_path), "focal_seeds": [2001]}))


def test_cli_rejects_overlapping_seeds_in_one_line(tmp_path, capsys):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({**micro_config(tmp_path), "validation_seeds": [2]}))
    with pytest.raises(SystemExit) as exc:
        ex.main(["--config", str(path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("experiment:") and "overlap" in err and "\n" not in err
    assert not (tmp_path / "runs").exists()  # nothing ran


# ------------------------------------------------------------------ the protocol
def test_csv_schema_and_one_row_per_condition_training_seed_test_seed(protocol):
    p, rows, _ = protocol
    with open(p.results / "selfish_experiment.csv") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        body = list(reader)
    assert header == ex.CSV_COLUMNS
    trained = {"learned", "learned_capped", "learned_weather", "learned_in_rule", "rule_in_learned", "br_in_learned",
               "br1_in_learned", "br_in_rule",
               "cross_play", "learned_groups"}
    expected = sum((2 if c in trained else 1) * 2 for c in ex.CONDITIONS)
    assert len(body) == len(rows) == expected
    # the one-deviant best response: one bird learns among the learned residents, whatever br_deviants says
    three = ex.Protocol({**p.cfg, "br_deviants": 3})
    for kind, k in (("br1_learned", "1"), ("br_learned", "3")):
        argv = three.train_argv(kind, p.cfg["br_seeds"][0])
        assert argv[argv.index("--deviants") + 1] == k
    assert all(r["train_seed"] in p.cfg["train_seeds"] for r in rows if r["condition"] == "br1_in_learned")
    keys = {(r["condition"], r["train_seed"], r["eval_seed"]) for r in rows}
    assert len(keys) == expected
    assert {r["eval_seed"] for r in rows} == {2000, 2001}
    assert {r["train_seed"] for r in rows if r["condition"] == "learned_in_rule"} == {10, 11}
    assert {r["train_seed"] for r in rows if r["condition"] == "br_in_learned"} == {0, 1}  # its residents' seeds
    assert {r["train_seed"] for r in rows if r["condition"] == "rule"} == {-1}
    for r in rows:
        assert r["deviant_minus_resident_w"] == pytest.approx(r["deviant_heat_loss_w"] - r["resident_heat_loss_w"])
        assert 0.0 <= r["boundary_share"] <= 1.0 and 0.0 <= r["tnz_fraction"] <= 1.0
    md = (p.results / "selfish_experiment.md").read_text()
    assert "learned − rule" in md and "invasion: rule deviant" in md and "[" in md
    for fig in ("learning_curves", "outcomes", "snapshots"):
        assert (p.results / f"selfish_experiment_{fig}.png").stat().st_size > 0
    saved = p.results / "selfish_experiment_models" / "learned_s0"
    assert (saved / "model.zip").exists() and not list(saved.glob("*.pkl"))
    from agents.evaluate import LearnedPolicy  # the copy loads with its statistics, read as data

    assert LearnedPolicy(saved).normaliser is not None
    for g in range(2):  # the policies trained together: every group's chosen checkpoint
        assert LearnedPolicy(p.results / "selfish_experiment_models" / "groups_s1" / f"group_{g}").normaliser is not None


def test_policies_trained_together_are_tested_together_and_their_groups_compared(protocol):
    p, rows, _ = protocol
    sel = json.loads((p.run_dir("groups", 0) / "selection.json").read_text())
    assert sel["checkpoint"] == max(sel["validation_scores"], key=sel["validation_scores"].get)
    run = json.loads((p.run_dir("groups", 0) / "config.json").read_text())
    assert run["mode"] == "groups" and run["groups"] == 2 and run["group_slices"] == [[0, 2], [2, 4]]
    g_rows = [r for r in rows if r["condition"] == "learned_groups"]
    assert {r["train_seed"] for r in g_rows} == {0, 1}
    for r in g_rows:
        assert r["checkpoint"] == "+".join(f"group_{g}/{sel['checkpoint']}" for g in range(2)) or r["train_seed"] == 1
        h = r["group_heat_loss_w"]  # each group's mean; the colony's is their mean (two groups of two birds)
        assert len(h) == 2 and np.mean(h) == pytest.approx(r["heat_loss_w"])
        assert r["group_spread_w"] == pytest.approx(abs(h[0] - h[1]))
        assert r["deviant_minus_resident_w"] == pytest.approx(h[0] - h[1])
    spec = json.loads((p.out / "episodes" / "test" / "train" / "learned_groups_t0_e2000.json").read_text())["spec"]
    assert spec["models"] == p.group_models(0, sel["checkpoint"]) and spec["residents"] == "mixed"
    md = (p.results / "selfish_experiment.md").read_text()
    assert "policies trained together − rule" in md and "Does one group of the colony fare better" in md
    assert "| learned_groups | 2 |" in md and "| cross_play | 2 |" in md


def test_checkpoints_chosen_on_validation_and_speeds_recorded(protocol):
    p, rows, _ = protocol
    m = p.measurements()
    sel = json.loads((p.run_dir("learned", 0) / "selection.json").read_text())
    assert sel["validation_seeds"] == [1000]
    assert sel["checkpoint"] == max(sel["validation_scores"], key=sel["validation_scores"].get)
    assert {r["checkpoint"] for r in rows if r["condition"] == "learned" and r["train_seed"] == 0} == {sel["checkpoint"]}
    # the capped runs train (and test) with max_speed = the rule's measured walking speed
    cfg = json.loads((p.run_dir("learned_capped", 1) / "config.json").read_text())
    assert cfg["scene"]["max_speed"] == m["rule_speed_m_s"] > 0
    # the fast rule uses the recorded trial closest to the learned birds' speed
    trials = m["rule_fast_trials"]
    best = min(trials, key=lambda t: abs(np.log(t["walking_speed_m_s"] / m["learned_speed_m_s"])))
    assert m["rule_fast_drive_slope"] == best["drive_slope"]
    spec = json.loads((p.out / "episodes" / "test" / "train" / "rule_fast_t-1_e2000.json").read_text())["spec"]
    assert spec["env_kw"]["drive_slope"] == m["rule_fast_drive_slope"]


def test_a_second_call_trains_and_simulates_nothing(protocol, monkeypatch):
    p, rows, path = protocol
    before = (p.results / "selfish_experiment.csv").read_text()

    def forbidden(*a, **k):
        raise AssertionError("a finished cell ran again")

    monkeypatch.setattr("agents.train.main", forbidden)
    from agents.experiment import tasks

    monkeypatch.setattr(tasks, "run_episode", forbidden)
    rows2 = ex.Protocol(ex.load_config(path)).run()
    assert rows2 == rows
    assert (p.results / "selfish_experiment.csv").read_text() == before


def test_an_unfinished_training_run_is_trained_again(protocol, monkeypatch):
    p, _, path = protocol
    calls = []
    from agents.experiment import tasks

    monkeypatch.setattr(tasks, "train_task", lambda spec, _orig=tasks.train_task: calls.append(spec["out"]) or _orig(spec))
    done = p.run_dir("learned_capped", 1) / "done.json"
    done.unlink()
    (p.run_dir("learned_capped", 1) / "selection.json").unlink()
    q = ex.Protocol(ex.load_config(path))
    q.train()
    assert calls == [str(p.run_dir("learned_capped", 1))]
    assert done.exists()
    # its test episodes were made with the old model file: they run again, the others do not
    jobs = q.test_jobs(q.selections())
    stale = [j for j in jobs if json.loads(open(j[1]["path"]).read())["spec"]["model_sha1"] != j[1]["model_sha1"]]
    assert {(j[1]["condition"], j[1]["train_seed"]) for j in stale} == {("learned_capped", 1)}


def test_resuming_with_another_config_is_refused(protocol, tmp_path):
    p, _, path = protocol
    rows = ex.Protocol(ex.load_config(path, results_dir=str(tmp_path / "elsewhere"))).run()  # where results go may change
    assert (tmp_path / "elsewhere" / "selfish_experiment.csv").exists() and rows
    other = ex.load_config(path)
    other["test_seeds"] = [2000, 2002]
    with pytest.raises(ValueError, match="another config.*test_seeds"):
        ex.Protocol(other).run()


def test_a_training_mode_only_one_config_uses_does_not_block_a_resume():
    from agents.experiment.config import DEFAULTS, resume_views

    base = json.loads(json.dumps(DEFAULTS))
    fields = {**base, "conditions": ["learned", "rule"]}  # the groups mode at its default, unused
    groups = {**base, "conditions": ["learned", "learned_groups"],
              "train": {**base["train"], "groups": {"timesteps": 500, "ppo": {}}}}
    a, b = resume_views(fields, groups)
    assert a == b
    shared = {**groups, "train": {**groups["train"], "shared": {**base["train"]["shared"], "timesteps": 7}}}
    a, b = resume_views(fields, shared)  # a mode both use, changed: refused
    assert a["train"]["shared"] != b["train"]["shared"]
    a, b = resume_views({**groups, "train": {**groups["train"], "groups": {"timesteps": 9}}}, groups)
    assert a != b


def test_invasion_wiring_bird_zero_follows_the_deviant_policy(protocol):
    from agents.evaluate import LearnedPolicy
    from huddle_env.envs.parallel import HuddleParallelEnv

    p, _, _ = protocol
    env = HuddleParallelEnv(**ex.env_kwargs(p.scene))
    obs = env.reset_arrays(seed=7)
    n = obs.shape[0]
    # rule birds are handed to the simulation's built-in rule; the others act
    assert ex.follow_rule_mask(n, "still", None) is None
    assert ex.follow_rule_mask(n, "rule", None).all()
    m = ex.follow_rule_mask(n, "still", "rule")
    assert m[0] and not m[1:].any()
    m = ex.follow_rule_mask(n, "rule", "learned")
    assert not m[0] and m[1:].all()
    assert not ex.make_policy(env, 7, "still", "rule")(obs).any()
    model = str(p.run_dir("learned", 0) / "model.zip")
    learned = LearnedPolicy(model)(obs)
    act = ex.make_policy(env, 7, "learned", "rule", model)(obs)
    assert np.array_equal(act[1:], learned[1:])
    focal = str(p.run_dir("focal", 10) / "model.zip")
    act = ex.make_policy(env, 7, "rule", "learned", focal)(obs)
    assert np.array_equal(act[0], LearnedPolicy(focal)(obs[:1])[0])


def test_boundary_share_counts_birds_near_an_edge():
    kw = dict(scene="training", n_penguins=4, length_x=20.0, length_y=10.0, placement_region=(8.0, 12.0, 3.0, 7.0),
              wind_spinup_time=2.0, decision_interval=1.0, max_cycles=3)
    along_wall = ex.run_episode({**kw, "placement": "wall"}, 0, "still", record_every=1.0)["row"]
    assert along_wall["boundary_share"] == 1.0  # one row touching the south wall
    clump = ex.run_episode({**kw, "placement": "clump"}, 0, "still", record_every=1.0)["row"]
    assert clump["boundary_share"] == 0.0  # a clump at (10, 5): > 2 m from every edge
    assert np.isfinite(clump["heat_loss_w"]) and clump["simulated_s"] == 3.0


def test_dynamics_outcomes_of_a_still_huddle():
    """A huddle that never moves: no transitions, and every interior stay lasts the whole record."""
    from agents.experiment import dynamics_outcomes
    from huddle_env.colony.placement import hex_lattice

    x = hex_lattice(0.7, (20.0, 10.0), n=37)
    times = np.arange(0.0, 601.0, 60.0)
    out = dynamics_outcomes(times, np.repeat(x[None], len(times), axis=0))
    assert out["turnover_per_bird_hour"] == 0.0
    assert out["interior_residence_median_s"] == pytest.approx(600.0)


def test_dynamics_outcomes_follow_the_wind_of_each_frame_and_time_the_drift_after_a_turn():
    """A huddle drifting toward +x, then from t = 1800 s toward +y, under a wind that turns the same way: over
    the last window its drift is straight downwind (0 degrees) in the frames' own wind and 90 degrees off the
    default west wind; the drift follows the turn within the fitting window, and without a turn it is not timed."""
    from agents.experiment import dynamics_outcomes
    from huddle_env.analysis import DRIFT_WINDOW
    from huddle_env.colony.placement import hex_lattice

    x = hex_lattice(0.7, (20.0, 10.0), n=37)
    times = np.arange(0.0, 3601.0, 60.0)
    before = np.minimum(times, 1800.0)
    shift = np.column_stack([5e-4 * before, 5e-4 * (times - before)])
    traj = x[None] + shift[:, None, :]
    turned = dynamics_outcomes(times, traj, window_start=2400.0, wind_degrees=np.where(times < 1800.0, 0.0, 90.0),
                               turn_end=1800.0)
    assert turned["drift_off_wind_deg"] == pytest.approx(0.0, abs=1e-6)
    assert 60.0 <= turned["drift_follows_s"] <= DRIFT_WINDOW
    west = dynamics_outcomes(times, traj, window_start=2400.0)
    assert west["drift_off_wind_deg"] == pytest.approx(90.0, abs=1e-6)
    assert math.isnan(west["drift_follows_s"])


# ------------------------------------------------------------------ open ice, test fields, kill and resume
def open_ice_config(tmp_path, name: str) -> dict:
    scene = {k: list(v) if isinstance(v, tuple) else v for k, v in TINY_OPEN_ICE_ENV.items()
             if k not in ("scene", "n_penguins", "decision_interval", "max_cycles")}
    return {
        "name": "selfish_open_ice", "out": str(tmp_path / name), "results_dir": str(tmp_path / name / "results"),
        "scene": {"preset": "open_ice", "n_penguins": 4, "decision_interval": 1.0, "max_cycles": 6, "overrides": scene},
        "conditions": ["learned", "rule", "still", "rule_in_learned", "br_in_learned", "br_in_rule", "cross_play"],
        "cross_play_groups": 2,
        "train_seeds": [0, 1], "focal_seeds": [10, 11], "validation_seeds": [1000], "test_seeds": [2000, 2001],
        "br_seeds": [20, 21], "br_deviants": 2,
        "train": {"shared": {"timesteps": 64, "n_envs": 1, "workers": 1, "ppo": {"n_steps": 16, "n_epochs": 1}},
                  "focal": {"timesteps": 32, "n_envs": 1, "ppo": {"n_steps": 16, "n_epochs": 1}},
                  "deviants": {"timesteps": 32, "ppo": {"n_steps": 8, "n_epochs": 1}},
                  "obs_norm": "running", "checkpoint_every": 0},
        "test_fields": {"default": {}, "fast": {"numerics": "fast"}},
        "jobs": 1, "record_every": 1.0, "last_window_s": 3.0,
    }


def test_open_ice_protocol_on_two_test_fields_resumes_after_a_kill_to_the_same_results(tmp_path, monkeypatch):
    """The protocol on open ice, tested on the training numerics and on the fast preset: one row per
    condition × field × training seed × test start with its field and numerics; killed (Ctrl-C) after a few
    test episodes and run again, it finishes what was missing and writes the results a run without the kill
    writes, bit for bit."""
    from agents.experiment import tasks

    straight = ex.Protocol(ex.load_config(None, **open_ice_config(tmp_path, "straight")))
    rows = straight.run()
    # the tiny scene's 0.5 m grid is no preset's with the default stepping; the fast field is the fast preset
    assert {(r["field"], r["numerics"]) for r in rows} == {("default", "custom"), ("fast", "fast")}
    expected = 2 * sum((1 if c in ("rule", "still") else 2) * 2 for c in straight.conditions)
    assert len(rows) == expected
    # a best response to learned residents carries its residents' training seed, and learned among them
    br = json.loads((straight.run_dir("br_learned", 21) / "config.json").read_text())
    chosen = straight.select("learned", 1)["checkpoint"]
    assert br["mode"] == "deviants" and br["deviants"] == 2
    assert br["residents"] == str(straight.run_dir("learned", 1) / chosen)
    assert {r["train_seed"] for r in rows if r["condition"] == "br_in_learned"} == {0, 1}
    assert {r["train_seed"] for r in rows if r["condition"] == "br_in_rule"} == {20, 21}
    assert br["command"].startswith("python -m agents.train --mode deviants")
    # cross-play: unit i puts the policies of seeds i and i + 1 (cyclically) on the two halves of the colony
    cp = [r for r in rows if r["condition"] == "cross_play"]
    sel = {s: json.loads((straight.run_dir("learned", s) / "selection.json").read_text())["checkpoint"] for s in (0, 1)}
    assert {r["checkpoint"] for r in cp if r["train_seed"] == 1} == {f"learned_s1/{sel[1]}+learned_s0/{sel[0]}"}
    assert all(r["group_spread_w"] >= abs(r["deviant_minus_resident_w"]) - 1e-12 for r in cp)
    assert all(r["fringe_share"] == 0.0 for r in rows)  # no bird ever in the fringe band or across the seam
    md = (straight.results / "selfish_open_ice.md").read_text()
    assert "Test field `default`" in md and "Test field `fast`" in md
    for fig in ("outcomes_default", "snapshots_fast", "spacetime_default", "learning_curves"):
        assert (straight.results / f"selfish_open_ice_{fig}.png").stat().st_size > 0

    cfg = open_ice_config(tmp_path, "killed")
    done = []
    real = tasks.episode_task

    def killed_after_three(spec):
        if "test" in spec["path"] and len(done) == 3:
            raise KeyboardInterrupt
        path = real(spec)
        done.append(path)
        return path

    monkeypatch.setattr(tasks, "episode_task", killed_after_three)
    with pytest.raises(KeyboardInterrupt):
        ex.Protocol(ex.load_config(None, **cfg)).run()
    monkeypatch.setattr(tasks, "episode_task", real)
    again = ex.Protocol(ex.load_config(None, **cfg))
    assert ex.load_config(None, **cfg)["out"] != straight.cfg["out"]
    rows2 = again.run()

    def strip(rs):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rs]

    assert strip(rows2) == strip(rows)


def test_a_test_field_whose_scene_changed_runs_again(tmp_path):
    cfg = open_ice_config(tmp_path, "fields")
    p = ex.Protocol(ex.load_config(None, **{**cfg, "conditions": ["still"]}))
    p.run()
    jobs = ex.Protocol(ex.load_config(None, **{**cfg, "conditions": ["still"],
                                               "test_fields": {"default": {}, "fast": {"numerics": "quick"}}})).test_jobs({})
    stale = {j[1]["field"] for j in jobs if not ex.tasks.episode_done(j[1])}
    assert stale == {"fast"}


def test_learned_under_changing_weather_trains_and_chooses_its_checkpoint_in_that_weather(tmp_path):
    """learned_weather: its runs train with weather_training's scene fields (agents.train --set) and its
    checkpoint is chosen on validation episodes in that weather; its test rows are on the test fields as every
    condition's are; a weather_training that names no weather is refused."""
    band = {"weather": "random", "length_y": 14.0, "cross_fringe_length": 6.0}  # a wind across x needs the band
    cfg = {**open_ice_config(tmp_path, "weather"), "conditions": ["learned_weather", "rule"],
           "test_fields": {"default": {}}, "weather_training": band}
    p = ex.Protocol(ex.load_config(None, **cfg))
    rows = p.run()
    argv = json.loads((p.run_dir("learned_weather", 0) / "done.json").read_text())["argv"]
    sets = argv[argv.index("--set") + 1:]
    assert {'weather="random"', "length_y=14.0", "cross_fringe_length=6.0"} <= set(sets)
    val = sorted((p.out / "episodes" / "validation").glob("learned_weather_s0_*.json"))
    assert val and all(json.loads(v.read_text())["spec"]["env_kw"]["weather"] == "random" for v in val)
    assert {r["train_seed"] for r in rows if r["condition"] == "learned_weather"} == {0, 1}
    assert "learned under changing weather − rule" in (p.results / "selfish_open_ice.md").read_text()
    with pytest.raises(ValueError, match="weather_training"):
        ex.load_config(None, **{**cfg, "weather_training": {"length_y": 14.0}})
    narrow = ex.Protocol(ex.load_config(None, **{**cfg, "out": str(tmp_path / "narrow"),
                                                 "weather_training": {"weather": "random"}}))
    with pytest.raises(ValueError, match="weather_training .*cross_fringe_length"):  # refused before anything runs
        narrow.run()
    assert not (tmp_path / "narrow").exists()
    wider = ex.Protocol(ex.load_config(None, **{**cfg, "weather_training": {**band, "length_y": 16.0}}))
    with pytest.raises(ValueError, match="made with other arguments"):  # the finished runs are not reused
        wider.train()


def test_a_stored_episode_without_a_later_measure_gets_it_from_its_recorded_positions(protocol, tmp_path):
    """completed_row: an episode stored before the drift measures existed (its row lacks them) gets the values a
    fresh episode computes, from its .npz, written back to its JSON; a complete row is returned as it is."""
    import shutil

    from agents.experiment.episodes import completed_row

    p, _, _ = protocol
    src = sorted((p.out / "episodes").rglob("learned_t0_*.json"))[0]
    old = tmp_path / src.name
    shutil.copy(src, old)
    shutil.copy(src.with_suffix(".npz"), old.with_suffix(".npz"))
    stored = json.loads(old.read_text())
    fresh = dict(stored["row"])
    stored["row"] = {k: v for k, v in fresh.items() if k not in ("drift_off_wind_deg", "drift_follows_s")}
    old.write_text(json.dumps(stored))
    row = completed_row(old, stored["row"])
    for k in ("drift_off_wind_deg", "drift_follows_s"):
        assert row[k] == fresh[k] or (math.isnan(row[k]) and math.isnan(fresh[k]))
    assert "drift_off_wind_deg" in json.loads(old.read_text())["row"]
    assert completed_row(old, row) is row


def test_a_finished_run_is_the_same_run_moved_or_with_its_keys_reordered(tmp_path):
    """check_same_run: the run folder, the experiment folder it lies in and the order of the --set items are no
    argument; a value that changed is, and only a path under the experiment folder is rewritten."""
    from agents.experiment.protocol import check_same_run

    run = tmp_path / "a" / "train" / "learned_s0"
    run.mkdir(parents=True)
    argv = ["--mode", "shared", "--out", str(run), "--residents", str(tmp_path / "a" / "train" / "x" / "model.zip"),
            "--scene", "rule_scene", "--set", "length_x=88.0", "length_y=30.0"]
    (run / "done.json").write_text(json.dumps({"argv": argv}))
    moved = tmp_path / "b" / "train" / "learned_s0"
    check_same_run(run, ["--mode", "shared", "--out", str(moved), "--residents",
                         str(tmp_path / "b" / "train" / "x" / "model.zip"), "--scene", "rule_scene",
                         "--set", "length_y=30.0", "length_x=88.0"])
    with pytest.raises(ValueError, match=r"other arguments \(differing: \['--set'\]\)"):
        check_same_run(run, [*argv[:-1], "length_y=58.0"])


def test_limits_on_open_ice_are_the_lines_the_birds_are_held_to():
    from agents.experiment.episodes import limit_masks
    from huddle_env.scene import Scene

    s = Scene.open_ice()
    x0, x1, y0, y1 = s.domain.body_bounds(s.penguins.body_radius)
    assert (x0, x1, y0, y1) == (2.0, 98.0, 2.0, 48.0)
    x = np.array([50.0, 3.9, 4.1, 96.5, 50.0, 50.0, 101.0])
    y = np.array([25.0, 25.0, 25.0, 25.0, 3.0, 46.5, 25.0])
    near, outside = limit_masks(s, x, y, 2.0)
    assert near.tolist() == [False, True, False, True, True, True, True]
    assert outside.tolist() == [False] * 6 + [True]  # x = 101 m lies in the fringe band (100 m … 128 m)
    box = Scene.paper()
    near, outside = limit_masks(box, np.array([1.0, 50.0]), np.array([25.0, 25.0]), 2.0)
    assert near.tolist() == [True, False] and not outside.any()


def test_numerics_preset_of_names_the_preset_a_scene_matches():
    from huddle_env.scene import NUMERICS_PRESETS, Scene, numerics_preset_of

    for name in NUMERICS_PRESETS:
        assert numerics_preset_of(Scene.paper(numerics=name)) == name
    assert numerics_preset_of(Scene.training()) == "quick"
    assert numerics_preset_of(Scene.paper(heat_every=3)) == "custom"


def test_deviants_and_their_residents_in_an_episode(protocol):
    """Birds 0 … k − 1 follow the deviant policy, the others the residents' (a learned deviant among learned
    residents runs each model on its own birds); the rule's birds are handed to the simulation."""
    from agents.evaluate import LearnedPolicy
    from huddle_env.envs.parallel import HuddleParallelEnv

    p, _, _ = protocol
    env = HuddleParallelEnv(**ex.env_kwargs(p.scene))
    obs = env.reset_arrays(seed=7)
    a, b = str(p.run_dir("learned", 0) / "model.zip"), str(p.run_dir("learned_capped", 0) / "model.zip")
    act = ex.make_policy(env, 7, "learned", "learned", a, n_deviants=2, resident_model=b)(obs)
    assert np.array_equal(act[:2], LearnedPolicy(a)(obs[:2])) and np.array_equal(act[2:], LearnedPolicy(b)(obs)[2:])
    m = ex.follow_rule_mask(obs.shape[0], "rule", "learned", n_deviants=2)
    assert not m[:2].any() and m[2:].all()


def test_deviant_vec_env_steps_the_deviants_among_rule_residents():
    """SB3DeviantVecEnv: k sub-envs (birds 0 … k − 1) whose steps are those of the parallel env stepped with the
    residents on the rule; an episode's end truncates every deviant with its terminal observation."""
    from agents.vec_env import SB3DeviantVecEnv
    from huddle_env.envs.parallel import HuddleParallelEnv

    kw = {k: v for k, v in TINY_SCENE.items()}
    kw.update(decision_interval=1.0, max_cycles=3)
    venv = SB3DeviantVecEnv(2, "rule", **kw)
    venv.seed(5)
    obs = venv.reset()
    ref = HuddleParallelEnv(**kw)
    ref_obs = ref.reset_arrays(seed=5)
    assert obs.shape == (2, 10) and np.array_equal(obs, ref_obs[:2])
    follow = np.array([False, False, True, True])
    act = np.full((2, 2), 0.5, dtype=np.float32)
    for _ in range(3):
        o, r, d, infos = venv.step(act)
        full = np.zeros((4, 2), dtype=np.float32)
        full[:2] = act
        ro, rr, trunc, _, _ = ref.step_arrays(full, follow_rule=follow)
        assert np.array_equal(r, rr[:2].astype(np.float32)) and d.tolist() == [trunc] * 2
        if trunc:
            assert all(i["TimeLimit.truncated"] for i in infos)
            assert np.array_equal(infos[0]["terminal_observation"], ro[0])
        else:
            assert np.array_equal(o, ro[:2])
    with pytest.raises(ValueError, match="n_deviants"):
        SB3DeviantVecEnv(4, "rule", **kw)
