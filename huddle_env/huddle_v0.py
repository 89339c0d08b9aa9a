"""``huddle_v0``: the PettingZoo environment (``env``, ``parallel_env``, ``raw_env``).

``parallel_env(**kwargs)`` is the native parallel API; ``env(**kwargs)`` its
AEC conversion with PettingZoo's usual order-enforcing wrappers; ``raw_env``
the AEC env without them. Also ``pettingzoo.make("parallel", "huddle-v0")``.
See :class:`huddle_env.penguin_env.HuddleParallelEnv` for the documentation.
"""

from __future__ import annotations

from pettingzoo.utils import conversions, wrappers

from .penguin_env import HuddleParallelEnv


def parallel_env(**kwargs) -> HuddleParallelEnv:
    """The parallel environment; keywords as :class:`HuddleParallelEnv`."""
    return HuddleParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC conversion of the parallel env, without wrappers."""
    return conversions.parallel_to_aec(HuddleParallelEnv(**kwargs))


def env(**kwargs):
    """The AEC environment with the order-enforcing and bounds-asserting wrappers."""
    aec = raw_env(**kwargs)
    aec = wrappers.OrderEnforcingWrapper(aec)
    return aec


__all__ = ["HuddleParallelEnv", "env", "parallel_env", "raw_env"]
