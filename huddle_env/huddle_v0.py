"""``huddle_v0``: the PettingZoo environment (``env``, ``parallel_env``, ``raw_env``).

``parallel_env(**kwargs)`` is the native parallel API; ``env(**kwargs)`` its
AEC conversion with PettingZoo's usual order-enforcing wrappers; ``raw_env``
the AEC env without them. Also ``pettingzoo.make("parallel", "huddle-v0")``.
See :class:`huddle_env.envs.parallel.HuddleParallelEnv` for the documentation.
"""

from __future__ import annotations

from pettingzoo.utils import conversions, wrappers

from huddle_env.envs.parallel import HuddleParallelEnv


def parallel_env(**kwargs) -> HuddleParallelEnv:
    """The parallel environment; keywords as :class:`HuddleParallelEnv`."""
    return HuddleParallelEnv(**kwargs)


class HuddleAEC(conversions.parallel_to_aec_wrapper):
    """PettingZoo's parallel-to-AEC conversion, checking each action at its agent's own turn.

    PettingZoo's converter buffers the actions of a cycle and hands them to the
    parallel env when the last agent acts, so a bad action (NaN, wrong shape)
    would be refused only then, and stay buffered: every later call would
    raise. Here it is refused when it is given, and nothing is buffered.
    """

    def step(self, action):
        agent = self.agent_selection
        if not (self.terminations.get(agent, False) or self.truncations.get(agent, False)):
            if self.env.sim is None:
                raise ValueError("step() called on an un-reset environment; call reset() first")
            self.env.check_action(agent, action)  # raises before anything is buffered
        super().step(action)

    def observe(self, agent):
        self.env._check_agent(agent)  # ValueError naming the agents for a name that is none of them
        if agent not in getattr(self, "_observations", {}):
            raise ValueError(f"observe({agent!r}): {agent} has no observation now (the episode has ended or was "
                             "not reset); call reset()")
        return super().observe(agent)

    def last(self, observe: bool = True):
        agent = self.agent_selection if hasattr(self, "agent_selection") else None
        if agent is None or agent not in getattr(self, "_cumulative_rewards", {}) or \
                agent not in getattr(self, "_observations", {}):
            raise ValueError("last(): no agent is selected (the episode has ended or was not reset); call reset()")
        return super().last(observe)


class _OrderEnforcing(wrappers.OrderEnforcingWrapper):
    """PettingZoo's order-enforcing wrapper, whose ``last()`` is the environment's own (a one-line ValueError
    once no agent is selected)."""

    def last(self, observe: bool = True):
        if not getattr(self, "_has_reset", True):
            return super().last(observe)  # the wrapper's own order error
        return self.env.last(observe)


def raw_env(**kwargs):
    """The AEC conversion of the parallel env, without wrappers."""
    return HuddleAEC(HuddleParallelEnv(**kwargs))


def env(**kwargs):
    """The AEC environment with the order-enforcing and bounds-asserting wrappers."""
    aec = raw_env(**kwargs)
    aec = _OrderEnforcing(aec)
    return aec


__all__ = ["HuddleAEC", "HuddleParallelEnv", "env", "parallel_env", "raw_env"]
