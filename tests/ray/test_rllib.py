"""agents.train_rllib on a local Ray node: PPO iterations with one env runner, checkpoint, resume, evaluation."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

pytest.importorskip("ray.rllib")

from agents import evaluate, train_rllib  # noqa: E402

TINY = ["length_x=10", "length_y=6", "placement_region=[2,7,1,5]", "wind_spinup_time=2", "drive_slope=0.02"]
N = 4
CYCLES = 10


def _args(out, *extra):
    return ["--scene", "training", "--penguins", str(N), "--max-cycles", str(CYCLES), "--set", *TINY,
            "--batch", "20", "--minibatch", "40", "--epochs", "2", "--env-runners", "1", "--out", str(out), *extra]


def _curve(run):
    with open(run / "rllib_curve.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_two_ppo_iterations_checkpoint_resume_and_evaluate(ray_local, tmp_path):
    run = tmp_path / "ppo"
    cfg = train_rllib.main(_args(run, "--iterations", "2"))
    rows = _curve(run)
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    # RLlib's batch counts env steps; each env step is N agent-steps
    env_steps = [int(r["env_steps"]) for r in rows]
    assert env_steps[0] >= 20 and env_steps[1] >= 2 * 20
    assert [int(r["agent_steps"]) for r in rows] == [N * s for s in env_steps]
    # episode_return_mean is the sum over agents: N x the per-agent figure; a bird loses heat every step
    for r in rows:
        total, per = float(r["episode_return_mean_sum_agents"]), float(r["episode_return_mean_per_agent"])
        assert math.isfinite(total) and total < 0 and total == pytest.approx(N * per)
    assert cfg["iterations_done"] == 2 and (run / "checkpoint").is_dir()
    assert train_rllib.is_rllib_run(run)
    # resume: the restored algorithm continues its own counters
    cfg = train_rllib.main(["--resume", str(run), "--iterations", "3"])
    rows = _curve(run)
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3]
    assert int(rows[2]["env_steps"]) > int(rows[1]["env_steps"])
    assert cfg["iterations_done"] == 3
    # the saved policy: deterministic actions in [-1, 1] for a batch of observations
    policy = train_rllib.RLlibPolicy(run)
    obs = np.zeros((N, 10), dtype=np.float32)
    act = policy(obs)
    assert act.shape == (N, 2) and np.all(np.abs(act) <= 1.0)
    np.testing.assert_array_equal(act, policy(obs))
    # evaluated through agents.evaluate, as an SB3 model is
    env_kwargs = json.loads((run / "config.json").read_text())["env_kwargs"]
    res = evaluate.run_episode("learned", 0, env_kwargs, model_path=str(run), record_every=5.0)
    assert res["row"]["policy"] == "learned" and res["row"]["simulated_s"] == pytest.approx(CYCLES * 5.0)
    assert math.isfinite(res["row"]["mean_heat_loss_w"])


def test_resume_needs_a_run_folder(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        train_rllib.parse_args(["--resume", str(tmp_path)])
    assert exc.value.code == 2
    assert "not a run folder" in capsys.readouterr().err
