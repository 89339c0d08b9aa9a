"""PettingZoo parallel environment over one :class:`~huddle_env.sim.simulation.Simulation`.

No physics here: the env turns actions into drives, steps the simulation for
one decision interval, and reads observations and rewards back.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from huddle_env import limits
from huddle_env.colony import thermal
from huddle_env.colony.bodies import clip_drive
from huddle_env.envs import observations as _obs
from huddle_env.errors import NumericalInstabilityError
from huddle_env.scene import Scene
from huddle_env.sim.simulation import Simulation

if TYPE_CHECKING:  # matplotlib is imported by the human render mode only
    from matplotlib.figure import Figure

#: energy cost of walking, J per metre walked (assumption: small next to the
#: heat loss of an exposed bird, ~8 W × a 5 s decision = 40 J vs 2.5 m × 2 J/m
#: at full speed, so it discourages jitter without forbidding movement).
DEFAULT_WALKING_COST = 2.0
#: the largest walking_cost accepted, J/m: 500 x the default, a bird's whole 5-s decision at its walking speed
#: then costs about 100 x the heat it loses over it (the reward stays bounded)
MAX_WALKING_COST = 1000.0


INFO_KEYS = ("heat_loss_w", "energy_lost_j", "distance_m", "t_wc", "in_tnz")


def agent_infos(arrays: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """One ``infos`` dict per agent (Python floats and bools) from the (N,) arrays of
    :meth:`HuddleParallelEnv.info_arrays`, agent i at i."""
    cols = [arrays[k].tolist() for k in INFO_KEYS]
    return [dict(zip(INFO_KEYS, values)) for values in zip(*cols)]


class HuddleParallelEnv(ParallelEnv):
    """Emperor penguins in the Antarctic wind, each rewarded only for its own warmth.

    ## Description
    A 2-D Navier–Stokes wind field on a grid is coupled two ways to penguins
    (SPH particles): the wind and the air temperature set each penguin's
    wind-chill temperature T_wc and its metabolic heat loss
    MR = C (T_b − T_wc) A; the penguins block the wind and warm the air
    (Gu, Christian & Woodson 2018, PLoS ONE 13(8): e0203231). Each penguin is
    an agent that chooses its own drive (a walking acceleration) every
    ``decision_interval`` simulated seconds.

    ## Action Space
    ``Box(-1, 1, (2,), float32)`` per agent: the penguin's drive (x, y) in units
    of the scene's ``max_drive`` (m/s²). Components are clipped to [−1, 1] and
    the vector to norm 1; NaN or inf raise ``ValueError`` naming the agent.
    The drive replaces the article's rule b(T_wc) ê; bodies still cannot
    overlap and speeds stay below ``max_speed``.

    ## Observation Space
    ``Box(low, high, (10,), float32)`` per agent, egocentric:

    | index | observation | unit | bounds |
    |---|---|---|---|
    | 0 | wind chill T_wc | °C | [-100, 60] |
    | 1 | exposed temperature T_exp | °C | [-100, 60] |
    | 2 | local wind u (along x) | m/s | [-60, 60] |
    | 3 | local wind v (along y) | m/s | [-60, 60] |
    | 4 | own velocity v_x | m/s | [-max_speed, max_speed] |
    | 5 | own velocity v_y | m/s | [-max_speed, max_speed] |
    | 6 | heading to the huddle, x | - | [-1, 1] |
    | 7 | heading to the huddle, y | - | [-1, 1] |
    | 8 | distance to the huddle | m | [0, domain diagonal] |
    | 9 | local density | birds/m² | [0, ρ_max] for every N (``observations.density_bound``: from h and the hard core) |

    ## Rewards
    Selfish: ``r_i = −(E_i + walking_cost · d_i) / E_ref`` with E_i the
    penguin's own metabolic heat lost over the step (J), d_i the distance it
    walked (m), and ``E_ref = C (T_b − LCT) A · decision_interval`` the heat a
    bird at the lower critical temperature loses in one step — so a bird at
    the edge of the thermo-neutral zone earns −1 per step, an exposed bird at
    −36 °C wind chill about −1.55, one at 20 °C about −0.37. No shared term.

    ## Starting State
    The scene's ``placement`` (default: uniform random in ``placement_region``)
    drawn from the reset seed; the wind spun up; air at ambient. With
    ``weather="random"`` each episode's weather is drawn from the reset seed
    too (huddle_env.weather; docs/weather.md); the spaces keep their shapes.

    ## Episode End
    No termination (no penguin leaves). Truncation of all agents after
    ``max_cycles`` steps (default: the scene's duration / decision_interval;
    article: 2 h).

    ## Arguments
    ``scene`` ("paper" | "training" or a :class:`Scene`), ``n_penguins``,
    ``decision_interval`` (s, a whole number of coupling steps),
    ``max_cycles``, ``walking_cost`` (J/m), ``render_mode``
    ("rgb_array" | "human" | None), and any scene field by name
    (``air_temperature=-40.0``, ``weather="random"``). Unknown keywords raise ``ValueError``.

    ## Version History
    * v0: initial release.
    """

    metadata: dict[str, Any] = {"name": "huddle_v0", "render_modes": ["rgb_array", "human"], "render_fps": 10,
                "is_parallelizable": True}

    def __init__(self, scene: str | Scene = "training", n_penguins: int | None = None,
                 decision_interval: float = 5.0, max_cycles: int | None = None,
                 walking_cost: float = DEFAULT_WALKING_COST, render_mode: str | None = None,
                 **scene_fields: Any) -> None:
        if isinstance(scene, Scene):
            base = scene
        elif isinstance(scene, str):
            if n_penguins is not None:
                scene_fields["n_penguins"] = n_penguins
            # a weather is the preset's to fit (Scene.open_ice adds the band across y for a turning wind)
            base = Scene.preset(scene, **scene_fields) if "weather" in scene_fields else Scene.preset(scene)
        else:
            raise ValueError(f"scene must be 'paper', 'training', 'open_ice' or a Scene; got {scene!r}")
        if n_penguins is not None:
            scene_fields["n_penguins"] = n_penguins
        self.scene = base.replace(**scene_fields) if scene_fields else base
        dt = self.scene.numerics.coupling_dt
        if (isinstance(decision_interval, bool) or not isinstance(decision_interval, (int, float, np.integer, np.floating))
                or not math.isfinite(decision_interval) or decision_interval <= 0):
            raise ValueError(f"decision_interval must be a finite time > 0 in s; got {decision_interval!r}")
        limits.check(self.scene, float(decision_interval), placement=True)  # the decision's cost, before any per-agent object
        k = decision_interval / dt
        if abs(k - round(k)) > 1e-6 or round(k) < 1:
            raise ValueError(f"decision_interval = {decision_interval} s must be a whole number (>= 1) of "
                             f"coupling_dt = {dt} s")
        self.decision_interval = float(decision_interval)
        self.steps_per_decision = int(round(k))
        if max_cycles is None:
            max_cycles = int(math.ceil(self.scene.numerics.duration / self.decision_interval - 1e-9))
        if isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer)) or max_cycles < 1:
            raise ValueError(f"max_cycles must be an integer >= 1; got {max_cycles!r}")
        if max_cycles * self.steps_per_decision > limits.LIMITS["coupling_steps_per_run"]:
            raise ValueError(f"max_cycles = {max_cycles} gives {max_cycles * self.steps_per_decision:.3g} coupling "
                             f"steps; at most {limits.LIMITS['coupling_steps_per_run']:.3g} (limit "
                             "coupling_steps_per_run in huddle_env.limits)")
        self.max_cycles = int(max_cycles)
        if (isinstance(walking_cost, bool) or not isinstance(walking_cost, (int, float, np.integer, np.floating))
                or not math.isfinite(walking_cost) or not 0 <= walking_cost <= MAX_WALKING_COST):
            raise ValueError(f"walking_cost must be an energy per metre in [0, {MAX_WALKING_COST:g}] J/m; "
                             f"got {walking_cost!r}")
        self.walking_cost = float(walking_cost)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None; got {render_mode!r}")
        self.render_mode = render_mode
        p, b = self.scene.penguins, self.scene.behaviour
        self.energy_scale = p.conductance * (p.body_temperature - b.lower_critical_temperature) * p.exposed_area \
            * self.decision_interval
        n = p.n_penguins
        self.possible_agents = [f"penguin_{i}" for i in range(n)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        low, high = self._bounds = _obs.observation_bounds(self.scene)
        self._observation_space = spaces.Box(low, high, dtype=np.float32)
        self._action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_spaces = {a: self._observation_space for a in self.possible_agents}
        self.action_spaces = {a: self._action_space for a in self.possible_agents}
        lx, ly = self.scene.domain.length_x, self.scene.domain.length_y
        st_low = np.concatenate([np.zeros(2 * n), np.full(2 * n, -b.max_speed), np.full(n, -100.0), [0.0]])
        st_high = np.concatenate([np.tile([lx, ly], n), np.full(2 * n, b.max_speed), np.full(n, 60.0), [self.max_cycles * self.decision_interval]])
        self.state_space = spaces.Box(st_low.astype(np.float32), st_high.astype(np.float32), dtype=np.float32)
        self.agents: list[str] = []
        self.sim: Simulation | None = None
        self._np_random = np.random.default_rng()
        self._cycles = 0
        self._figure: Figure | None = None

    # ----------------------------------------------------------------- spaces
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._action_space

    def _check_agent(self, agent: Any) -> None:
        if agent not in self.agent_name_mapping:
            raise ValueError(f"unknown agent {agent!r}; agents are penguin_0 … penguin_{len(self.possible_agents) - 1}")

    # ------------------------------------------------------------------ reset
    @staticmethod
    def _check_seed(seed: Any) -> None:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer or None; got {seed!r}")

    def _new_episode(self, seed: int | None) -> np.ndarray:
        """A new simulation from the env's seeded stream; returns its (N, 10) observations."""
        if seed is not None:
            self._np_random = np.random.default_rng(int(seed))
        sim_seed = int(self._np_random.integers(0, 2**63 - 1))
        self.sim = Simulation(self.scene, seed=sim_seed)
        self.agents = list(self.possible_agents)
        self._cycles = 0
        return _obs.build_observations(self.sim, self._bounds)

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._check_seed(seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None; got {options!r}")
        obs = self._new_episode(seed)
        assert self.sim is not None  # _new_episode made it
        infos = self._infos(np.zeros(self.sim.n_penguins), np.zeros(self.sim.n_penguins))
        return {a: obs[i] for i, a in enumerate(self.agents)}, infos

    # ------------------------------------------------------------------- step
    def _actions_to_drive(self, actions: Any) -> np.ndarray:
        if self.sim is None or not self.agents:
            raise ValueError("step() called on a finished or un-reset episode; call reset() first")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict {{agent: action}}; got {type(actions).__name__}")
        for a in actions:
            self._check_agent(a)
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions missing for {len(missing)} agent(s), e.g. {missing[0]!r}; every live agent acts")
        drive = np.empty((self.sim.n_penguins, 2))
        idx = self.agent_name_mapping
        try:  # fast path: every action a real (2,) array; one finiteness check for all
            vals = [actions[a] for a in self.agents]
            if all(type(v) is np.ndarray and v.shape == (2,) and v.dtype.kind in "biuf" for v in vals):
                drive[[idx[a] for a in self.agents]] = np.stack(vals)
                if np.isfinite(drive).all():
                    return drive
        except (TypeError, ValueError):
            pass
        for a in self.agents:  # the checked path: names the first bad agent
            drive[idx[a]] = self.check_action(a, actions[a])
        return drive  # clipped by the simulation (huddle_env.colony.bodies.clip_drive)

    def check_action(self, agent: str, action: Any) -> np.ndarray:
        """One agent's action as a float64 (2,) array, or ``TypeError``/``ValueError`` naming the agent
        (non-real dtype, wrong shape, NaN or inf). Used by :meth:`step` and by the AEC conversion at
        each agent's own turn."""
        raw = np.asarray(action)
        if raw.dtype.kind not in "biuf":
            raise TypeError(f"action of {agent!r} must be real numbers (bool/int/float); got dtype {raw.dtype}")
        try:
            act = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise TypeError(f"action of {agent!r} must be numeric of shape (2,); got {action!r}") from None
        if act.shape != (2,):
            raise ValueError(f"action of {agent!r} must have shape (2,); got {np.shape(action)}")
        if not np.all(np.isfinite(act)):
            raise ValueError(f"action of {agent!r} holds NaN or inf: {act.tolist()}")
        return act

    def step(self, actions: dict):
        drive = self._actions_to_drive(actions)  # validated before anything changes
        obs, rew, trunc, energy, dist = self._advance(drive)
        agents = self.agents
        observations = {a: obs[self.agent_name_mapping[a]] for a in agents}
        rewards = {a: float(rew[self.agent_name_mapping[a]]) for a in agents}
        terminations = {a: False for a in agents}
        truncations = {a: trunc for a in agents}
        infos = self._infos(energy, dist)
        if trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _advance(self, drive: np.ndarray, follow_rule: np.ndarray | None = None):
        """One decision with a checked (N, 2) drive: (obs (N, 10) float32, rewards (N,), truncated,
        energy (N,) J, distance (N,) m). The dict API above and the array API below share it."""
        sim = self.sim
        assert sim is not None  # the callers checked that an episode runs
        start = sim.time
        try:
            energy, dist = sim.steps(self.steps_per_decision, drive, follow_rule)
        except NumericalInstabilityError as err:  # what drove it, in the same one line
            raise err.at(context=_decision_context(self._cycles, start, start + self.decision_interval,
                                                   clip_drive(drive))) from err
        self._cycles += 1
        rew = -(energy + self.walking_cost * dist) / self.energy_scale
        obs = _obs.build_observations(sim, self._bounds)
        return obs, rew, self._cycles >= self.max_cycles, energy, dist

    # ------------------------------------------------------------ array API
    def reset_arrays(self, seed: int | None = None) -> np.ndarray:
        """:meth:`reset` without the dicts: the (N, 10) float32 observations, agent i in row i."""
        self._check_seed(seed)
        return self._new_episode(seed)

    def step_arrays(self, actions: Any, follow_rule: Any = None
                    ) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray, np.ndarray]:
        """:meth:`step` for every agent at once, without the dicts (what a vectorised env calls).

        :param actions: (N, 2) real array, agent i in row i (clipped as :meth:`step` clips them).
        :param follow_rule: optional (N,) booleans: agents that follow the scene's built-in rule (the
            article's b(T_wc) ê and, with ``relocation_drive`` > 0, relocation round the huddle),
            re-evaluated every coupling step as in a rollout; their rows of ``actions`` are ignored.
        :return: observations (N, 10) float32, rewards (N,) float64, truncated (one flag: every
            agent's episode ends together), heat lost (N,) J and distance walked (N,) m over the step.
            The same numbers :meth:`step` returns in its dicts, bit for bit. After truncation call
            :meth:`reset_arrays` (or :meth:`reset`).
        """
        if self.sim is None or not self.agents:
            raise ValueError("step_arrays() called on a finished or un-reset episode; call reset() first")
        act = np.asarray(actions)
        n = self.sim.n_penguins
        if act.dtype.kind not in "biuf":
            raise TypeError(f"actions must be real numbers, shape ({n}, 2); got dtype {act.dtype}")
        if act.shape != (n, 2):
            raise ValueError(f"actions must have shape ({n}, 2) (one row per agent); got {act.shape}")
        drive = act.astype(np.float64)
        if not np.isfinite(drive).all():
            bad = int(np.argwhere(~np.isfinite(drive))[0, 0])
            raise ValueError(f"action of {self.possible_agents[bad]!r} holds NaN or inf: {act[bad].tolist()}")
        obs, rew, trunc, energy, dist = self._advance(drive, follow_rule)  # clipped by the simulation
        if trunc:
            self.agents = []
        return obs, rew, trunc, energy, dist

    def info_arrays(self, energy: np.ndarray, dist: np.ndarray) -> dict[str, np.ndarray]:
        """What ``infos[agent]`` holds, for every agent as (N,) arrays (agent i at i): heat_loss_w,
        energy_lost_j and distance_m over the step (the ``energy``/``dist`` given), t_wc, in_tnz."""
        sim, b = self.sim, self.scene.behaviour
        assert sim is not None, "info_arrays() called before reset()"
        tnz = thermal.in_thermoneutral_zone(sim.t_wc, lower=b.lower_critical_temperature,
                                            upper=b.upper_critical_temperature)
        return {"heat_loss_w": sim.heat_loss, "energy_lost_j": energy, "distance_m": dist, "t_wc": sim.t_wc,
                "in_tnz": tnz}

    def _infos(self, energy: np.ndarray, dist: np.ndarray) -> dict:
        rows = agent_infos(self.info_arrays(energy, dist))
        return {a: rows[i] for a, i in self.agent_name_mapping.items() if a in self.agents}

    # ------------------------------------------------------------------ state
    def state(self) -> np.ndarray:
        """Global state: positions (2N, m), velocities (2N, m/s), T_wc (N, °C), time (s), float32. The positions
        are in the simulation's frame, inside the domain (on open ice the frame follows the colony: they move by
        whole cells at a shift; ``sim.frame_offset`` is the frame's place on the ground)."""
        if self.sim is None:
            raise ValueError("state() called before reset()")
        s = self.sim
        vec = np.concatenate([s.positions.ravel(), s.velocities.ravel(), np.clip(s.t_wc, -100, 60), [s.time]])
        return vec.astype(np.float32)

    # ---------------------------------------------------------------- render
    def render(self, *args: Any, **kwargs: Any):
        """``rgb_array``: a uint8 (H, W, 3) frame; ``human``: shows it; None: warns and returns None."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.sim is None:
            raise ValueError("render() called before reset()")
        from huddle_env.analysis.rendering import render_frame

        s = self.sim
        frame = render_frame(s.wind_speed_field(), s.positions, s.t_wc, s.grid.spacing,
                             self.scene.penguins.body_radius,
                             pixels_per_metre=max(2.0, min(12.0, 800.0 / self.scene.domain.length_x)))
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._figure is None:
            plt.ion()
            self._figure = plt.figure("huddle_v0")
            self._image = self._figure.add_subplot(111).imshow(frame)
            self._figure.axes[0].set_axis_off()
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None


def _decision_context(index: int, start: float, end: float, drive: np.ndarray) -> str:
    """``decision 12 (t = 60–65 s; actions x in [-1, 1], y in [-0.98, 1], largest norm 1)``: the decision
    a step failed in and the extremes of its (clipped) actions."""
    d = np.asarray(drive, dtype=float).reshape(-1, 2)
    if d.size == 0:
        return f"decision {index} (t = {start:g}–{end:g} s)"
    norm = float(np.hypot(d[:, 0], d[:, 1]).max())
    return (f"decision {index} (t = {start:g}–{end:g} s; actions x in [{d[:, 0].min():.3g}, {d[:, 0].max():.3g}], "
            f"y in [{d[:, 1].min():.3g}, {d[:, 1].max():.3g}], largest norm {norm:.3g})")
