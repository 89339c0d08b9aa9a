"""The baseline policies, kept importable as ``baselines.rule_policy``; they live in :mod:`huddle_env.envs.policies`."""

from huddle_env.envs.policies import RandomPolicy, RulePolicy, StandStillPolicy

__all__ = ["RandomPolicy", "RulePolicy", "StandStillPolicy"]
