"""Does selfishness make huddles? The experiment, resumable, from one command.

    python -m agents.experiment --config agents/experiment_config.json            # the full protocol
    python -m agents.experiment --config agents/experiment_config.json --out /tmp/x --results-dir /tmp/x/results
    python -m agents.experiment scenes --config agents/experiment_config.json     # rule pilot of the candidate scenes
    python -m agents.experiment cost --config agents/experiment_config.json       # measured cost of one training run

Conditions (``conditions`` in the config):

* ``learned``: one PPO policy shared by every bird (each rewarded for its own heat loss);
* ``learned_capped``: the same, trained and tested with the walking-speed cap ``max_speed`` set to the
  rule's measured walking speed (speed-matched: learned birds no faster than the rule's);
* ``learned_weather``: the same, trained and its checkpoint chosen under changing weather (``weather_training``:
  by default ``weather="random"``, a schedule drawn from each reset's seed), tested on every test field as the
  others are;
* ``rule``: the article's rule b(T_wc) ê with the scene's calibrated drive;
* ``rule_fast``: the rule with its ``drive_slope`` raised until its birds walk at the learned birds'
  measured walking speed (speed-matched: the rule as fast as the learned birds);
* ``random``, ``still``: uniform random drives, no drive;
* ``learned_in_rule`` (invasion): one learned bird (bird 0, ``HuddleFocal-v0``, its own training runs)
  among rule birds;
* ``rule_in_learned`` (invasion): one rule bird (bird 0) among birds of a shared learned policy.
* ``br_in_learned``, ``br_in_rule`` (best responses): ``br_deviants`` birds learn a fresh policy among frozen learned
  (rule) residents; ``br1_in_learned``: one bird does, among frozen learned residents (1 of N);
* ``cross_play``: the colony in groups, each the chosen policy of another training seed.

Seeds: training runs use ``agents.train --seed s`` (its envs reset with s … s + n_envs·N − 1);
checkpoints (every ``model*.zip`` a run leaves) are chosen on the validation start seeds; every
condition is tested on the test start seeds. The three sets are checked disjoint before anything runs.

Resumable: every training run is a folder ``<out>/train/<condition>_s<seed>`` with ``done.json`` once
finished (an unfinished one is trained again from scratch), every episode one
``<out>/episodes/<split>/<name>.json`` (+ ``.npz``); the measurements (walking speeds, the fast rule's
slope) and checkpoint choices are files too. A rerun does only what is missing, then rewrites the
results from the stored episodes: ``<results-dir>/selfish_experiment.csv`` (one row per condition ×
training seed × test seed), ``selfish_experiment.md`` (means with 95 % percentile-bootstrap intervals
over training seeds with Student's t-intervals beside them, paired differences, invasion tests), figures ``selfish_experiment_*.png`` and the
chosen models with their configs under ``selfish_experiment_models/``.

Layout: :mod:`~agents.experiment.config` (conditions, defaults, seed splits), :mod:`~agents.experiment.episodes`
(a condition's policies, one episode's row), :mod:`~agents.experiment.tasks` (resumable tasks and their pool),
:mod:`~agents.experiment.protocol` (the protocol in order), :mod:`~agents.experiment.tables` and
:mod:`~agents.experiment.plots` (results), :mod:`~agents.experiment.cli` (the command line).
"""

from agents.experiment.cli import cost, episode_count, main, parse_args, scene_pilot
from agents.experiment.config import (
    CONDITION_SPEC,
    CONDITIONS,
    CSV_COLUMNS,
    DEFAULTS,
    METRICS,
    check_seed_splits,
    env_kwargs,
    load_config,
    training_reset_seeds,
)
from agents.experiment.episodes import dynamics_outcomes, follow_rule_mask, make_policy, run_episode
from agents.experiment.protocol import Protocol
from agents.experiment.tasks import episode_task, run_tasks, train_task

__all__ = ["CONDITIONS", "CONDITION_SPEC", "CSV_COLUMNS", "DEFAULTS", "METRICS", "Protocol", "check_seed_splits",
           "cost", "dynamics_outcomes", "env_kwargs", "episode_count", "episode_task", "follow_rule_mask", "load_config",
           "main", "make_policy", "parse_args", "run_episode", "run_tasks", "scene_pilot", "train_task",
           "training_reset_seeds"]
