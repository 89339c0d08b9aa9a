"""Learned policies for ``huddle_env``: PPO with one policy shared by all penguins, or one focal learner.

* :mod:`agents.vec_env` — :class:`~agents.vec_env.SB3ParallelVecEnv`, an SB3 ``VecEnv``
  with one sub-env per penguin (needs the ``train`` extra: stable-baselines3, torch);
* :mod:`agents.train` — ``python -m agents.train``: PPO training, model, config and learning curve;
* :mod:`agents.evaluate` — ``python -m agents.evaluate``: learned vs rule, random and standing-still.

Nothing is imported here, so ``import agents`` works without the extra.
"""
