"""Baseline policies and the rule rollout (run from the repository root: ``python -m baselines.rollout``)."""
