"""Reference policies for the environments: observation → action, importable from the installed package.

* :class:`ArticleRulePolicy` — the article's hand-coded rule b(T_wc) ê, without relocation (the
  *article rule*; the simulation's built-in rule, :meth:`~huddle_env.sim.simulation.Simulation.rule_drive`,
  is the *rule with relocation*: cold edge birds walk round the huddle, docs/model.md). Uses only what the
  observation holds (index 0, the bird's wind chill, and 6–7, its heading to the
  huddle); the scene's behaviour parameters (LCT, UCT, drive slope, max drive) are
  the policy's own constants. The implementation lives in
  :func:`huddle_env.envs.observations.article_rule_action` (one home, shared with the focal
  env's rule followers).
* :class:`StandStillPolicy` — never walks.
* :class:`RandomPolicy` — uniform random drives from its own seeded stream.

    from huddle_env.huddle_v0 import parallel_env
    from huddle_env.envs.policies import ArticleRulePolicy

    env = parallel_env(scene="training", n_penguins=30)
    obs, infos = env.reset(seed=0)
    policy = ArticleRulePolicy(env.scene)
    while env.agents:
        obs, rewards, terminations, truncations, infos = env.step(policy.act(obs))
"""

from __future__ import annotations

import numpy as np

from huddle_env.envs.observations import article_rule_action
from huddle_env.scene import Behaviour, Scene

__all__ = ["RandomPolicy", "ArticleRulePolicy", "StandStillPolicy"]


class ArticleRulePolicy:
    """``policy(obs) -> action`` for one observation (10,) or a batch (n, 10)."""

    def __init__(self, behaviour: Behaviour | Scene | None = None) -> None:
        if isinstance(behaviour, Scene):
            behaviour = behaviour.behaviour
        self.behaviour = behaviour if behaviour is not None else Behaviour()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return article_rule_action(obs, self.behaviour)

    def act(self, observations: dict) -> dict:
        """Parallel-API helper: {agent: obs} → {agent: action}."""
        agents = list(observations)
        if not agents:
            return {}
        acts = article_rule_action(np.stack([observations[a] for a in agents]), self.behaviour)
        return {a: acts[i] for i, a in enumerate(agents)}


class StandStillPolicy:
    """Never walks (drive 0)."""

    def act(self, observations: dict) -> dict:
        return {a: np.zeros(2, dtype=np.float32) for a in observations}


class RandomPolicy:
    """Uniform random drives in [−1, 1]², from its own seeded stream."""

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, observations: dict) -> dict:
        return {a: self.rng.uniform(-1.0, 1.0, 2).astype(np.float32) for a in observations}
